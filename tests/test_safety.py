"""The safety catalog (issue 10): hostile and careless inputs, file-system states and signals.

Every case is data: what is set up, the command and its arguments, the exit code, the field or
path the one-line message must name, and what must be left exactly as it was. Commands run
in-process (their ``main``) where that is enough, and in a subprocess where signals or a fresh
interpreter matter. Exit codes are hzd_mj.cli's: 0 ok, 1 fell or check failed, 2 bad input,
3 unsupported MuJoCo, 4 internal error, 5 output not writable, 130/143/129 interrupted.
"""

from __future__ import annotations

import errno
import json
import os
import signal
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import pytest

from hzd_mj import folders
from hzd_mj import run as run_mod
from hzd_mj import sweep as sweep_mod
from hzd_mj.errors import SpecError
from hzd_mj.product import cli, outdir
from hzd_mj.product.report import compare, report, captions, reader
from hzd_mj.product.run import pipeline

ROOT = Path(__file__).resolve().parents[1]
RESOLVED = json.loads((ROOT / "gaits" / "optimized_resolved.json").read_text())
BEZIER = RESOLVED["gait"]["bezier"]
SEED_F = [-0.3478, -3.0765, 0.1520, 0.3604, 0.5711, 2.8535, 2.8806, 3.2398]
COMMANDS = {"run": run_mod.main, "sweep": sweep_mod.main, "compare": compare.main, "report": report.main}


def _gait(**over) -> dict:
    out = json.loads(json.dumps(RESOLVED))
    for dotted, value in over.items():
        *path, last = dotted.split(".")
        d = out
        for k in path:
            d = d.setdefault(k, {})
        d[last] = value
    return out


def _snapshot(root: Path) -> dict[str, tuple]:
    """Every entry under ``root``: kind, its number of names and content hash (a changed or removed
    file shows; a link by its target)."""
    import hashlib

    snap = {}
    for dirpath, dirnames, filenames in os.walk(root, followlinks=False):
        for name in dirnames + filenames:
            p = Path(dirpath) / name
            rel = str(p.relative_to(root))
            if p.is_symlink():
                snap[rel] = ("link", os.readlink(p))
            elif p.is_dir():
                snap[rel] = ("dir",)
            else:
                snap[rel] = ("file", os.lstat(p).st_nlink, hashlib.sha256(p.read_bytes()).hexdigest())
    return snap


@dataclass
class Case:
    """One catalog entry. ``setup(tmp)`` makes the files and returns the argument list (paths
    relative to tmp, the working folder); ``field`` must appear in the one-line message."""

    name: str
    command: str
    setup: Callable[[Path], list[str]]
    code: int
    field: str
    untouched: bool = True  # nothing under tmp changes (beyond files setup made for output)


def _write(tmp: Path, name: str, content) -> str:
    path = tmp / name
    path.write_text(content if isinstance(content, str) else json.dumps(content))
    return name


def _user_folder(tmp: Path) -> str:
    d = tmp / "thesis"
    d.mkdir()
    (d / "thesis.tex").write_text("\\documentclass{article} years of work")
    return "thesis"


def _gait_file(tmp: Path, **over) -> str:
    return _write(tmp, "g.json", _gait(**over))


def _cases() -> list[Case]:
    g = lambda tmp: _gait_file(tmp)  # noqa: E731
    return [
        # --- data loss: --force only replaces a folder hzd_mj wrote
        Case("force_dot", "run", lambda t: [g(t), "--out", ".", "--force", "--no-mujoco"], 2, "--out"),
        Case("force_dotdot", "run", lambda t: [g(t), "--out", "..", "--force", "--no-mujoco"], 2, "--out"),
        Case("force_root", "run", lambda t: [g(t), "--out", "/", "--force", "--no-mujoco"], 2, "--out"),
        Case("force_home", "run", lambda t: [g(t), "--out", str(Path.home()), "--force", "--no-mujoco"], 2, "--out"),
        Case("force_repo", "run", lambda t: [g(t), "--out", str(ROOT), "--force", "--no-mujoco"], 2, "--out"),
        Case("force_user_folder", "run", lambda t: [g(t), "--out", _user_folder(t), "--force", "--no-mujoco"], 2, "not a folder hzd_mj wrote"),
        Case("force_symlink_to_folder", "run",
             lambda t: [g(t), "--out", _link(t, "link", _user_folder(t)), "--force", "--no-mujoco"], 2, "symbolic link"),
        Case("dangling_symlink", "run", lambda t: [g(t), "--out", _link(t, "nowhere", "missing"), "--no-mujoco"], 2, "symbolic link"),
        Case("compare_force_user_folder", "compare", lambda t: [*_two_runs(t), "--out", _user_folder(t), "--force"], 2, "--out"),
        Case("sweep_into_user_folder", "sweep", lambda t: [_sweep_file(t), "--out", _user_folder(t)], 2, "not a sweep folder"),
        Case("report_into_user_folder", "report", lambda t: [_fake_run(t)], 2, "not a run folder hzd_mj wrote"),
        # --- the output target, checked before any work
        Case("file_in_path", "run", lambda t: [g(t), "--out", _file_then(t, "existing_file", "run"), "--no-mujoco"], 2, "is a file"),
        Case("file_in_path_deep", "run", lambda t: [g(t), "--out", _file_then(t, "f", "a/b/run"), "--no-mujoco"], 2, "is a file"),
        Case("name_too_long", "run", lambda t: [g(t), "--out", "x" * 300, "--no-mujoco"], 2, "--out"),
        Case("out_is_a_file", "run", lambda t: [g(t), "--out", _write(t, "afile", "x"), "--no-mujoco"], 2, "--out"),
        # --- the loader
        Case("nested_brackets", "run", lambda t: [_write(t, "n.json", "[" * 100000 + "]" * 100000)], 2, "nested"),
        Case("huge_integer", "run", lambda t: [_write(t, "i.json", '{"gait": {"seed_f": [' + "1" * 5000 + "]}}")], 2, "digits"),
        Case("duplicate_key", "run", lambda t: [_write(t, "d.json", '{"gait": {"seed_f": [1,2,3,4,5,6,7,8]},'
                                                                 ' "simulation": {"steps": 3, "steps": 4}}')], 2, "simulation.steps"),
        Case("name_trailing_newline", "run", lambda t: [_gait_write(t, name="abc\n")], 2, "name"),
        Case("name_inner_newline", "run", lambda t: [_gait_write(t, name="a\nb")], 2, "name"),
        Case("not_utf8", "run", lambda t: [_bytes(t, "u.json", b'{"name": "\xff"}')], 2, "UTF-8"),
        Case("gait_is_folder", "run", lambda t: [_mkdir(t, "gdir")], 2, "not a regular file"),
        # --- bounds on work and memory
        Case("steps_1e9", "run", lambda t: [_gait_write(t, **{"simulation.steps": 10**9})], 2, "simulation.steps"),
        Case("mujoco_steps_1e9", "run", lambda t: [_gait_write(t, **{"mujoco.steps": 10**9})], 2, "mujoco.steps"),
        Case("timestep_1e-9", "run", lambda t: [_gait_write(t, **{"mujoco.timestep": 1e-9})], 2, "mujoco.timestep"),
        Case("sample_dt_1e-9", "run", lambda t: [_gait_write(t, **{"simulation.sample_dt": 1e-9})], 2, "simulation.sample_dt"),
        Case("max_step_time_1e9", "run", lambda t: [_gait_write(t, **{"simulation.max_step_time": 1e9})], 2, "simulation.max_step_time"),
        Case("nodes_1e6", "run", lambda t: [_write(t, "o.json", {"gait": {"optimize": {"from": {"seed_f": SEED_F}, "nodes": 10**6}}})],
             2, "gait.optimize.nodes"),
        Case("slowmo_1e9", "run", lambda t: [_gait_write(t, **{"render.slowmo_factor": 1e9})], 2, "render.slowmo_factor"),
        Case("kp_1e308", "run", lambda t: [_gait_write(t, **{"controller.kp": 1e308})], 2, "controller.kp"),
        Case("physics_budget", "run", lambda t: [_gait_write(t, **{"mujoco.steps": 1000, "mujoco.timestep": 1e-6})], 2, "mujoco.steps"),
        Case("steps_flag_1e9", "run", lambda t: [g(t), "--steps", str(10**9)], 2, "--steps"),
        # --- numeric edge cases name the field the user got wrong
        Case("theta_plus_1e308", "run", lambda t: [_gait_write(t, **{"gait.bezier.theta_plus": 1e308})], 2, "gait.bezier.theta_plus"),
        Case("dq1_minus_-1e308", "run", lambda t: [_gait_write(t, **{"simulation.start": {"dq1_minus": -1e308}})], 2,
             "simulation.start.dq1_minus"),
        Case("Mh_1e308", "run", lambda t: [_gait_write(t, **{"model.Mh": 1e308})], 2, "model.Mh"),
        Case("r_1e-300", "run", lambda t: [_gait_write(t, **{"model.r": 1e-300})], 2, "model.r"),
        Case("timestep_1", "run", lambda t: [_gait_write(t, **{"mujoco.timestep": 1.0})], 2, "mujoco.timestep"),
        # --- sweep folders
        Case("results_csv_is_a_folder", "sweep", lambda t: [_sweep_file(t), "--out", _sweep_with_csv_folder(t)], 2, "results.csv"),
        Case("sweep_out_is_symlink", "sweep", lambda t: [_sweep_file(t), "--out", _link(t, "s", "elsewhere")], 2, "symbolic link"),
        Case("sweep_bad_threads", "sweep", lambda t: [_sweep_file(t), "--threads", "100000"], 2, "--threads"),
        Case("sweep_name_newline", "sweep", lambda t: [_sweep_file(t, name="a\n")], 2, "name"),
        Case("sweep_huge_grid", "sweep", lambda t: [_sweep_file(t, grid={"friction": [0.5 + i / 1000 for i in range(400)],
                                                                     "dampratio": [1.0 + i for i in range(400)]})], 2, "grid"),
        Case("report_missing_folder", "report", lambda t: ["nowhere"], 2, "nowhere"),
        Case("sweep_report_user_folder", "sweep", lambda t: ["--report", _user_sweep_like(t)], 2, "not a sweep folder hzd_mj wrote"),
        Case("compare_one_run", "compare", lambda t: ["a"], 2, "at least two"),
    ]


def _link(tmp: Path, name: str, target: str) -> str:
    os.symlink(target, tmp / name)
    return name


def _file_then(tmp: Path, file: str, rest: str) -> str:
    (tmp / file).write_text("not a folder")
    return f"{file}/{rest}"


def _bytes(tmp: Path, name: str, data: bytes) -> str:
    (tmp / name).write_bytes(data)
    return name


def _mkdir(tmp: Path, name: str) -> str:
    (tmp / name).mkdir()
    return name


def _gait_write(tmp: Path, **over) -> str:
    return _write(tmp, "g.json", _gait(**over))


def _sweep_file(tmp: Path, **over) -> str:
    content = {"name": "s", "gait": str(ROOT / "gaits" / "optimized_resolved.json"),
               "experiment": {"kind": "footstrike", "random_states": 0, "lead_s": 0.05}, "points": [{"dampratio": 10.0}], **over}
    return _write(tmp, "s.json", content)


def _sweep_with_csv_folder(tmp: Path) -> str:
    """A sweep folder of this sweep (marker, sweep.json) whose results.csv is a folder."""
    from hzd_mj.product.input.sweep_file import load_sweep

    d = tmp / "sw"
    d.mkdir()
    (d / "results.csv").mkdir()
    spec = load_sweep(tmp / "s.json")
    (d / "sweep.json").write_text(json.dumps({"digest": spec.digest}))
    folders.write_marker(d, "sweep")
    return "sw"


def _user_sweep_like(tmp: Path) -> str:
    d = tmp / "mine"
    d.mkdir()
    (d / "sweep.json").write_text("{}")
    (d / "figure.png").write_bytes(b"my own figure")
    (d / "notes.txt").write_text("mine")
    return "mine"


def _fake_run(tmp: Path) -> str:
    d = tmp / "notarun"
    d.mkdir()
    (d / "metrics.json").write_text("{}")
    (d / "notes.txt").write_text("mine")
    return "notarun"


def _two_runs(tmp: Path) -> list[str]:
    out = []
    for name in ("ra", "rb"):
        d = tmp / name
        d.mkdir()
        (d / "metrics.json").write_text(json.dumps({"name": name}))
        out.append(name)
    return out


CASES = _cases()


@pytest.mark.parametrize("case", CASES, ids=[c.name for c in CASES])
def test_catalog(case: Case, workdir, capsys):
    args = case.setup(workdir)
    before = _snapshot(workdir)
    t0 = time.perf_counter()
    code = COMMANDS[case.command](args + (["--quiet"] if case.command in ("run", "sweep") else []))
    err = capsys.readouterr().err
    lines = [line for line in err.splitlines() if line.strip()]
    assert code == case.code, err
    assert len(lines) == 1, err
    assert case.field in lines[0], lines[0]
    assert "Traceback" not in err
    if case.untouched:
        assert _snapshot(workdir) == before, "the command changed or left files"
    assert time.perf_counter() - t0 < 60, "refused only after long work"  # a refusal comes before the work


# ---------------------------------------------------------------------------------------------
# cases that need more than one command, a signal or a fault


def _run(args: list[str], **kw) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "hzd_mj.run", *args], capture_output=True, text=True, timeout=300, **kw)


@pytest.mark.slow
def test_force_replaces_only_its_own_run_folder(workdir, capsys):
    gait = _gait_file(workdir)
    assert run_mod.main([gait, "--out", "r", "--no-mujoco", "--steps", "1", "--quiet"]) == 0
    first = (workdir / "r" / "metrics.json").stat().st_ino
    assert run_mod.main([gait, "--out", "r", "--no-mujoco", "--steps", "1", "--quiet"]) == 2  # no --force
    assert run_mod.main([gait, "--out", "r", "--no-mujoco", "--steps", "1", "--quiet", "--force"]) == 0
    assert (workdir / "r" / "metrics.json").stat().st_ino != first
    assert sorted(p.name for p in workdir.iterdir()) == ["g.json", "r"]  # no temporary or set-aside folder
    mode = (workdir / "r").stat().st_mode & 0o777
    umask = os.umask(0)
    os.umask(umask)
    assert mode == 0o777 & ~umask, oct(mode)  # the umask applies, as for mkdir


@pytest.mark.slow
def test_folder_without_the_marker_is_never_replaced(workdir):
    """No layout heuristic (issue 21): a run folder whose marker is gone holds nothing that
    proves it is hzd_mj's, so --force refuses it even when it holds only a run's own files.
    (Until issue 21 such a folder was replaced, as "written before the marker existed".)"""
    gait = _gait_file(workdir)
    assert run_mod.main([gait, "--out", "r", "--no-mujoco", "--steps", "1", "--quiet"]) == 0
    (workdir / "r" / folders.MARKER).unlink()
    assert folders.folder_kind(workdir / "r") is None
    before = _snapshot(workdir)
    assert run_mod.main([gait, "--out", "r", "--no-mujoco", "--steps", "1", "--quiet", "--force"]) == 2
    assert _snapshot(workdir) == before


def test_second_writer_on_the_same_out_is_refused(workdir, capsys):
    """While one command holds --out (its lock), a second on the same --out fails at once with
    one line; the first one's result is not lost."""
    gait = _gait_file(workdir)
    held = outdir.OutputFolder.claim(workdir / "same", "run")
    try:
        code = run_mod.main([gait, "--out", "same", "--no-mujoco", "--steps", "1", "--quiet"])
        err = capsys.readouterr().err.strip().splitlines()
        assert code == 2 and len(err) == 1 and "another hzd_mj command is writing" in err[0]
        (held.tmp / "metrics.json").write_text("{}")
        held.commit()
    finally:
        held.abort()
    assert (workdir / "same" / "metrics.json").read_text() == "{}"
    assert sorted(p.name for p in workdir.iterdir()) == ["g.json", "same"]


@pytest.mark.slow
def test_two_runs_at_once_in_subprocesses(tmp_path):
    gait = tmp_path / "g.json"
    gait.write_text(json.dumps(_gait()))
    out = tmp_path / "x"
    a = subprocess.Popen([sys.executable, "-m", "hzd_mj.run", str(gait), "--out", str(out), "--no-mujoco", "--quiet"],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 60
    while not _found(tmp_path, ".x.hzd_mj-tmp-*") and time.monotonic() < deadline:
        time.sleep(0.02)
    b = _run([str(gait), "--out", str(out), "--no-mujoco", "--quiet"])
    _, err_a = a.communicate(timeout=300)
    assert a.returncode == 0, err_a
    assert b.returncode == 2 and b.stderr.count("\n") == 1, b.stderr
    assert ("another hzd_mj command is writing" in b.stderr) or ("already exists" in b.stderr)
    assert (out / "metrics.json").is_file()


@pytest.mark.slow
def test_force_replacement_is_atomic(workdir, monkeypatch, capsys):
    """Interrupted while the replaced folder is deleted: the new results are already in place,
    and the set-aside old folder is removed by the next command in that folder. (A signal there
    now waits until the old folder is gone, issue 21: the exception stands for what a signal can
    no longer do, a failure in the middle of the deletion.)"""
    gait = _gait_file(workdir)
    assert run_mod.main([gait, "--out", "r", "--no-mujoco", "--steps", "1", "--quiet"]) == 0
    first = (workdir / "r" / "metrics.json").stat().st_ino  # (a file added to r would now make --force refuse: issue 21)
    real_remove = outdir.remove_own

    def interrupted(path, *a, **k):
        if folders.OLD_TAG in str(path):
            raise KeyboardInterrupt
        return real_remove(path, *a, **k)

    monkeypatch.setattr(outdir, "remove_own", interrupted)
    capsys.readouterr()
    assert run_mod.main([gait, "--out", "r", "--no-mujoco", "--steps", "1", "--quiet", "--force"]) == 130
    assert capsys.readouterr().err.strip().splitlines() == ["interrupted: after r was written (it is complete)"]
    monkeypatch.setattr(outdir, "remove_own", real_remove)
    assert (workdir / "r" / "metrics.json").stat().st_ino != first
    assert list(workdir.glob(".r.hzd_mj-old-*")), "the old folder is set aside, not half-deleted"
    assert run_mod.main([gait, "--out", "other", "--no-mujoco", "--steps", "1", "--quiet"]) == 0
    assert not list(workdir.glob(".r.hzd_mj-old-*")), "the next command removed the stale set-aside folder"


def test_error_after_start_leaves_nothing(workdir, capsys):
    """A gait without a periodic orbit fails after the run started: the error is the last line
    and neither the run folder nor the runs/ parent it made is left."""
    f = list(SEED_F)
    f[4] = -2 * f[0]
    gait = _write(workdir, "nofp.json", {"gait": {"seed_f": f}})
    code = run_mod.main([gait, "--out", "runs/deep/nofp", "--no-mujoco"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and "no periodic orbit" in err[-1] and err[-1].startswith("error: ")
    assert sorted(p.name for p in workdir.iterdir()) == ["nofp.json"]


@pytest.mark.slow
@pytest.mark.parametrize("command, target", [("run", "hzd_mj.hzd.zero_dynamics.analyze"), ("compare", "hzd_mj.product.report.compare._velocity_figure"),
                                             ("report", "hzd_mj.product.report.report.build"), ("sweep", "hzd_mj.study.experiments.evaluate")])
def test_internal_error_is_one_line_and_a_saved_traceback(command, target, workdir, tmp_path, monkeypatch, capsys):
    import importlib

    module, name = target.rsplit(".", 1)

    def broken(*a, **k):
        raise RuntimeError("injected fault")

    if command == "run":
        args = [_gait_file(workdir), "--out", "r", "--no-mujoco", "--quiet"]
    elif command == "sweep":
        args = [_sweep_file(workdir), "--out", "sw", "--quiet"]
    else:
        gait = _gait_file(workdir)
        for name_ in ("ra", "rb"):
            assert run_mod.main([gait, "--out", name_, "--no-mujoco", "--steps", "1", "--quiet"]) == 0
        args = ["ra", "rb", "--out", "cmp"] if command == "compare" else ["ra"]
    before = _snapshot(workdir)
    capsys.readouterr()
    with monkeypatch.context() as m:
        m.setattr(importlib.import_module(module), name, broken)
        code = COMMANDS[command](args)
    err = capsys.readouterr().err.strip().splitlines()
    assert code == cli.EXIT_INTERNAL and len(err) == 1, err
    assert f"internal error in {command}" in err[0] and "RuntimeError: injected fault" in err[0]
    saved = Path(err[0].split("traceback saved to ")[1])
    assert saved.is_file() and "injected fault" in saved.read_text() and "Traceback" in saved.read_text()
    assert _snapshot(workdir) == before, "nothing left behind, nothing changed"


def test_full_disk_is_one_line(workdir, monkeypatch, capsys):
    def full(*a, **k):
        raise OSError(errno.ENOSPC, "No space left on device", "metrics.json")

    monkeypatch.setattr(pipeline, "write_json", full)
    code = run_mod.main([_gait_file(workdir), "--out", "r", "--no-mujoco", "--steps", "1", "--quiet"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == cli.EXIT_OUTPUT and len(err) == 1 and "No space left on device" in err[0]
    assert sorted(p.name for p in workdir.iterdir()) == ["g.json"]


def test_read_only_target_is_one_line(workdir, monkeypatch, capsys):
    real = os.mkdir

    def read_only(path, *a, **k):
        if "ro" in Path(path).parts:
            raise OSError(errno.EROFS, "Read-only file system", str(path))
        return real(path, *a, **k)

    monkeypatch.setattr(outdir.os, "mkdir", read_only)
    code = run_mod.main([_gait_file(workdir), "--out", "ro/a/b/run", "--no-mujoco", "--quiet"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and "--out" in err[0] and "Read-only file system" in err[0]
    assert sorted(p.name for p in workdir.iterdir()) == ["g.json"]


def _start(args, cwd) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "hzd_mj.run", *args], cwd=cwd, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)


def _found(folder: Path, pattern: str) -> list[Path]:
    try:
        return list(folder.glob(pattern))
    except FileNotFoundError:  # a folder renamed or removed while it was being listed
        return []


def _wait_for(pattern: str, folder: Path, timeout: float = 120) -> None:
    deadline = time.monotonic() + timeout
    while not _found(folder, pattern) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert _found(folder, pattern), f"{pattern} never appeared"


@pytest.mark.slow
@pytest.mark.parametrize("sig, code", [(signal.SIGTERM, 143), (signal.SIGHUP, 129), (signal.SIGINT, 130)])
def test_termination_signals_clean_up(sig, code, tmp_path):
    gait = tmp_path / "g.json"
    gait.write_text(json.dumps(_gait()))
    proc = _start([str(gait), "--out", "runs/r", "--no-video"], tmp_path)
    _wait_for("runs/.r.hzd_mj-tmp-*", tmp_path)
    time.sleep(1.0)
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == code, err
    assert "Traceback" not in err and err.strip().splitlines()[-1].startswith("interrupted")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["g.json"], "the runs/ parent and the temporary folder are gone"


@pytest.mark.slow
def test_sigkill_leftovers_are_cleaned_by_the_next_run_and_nothing_else(tmp_path):
    gait = tmp_path / "g.json"
    gait.write_text(json.dumps(_gait()))
    runs = tmp_path / "runs"
    runs.mkdir()
    foreign = runs / ".r.hzd_mj-tmp-MINE"  # looks like ours, but has no marker: never touched
    foreign.mkdir()
    (foreign / "keep.txt").write_text("mine")
    proc = _start([str(gait), "--out", "runs/r", "--no-video"], tmp_path)
    _wait_for("runs/.r.hzd_mj-tmp-*[0-9a-f]", tmp_path)
    time.sleep(0.5)
    proc.kill()
    proc.communicate(timeout=60)
    left = [p for p in runs.glob(".r.hzd_mj-tmp-*") if p != foreign]
    assert left, "SIGKILL leaves the temporary folder (nothing can run at SIGKILL)"
    done = _run([str(gait), "--out", "runs/other", "--no-mujoco", "--steps", "1", "--quiet"], cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    assert sorted(p.name for p in runs.iterdir()) == [".r.hzd_mj-tmp-MINE", "other"]
    assert (foreign / "keep.txt").read_text() == "mine"


def test_ctrl_c_during_imports_is_an_interruption(tmp_path):
    """A KeyboardInterrupt while numpy is being imported: exit 130 and one line."""
    gait = tmp_path / "g.json"
    gait.write_text(json.dumps(_gait()))
    code = (
        "import builtins, runpy, sys\n"
        "real = builtins.__import__\n"
        "def imp(name, *a, **k):\n"
        "    if name == 'numpy':\n"
        "        raise KeyboardInterrupt\n"
        "    return real(name, *a, **k)\n"
        "builtins.__import__ = imp\n"
        f"sys.argv = ['hzd_mj.run', {str(gait)!r}, '--out', {str(tmp_path / 'r')!r}]\n"
        "runpy.run_module('hzd_mj.run', run_name='__main__')\n"
    )
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120, cwd=tmp_path)
    assert proc.returncode == 130, proc.stderr
    assert proc.stderr.strip().splitlines() == ["interrupted: no run folder written"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["g.json"]


@pytest.mark.slow
def test_report_embeds_only_the_runs_own_files(workdir):
    gait = _gait_file(workdir)
    assert run_mod.main([gait, "--out", "r", "--no-mujoco", "--steps", "1", "--quiet"]) == 0
    secret = workdir / "secret.txt"
    secret.write_text("root:x:0:0:SECRET-CONTENT")
    os.symlink(secret, workdir / "r" / "leak.png")
    os.symlink(secret, workdir / "r" / "zero_dynamics_limit_cycle_copy.png")
    (workdir / "r" / "planted.png").write_bytes(b"\x89PNG planted")
    run = reader.load_run(workdir / "r")
    assert "leak.png" not in run.figures and "planted.png" not in run.figures
    html_path, _ = report.write_report(workdir / "r")
    import base64

    text = html_path.read_text()
    assert base64.b64encode(secret.read_bytes()).decode() not in text and "SECRET" not in text
    assert base64.b64encode(b"\x89PNG planted").decode() not in text
    # a figure of the run's own replaced by a link is not read through either
    fig = workdir / "r" / "zero_dynamics_limit_cycle.png"
    fig.unlink()
    os.symlink(secret, fig)
    with pytest.raises(SpecError, match="symbolic link"):  # refused (issue 21), no longer skipped silently
        reader.load_run(workdir / "r")


def test_help_prints_usage_once():
    proc = _run(["--help"])
    assert proc.returncode == 0 and proc.stdout.lower().count("usage:") == 1, proc.stdout


def test_bad_flag_is_one_line():
    proc = _run(["gaits/optimized.json", "--frobnicate"], cwd=ROOT)
    assert proc.returncode == 2 and proc.stderr.count("\n") == 1 and "--frobnicate" in proc.stderr


def test_seeded_fuzz_of_the_gait_loader(tmp_path):
    """A few hundred mutations of the shipped gait files, through the whole loader (read,
    decode, validate, resolve the non-optimized forms): every one is accepted or refused with
    one line naming something; no other exception, no hang."""
    import random

    from hzd_mj.errors import HzdError
    from hzd_mj.model.planar import model_of
    from hzd_mj.product.input import gait_file as spec_mod
    from hzd_mj.product.input.robot_gait_file import RobotRunSpec, parse_any
    from hzd_mj.product.run.robot_pipeline import resolve as resolve_robot

    rng = random.Random(0)
    sources = [json.loads(p.read_text()) for p in sorted((ROOT / "gaits").glob("*.json"))]
    values = [0, -1, 1e308, -1e308, 1e-300, 0.5, 3, "x", "", None, True, [], {}, [1, 2], float("nan"), 10**30, "a\nb", {"k": 1}]

    def leaves(obj, path=()):
        if isinstance(obj, dict):
            for k, v in obj.items():
                yield from leaves(v, path + (k,))
        elif isinstance(obj, list):
            for i, v in enumerate(obj):
                yield from leaves(v, path + (i,))
        yield path

    def mutate(obj):
        obj = json.loads(json.dumps(obj))
        paths = [p for p in leaves(obj) if p]
        for _ in range(rng.randint(1, 3)):
            path = rng.choice(paths)
            op = rng.random()
            try:  # an earlier mutation may have removed or replaced the path
                parent = obj
                for k in path[:-1]:
                    parent = parent[k]
                if op < 0.6:
                    parent[path[-1]] = rng.choice(values)
                elif op < 0.8 and isinstance(parent, dict):
                    del parent[path[-1]]
                elif isinstance(parent, dict):
                    parent[str(path[-1]) + rng.choice(["x", "_", "s"])] = rng.choice(values)
            except (KeyError, IndexError, TypeError):
                pass
        return obj

    outcomes = {"accepted": 0, "refused": 0}
    for k in range(300):
        raw = mutate(rng.choice(sources))
        text = json.dumps(raw, allow_nan=True)
        if rng.random() < 0.1:  # some byte-level damage too
            i = rng.randrange(len(text))
            text = text[:i] + rng.choice(["{", "]", '"', "\\", ",", "1e999", "\x00"]) + text[i + 1:]
        path = tmp_path / f"m{k}.json"
        path.write_text(text)
        signal.alarm(20)
        try:
            s = parse_any(spec_mod.read_gait_file(path), path)
            if isinstance(s, RobotRunSpec):
                if s.gait.form != "optimize":
                    resolve_robot(s, model_of(s.robot))
            elif s.gait.form != "optimize":
                spec_mod.resolve_gait(s.gait, s.model)
            outcomes["accepted"] += 1
        except HzdError as err:
            message = str(err)
            assert message and "\n" not in cli.one_line(message), message
            outcomes["refused"] += 1
        finally:
            signal.alarm(0)
    assert outcomes["accepted"] > 10 and outcomes["refused"] > 100, outcomes


# ---------------------------------------------------------------------------------------------
# sweep folders: the result store, results.csv exported from it, folders from before the store


def _two_point_sweep(tmp: Path) -> str:
    return _sweep_file(tmp, points=[{"dampratio": 10.0}, {"dampratio": 8.0}], chunk=1)


def _csv_rows(folder: Path) -> list[dict]:
    import csv

    with open(folder / "results.csv", newline="", encoding="utf-8") as f:
        return list(csv.DictReader(f))


def _damage(kind: str, path: Path) -> None:
    text = path.read_text(encoding="utf-8")
    lines = text.splitlines(keepends=True)
    if kind == "duplicate_row":
        path.write_text(text + lines[1], encoding="utf-8")
    elif kind == "extra_field":
        path.write_text(lines[0] + lines[1].rstrip("\n") + ",surplus\n" + "".join(lines[2:]), encoding="utf-8")
    elif kind == "not_utf8":
        path.write_bytes(text.encode("utf-8").replace(b"validation", b"valid\xff\xfeion", 1))
    elif kind == "renamed_header":
        path.write_text(text.replace("velocity_error,", "velocity_err,", 1), encoding="utf-8")
    elif kind == "swapped_header":
        path.write_text(text.replace("restitution,peak_penetration_m", "peak_penetration_m,restitution", 1), encoding="utf-8")
    else:
        raise ValueError(kind)


DAMAGE = ("duplicate_row", "extra_field", "not_utf8", "renamed_header", "swapped_header")


@pytest.mark.slow
@pytest.mark.parametrize("damage", DAMAGE)
def test_damaged_results_csv_is_moved_aside_and_rewritten_from_the_store(damage, workdir, capsys):
    sweep = _two_point_sweep(workdir)
    assert sweep_mod.main([sweep, "--out", "sw", "--limit", "1", "--quiet"]) == 0
    good = (workdir / "sw" / "results.csv").read_bytes()
    _damage(damage, workdir / "sw" / "results.csv")
    capsys.readouterr()
    assert sweep_mod.main([sweep, "--out", "sw"]) == 0
    err = capsys.readouterr().err
    assert "did not match the result store" in err and "results.csv.edited-1" in err
    assert (workdir / "sw" / "results.csv.edited-1").is_file()
    rows = _csv_rows(workdir / "sw")
    assert [r["point_id"] for r in rows] == ["0", "1"]
    assert (workdir / "sw" / "results.csv").read_bytes().startswith(good.splitlines(keepends=True)[0])
    assert (workdir / "sw" / "report.html").is_file() and "2 of 2 points finished" in (workdir / "sw" / "report.md").read_text()


def _legacy_folder(workdir: Path, sweep: str) -> Path:
    """A sweep folder as hzd_mj wrote it before the result store: sweep.json and results.csv."""
    assert sweep_mod.main([sweep, "--out", "sw", "--quiet"]) == 0
    folder = workdir / "sw"
    for name in ("results.sqlite", folders.MARKER, "report.html", "report.md"):
        (folder / name).unlink()
    for png in folder.glob("*.png"):
        png.unlink()
    return folder


@pytest.mark.slow
@pytest.mark.parametrize("damage", DAMAGE)
def test_damaged_legacy_results_csv_keeps_its_intact_rows(damage, workdir, capsys):
    sweep = _two_point_sweep(workdir)
    folder = _legacy_folder(workdir, sweep)
    reference = _csv_rows(folder)
    _damage(damage, folder / "results.csv")
    capsys.readouterr()
    assert sweep_mod.main([sweep, "--out", "sw"]) == 0
    err = capsys.readouterr().err
    assert "was damaged" in err and "results.csv.corrupt-1" in err, err
    kept = int(err.split("its ")[1].split(" intact rows")[0])
    # a repeated row is dropped (its first copy kept); a broken row is recomputed; under a
    # renamed or swapped header no row can be trusted
    assert kept == {"duplicate_row": 2, "extra_field": 1, "not_utf8": 1}.get(damage, 0), err
    assert f"resuming: {kept} of 2 points" in err if kept else "resuming" not in err
    rows = _csv_rows(folder)
    assert [r["point_id"] for r in rows] == ["0", "1"]
    for a, b in zip(rows, reference):  # recomputed or kept: the same results (wall times aside)
        assert {k: v for k, v in a.items() if "wall" not in k and "cost" not in k and k != "mujoco_version"} == \
               {k: v for k, v in b.items() if "wall" not in k and "cost" not in k and k != "mujoco_version"}


@pytest.mark.slow
def test_intact_legacy_folder_is_imported(workdir, capsys):
    sweep = _two_point_sweep(workdir)
    folder = _legacy_folder(workdir, sweep)
    capsys.readouterr()
    assert sweep_mod.main([sweep, "--out", "sw"]) == 0
    err = capsys.readouterr().err
    assert "imported 2 rows" in err and "resuming: 2 of 2" in err
    assert (folder / "results.sqlite").is_file() and not list(folder.glob("results.csv.*"))


def test_folder_left_between_mkdir_and_sweep_json_is_refused_untouched(workdir, capsys):
    """What a SIGKILL between creating the folder and renaming sweep.json in leaves: a file at
    a temporary name, which nothing proves is hzd_mj's (issue 21: it is never written through or
    removed), so the command stops in one line naming it. (Until issue 21 it was overwritten.)"""
    sweep = _sweep_file(workdir)
    (workdir / "sw").mkdir()
    (workdir / "sw" / ".sweep.json.tmp").write_text('{"half": ')
    before = _snapshot(workdir)
    assert sweep_mod.main([sweep, "--out", "sw", "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and ".sweep.json.tmp" in err[0], err
    assert _snapshot(workdir) == before
    (workdir / "sw" / ".sweep.json.tmp").unlink()
    assert sweep_mod.main([sweep, "--out", "sw", "--quiet"]) == 0
    assert [r["point_id"] for r in _csv_rows(workdir / "sw")] == ["0"]


def test_second_sweep_driver_is_refused(workdir, capsys):
    from hzd_mj.study.store import SweepFolder

    sweep = _sweep_file(workdir)
    assert sweep_mod.main([sweep, "--out", "sw", "--limit", "1", "--quiet"]) == 0
    from hzd_mj.product.input.sweep_file import load_sweep

    spec = load_sweep(workdir / sweep)
    held = SweepFolder.open(workdir / "sw", {"digest": spec.digest}, "footstrike", {p.id: p.key for p in spec.points})
    try:
        capsys.readouterr()
        assert sweep_mod.main([sweep, "--out", "sw", "--quiet"]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and "another hzd_mj sweep is working in this folder" in err[0]
    finally:
        held.close()


def test_failed_new_sweep_leaves_nothing(workdir, monkeypatch, capsys):
    import hzd_mj.study.experiments as ex

    def broken(*a, **k):
        raise KeyboardInterrupt

    monkeypatch.setattr(ex, "evaluate", broken)
    assert sweep_mod.main([_sweep_file(workdir), "--out", "deep/sw", "--quiet"]) == 130
    assert sorted(p.name for p in workdir.iterdir()) == ["s.json"]


def test_signal_surfacing_as_another_exception_is_an_interruption(capsys):
    """A C extension's initialization turns a KeyboardInterrupt into ImportError
    ("initialization failed", seen when Ctrl-C lands in ``import mujoco``): still exit 130."""

    def body(stage):
        try:
            os.kill(os.getpid(), signal.SIGINT)
            time.sleep(1.0)
        except KeyboardInterrupt as err:
            raise ImportError("initialization failed") from err
        return 0

    assert cli.guarded("run", body, "interrupted: nothing written") == 130
    assert capsys.readouterr().err.strip().splitlines() == ["interrupted: nothing written"]
