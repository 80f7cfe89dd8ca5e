"""The sweep driver: run every unfinished point of a sweep, chunk by chunk, on one of three
executors, storing each chunk's rows as it finishes.

* ``local``: each chunk is one fleet on ``mujoco.batch`` with ``threads`` threads;
* ``serial``: the same points one simulation at a time (the bit-identical reference);
* ``ray``: each chunk is one Ray task on a cluster (``address``, or a local one).

The folder (``study.store.SweepFolder``) is opened and locked first, so a second driver is
refused and a resumed sweep skips what is stored. The report is the product layer's
(``product.sweep_cli``). Everything here is deterministic given the points.
"""


from __future__ import annotations

import os
import time
from pathlib import Path
from typing import TYPE_CHECKING

from ..engine import api
from ..errors import SpecError

__all__ = ["run_sweep"]

if TYPE_CHECKING:
    from .plan import SweepSpec



# ---------------------------------------------------------------------------------------
# the folder


def _open_folder(spec: SweepSpec, sweep_file: Path, out: Path, progress, executor: str):
    """Create or reopen the sweep folder (locked); say what opening it found."""
    from .experiments import settings_columns
    from .store import SweepFolder, cell

    record = {"sweep_file": str(sweep_file), "gait_path": str(spec.gait_path), "digest": spec.digest,
              "points": len(spec.points), "sweep": spec.raw, **({"robot": spec.robot} if spec.robot is not None else {})}
    points = {p.id: p.key for p in spec.points}
    settings = {p.id: {k: cell(v) for k, v in settings_columns(p).items()} for p in spec.points}
    folder = SweepFolder.open(out, record, spec.experiment.kind, points, settings, engine=api.engine_version({"warp": "warp"}.get(executor, "batch")))
    for note in folder.notes:
        progress(note)
    return folder


def _chunks(points, size):
    return [points[i : i + size] for i in range(0, len(points), size)]


def run_sweep(
    spec: SweepSpec,
    context,
    sweep_file: Path,
    out: Path,
    executor: str = "local",
    threads: int = 0,
    address: str | None = None,
    chunk: int | None = None,
    limit: int | None = None,
    progress=None,
    report=None,
) -> list[dict]:
    """Evaluate every unfinished point, storing each chunk's rows as it finishes.

    ``context()`` gives the sweep's ``experiments.Context`` (the resolved gait, its zero
    dynamics; called once, and only if there are points to run). ``limit`` stops after that
    many new points (the rest stay for a later resume). ``report(folder)`` is called, the
    folder still locked, once every point is stored. Returns all rows (strings, as in
    results.csv).

    Args:
      spec: the sweep.
      context: ``context() -> experiments.Context``.
      sweep_file: the sweep file's path (recorded in sweep.json).
      out: the sweep folder.
      executor: one of ``plan.EXECUTORS``.
      threads: threads of the local batch (0: every CPU).
      address: the Ray cluster's address, or None for a local one.
      chunk: points per chunk, or None for ``spec.chunk``.
      limit: most new points to run, or None for all.
      progress: ``progress(line)``, or None.
      report: ``report(folder_path)``, or None.
    Returns:
      Every stored row, by point id (dicts of strings).
    """
    progress = progress or (lambda msg: None)
    threads = threads or os.cpu_count() or 1
    folder = _open_folder(spec, sweep_file, out, progress, executor)
    try:
        return _run_in(folder, spec, context, executor, threads, address, chunk, limit, progress, report)
    except BaseException as err:
        gone = folder.gone() if isinstance(err, Exception) else None
        folder.close(keep=False)
        if gone is not None:  # removed under us (rm -r): the output's fault (exit 5), not a bug
            raise gone from None
        raise


def _run_in(folder, spec: SweepSpec, context, executor, threads, address, chunk, limit, progress, report) -> list[dict]:
    from . import experiments

    out = folder.path
    done = folder.rows()
    total = len(spec.points)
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
    if parts:
        chunks = "1 chunk" if len(parts) == 1 else f"{len(parts)} chunks of up to {size} points"
        progress(f"sweep {spec.name}: {len(todo)} point{'s' if len(todo) != 1 else ''} to run ({spec.experiment.kind}), {chunks}, "
                 f"executor {executor}" + _executor_detail(executor, threads))
    ctx = context() if parts else None  # the gait, resolved once (optimization) for every worker
    if executor == "warp" and parts:
        _check_warp(todo, ctx)
    if executor == "ray":
        rows_iter = _ray_chunks(spec, ctx, parts, threads, address)
    else:
        mode = {"serial": "serial", "warp": "warp"}.get(executor, "batch")
        # ctx is None only when parts is empty, and then evaluate is never called
        rows_iter = ((part, experiments.evaluate(spec, part, mode, threads, ctx, progress))  # type: ignore[arg-type]
                     for part in parts)
    for k, (part, rows) in enumerate(rows_iter):
        folder.add(rows)
        done = folder.rows()
        n_done += len(rows)
        el = time.perf_counter() - t_start
        which = f"point {part[0].id}" if len(part) == 1 else f"points {part[0].id}-{part[-1].id}"
        progress(f"  chunk {k + 1}/{len(parts)}: {which} done, {n_done}/{total} in results.csv ({el:.1f} s elapsed)")
    if len(done) == total:
        if report is not None:
            report(out)
            progress(f"report: {out / 'report.html'}")
    else:
        progress(f"{len(done)}/{total} points done; rerun the same command to continue")
    folder.close()
    return done


def _executor_detail(executor: str, threads: int) -> str:
    if executor == "ray":
        return ""
    return f" ({api.engine_version('warp')})" if executor == "warp" else f", {threads} threads"


def _check_warp(points, ctx) -> None:
    """Refuse, before any point runs, a sweep that the MuJoCo Warp executor cannot run."""
    from .robot_experiments import RobotContext

    if isinstance(ctx, RobotContext):
        raise SpecError("--executor warp: a described robot's sweep walks on MuJoCo's C engine (or the point's engine); "
                        "use --executor local")
    settings = [p.settings for p in points]
    reason = api.warp_problem([api.build_model(ctx.params, st) for st in settings], settings)
    if reason is not None:
        raise SpecError(f"--executor warp: {reason}; use --executor local")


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
