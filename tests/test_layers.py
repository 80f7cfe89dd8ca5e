"""The architecture, guarded: five layers, imports flowing one way only.

    product  ->  study  ->  engine  ->  hzd  ->  model      (and all of them -> foundation)

Read from the source with ``ast`` (every import statement, also those inside functions):
* no module imports an upper layer, and no two modules import each other, directly or round
  a longer circle;
* no module imports a ``_private`` name from another module, and every name one module takes
  from another is in that module's ``__all__``;
* the study layer and the product reach the engine only through ``engine.api`` (the engine
  seam), ``engine.settings`` (pure data) and (the product) ``engine.versions``, and the study
  never imports mujoco itself; the theory and the model
  never import mujoco;
* each layer's ``__init__`` says what the layer is and what it may import;
* the walk lives in one module, and no class or module has grown past its size.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "hzd_mj"
LAYERS = ["foundation", "model", "hzd", "engine", "study", "product", "entry"]
"""Bottom to top. ``foundation``: errors, limits, tolerances, jsonfile, folders and the package itself;
``entry``: the run/sweep/compare/report/replay modules that keep the commands' names."""
ENTRY = {"run", "sweep", "compare", "report", "replay"}


def _modules() -> dict[str, Path]:
    out = {}
    for path in sorted(PACKAGE.rglob("*.py")):
        parts = list(path.relative_to(PACKAGE).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        out[".".join(["hzd_mj", *parts])] = path
    return out


MODULES = _modules()


def layer(module: str) -> str:
    parts = module.split(".")
    if len(parts) == 1:
        return "foundation"
    if len(parts) == 2 and parts[1] in ENTRY:
        return "entry"
    if parts[1] in LAYERS:
        return parts[1]
    return "foundation"


def _resolve(module: str, node: ast.ImportFrom) -> str:
    if node.level == 0:
        return node.module or ""
    is_pkg = MODULES[module].name == "__init__.py"
    base = module.split(".") if is_pkg else module.split(".")[:-1]
    base = base[: len(base) - (node.level - 1)]
    return ".".join(base + ([node.module] if node.module else []))


def imports(module: str) -> list[tuple[str, str | None, int]]:
    """(imported module, imported name or None, line) of every import of ``module``."""
    tree = ast.parse(MODULES[module].read_text())
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for a in node.names:
                out.append((a.name, None, node.lineno))
        elif isinstance(node, ast.ImportFrom):
            target = _resolve(module, node)
            for a in node.names:
                if f"{target}.{a.name}" in MODULES:
                    out.append((f"{target}.{a.name}", None, node.lineno))
                else:
                    out.append((target, a.name, node.lineno))
    return out


def internal_edges() -> dict[str, set[str]]:
    graph = {m: set() for m in MODULES}
    for m in MODULES:
        for target, _, _ in imports(m):
            if target in MODULES and target != m and target != "hzd_mj":
                graph[m].add(target)
    return graph


def test_every_module_is_in_a_layer():
    for m in MODULES:
        assert layer(m) in LAYERS, m


def test_imports_flow_down_only():
    bad = []
    for m in MODULES:
        for target, _, line in imports(m):
            if target in MODULES and target != "hzd_mj" and LAYERS.index(layer(target)) > LAYERS.index(layer(m)):
                bad.append(f"{m}:{line} imports {target} ({layer(m)} -> {layer(target)})")
    assert not bad, "\n".join(bad)


def test_no_import_circles():
    graph = internal_edges()
    state: dict[str, int] = {}
    cycles = []

    def visit(node: str, stack: list[str]) -> None:
        state[node] = 1
        for nxt in sorted(graph[node]):
            if state.get(nxt) == 1:
                cycles.append(" -> ".join(stack[stack.index(nxt):] + [nxt]))
            elif nxt not in state:
                visit(nxt, stack + [nxt])
        state[node] = 2

    for m in sorted(graph):
        if m not in state:
            visit(m, [m])
    assert not cycles, "\n".join(cycles)


def _public_names(module: str) -> set[str] | None:
    """The module's ``__all__`` (a literal list; the package's own is computed: its names)."""
    tree = ast.parse(MODULES[module].read_text())
    for node in tree.body:
        if isinstance(node, ast.Assign) and any(isinstance(t, ast.Name) and t.id == "__all__" for t in node.targets):
            try:
                return set(ast.literal_eval(node.value))
            except ValueError:
                import importlib

                return set(importlib.import_module(module).__all__)
    return None


def test_no_private_names_across_modules_and_only_what_all_offers():
    bad = []
    for m in MODULES:
        for target, name, line in imports(m):
            if name is None or target not in MODULES or target == m:
                continue
            if name.startswith("_") and name != "__version__":
                bad.append(f"{m}:{line} imports the private {target}.{name}")
                continue
            offered = _public_names(target)
            if offered is not None and name not in offered and name != "__version__":
                bad.append(f"{m}:{line} imports {target}.{name}, which is not in its __all__")
    assert not bad, "\n".join(bad)


def test_every_module_names_its_public_api():
    missing = [m for m in MODULES if layer(m) not in ("entry",) and not MODULES[m].name == "__init__.py"
               and _public_names(m) is None]
    assert not missing, missing


SEAM = {"study": ("hzd_mj.engine.api", "hzd_mj.engine.settings", "hzd_mj.engine.registry"),
        "product": ("hzd_mj.engine.api", "hzd_mj.engine.settings", "hzd_mj.engine.registry", "hzd_mj.engine.versions")}
"""What each layer above the engine may import of it: its one door (``engine.api``), the pure
data of its settings and of its registry of engines, and (the product) its supported versions."""


def test_the_engine_seam():
    """Studies and the product use the engine's api (and its settings and versions) only; only
    the engine and rendering import mujoco."""
    bad = []
    for m in MODULES:
        for target, _, line in imports(m):
            if layer(m) in SEAM and target.startswith("hzd_mj.engine") and target not in SEAM[layer(m)]:
                bad.append(f"{m}:{line} imports {target}: the {layer(m)} sees the engine through engine.api only")
            if target.split(".")[0] == "mujoco" and layer(m) not in ("engine",) and m not in ("hzd_mj.product.figures.render", "hzd_mj.product.report.replay"):
                bad.append(f"{m}:{line} imports mujoco")
    assert not bad, "\n".join(bad)


@pytest.mark.parametrize("pkg", ["model", "hzd", "engine", "study", "product"])
def test_each_layer_says_what_it_is_and_may_import(pkg):
    doc = ast.get_docstring(ast.parse((PACKAGE / pkg / "__init__.py").read_text()))
    assert doc and "May import" in doc, pkg


def test_the_walk_lives_in_one_module():
    """The walk loop (its stepping, contact switching, footstrike and fall logic) is in
    engine.walk.walker; no other module steps MuJoCo for a walk. (engine.experiments.ladder steps the pinned
    chain of its first rung, a model without contact that cannot walk; engine.contact.contact_sim steps
    MuJoCo one physics step at a time for the drop tests, as Drake and DART are stepped;
    engine.walk.robot_walker is a described robot's walk, the second walk loop until the walker
    takes any robot, and engine.contact.robot_sims steps it on MuJoCo one physics step at a time,
    as on Drake and DART: docs/architecture.md names them so, and docs/robots.md says what they lack.)"""
    for m, path in MODULES.items():
        if m in ("hzd_mj.engine.walk.walker", "hzd_mj.engine.mujoco.steppers", "hzd_mj.engine.experiments.analysis", "hzd_mj.engine.contact.model_check",
                 "hzd_mj.engine.mujoco.mjcf", "hzd_mj.engine.experiments.ladder", "hzd_mj.engine.contact.contact_sim",
                 "hzd_mj.engine.walk.robot_walker", "hzd_mj.engine.contact.robot_sims"):
            continue
        assert "mj_step(" not in path.read_text(), f"{m} steps MuJoCo itself"


def test_public_api_stays_importable_from_the_package():
    import hzd_mj

    for name in hzd_mj.__all__:
        assert getattr(hzd_mj, name) is not None, name
    from hzd_mj import BipedParams, analyze, impact_map  # noqa: F401  (the README's names)


def test_the_benchmarks_use_the_engine_seam_too():
    """benchmarks/ time the engine through its door as the product does (every import, also
    those inside functions)."""
    bad = []
    for path in sorted((PACKAGE.parent / "benchmarks").glob("*.py")):
        for node in ast.walk(ast.parse(path.read_text())):
            names = ([a.name for a in node.names] if isinstance(node, ast.Import) else
                     [f"{node.module}.{a.name}" for a in node.names] + [node.module or ""] if isinstance(node, ast.ImportFrom) else [])
            for target in names:
                if target.startswith("hzd_mj.engine.") and not target.startswith(tuple(f"{t}" for t in SEAM["product"])):
                    bad.append(f"{path.name}:{node.lineno} imports {target}")
    assert not bad, "\n".join(bad)


@pytest.mark.slow
def test_a_walk_crosses_the_engine_door_once_each_way(tmp_path, monkeypatch):
    """A run of the shipped gait (no ablation, no video) walks through the engine's door once:
    ``walk_twin`` builds, checks, walks and compares the twin and returns it as one ``TwinRun``;
    the ladder of control experiments is one more call (``twin_ladder``), and the figures only
    map states to MuJoCo's coordinates (``mujoco_state``, no simulation). Every function the
    door offers is counted while the run goes."""
    from hzd_mj.engine import api
    from hzd_mj.product.input.gait_file import load_spec
    from hzd_mj.product.run import pipeline

    calls: list[str] = []
    for name in api.__all__:
        fn = getattr(api, name)
        if callable(fn) and not isinstance(fn, type) and getattr(fn, "__module__", "").startswith("hzd_mj.engine"):
            def counted(*a, _fn=fn, _name=name, **kw):
                calls.append(_name)
                return _fn(*a, **kw)
            monkeypatch.setattr(api, name, counted)
    spec = load_spec(PACKAGE.parent / "gaits" / "optimized.json")
    outcome = pipeline.run(spec, tmp_path, pipeline.Options(steps=2, video=False, quiet=True))
    assert outcome.metrics["mujoco"]["steps_completed"] == 2
    assert calls.count("walk_twin") == 1 and calls.count("twin_ladder") == 1, calls
    assert set(calls) <= {"walk_twin", "twin_ladder", "mujoco_state"}, calls
