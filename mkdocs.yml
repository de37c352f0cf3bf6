# The documentation site: `pip install -e ".[docs]" && mkdocs build --strict` (CI builds it
# so, every warning an error: a broken link or anchor, a page outside the navigation, a
# reference the API pages cannot resolve).
site_name: flexsense
site_description: Sensorless identification and external-torque estimation for flexible multi-mass drives
docs_dir: docs
site_dir: site
theme:
  name: material
  features:
    - navigation.sections
    - content.code.copy
markdown_extensions:
  - tables
  - admonition
  - toc:
      permalink: true
  - pymdownx.superfences
  - pymdownx.snippets:
      base_path: ["."]
      check_paths: true
plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          paths: ["."]
          options:
            docstring_style: numpy
            show_source: false
            show_root_heading: false
            members_order: source
            filters: ["!^_"]
validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn
nav:
  - Home: index.md
  - User guide:
      - Logs: logs.md
      - Plant files: plant-files.md
      - Excitation design: excitation.md
      - Identification: identification.md
      - "The paper's estimator": paper-estimator.md
      - Model-based estimation: estimation.md
      - Batch jobs: batch.md
      - Watching a drive: monitor.md
      - Reports: report.md
      - Sensorless torque control: control.md
      - The filter as C: export.md
      - Verdicts you can trust: verdicts.md
      - What a bad input gets: bad-input.md
      - Real rigs: real-rigs.md
  - Design:
      - Conventions: conventions.md
      - Layout: layout.md
      - Python API: api.md
      - Paper equations → code: equations.md
  - API reference:
      - flexsense: reference/flexsense.md
      - flexsense.plant: reference/plant.md
      - flexsense.io: reference/io.md
      - flexsense.dsp: reference/dsp.md
      - flexsense.excitation: reference/excitation.md
      - flexsense.ident: reference/ident.md
      - flexsense.observers: reference/observers.md
      - flexsense.pipeline: reference/pipeline.md
      - flexsense.report: reference/report.md
      - flexsense.control: reference/control.md
      - flexsense.errors: reference/errors.md
  - Measured: measured.md
  - Changelog: changelog.md
