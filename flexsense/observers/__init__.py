"""Reserved: see DESIGN.md."""
