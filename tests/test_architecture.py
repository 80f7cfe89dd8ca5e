"""docs/architecture.md against the code: the map of rooms ("The rooms") names every module and
folder that exists and none that does not, and no import crosses from a room to one its row
does not allow.

The map is read from the page itself (its table: room, folder, modules, what it is, may import),
so the page cannot drift: a new module, a moved file or a new import between rooms fails here
until the page says so. (tests/test_layers.py holds the layer order, the engine's door and the
absence of module circles, from the code alone.)
"""

from __future__ import annotations

import ast
import re
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
PAGE = REPO / "docs" / "architecture.md"
TREES = ("hzd_mj", "benchmarks", "scripts", "ci")
"""The folders whose Python files the map covers (tests/ aside: each test file is named for what it tests)."""


def _cells(line: str) -> list[str]:
    return [c.strip() for c in line.strip().strip("|").split("|")]


def _ticked(cell: str) -> list[str]:
    return re.findall(r"`([^`]+)`", cell)


def read_map() -> list[dict]:
    """The rooms' table: one dict a row (room, folder, modules, may)."""
    text = PAGE.read_text(encoding="utf-8")
    section = text.split("## The rooms", 1)[1].split("\n## ", 1)[0]
    rows = []
    for line in section.splitlines():
        if not line.startswith("| `"):
            continue
        room, folder, modules, _what, may = _cells(line)
        (room,), (folder,) = _ticked(room), _ticked(folder)
        rows.append({"room": room, "folder": folder, "modules": _ticked(modules), "may": _ticked(may)})
    return rows


MAP = read_map()


def _room_of_file() -> dict[Path, str]:
    """Each Python file the map names, to its room (a folder's ``__init__.py`` to the folder's first room)."""
    out: dict[Path, str] = {}
    for row in MAP:
        for m in row["modules"]:
            out[REPO / row["folder"] / f"{m}.py"] = row["room"]
        init = REPO / row["folder"] / "__init__.py"
        out.setdefault(init, row["room"])
    return out


def test_the_map_has_its_rooms():
    assert len(MAP) >= 15
    names = [r["room"] for r in MAP]
    assert len(names) == len(set(names)), "a room is listed twice"
    for r in MAP:
        for other in r["may"]:
            assert other in names, f"{r['room']} may import {other}, a room the map does not have"


def test_every_module_and_folder_is_on_the_map_and_nothing_else():
    named = _room_of_file()
    existing = {p for tree in TREES for p in (REPO / tree).rglob("*.py") if "__pycache__" not in p.parts}
    folders = {p.parent for p in existing}
    missing = sorted(str(p.relative_to(REPO)) for p in existing if p not in named)
    assert not missing, f"modules docs/architecture.md does not name: {missing}"
    ghosts = sorted(str(p.relative_to(REPO)) for p in named if p not in existing and p.name != "__init__.py")
    assert not ghosts, f"modules docs/architecture.md names that do not exist: {ghosts}"
    mapped = {(REPO / r["folder"]).resolve() for r in MAP}
    assert not {f.resolve() for f in folders} - mapped, f"folders without a row: {sorted(map(str, folders - mapped))}"


def _modname(path: Path) -> str:
    parts = list(path.relative_to(REPO).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def _targets(path: Path, modules: dict[str, Path]) -> list[tuple[str, int]]:
    """The hzd_mj modules ``path`` imports (every import statement, also inside functions), with lines."""
    me = _modname(path)
    out = []
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            out += [(a.name, node.lineno) for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = me.split(".") if path.name == "__init__.py" else me.split(".")[:-1]
                base = base[: len(base) - (node.level - 1)]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            for a in node.names:
                out.append((f"{target}.{a.name}" if f"{target}.{a.name}" in modules else target, node.lineno))
    return [(t, line) for t, line in out if t in modules and t != "hzd_mj"]


def test_no_import_crosses_a_line_the_map_forbids():
    rooms = _room_of_file()
    may = {r["room"]: set(r["may"]) for r in MAP}
    modules = {_modname(p): p for p in rooms if p.exists() and p.relative_to(REPO).parts[0] == "hzd_mj"}
    bad = []
    for path, room in rooms.items():
        if not path.exists():
            continue
        for target, line in _targets(path, modules):
            other = rooms[modules[target]]
            if other != room and other not in may[room]:
                bad.append(f"{path.relative_to(REPO)}:{line} imports {target}: {room} may not import {other}")
    assert not bad, "\n".join(bad)


def test_every_allowed_line_is_used():
    """A room's "may import" lists only rooms it does import, so the map says what the code does."""
    rooms = _room_of_file()
    modules = {_modname(p): p for p in rooms if p.exists() and p.relative_to(REPO).parts[0] == "hzd_mj"}
    used: dict[str, set[str]] = {r["room"]: set() for r in MAP}
    for path, room in rooms.items():
        if path.exists():
            used[room] |= {rooms[modules[t]] for t, _ in _targets(path, modules)} - {room}
    unused = {r["room"]: sorted(set(r["may"]) - used[r["room"]]) for r in MAP if set(r["may"]) - used[r["room"]]}
    assert not unused, f"rows that allow imports nothing makes: {unused}"


@pytest.mark.parametrize("pattern", [r"`hzd_mj/[\w/]+\.py`", r"`(?:engine|product|hzd|model|study)/[\w/]+\.py`"])
def test_every_file_the_page_names_exists(pattern):
    text = PAGE.read_text(encoding="utf-8")
    for ref in re.findall(pattern, text):
        path = ref.strip("`")
        candidates = [REPO / path, REPO / "hzd_mj" / path]
        assert any(c.is_file() for c in candidates), f"docs/architecture.md names {path}, which does not exist"
