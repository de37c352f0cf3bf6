"""The package's longest functions: lines of code (the docstring, comments and blank lines
left out) and a McCabe-style complexity (1 + the branches: ``if``, loops, ``except``,
boolean operators, comprehension conditions, conditional expressions), the 20 longest and
how many pass 80 and 100 lines.

Run: ``python benchmarks/bench_functions.py [N]`` (instant).
"""

from __future__ import annotations

import ast
import sys
from pathlib import Path

PACKAGE = Path(__file__).resolve().parents[1] / "flexsense"
_BRANCHES = (ast.If, ast.For, ast.While, ast.AsyncFor, ast.ExceptHandler, ast.IfExp,
             ast.comprehension, ast.With, ast.Assert)


def _code_lines(node: ast.FunctionDef | ast.AsyncFunctionDef, lines: list[str]) -> int:
    body = node.body
    start = body[0].lineno
    first = body[0]
    if isinstance(first, ast.Expr) and isinstance(first.value, ast.Constant) \
            and isinstance(first.value.value, str):
        start = first.end_lineno + 1 if first.end_lineno is not None else start
    end = node.end_lineno or start
    return sum(1 for line in lines[start - 1:end]
               if line.strip() and not line.strip().startswith("#"))


def _complexity(node: ast.AST) -> int:
    count = 1
    for child in ast.walk(node):
        if isinstance(child, _BRANCHES):
            count += 1 + (len(child.ifs) if isinstance(child, ast.comprehension) else 0)
        elif isinstance(child, ast.BoolOp):
            count += len(child.values) - 1
    return count


def functions() -> list[tuple[int, int, str]]:
    rows = []
    for path in sorted(PACKAGE.rglob("*.py")):
        text = path.read_text()
        lines = text.splitlines()
        for node in ast.walk(ast.parse(text)):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                rows.append((_code_lines(node, lines), _complexity(node),
                             f"{path.relative_to(PACKAGE.parent)}:{node.lineno} {node.name}"))
    return sorted(rows, reverse=True)


def main(top: int) -> None:
    rows = functions()
    print("| lines of code | complexity | function |\n|---|---|---|")
    for n, c, where in rows[:top]:
        print(f"| {n} | {c} | {where} |")
    print(f"\n{len(rows)} functions; {sum(n > 80 for n, _, _ in rows)} over 80 lines of code, "
          f"{sum(n > 100 for n, _, _ in rows)} over 100; "
          f"{sum(c > 15 for _, c, _ in rows)} with complexity over 15")


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 20)
