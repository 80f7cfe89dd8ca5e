"""Sweep MuJoCo's contact and integration settings against the HZD ideal.

Usage:
  python -m hzd_mj.sweep SWEEP.json [--out DIR] [--executor local|serial|ray|warp] [--address ADDR]
                         [--threads N] [--chunk N] [--limit N] [--quiet]
  python -m hzd_mj.sweep --report DIR       rewrite DIR's figures and report from results.csv

The sweep file (see hzd_mj/product/input/sweep_file.py and docs/validation.md) names a gait
file, an experiment (footstrike, walk, ladder, poincare or ablation) and a grid of settings.
Each chunk of points runs as one fleet of simulations on mujoco.batch (hzd_mj/engine/walk/walker.py)
with --threads threads (default: all CPUs). --executor serial runs the same points one
simulation at a time (the bit-identical reference); --executor ray sends each chunk to a Ray
cluster as one task (pip install "hzd_mj[ray]"; --address of a running cluster, default: start a
local one); --executor warp runs each chunk's simulations as the worlds of one MuJoCo Warp
model, on the GPU when there is one (pip install "hzd_mj[warp]"; float32, and only contact
settings and the timestep may vary between points: hzd_mj/engine/mujoco/warp_stepper.py).

The sweep folder (default runs/sweeps/<name>) holds:
  sweep.json     the sweep file as given, with its resolved gait path and digest
  results.sqlite the result store: one row per point (an interrupted sweep continues from
                 it: rerun the same command)
  results.csv    the same rows, every setting and metric a column, exported after each chunk
  *.png          figures for the axes the sweep varies
  report.html    the figures and tables, self-contained; report.md the same in Markdown

The results live in results.sqlite; results.csv is exported from it after every chunk
(hzd_mj/study/store.py says why). One driver works in a folder at a time.

Exit status: 0 done, 2 bad input (one line on stderr), 3 the installed MuJoCo is outside the
supported range, 4 internal error, 5 output not writable, 130/143/129 interrupted (finished
points kept).
"""

from __future__ import annotations

import sys
from pathlib import Path

from ..errors import SpecError
from ..study.plan import EXECUTORS
from . import cli

__all__ = ["main"]


def main(argv: list[str] | None = None) -> int:
    """``python -m hzd_mj.sweep``: ``argv`` (None: sys.argv[1:]) to the exit status (the module's
    docstring lists them)."""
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

    def body(stage) -> int:
        say = (lambda m: None) if args.quiet else (lambda m: print(m, file=sys.stderr, flush=True))
        if args.report:
            from ..folders import folder_kind, lock_file, unlock_file
            from ..study.store import LOCK
            from .sweep.report import write_sweep_report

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
        from ..engine import versions

        versions.check_mujoco()
        if args.executor == "warp":
            from ..engine.api import warp_unavailable

            if (reason := warp_unavailable()) is not None:
                raise SpecError(f"--executor warp: {reason}")
        stage("sweep file")
        from ..study.runner import run_sweep
        from .input.sweep_file import load_sweep, sweep_context
        from .sweep.report import write_sweep_report

        path = Path(args.sweep)
        spec = load_sweep(path)
        from ..engine import registry
        from ..engine.api import engine_problem
        from ..errors import UnsupportedEngineError

        engines = {registry.engine_of(p.engine).name: registry.engine_of(p.engine) for p in spec.points}
        for name in sorted(n for n in engines if n != "mujoco"):
            if (why := engine_problem(name)) is not None:  # before any point: one line with the install command
                raise UnsupportedEngineError(f"{path.name}: its points walk on {name}: {why}")
        if args.executor == "warp" and (no := [e.label for e in engines.values() if not e.capabilities.warp]):
            raise SpecError(f"--executor warp: the sweep has points on {' and '.join(no)}; use the local or serial executor")
        out = Path(args.out) if args.out else Path("runs") / "sweeps" / spec.name
        stage("points")
        run_sweep(spec, lambda: sweep_context(spec), path, out, args.executor, args.threads, args.address, args.chunk,
                  args.limit, say, report=write_sweep_report)
        print(out)
        return 0

    return cli.guarded("sweep", body, "interrupted: the finished points are stored; rerun the same command to continue")


if __name__ == "__main__":
    sys.exit(main())
