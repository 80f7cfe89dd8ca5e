"""The largest modules, classes and functions of hzd_mj: a report, not a limit.

usage: python ci/sizes.py [N]

Size follows the concept (a module is split when it holds two jobs, never compacted to fit a
number), so there is no line cap in the tests; .ci/run prints this report so that growth is
seen and judged. N: how many of each to list (default 12).
"""

from __future__ import annotations

import ast
import sys
from pathlib import Path

PACKAGE = Path(__file__).resolve().parents[1] / "hzd_mj"


def sizes() -> tuple[list, list, list]:
    """(module, lines), (class, lines) and (function, lines), each largest first."""
    modules, classes, functions = [], [], []
    for path in sorted(PACKAGE.rglob("*.py")):
        name = ".".join(path.relative_to(PACKAGE.parent).with_suffix("").parts)
        text = path.read_text(encoding="utf-8")
        modules.append((name, len(text.splitlines())))
        for node in ast.walk(ast.parse(text)):
            if isinstance(node, (ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef)):
                into = classes if isinstance(node, ast.ClassDef) else functions
                into.append((f"{name}.{node.name}", node.end_lineno - node.lineno + 1))
    return tuple(sorted(x, key=lambda item: -item[1]) for x in (modules, classes, functions))


def main(argv: list[str]) -> int:
    top = int(argv[0]) if argv else 12
    for title, rows in zip(("modules", "classes", "functions"), sizes()):
        print(f"largest {title} [lines]:")
        for name, n in rows[:top]:
            print(f"  {n:5d}  {name}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
