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
@pytest.mark.parametrize("home", ("a_file", "missing", "read_only"))
def test_unwritable_home_is_quiet(home, tmp_path):
    """matplotlib's cache warnings do not reach the user when HOME cannot hold its folders. A
    read-only HOME: a folder of mode 0555, or, as root (who writes through modes), a read-only
    file system mounted there in a private mount namespace (``unshare -m``)."""
    _sweep_file(tmp_path, points=2)  # two points: figures, so matplotlib is imported
    path = tmp_path / home
    if home == "a_file":
        path.write_text("")
    env = _env(HOME=str(path), XDG_CONFIG_HOME=None, XDG_CACHE_HOME=None, MPLCONFIGDIR=None)
    argv = [sys.executable, "-m", "hzd_mj.sweep", "s.json", "--out", "sw", "--quiet"]
    if home == "read_only":
        path.mkdir()
        path.chmod(0o555)
        if os.geteuid() == 0:
            if shutil.which("unshare") is None or subprocess.run(["unshare", "-m", "true"], capture_output=True).returncode:
                pytest.skip("root, and no private mount namespace for a read-only HOME")
            argv = ["unshare", "-m", "bash", "-c", f"mount -t tmpfs -o ro tmpfs '{path}' && exec " +
                    " ".join(f"'{a}'" for a in argv)]
    proc = subprocess.run(argv, cwd=tmp_path, env=env, capture_output=True, text=True, timeout=300)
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


# ---------------------------------------------------------------------------------------------
# a full disk while the videos are written (ffmpeg's words), and videos that fail otherwise


FFMPEG_SAYS = {
    "disk_full": ("[out#0/mp4 @ 0x1] Could not write header (incorrect codec parameters ?): No space left on device", 28),
    "quota": ("[out#0/mp4 @ 0x1] Error writing trailer: Disk quota exceeded", 122),
    "other": ("Unknown encoder 'libx264'", None),
}


def _fake_ffmpeg(folder: Path, said: str) -> Path:
    """An ffmpeg that fails as a real one does on a full disk: it creates its output (empty), says
    why on stderr and exits 1, while frames are still being written to it."""
    exe = folder / "fake-ffmpeg"
    exe.write_text(f"#!/bin/sh\nfor last; do :; done\n: > \"$last\"\necho {json.dumps(said)} >&2\nexit 1\n")
    exe.chmod(0o755)
    return exe


@pytest.mark.parametrize("case", FFMPEG_SAYS)
def test_a_video_that_ffmpeg_cannot_write(case, tmp_path, monkeypatch):
    """A full disk during the video was "no video: offscreen rendering is not available here"
    and exit 0, with an empty mujoco.mp4 left in the run folder (issue 21). Now ffmpeg's disk
    error is the disk's error (exit 5 by cli.disk_error), and any other failure leaves no video
    file behind."""
    import errno

    import numpy as np

    from hzd_mj.product.figures import render
    from hzd_mj.product.input.gait_file import load_spec
    from hzd_mj.product.run import pipeline, staging

    said, code = FFMPEG_SAYS[case]
    monkeypatch.setenv("IMAGEIO_FFMPEG_EXE", str(_fake_ffmpeg(tmp_path, said)))
    spec = load_spec(GAIT)

    def render_walk(model, result, analytic, params, settings, out_dir, progress=None, slow_progress=None, *, engine=None):
        with render._encoder(out_dir / "mujoco.mp4", settings) as writer:
            for _ in range(3):
                writer.add_image(np.zeros((settings.height, settings.width, 3), np.uint8))
        return {}

    monkeypatch.setattr(render, "render_walk", render_walk)
    out = tmp_path / "run"
    out.mkdir()
    checks: list = []
    args = (spec, (None, None), None, out, pipeline.Progress(quiet=True), checks, False)
    if code is None:
        section = staging.video_stage(*args)
        assert "Unknown encoder" in section["skipped"]
        assert sorted(os.listdir(out)) == [], "the empty mp4 ffmpeg began is removed"
    else:
        with pytest.raises(OSError) as caught:
            staging.video_stage(*args)
        assert caught.value.errno == code == getattr(errno, {28: "ENOSPC", 122: "EDQUOT"}[code])
        assert caught.value.filename.endswith("mujoco.mp4") and "ffmpeg" in caught.value.strerror
        from hzd_mj.product.cli import disk_error

        assert disk_error(caught.value)


@pytest.mark.slow
@pytest.mark.parametrize("case", ("disk_full", "other"))
def test_run_whose_video_ffmpeg_cannot_write(case, tmp_path):
    """The whole run, with a gait file that does not require video: exit 5 and nothing left on a
    full disk; otherwise the run completes without video and without a video file."""
    from hzd_mj.product.figures.render_settings import offscreen_problem

    if offscreen_problem() is not None:
        pytest.skip(f"no offscreen rendering here: {offscreen_problem()}")
    raw = json.loads(GAIT.read_text())
    raw.pop("render", None)
    (tmp_path / "g.json").write_text(json.dumps(raw))
    env = _env(IMAGEIO_FFMPEG_EXE=str(_fake_ffmpeg(tmp_path, FFMPEG_SAYS[case][0])))
    proc = _cmd("run", "g.json", "--steps", "1", "--out", "r", "--quiet", cwd=tmp_path, env=env)
    if case == "disk_full":
        _one_line(proc, 5, "No space left on device", "mujoco.mp4")
        assert sorted(p.name for p in tmp_path.iterdir()) == ["fake-ffmpeg", "g.json"]
        return
    if proc.returncode == 0 and not (tmp_path / "r" / "mujoco.mp4").exists():
        metrics = json.loads((tmp_path / "r" / "metrics.json").read_text())
        if "Error writing" not in str(metrics["video"]):
            pytest.skip(f"the video did not get as far as ffmpeg here: {metrics['video']}")
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert not [p for p in os.listdir(tmp_path / "r") if p in ("mujoco.mp4", "impact_slowmo.mp4", "ghost_lag.png")]


# ---------------------------------------------------------------------------------------------
# the folder being written removed by someone else (rm -r runs/ mid-run): exit 5, one line


def test_run_folder_removed_while_written_is_the_outputs_fault(tmp_path, monkeypatch, capsys):
    """Every write after ``rm -r runs/`` fails with FileNotFoundError: that was an internal error
    (exit 4, a saved traceback) and is the output's fault now (exit 5), in one line."""
    from hzd_mj.product import cli, outdir

    monkeypatch.chdir(tmp_path)

    def body(stage):
        folder = outdir.OutputFolder.claim(Path("runs") / "r", "run")
        with outdir.writing(folder) as tmp:
            (tmp / "gait.json").write_text("{}")
            shutil.rmtree("runs")
            (tmp / "metrics.json").write_text("{}")
        return 0

    code = cli.guarded("run", body, "interrupted: no run folder written")
    err = capsys.readouterr().err.strip().splitlines()
    assert code == cli.EXIT_OUTPUT, err
    assert len(err) == 1 and "cannot write the output (runs/r)" in err[0] and "was removed" in err[0], err
    assert sorted(os.listdir(tmp_path)) == []


def test_sweep_folder_removed_while_written_is_the_outputs_fault(tmp_path, monkeypatch, capsys):
    """SQLite writes into a removed store without a word; the next export fails. Exit 5, one line."""
    import hzd_mj.study.experiments as ex
    from hzd_mj import sweep as sweep_mod

    monkeypatch.chdir(tmp_path)
    _sweep_file(tmp_path, points=2)

    def evaluate(spec, part, *a, **k):
        shutil.rmtree(tmp_path / "deep")
        return [{"point_id": p.id, "key": p.key} for p in part]

    monkeypatch.setattr(ex, "evaluate", evaluate)
    assert sweep_mod.main(["s.json", "--out", "deep/sw", "--quiet"]) == 5
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "cannot write the output (deep/sw)" in err[0] and "was removed" in err[0], err
    assert sorted(os.listdir(tmp_path)) == ["s.json"]


def test_a_sweep_folder_replaced_while_written_is_noticed(tmp_path):
    """Removed and made again (an empty folder of the same name): the rows went into the removed
    store, so this is no success either."""
    from hzd_mj.errors import OutputGone
    from hzd_mj.study.store import open_folder

    folder = open_folder(tmp_path / "sw", {"digest": "d"}, "footstrike", {0: "k0"})
    try:
        shutil.rmtree(tmp_path / "sw")
        (tmp_path / "sw").mkdir()
        with pytest.raises(OutputGone, match="was removed"):
            folder.add([{"point_id": 0, "key": "k0", "restitution": 0.5}])
    finally:
        folder.close()


@pytest.mark.slow
@pytest.mark.parametrize("command", ("run", "sweep"))
def test_output_removed_mid_command(command, tmp_path):
    """The probe's case as a user makes it: ``rm -r`` of the folder being written, mid-run."""
    import time

    if command == "run":
        args, wait_for = [str(GAIT), "--out", "runs/r", "--steps", "1", "--no-video"], "runs/.r.hzd_mj-tmp-*"
    else:
        _sweep_file(tmp_path, points=6)
        args, wait_for = ["s.json", "--out", "runs/sw"], "runs/sw/results.sqlite"
    proc = subprocess.Popen([sys.executable, "-m", f"hzd_mj.{command}", *args], cwd=tmp_path, env=_env(),
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 120
    while not list(tmp_path.glob(wait_for)) and time.monotonic() < deadline:
        time.sleep(0.01)
    time.sleep(1.0)
    shutil.rmtree(tmp_path / "runs")
    _, err = proc.communicate(timeout=300)
    assert proc.returncode == 5, err[-2000:]
    assert "Traceback" not in err and "internal error" not in err
    assert "was removed" in err.strip().splitlines()[-1]
    assert "runs" not in os.listdir(tmp_path)


# ---------------------------------------------------------------------------------------------
# --force over a mount point: refused before any work (it cannot be renamed aside)


def test_mount_points_are_recognised(tmp_path, monkeypatch):
    from hzd_mj.product import outdir

    assert outdir._mount_point(Path("/"))
    assert not outdir._mount_point(tmp_path)
    bound = tmp_path / "b r"  # a bind mount of a folder of the same file system: only mountinfo knows it
    bound.mkdir()
    info = tmp_path / "mountinfo"
    escaped = str(bound).replace(" ", "\\040")
    info.write_text(f"22 1 8:1 / / rw - ext4 /dev/sda1 rw\n99 22 8:1 /src {escaped} rw - ext4 /dev/sda1 rw\n")
    monkeypatch.setattr(outdir, "MOUNTINFO", str(info))
    assert outdir._mount_point(bound)
    assert not outdir._mount_point(tmp_path)


@pytest.mark.slow
@pytest.mark.parametrize("mount", ("tmpfs", "bind"))
def test_force_over_a_mount_point_is_refused_before_any_work(mount, tmp_path):
    """Was exit 4 after the whole run (EBUSY renaming it aside). In a private mount namespace
    (``unshare -m``: root, or skipped), a run folder hzd_mj wrote, mounted at --out."""
    import time

    if shutil.which("unshare") is None or subprocess.run(["unshare", "-m", "true"], capture_output=True).returncode:
        pytest.skip("no private mount namespace here (unshare -m needs root)")
    first = _cmd("run", str(GAIT), "--no-mujoco", "--steps", "1", "--out", "src", "--quiet", cwd=tmp_path)
    assert first.returncode == 0, first.stderr
    (tmp_path / "r").mkdir()
    mount = "mount -t tmpfs tmpfs r && cp -a src/. r/" if mount == "tmpfs" else "mount --bind src r"
    line = (f"{mount} && '{sys.executable}' -m hzd_mj.run '{GAIT}' --no-mujoco --steps 1 --out r --force --quiet;"
            " code=$?; ls -A r; exit $code")
    t0 = time.monotonic()
    proc = subprocess.run(["unshare", "-m", "bash", "-c", line], cwd=tmp_path, env=_env(), capture_output=True, text=True,
                          timeout=300)
    if proc.returncode != 2 and "mount:" in proc.stderr:
        pytest.skip(f"cannot mount here: {proc.stderr.strip()}")
    _one_line(proc, 2, "--out: r is a mount point", "--force")
    assert time.monotonic() - t0 < 30, "refused before the work"
    assert sorted(proc.stdout.split()) == sorted(os.listdir(tmp_path / "src")), "the mounted folder is as it was"


@pytest.mark.parametrize("fails", ("create_store", "write_sweep_json"))
def test_a_new_sweep_on_a_full_disk_leaves_nothing(fails, tmp_path, monkeypatch, capsys):
    """A full disk after the new folder's marker was written used to leave the folder (its
    marker, sometimes sweep.json) while the line said "nothing half-written was kept"."""
    import errno

    from hzd_mj import sweep as sweep_mod
    from hzd_mj.study import store

    monkeypatch.chdir(tmp_path)
    _sweep_file(tmp_path)

    def full(*a, **k):
        raise OSError(errno.ENOSPC, "No space left on device")

    if fails == "create_store":
        monkeypatch.setattr(store, "_create_store", full)
    else:
        real = store.write_new
        monkeypatch.setattr(store, "write_new", lambda path, *a, **k: full() if path.name == "sweep.json" else real(path, *a, **k))
    assert sweep_mod.main(["s.json", "--out", "deep/sw", "--quiet"]) == 5
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "No space left on device" in err[0], err
    assert sorted(os.listdir(tmp_path)) == ["s.json"]


@pytest.mark.slow
@pytest.mark.skipif(sys.platform == "win32", reason="ulimit")
@pytest.mark.parametrize("blocks", (1, 4, 12))
def test_a_new_sweep_past_a_file_size_limit_leaves_nothing(blocks, tmp_path):
    """The same with a real limit (``ulimit -f``, SIGXFSZ ignored: each write past it fails as on
    a full disk), the folder new."""
    _sweep_file(tmp_path)
    script = f"trap '' XFSZ; ulimit -f {blocks}; exec '{sys.executable}' -m hzd_mj.sweep s.json --out deep/sw --quiet"
    proc = subprocess.run(["bash", "-c", script], cwd=tmp_path, env=_env(), capture_output=True, text=True, timeout=300)
    _one_line(proc, 5, "cannot write the output")
    assert sorted(os.listdir(tmp_path)) == ["s.json"]
