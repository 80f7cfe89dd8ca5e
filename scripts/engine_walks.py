"""The walks of docs/engines.md, from the engines sweep: the optimized gait walked in each contact
family by the same control law through the same walk loop (``python -m hzd_mj.sweep
sweeps/engines.json``), each footstrike against the same rigid impact map, each walk's converged
period gap and its budget, and each family's approach to its rigid limit
(``hzd_mj.product.sweep.engines``, which the sweep's own report shows too).

    python -m hzd_mj.sweep sweeps/engines.json                     (about 12 min on 2 cores; needs .[drake,dart])
    python scripts/engine_walks.py [--results runs/sweeps/engines/results.csv] [--json PATH] [--figure PATH]

Prints the tables docs/engines.md quotes; ``--json`` writes the rows and the extrapolations
(docs/numbers/engine_walks.json), ``--figure`` the accuracy-against-cost figure
(docs/img/engine_walks.png).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DEFAULT_RESULTS = ROOT / "runs" / "sweeps" / "engines" / "results.csv"

from hzd_mj.product.sweep import engines  # noqa: E402


def main(argv: list[str] | None = None) -> int:
    """Print the tables; write the JSON and the figure when asked."""
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--results", type=Path, default=DEFAULT_RESULTS, help="the engines sweep's results.csv")
    ap.add_argument("--json", type=Path, help="write the rows and the rigid limits here")
    ap.add_argument("--figure", type=Path, help="write the accuracy-against-cost figure here")
    args = ap.parse_args(argv)
    if not args.results.is_file():
        print(f"error: {args.results}: no such file; run python -m hzd_mj.sweep sweeps/engines.json first", file=sys.stderr)
        return 2
    out = engines.summarize(engines.walk_rows(engines.read_csv(args.results)))
    print(engines.tables(out))
    if args.json:
        args.json.write_text(json.dumps(out.as_dict(), indent=1) + "\n", encoding="utf-8")
    if args.figure:
        if args.figure.exists():
            args.figure.unlink()  # the figure is written as a new file (folders.write_new)
        engines.figure(out, args.figure)
    return 0


if __name__ == "__main__":
    sys.exit(main())
