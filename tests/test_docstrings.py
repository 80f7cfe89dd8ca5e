"""Every public name is documented: each function and class a module offers in its ``__all__``
has a docstring (python-control's habit: a test that reads them). Read with ``ast``, so it
imports nothing."""

from __future__ import annotations

import ast
from pathlib import Path

PACKAGE = Path(__file__).resolve().parents[1] / "hzd_mj"


def _public_undocumented(package: Path = PACKAGE) -> list[str]:
    missing = []
    for path in sorted(package.rglob("*.py")):
        tree = ast.parse(path.read_text())
        public: set[str] = set()
        for node in tree.body:
            if isinstance(node, ast.Assign) and any(isinstance(t, ast.Name) and t.id == "__all__" for t in node.targets):
                try:
                    public = set(ast.literal_eval(node.value))
                except ValueError:  # a computed __all__ (the package's): its names are re-exports
                    public = set()
        for node in tree.body:
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)) and node.name in public:
                if not (ast.get_docstring(node) or "").strip():
                    missing.append(f"{path.relative_to(package.parent)}:{node.lineno} {node.name}")
    return missing


def test_every_public_function_and_class_has_a_docstring():
    missing = _public_undocumented()
    assert not missing, f"{len(missing)} public names without a docstring:\n" + "\n".join(missing)


def test_the_check_sees_a_missing_docstring(tmp_path):
    """The reader is not blind: a module with an undocumented public function is caught."""
    pkg = tmp_path / "hzd_mj"
    pkg.mkdir()
    (pkg / "m.py").write_text('__all__ = ["f", "g"]\n\ndef f():\n    """Documented."""\n\ndef g():\n    return 1\n')
    assert _public_undocumented(pkg) == ["hzd_mj/m.py:6 g"]
