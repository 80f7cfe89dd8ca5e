"""Sweep MuJoCo's contact and integration settings against the HZD ideal.

Usage:
  python -m hzd_mj.sweep SWEEP.json [--out DIR] [--executor local|serial|ray] [--address ADDR]
                         [--threads N] [--chunk N] [--limit N] [--quiet]
  python -m hzd_mj.sweep --report DIR       rewrite DIR's figures and report from results.csv

The sweep file (see hzd_mj/sweep_spec.py and docs/validation.md) names a gait file, an
experiment (footstrike, walk or poincare) and a grid of settings. Each chunk of points runs
as one fleet of simulations on mujoco.batch (hzd_mj/fleet.py) with --threads threads
(default: all CPUs). --executor serial runs the same points one simulation at a time (the
bit-identical reference); --executor ray sends each chunk to a Ray cluster as one task (pip
install "hzd_mj[ray]"; --address of a running cluster, default: start a local one).

The sweep folder (default runs/sweeps/<name>) holds:
  sweep.json     the sweep file as given, with its resolved gait path and digest
  results.sqlite the result store: one row per point (an interrupted sweep continues from
                 it: rerun the same command)
  results.csv    the same rows, every setting and metric a column, exported after each chunk
  *.png          figures for the axes the sweep varies
  report.html    the figures and tables, self-contained; report.md the same in Markdown

The results live in results.sqlite; results.csv is exported from it after every chunk
(hzd_mj/sweep_store.py says why). One driver works in a folder at a time.

Exit status: 0 done, 2 bad input (one line on stderr), 3 the installed MuJoCo is outside the
supported range, 4 internal error, 5 output not writable, 130/143/129 interrupted (finished
points kept).
"""

from __future__ import annotations

import os
import sys
import time
from pathlib import Path
from typing import TYPE_CHECKING

from . import versions
from .errors import SpecError

if TYPE_CHECKING:
    from .sweep_spec import SweepSpec

EXECUTORS = ("local", "serial", "ray")


# ---------------------------------------------------------------------------------------
# the folder


def _open_folder(spec: SweepSpec, sweep_file: Path, out: Path, progress):
    """Create or reopen the sweep folder (locked); say what opening it found."""
    from .experiments import settings_columns
    from .sweep_store import SweepFolder, cell

    record = {"sweep_file": str(sweep_file), "gait_path": str(spec.gait_path), "digest": spec.digest,
              "points": len(spec.points), "sweep": spec.raw}
    points = {p.id: p.key for p in spec.points}
    settings = {p.id: {k: cell(v) for k, v in settings_columns(p).items()} for p in spec.points}
    import mujoco

    folder = SweepFolder.open(out, record, spec.experiment.kind, points, settings, engine=mujoco.__version__)
    for note in folder.notes:
        progress(note)
    return folder


def _chunks(points, size):
    return [points[i : i + size] for i in range(0, len(points), size)]


def run_sweep(
    spec: SweepSpec,
    sweep_file: Path,
    out: Path,
    executor: str = "local",
    threads: int = 0,
    address: str | None = None,
    chunk: int | None = None,
    limit: int | None = None,
    progress=None,
) -> list[dict]:
    """Evaluate every unfinished point, writing results.csv after each chunk; then the report.

    ``limit`` stops after that many new points (the rest stay for a later resume).
    Returns all rows (strings, as in results.csv).
    """
    progress = progress or (lambda msg: None)
    threads = threads or os.cpu_count() or 1
    folder = _open_folder(spec, sweep_file, out, progress)
    try:
        return _run_in(folder, spec, executor, threads, address, chunk, limit, progress)
    except BaseException:
        folder.close(keep=False)
        raise


def _run_in(folder, spec: SweepSpec, executor, threads, address, chunk, limit, progress) -> list[dict]:
    from . import experiments

    out = folder.path
    done = folder.rows()
    if done:
        progress(f"resuming: {len(done)} of {len(spec.points)} points already stored in {out}")
    finished = {int(r["point_id"]) for r in done}
    todo = [p for p in spec.points if p.id not in finished]
    if limit is not None:
        todo = todo[:limit]
    size = chunk or spec.chunk
    parts = _chunks(todo, size)
    t_start = time.perf_counter()
    n_done = len(finished)
    total = len(spec.points)
    if parts:
        progress(f"sweep {spec.name}: {len(todo)} points to run ({spec.experiment.kind}), {len(parts)} chunks of up to {size}, "
                 f"executor {executor}" + ("" if executor == "ray" else f", {threads} threads"))
    ctx = experiments.context(spec) if parts else None  # the gait, resolved once (optimization) for every worker
    if executor == "ray":
        rows_iter = _ray_chunks(spec, ctx, parts, threads, address)
    else:
        mode = "serial" if executor == "serial" else "batch"
        rows_iter = ((part, experiments.evaluate(spec, part, mode, threads, ctx)) for part in parts)
    for k, (part, rows) in enumerate(rows_iter):
        folder.add(rows)
        done = folder.rows()
        n_done += len(rows)
        el = time.perf_counter() - t_start
        progress(f"  chunk {k + 1}/{len(parts)}: points {part[0].id}-{part[-1].id} done, {n_done}/{total} in results.csv"
                 f" ({el:.1f} s elapsed)")
    if len(done) == total:
        from .sweep_report import write_sweep_report

        write_sweep_report(out)
        progress(f"report: {out / 'report.html'}")
    else:
        progress(f"{len(done)}/{total} points done; rerun the same command to continue")
    folder.close()
    return done


def _ray_chunks(spec: SweepSpec, ctx, parts, threads: int, address: str | None):
    """Each chunk is one Ray task; rows come back in the order the tasks finish."""
    try:
        import ray
    except ImportError:
        raise SpecError('--executor ray: Ray is not installed; pip install "hzd_mj[ray]"') from None
    started = False
    if not ray.is_initialized():
        kwargs = {"address": address} if address else {"num_cpus": threads, "include_dashboard": False}
        ray.init(log_to_driver=False, configure_logging=False, **kwargs)
        started = True
    try:
        task = ray.remote(num_cpus=1)(_ray_task)
        ctx_ref = ray.put(ctx)
        pending = {task.remote(spec, ctx_ref, part, 1): part for part in parts}
        while pending:
            ready, _ = ray.wait(list(pending), num_returns=1)
            part = pending.pop(ready[0])
            yield part, ray.get(ready[0])
    finally:
        if started:
            ray.shutdown()


def _ray_task(spec, ctx, part, threads):
    from . import experiments

    return experiments.evaluate(spec, part, "batch", threads, ctx)


# ---------------------------------------------------------------------------------------


def main(argv: list[str] | None = None) -> int:
    from . import cli

    parser = cli.OneLineParser(prog="python -m hzd_mj.sweep", description=__doc__, usage=cli.SUPPRESS_USAGE,
                               formatter_class=cli.RawDescription)
    parser.add_argument("sweep", nargs="?", help="sweep file (.json)")
    parser.add_argument("--out", help="sweep folder (default runs/sweeps/<name>)")
    parser.add_argument("--executor", default="local", choices=EXECUTORS)
    parser.add_argument("--address", help="Ray cluster address (with --executor ray; default: a local cluster)")
    parser.add_argument("--threads", type=int, default=0, help="batch threads (default: all CPUs)")
    parser.add_argument("--chunk", type=int, help="points per batch / Ray task (default: the sweep file's chunk)")
    parser.add_argument("--limit", type=int, help="run at most this many new points, then stop (resume later)")
    parser.add_argument("--report", metavar="DIR", help="only rewrite the figures and report of a sweep folder")
    parser.add_argument("--quiet", action="store_true")
    args = parser.parse_args(argv)
    out: list[Path] = []

    def body(stage) -> int:
        say = (lambda m: None) if args.quiet else (lambda m: print(m, file=sys.stderr, flush=True))
        if args.report:
            from .outdir import folder_kind, lock_file, unlock_file
            from .sweep_report import write_sweep_report
            from .sweep_store import LOCK

            stage("report")
            folder = Path(args.report)
            if folder_kind(folder) != "sweep":
                raise SpecError(f"--report: {folder} is not a sweep folder hzd_mj wrote; give a folder written by python -m hzd_mj.sweep")
            fd = lock_file(folder / LOCK)
            if fd < 0:
                raise SpecError(f"--report: a sweep is working in {folder}; rewrite its report when it is done")
            try:
                print(write_sweep_report(folder))
            finally:
                unlock_file(folder / LOCK, fd)
            return 0
        if not args.sweep:
            raise SpecError("give a sweep file (e.g. sweeps/timeconst_timestep.json), or --report DIR")
        limits = {"threads": (0, 256), "chunk": (1, 100000), "limit": (1, 10**9)}
        for name, (low, high) in limits.items():
            v = getattr(args, name)
            if v is not None and not low <= v <= high:
                raise SpecError(f"--{name}: must be an integer from {low} to {high}, got {v}")
        if args.address and args.executor != "ray":
            raise SpecError("--address: only with --executor ray")
        stage("checks")
        versions.check_mujoco()
        stage("sweep file")
        from .sweep_spec import load_sweep

        path = Path(args.sweep)
        spec = load_sweep(path)
        out.append(Path(args.out) if args.out else Path("runs") / "sweeps" / spec.name)
        stage("points")
        run_sweep(spec, path, out[0], args.executor, args.threads, args.address, args.chunk, args.limit, say)
        print(out[0])
        return 0

    return cli.guarded("sweep", body, "interrupted: the finished points are stored; rerun the same command to continue")


if __name__ == "__main__":
    sys.exit(main())
