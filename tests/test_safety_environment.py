"""Environment faults (issue 21, part 5): each ends in one line and its exit code, nothing half-written.

Every case runs the real command in a fresh interpreter (``python -m hzd_mj.<command>``), with
the environment, the store or the path made bad the way a user's machine makes it: a
MUJOCO_GL mujoco does not know, no OSMesa library, no display; a damaged, truncated or locked
result store, a full disk; ``#``, ``?``, ``%`` and spaces in --out; ASCII or closed standard
streams; a HOME matplotlib cannot write. Exit codes are hzd_mj.product.cli's: 0 ok, 1 a check
failed, 2 bad input, 4 internal error, 5 output not writable.
"""

from __future__ import annotations

import json
import os
import shutil
import sqlite3
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
GAIT = ROOT / "gaits" / "optimized_resolved.json"
COMMANDS = ("run", "sweep", "compare", "report", "replay")
BAD_GL = ("bogus", "webgl", "egl2")


def _env(**over) -> dict:
    env = {k: v for k, v in os.environ.items() if not k.startswith(("HZD_MJ_", "MUJOCO_GL", "PYOPENGL"))}
    env["PYTHONPATH"] = str(ROOT) + os.pathsep + env.get("PYTHONPATH", "")
    for k, v in over.items():
        if v is None:
            env.pop(k, None)
        else:
            env[k] = v
    return env


def _cmd(command: str, *args: str, cwd: Path, env: dict | None = None, timeout: float = 300, **kw):
    return subprocess.run([sys.executable, "-m", f"hzd_mj.{command}", *args], cwd=cwd, env=env or _env(),
                          capture_output=True, text=True, timeout=timeout, **kw)


def _one_line(proc, code: int, *words: str) -> str:
    """The process ended with ``code`` and one line on stderr naming ``words``; no traceback."""
    err = proc.stderr.strip()
    assert proc.returncode == code, (proc.returncode, proc.stderr[-2000:])
    assert "Traceback" not in proc.stderr and "Traceback" not in proc.stdout, proc.stderr[-2000:]
    assert len(err.splitlines()) == 1, err
    for w in words:
        assert w in err, (w, err)
    return err


def _sweep_file(folder: Path, points: int = 1) -> Path:
    path = folder / "s.json"
    path.write_text(json.dumps({
        "name": "s", "gait": str(GAIT), "experiment": {"kind": "footstrike", "random_states": 0, "lead_s": 0.05},
        "points": [{"dampratio": 10.0 - k} for k in range(points)], "chunk": 1}))
    return path


@pytest.fixture(scope="module")
def done_sweep(tmp_path_factory) -> Path:
    """A finished one-point sweep folder (``sw``) beside its sweep file (``s.json``)."""
    base = tmp_path_factory.mktemp("sweep")
    _sweep_file(base)
    proc = _cmd("sweep", "s.json", "--out", "sw", "--quiet", cwd=base)
    assert proc.returncode == 0, proc.stderr
    return base


def _copy_of(done_sweep: Path, tmp_path: Path) -> Path:
    shutil.copy(done_sweep / "s.json", tmp_path / "s.json")
    shutil.copytree(done_sweep / "sw", tmp_path / "sw")
    return tmp_path


def _snapshot(root: Path) -> dict[str, bytes | None]:
    return {str(p.relative_to(root)): (p.read_bytes() if p.is_file() else None) for p in sorted(root.rglob("*"))}


# ---------------------------------------------------------------------------------------------
# MUJOCO_GL: checked before mujoco is imported; --help never touches it



def _first_fast(*axes):
    """The class's generator: every combination of ``axes``, the first one in the fast subset and
    the rest marked slow (.ci/run runs them all)."""
    import itertools

    combos = list(itertools.product(*axes))
    first = combos[0][0] if len(axes) == 1 else combos[0]
    return [first, *(pytest.param(*c, marks=pytest.mark.slow) for c in combos[1:])]


@pytest.mark.parametrize("command, value", _first_fast(COMMANDS, BAD_GL))
def test_bad_mujoco_gl_is_one_line(command, value, tmp_path):
    _sweep_file(tmp_path)
    (tmp_path / "folder").mkdir()
    args = {"run": [str(GAIT), "--no-video", "--out", "r"], "sweep": ["s.json", "--out", "sw"],
            "compare": ["folder", "folder"], "report": ["folder"], "replay": ["folder"]}[command]
    before = _snapshot(tmp_path)
    proc = _cmd(command, *args, cwd=tmp_path, env=_env(MUJOCO_GL=value))
    _one_line(proc, 2, f"MUJOCO_GL='{value}'", "egl, osmesa, glfw, glx")
    assert _snapshot(tmp_path) == before


_HELP = textwrap.dedent("""
    import runpy, sys
    sys.argv = ["hzd_mj", "--help"]
    try:
        runpy.run_module("hzd_mj." + COMMAND, run_name="__main__")
    except SystemExit as e:
        code = e.code
    print("EXIT", code, "MUJOCO", "mujoco" in sys.modules, "NUMPY", "numpy" in sys.modules, file=sys.stderr)
""")


@pytest.mark.parametrize("command, value", _first_fast(COMMANDS, (*BAD_GL, None)))
def test_help_never_imports_mujoco(command, value, tmp_path):
    script = _HELP.replace("COMMAND", repr(command))
    proc = subprocess.run([sys.executable, "-c", script], cwd=tmp_path, env=_env(MUJOCO_GL=value),
                          capture_output=True, text=True, timeout=120)
    assert "EXIT 0 MUJOCO False" in proc.stderr, proc.stderr[-2000:]
    assert "usage" in proc.stdout.lower() and "Traceback" not in proc.stderr
    if command in ("run", "sweep"):  # their imports wait behind the error handling: the standard library alone
        assert "NUMPY False" in proc.stderr, proc.stderr[-2000:]


@pytest.mark.slow
@pytest.mark.parametrize("gl", ("osmesa", "glfw", "disable"))
def test_a_platform_that_cannot_render_runs_without_video(gl, tmp_path):
    """osmesa without its library, a window system without a display, rendering turned off:
    the run completes without video and says why (a failed check: the gait file has a render
    section), with no window-system warnings and no traceback."""
    if gl == "osmesa":
        import ctypes.util

        if ctypes.util.find_library("OSMesa"):
            pytest.skip("OSMesa is installed here")
    env = _env(MUJOCO_GL=gl, DISPLAY=None, WAYLAND_DISPLAY=None)
    proc = _cmd("run", str(GAIT), "--steps", "2", "--out", "r", cwd=tmp_path, env=env)
    assert proc.returncode in (0, 1) and "Traceback" not in proc.stderr, proc.stderr[-3000:]
    assert "GLFWError" not in proc.stderr and "no video: offscreen rendering is not available here" in proc.stderr
    metrics = json.loads((tmp_path / "r" / "metrics.json").read_text())
    assert "no video" in metrics["video"]["skipped"]
    assert not (tmp_path / "r" / "mujoco.mp4").exists()


# ---------------------------------------------------------------------------------------------
# the result store: damage, a lock held by another program, a full disk


def _sql(statement: str):
    def damage(store: Path) -> None:
        db = sqlite3.connect(store)
        db.execute(statement)
        db.commit()
        db.close()
    return damage


def _write(data: bytes):
    return lambda store: store.write_bytes(data)


DAMAGE = {
    "garbage_json": (_sql("UPDATE points SET row = '{not json'"), "not JSON"),
    "not_an_object": (_sql("UPDATE points SET row = '[1, 2]'"), "not an object"),
    "missing_keys": (_sql("UPDATE points SET row = '{\"restitution\": \"0.1\"}'"), "does not name its point"),
    "empty_file": (_write(b""), "no tables"),
    "no_points_table": (_sql("DROP TABLE points"), "no points table"),
    "no_meta_table": (_sql("DROP TABLE meta"), "no meta table"),
    "not_sqlite": (_write(b"results, but not SQLite\n" * 200), "not a database"),
    "truncated": (lambda s: os.truncate(s, s.stat().st_size // 2), "malformed"),
}


@pytest.mark.parametrize("kind, how", _first_fast(DAMAGE, ("resume", "report")))
def test_damaged_store_is_one_line_offering_the_move_aside(kind, how, done_sweep, tmp_path):
    work = _copy_of(done_sweep, tmp_path)
    damage, words = DAMAGE[kind]
    damage(work / "sw" / "results.sqlite")
    before = _snapshot(work)
    args = ["s.json", "--out", "sw"] if how == "resume" else ["--report", "sw"]
    err = _one_line(_cmd("sweep", *args, cwd=work), 2, "results.sqlite is damaged", words, "move it aside", "mv ")
    assert "results.csv" in err
    assert _snapshot(work) == before  # results.csv is not blamed, nothing is recomputed


@pytest.mark.slow
def test_the_move_aside_repairs_the_folder(done_sweep, tmp_path):
    work = _copy_of(done_sweep, tmp_path)
    good = (work / "sw" / "results.csv").read_bytes()
    (work / "sw" / "results.sqlite").write_bytes(b"")
    os.rename(work / "sw" / "results.sqlite", work / "sw" / "results.sqlite.damaged")
    proc = _cmd("sweep", "s.json", "--out", "sw", cwd=work)
    assert proc.returncode == 0, proc.stderr
    assert "imported 1 rows" in proc.stderr and (work / "sw" / "results.csv").read_bytes() == good


@pytest.mark.slow
def test_store_locked_by_another_process_is_one_line(done_sweep, tmp_path):
    work = _copy_of(done_sweep, tmp_path)
    holder = subprocess.Popen([sys.executable, "-c", "import sqlite3, sys, time\n"
                               "db = sqlite3.connect(sys.argv[1], isolation_level=None)\n"
                               "db.execute('BEGIN EXCLUSIVE')\nprint('held', flush=True)\ntime.sleep(120)\n",
                               str(work / "sw" / "results.sqlite")], stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "held"
        before = _snapshot(work)
        for args in (["s.json", "--out", "sw"], ["--report", "sw"]):
            _one_line(_cmd("sweep", *args, cwd=work), 2, "results.sqlite is locked by another program", "close")
        assert _snapshot(work) == before
    finally:
        holder.kill()
        holder.wait()


@pytest.mark.slow
@pytest.mark.skipif(sys.platform == "win32", reason="ulimit")
@pytest.mark.parametrize("blocks", (8, 12, 20, 40))
def test_full_disk_during_a_sweep_is_one_line(blocks, tmp_path):
    """A file-size limit (``ulimit -f``, SIGXFSZ ignored) makes every write past it fail as on
    a full disk: exit 5 and one line, and the next run (with room) finishes the sweep."""
    work = tmp_path
    _sweep_file(work, points=2)
    first = _cmd("sweep", "s.json", "--out", "sw", "--limit", "1", "--quiet", cwd=work)
    assert first.returncode == 0, first.stderr
    script = f"trap '' XFSZ; ulimit -f {blocks}; exec '{sys.executable}' -m hzd_mj.sweep s.json --out sw --quiet"
    proc = subprocess.run(["bash", "-c", script], cwd=work, env=_env(), capture_output=True, text=True, timeout=300)
    _one_line(proc, 5, "cannot write the output")
    again = _cmd("sweep", "s.json", "--out", "sw", "--quiet", cwd=work)
    assert again.returncode == 0 and again.stderr == "", again.stderr
    assert (work / "sw" / "results.csv").read_text().count("\n") == 3


# ---------------------------------------------------------------------------------------------
# special characters in --out


OUTS = ("a#b/sw", "q?x/sw", "p%41c/sw", "s p/sw", "µ/sw")


@pytest.mark.slow
@pytest.mark.parametrize("out", OUTS)
def test_special_characters_in_the_sweep_folder(out, tmp_path):
    _sweep_file(tmp_path)
    proc = _cmd("sweep", "s.json", "--out", out, "--quiet", cwd=tmp_path)
    assert proc.returncode == 0 and proc.stderr == "", proc.stderr
    assert proc.stdout.strip() == out
    top = out.split("/")[0]
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(["s.json", top])  # no stray "a" or "q"
    assert (tmp_path / out / "report.html").is_file()
    again = _cmd("sweep", "--report", out, cwd=tmp_path)
    assert again.returncode == 0 and "report" in again.stdout, again.stderr
    resume = _cmd("sweep", "s.json", "--out", out, cwd=tmp_path)
    assert resume.returncode == 0 and "damaged" not in resume.stderr, resume.stderr


@pytest.mark.slow
@pytest.mark.parametrize("out", OUTS)
def test_special_characters_in_the_run_folder(out, tmp_path):
    proc = _cmd("run", str(GAIT), "--no-mujoco", "--out", out, "--quiet", cwd=tmp_path)
    assert proc.returncode == 0 and proc.stderr == "", proc.stderr
    assert (tmp_path / out / "report.html").is_file()
    assert [p.name for p in tmp_path.iterdir()] == [out.split("/")[0]]


# ---------------------------------------------------------------------------------------------
# standard streams and HOME


STREAMS = {
    "ascii": dict(env=_env(PYTHONIOENCODING="ascii")),
    "c_locale": dict(env=_env(LC_ALL="C", LANG=None, PYTHONCOERCECLOCALE="0", PYTHONUTF8="0", PYTHONIOENCODING=None)),
    "stdout_closed": dict(closed=1),
    "stderr_closed": dict(closed=2),
}


def _streamed(command: list[str], cwd: Path, case: str):
    """``command`` in ``cwd`` under the stream fault ``case``: (exit code, stdout, stderr)."""
    spec = dict(STREAMS[case])
    closed = spec.pop("closed", None)
    env = spec.pop("env", _env())
    if closed is not None:  # the shell closes the descriptor, as `2>&-` does
        line = " ".join(f"'{c}'" for c in [sys.executable, "-m", *command]) + f" {closed}>&-"
        proc = subprocess.run(["bash", "-c", line], cwd=cwd, env=env, capture_output=True, text=True, timeout=300)
        return proc.returncode, proc.stdout, proc.stderr
    proc = subprocess.run([sys.executable, "-m", *command], cwd=cwd, env=env, capture_output=True, timeout=300)
    return proc.returncode, proc.stdout.decode("ascii", "replace"), proc.stderr.decode("ascii", "replace")


@pytest.mark.slow
@pytest.mark.parametrize("case", STREAMS)
def test_sweep_survives_its_streams(case, tmp_path):
    _sweep_file(tmp_path)
    name = "µs" if case == "ascii" else "sw"  # (a file name the C locale cannot encode is another matter)
    code, out, err = _streamed(["hzd_mj.sweep", "s.json", "--out", name], tmp_path, case)
    assert code == 0 and "Traceback" not in err and "Error" not in err, err[-2000:]
    assert (tmp_path / name / "report.html").is_file()
    if case == "ascii":
        assert out.strip() == "\\xb5s", out


@pytest.mark.slow
def test_sweep_survives_a_reader_that_has_gone(tmp_path):
    _sweep_file(tmp_path)
    proc = subprocess.run(["bash", "-c", f"'{sys.executable}' -m hzd_mj.sweep s.json --out sw | true; "
                           "echo \"rc=${PIPESTATUS[0]}\""], cwd=tmp_path, env=_env(), capture_output=True, text=True,
                          timeout=300)
    assert "rc=0" in proc.stdout and "Traceback" not in proc.stderr and "BrokenPipe" not in proc.stderr, proc.stderr
    assert (tmp_path / "sw" / "report.html").is_file()


@pytest.mark.slow
@pytest.mark.parametrize("case", (*STREAMS, "reader_gone"))
def test_run_survives_its_streams(case, tmp_path):
    """The run prints µ and ± in its summary table: escaped on an ASCII terminal, dropped once
    the reader has gone; the folder is complete and the exit code the run's own."""
    if case == "reader_gone":
        proc = subprocess.run(["bash", "-c", f"'{sys.executable}' -m hzd_mj.run '{GAIT}' --no-mujoco --out r | head -c 1;"
                               " echo \"rc=${PIPESTATUS[0]}\""], cwd=tmp_path, env=_env(), capture_output=True,
                              text=True, timeout=300)
        assert "rc=0" in proc.stdout, proc.stderr
        code, err = 0, proc.stderr
    else:
        code, out, err = _streamed(["hzd_mj.run", str(GAIT), "--no-mujoco", "--out", "r"], tmp_path, case)
    assert code == 0 and "Traceback" not in err and "Error" not in err, err[-2000:]
    assert (tmp_path / "r" / "report.html").is_file() and (tmp_path / "r" / "metrics.json").is_file()


@pytest.mark.slow
@pytest.mark.parametrize("home", ("a_file", "missing"))
def test_unwritable_home_is_quiet(home, tmp_path):
    """matplotlib's cache warnings do not reach the user when HOME cannot hold its folders."""
    _sweep_file(tmp_path, points=2)  # two points: figures, so matplotlib is imported
    path = tmp_path / home
    if home == "a_file":
        path.write_text("")
    env = _env(HOME=str(path), XDG_CONFIG_HOME=None, XDG_CACHE_HOME=None, MPLCONFIGDIR=None)
    proc = _cmd("sweep", "s.json", "--out", "sw", "--quiet", cwd=tmp_path, env=env)
    assert proc.returncode == 0 and proc.stderr == "", proc.stderr
    assert (tmp_path / "sw" / "restitution_vs_dampratio.png").is_file()


def test_a_full_disk_mid_transaction_is_the_disk_error(tmp_path):
    """SQLite rolls a transaction back itself when the disk fills (SQLITE_FULL): the store's
    own ROLLBACK must not then fail ("cannot rollback - no transaction is active") and hide it.
    ``max_page_count`` makes the store full at its present size."""
    import errno

    from hzd_mj.study.store import open_folder

    folder = open_folder(tmp_path / "sw", {"digest": "d"}, "footstrike", {0: "k0", 1: "k1"})
    try:
        folder.add([{"point_id": 0, "key": "k0", "restitution": 0.5}])
        pages = folder.db.execute("PRAGMA page_count").fetchone()[0]
        folder.db.execute(f"PRAGMA max_page_count = {pages}")
        with pytest.raises(OSError) as caught:
            folder.add([{"point_id": 1, "key": "k1", "restitution": "x" * 100_000}])
        assert caught.value.errno == errno.ENOSPC and "full" in str(caught.value)
        assert not folder.db.in_transaction
        assert [r["point_id"] for r in folder.rows()] == ["0"]
    finally:
        folder.close()
