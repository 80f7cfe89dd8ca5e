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
  results.csv    one row per point: every setting and metric a column, written as each
                 chunk finishes (an interrupted sweep continues from it: rerun the same command)
  *.png          figures for the axes the sweep varies
  report.html    the figures and tables, self-contained; report.md the same in Markdown

Exit status: 0 done, 2 bad input (one line on stderr), 3 the installed MuJoCo is outside the
supported range, 130 interrupted (finished points kept).
"""

from __future__ import annotations

import argparse
import csv
import io
import json
import math
import os
import sys
import time
from pathlib import Path

from . import versions
from .errors import HzdError, SpecError, UnsupportedEngineError
from .sweep_spec import SweepSpec, load_sweep

EXECUTORS = ("local", "serial", "ray")


# ---------------------------------------------------------------------------------------
# results.csv


def _cell(v) -> str:
    if v is None:
        return ""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return "" if math.isnan(v) else repr(v)
    return str(v)


def read_results(path: Path) -> list[dict]:
    """Rows of a results.csv as strings; a torn last line (interrupted write) is dropped."""
    if not path.is_file():
        return []
    text = path.read_text(encoding="utf-8")
    if not text.endswith("\n"):
        text = text[: text.rfind("\n") + 1]
    rows = list(csv.DictReader(io.StringIO(text)))
    return [r for r in rows if r.get("point_id", "").isdigit() and None not in r.values()]


def _columns(rows: list[dict], existing: list[str]) -> list[str]:
    cols = list(existing)
    for r in rows:
        for k in r:
            if k not in cols:
                cols.append(k)
    return cols


def _write_all(path: Path, rows: list[dict]) -> None:
    cols = _columns(rows, ["point_id"])
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=cols, lineterminator="\n")
    w.writeheader()
    for r in sorted(rows, key=lambda r: int(r["point_id"])):
        w.writerow({k: (r.get(k, "") if isinstance(r.get(k, ""), str) else _cell(r.get(k))) for k in cols})
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_text(buf.getvalue(), encoding="utf-8")
    os.replace(tmp, path)


def _append(path: Path, done: list[dict], new: list[dict]) -> list[dict]:
    """Add finished rows: the whole file is rewritten atomically (never a half-written file)."""
    rows = done + [{k: _cell(v) for k, v in r.items()} for r in new]
    _write_all(path, rows)
    return rows


# ---------------------------------------------------------------------------------------
# the folder


def _prepare(spec: SweepSpec, sweep_file: Path, out: Path, progress) -> list[dict]:
    """Create or reopen the sweep folder; return the rows already finished."""
    record = {"sweep_file": str(sweep_file), "gait_path": str(spec.gait_path), "digest": spec.digest,
              "points": len(spec.points), "sweep": spec.raw}
    meta = out / "sweep.json"
    if out.exists() and not out.is_dir():
        raise SpecError(f"--out {out}: exists and is not a folder; choose another path")
    if meta.is_file():
        try:
            old = json.loads(meta.read_text(encoding="utf-8"))
        except (OSError, json.JSONDecodeError):
            raise SpecError(f"--out {out}: its sweep.json is unreadable; remove the folder or choose another --out") from None
        if old.get("digest") != spec.digest:
            raise SpecError(
                f"--out {out}: holds a different sweep ({old.get('sweep_file')}); choose another --out or remove that folder"
            )
        done = read_results(out / "results.csv")
        keys = {p.id: p.key for p in spec.points}
        done = [r for r in done if keys.get(int(r["point_id"])) == r.get("key")]
        _check_same_engine(out, done)
        if done:
            progress(f"resuming: {len(done)} of {len(spec.points)} points already in {out / 'results.csv'}")
        return done
    if out.is_dir() and any(out.iterdir()):
        raise SpecError(f"--out {out}: exists and is not a sweep folder; choose another --out")
    out.mkdir(parents=True, exist_ok=True)
    tmp = meta.with_name(".sweep.json.tmp")
    tmp.write_text(json.dumps(record, indent=2) + "\n", encoding="utf-8")
    os.replace(tmp, meta)
    return []


def _check_same_engine(out: Path, done: list[dict]) -> None:
    """A sweep's points all come from one MuJoCo version: resuming on another is refused."""
    import mujoco

    engines = sorted({r.get("mujoco_version") or "unknown" for r in done})
    if done and engines != [mujoco.__version__]:
        raise SpecError(
            f"--out {out}: its {len(done)} finished points were computed with MuJoCo {', '.join(engines)}, and this is"
            f" MuJoCo {mujoco.__version__}; resume it with that version, or choose another --out"
        )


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
    from . import experiments

    progress = progress or (lambda msg: None)
    threads = threads or os.cpu_count() or 1
    done = _prepare(spec, sweep_file, out, progress)
    finished = {int(r["point_id"]) for r in done}
    todo = [p for p in spec.points if p.id not in finished]
    if limit is not None:
        todo = todo[:limit]
    size = chunk or spec.chunk
    parts = _chunks(todo, size)
    results_csv = out / "results.csv"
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
        done = _append(results_csv, done, rows)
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
    parser = argparse.ArgumentParser(prog="python -m hzd_mj.sweep", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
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
    say = (lambda m: None) if args.quiet else (lambda m: print(m, file=sys.stderr, flush=True))
    try:
        if args.report:
            from .sweep_report import write_sweep_report

            html = write_sweep_report(Path(args.report))
            print(html)
            return 0
        if not args.sweep:
            raise SpecError("give a sweep file (e.g. sweeps/timeconst_timestep.json), or --report DIR")
        for name in ("threads", "chunk", "limit"):
            v = getattr(args, name)
            if v is not None and v < (0 if name == "threads" else 1):
                raise SpecError(f"--{name}: must be {'non-negative' if name == 'threads' else 'at least 1'}, got {v}")
        if args.address and args.executor != "ray":
            raise SpecError("--address: only with --executor ray")
        versions.check_mujoco()
        path = Path(args.sweep)
        spec = load_sweep(path)
        out = Path(args.out) if args.out else Path("runs") / "sweeps" / spec.name
        run_sweep(spec, path, out, args.executor, args.threads, args.address, args.chunk, args.limit, say)
    except UnsupportedEngineError as err:
        print(f"error: {err}", file=sys.stderr)
        return 3
    except HzdError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("interrupted: the finished points are in results.csv; rerun the same command to continue", file=sys.stderr)
        return 130
    print(out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
