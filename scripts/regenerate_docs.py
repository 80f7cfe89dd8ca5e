"""Regenerate the numbers and figures that README.md and docs/ quote, from the shipped gaits.

    python scripts/regenerate_docs.py            # walk every run, rewrite the numbers, copy the figures
    python scripts/regenerate_docs.py --reuse    # reuse the run folders under runs/docs/ that exist
    python scripts/regenerate_docs.py --check    # walk nothing: say which quoted number is not what the stored runs give
    python scripts/regenerate_docs.py --only dampratio   # run only this run or sweep (the others from docs/numbers/)

docs/numbers/manifest.json says what is quoted where:
- ``runs``: the runs the docs quote (``python -m hzd_mj.run`` arguments), written to
  runs/docs/<name>/; each run's metrics.json is kept as docs/numbers/<name>.metrics.json;
- ``sweeps``: the sweeps the docs quote (``python -m hzd_mj.sweep`` of a file in sweeps/), run
  into runs/docs/sweeps/<name>/; each sweep's results.csv is kept as docs/numbers/sweeps/<name>.csv;
- ``bench`` and ``budget_figures``: the arguments of ``python benchmarks/bench.py`` and of
  ``python scripts/budget_figures.py`` whose figures the docs quote (each script's ``--json``
  record, kept as docs/numbers/<name>.json; values ``bench:section.figure``); timings depend on
  the machine and its load, so a quote of one is "timing": a fresh run is not held to it;
- ``figures``: docs/img/<file> <- runs/docs/<run>/<file> or runs/docs/sweeps/<sweep>/<file>;
- ``quotes`` (and the files named by ``quote_files``): a text in a doc with placeholders, e.g.
  ``"within {worst:.2f} %"``, and where each placeholder's value comes from: a run's metrics
  (``"optimized:mujoco.summary.worst_velocity_error*100"``, or an aggregate over a list,
  ``"optimized:median(mujoco.impacts[*].velocity_error)"``) or a sweep's rows
  (``"dampratio{preset=validation,solref_1=10}:median_velocity_error*100"``: the one row whose
  columns have those values; ``min(...)``, ``max(...)``, ``median(...)``, ``sum(...)`` (true counts 1) and ``count(...)`` over
  all the rows that match; ``A / B`` the ratio of two such values);
- ``summaries``: an indented block of a doc that is a run's summary table, as the run prints it.

Regenerating finds each quote in its doc (its text with any numbers where the placeholders
are, exactly once) and writes the new values in; a quote that is not found is an error naming
it. tests/test_docs_numbers.py checks that every quote and summary in the docs is what the
stored metrics give (fast), and that a fresh run gives the stored metrics (slow; to the last
bit on the stored runs' CPU and versions, within each quote's tolerance elsewhere).
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import re
import shutil
import statistics
import string
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
NUMBERS = ROOT / "docs" / "numbers"
MANIFEST = NUMBERS / "manifest.json"
RUNS = ROOT / "runs" / "docs"
SWEEP_RUNS = RUNS / "sweeps"
STORED_SWEEPS = NUMBERS / "sweeps"
SCRIPTS = {"bench": "benchmarks/bench.py", "budget_figures": "scripts/budget_figures.py"}
"""The scripts whose ``--json`` record the docs quote, by manifest key."""
NUMBER = r"[-+−]?(?:\d+(?:\.\d*)?|\.\d+)(?:e[-+]?\d+)?"
"""What a number looks like in a doc (a formatted placeholder)."""


def manifest() -> dict:
    """The manifest, with the quotes of its ``quote_files`` appended to its own."""
    m = json.loads(MANIFEST.read_text())
    m.setdefault("sweeps", {})
    for name in m.get("quote_files", []):
        m["quotes"] = m["quotes"] + json.loads((NUMBERS / name).read_text())
    return m


def stored_metrics(name: str) -> dict:
    return json.loads((NUMBERS / f"{name}.metrics.json").read_text())


def read_rows(path: Path) -> list[dict[str, str]]:
    with path.open(newline="") as f:
        return list(csv.DictReader(f))


def stored_rows(name: str) -> list[dict[str, str]]:
    return read_rows(STORED_SWEEPS / f"{name}.csv")


def stored() -> dict[str, dict | list]:
    """Every run's metrics and every sweep's rows, as docs/numbers/ keeps them."""
    m = manifest()
    sweeps = {n: stored_rows(n) for n in m["sweeps"] if (STORED_SWEEPS / f"{n}.csv").is_file()}
    scripts = {n: json.loads((NUMBERS / f"{n}.json").read_text()) for n in SCRIPTS if n in m and (NUMBERS / f"{n}.json").is_file()}
    runs = {n: stored_metrics(n) for n in m["runs"] if (NUMBERS / f"{n}.metrics.json").is_file()}  # a new run: none yet
    return {**runs, **sweeps, **scripts}


def lookup(metrics: dict, path: str):
    """``a.b[2].c`` in a metrics dict."""
    value = metrics
    for part in re.findall(r"[^.\[\]]+|\[\d+\]", path):
        value = value[int(part[1:-1])] if part.startswith("[") else value[part]
    return value


def lookup_all(metrics: dict, path: str) -> list:
    """Every value at ``path``, where ``[*]`` stands for each item of a list
    (``mujoco.impacts[*].velocity_error``)."""
    head, star, tail = path.partition("[*]")
    if not star:
        return [lookup(metrics, path)]
    items = lookup(metrics, head) if head else metrics
    return [v for item in items for v in (lookup_all(item, tail.lstrip(".")) if tail else [item])]


def run_value(metrics: dict, expr: str, spec: str):
    """``path`` in a run's metrics, or ``agg(path)`` over the values a ``[*]`` path gives."""
    agg = re.fullmatch(r"(\w+)\((.+)\)", expr)
    if not agg:
        return lookup(metrics, expr)
    fn, path = agg.groups()
    if fn not in AGGREGATES:
        raise KeyError(f"{spec}: {fn} is not one of {sorted(AGGREGATES)}")
    return AGGREGATES[fn]([float(v) for v in lookup_all(metrics, path)]) if fn != "count" else len(lookup_all(metrics, path))


def _same(cell: str, want: str) -> bool:
    try:
        a, b = float(cell), float(want)
    except ValueError:
        return cell == want
    return math.isclose(a, b, rel_tol=1e-9, abs_tol=1e-300)


def _matching(rows: list[dict[str, str]], filters: str, spec: str) -> list[dict[str, str]]:
    out = rows
    for term in filter(None, (t.strip() for t in filters.split(","))):
        column, _, want = term.partition("=")
        if column not in (rows[0] if rows else {}):
            raise KeyError(f"{spec}: no column {column!r}")
        out = [r for r in out if _same(r[column], want)]
    return out


AGGREGATES = {"min": min, "max": max, "median": statistics.median, "count": len, "sum": math.fsum}


def sweep_value(name: str, filters: str, expr: str, rows: list[dict[str, str]], spec: str) -> float | str:
    """``column`` of the one row that matches, or ``agg(column)`` over every row that matches."""
    found = _matching(rows, filters, spec)
    agg = re.fullmatch(r"(\w+)\((\w+)\)", expr)
    if agg:
        fn, column = agg.groups()
        if fn not in AGGREGATES:
            raise KeyError(f"{spec}: {fn} is not one of {sorted(AGGREGATES)}")
        if fn == "count":
            return len(found)
        if not found:
            raise KeyError(f"{spec}: no row of {name} matches")
        return AGGREGATES[fn]([float(r[column]) for r in found])
    if len(found) != 1:
        raise KeyError(f"{spec}: {len(found)} rows of {name} match (one expected)")
    cell = found[0][expr]
    try:
        return float(cell)
    except ValueError:
        return cell


def names_in(spec: str) -> set[str]:
    """The runs and sweeps a value's spec reads."""
    return {re.split(r"[{:]", part.strip(), maxsplit=1)[0] for part in spec.split(" / ")}


def value_of(spec: str, runs: dict[str, dict | list]) -> float | str:
    """``run:path`` (a run's metrics), ``sweep{filters}:column`` or ``sweep{filters}:agg(column)``
    (a sweep's rows), each optionally ``*scale`` and then ``|abs``; ``A / B`` for a ratio."""
    if " / " in spec:
        a, b = spec.split(" / ", 1)
        return value_of(a, runs) / value_of(b, runs)
    absolute = spec.endswith("|abs")
    spec_ = spec.removesuffix("|abs")
    head, rest = spec_.split(":", 1) if "{" not in spec_ else (spec_[:spec_.index("}") + 1], spec_[spec_.index("}") + 2:])
    name, _, filters = head.partition("{")
    expr, scale = re.fullmatch(r"(.*?)(?:\*([-+0-9.e]+))?", rest).groups()
    source = runs[name]
    v = sweep_value(name, filters.rstrip("}"), expr, source, spec) if isinstance(source, list) else run_value(source, expr, spec)
    if isinstance(v, str):
        return v
    v = v * float(scale) if scale else v
    return abs(v) if absolute else v


def render(quote: dict, runs: dict[str, dict]) -> str:
    words = quote.get("words", {})
    values = {k: (words[k][v] if k in words else v) for k, v in ((k, value_of(spec, runs)) for k, spec in quote["values"].items())}
    return quote["text"].format(**values)


def pattern(text: str, words: dict | None = None) -> re.Pattern:
    """The quote's text with a number wherever a placeholder is (or, for a field of ``words``,
    one of its words)."""
    words = words or {}
    out = []
    for literal, field, _, _ in string.Formatter().parse(text):
        out.append(re.escape(literal))
        if field is not None:
            out.append("(?:" + "|".join(map(re.escape, words[field].values())) + ")" if field in words else NUMBER)
    return re.compile("".join(out))


def quote_pattern(quote: dict) -> re.Pattern:
    return pattern(quote["text"], quote.get("words"))


def summary_block(doc_text: str, after: str) -> tuple[int, int]:
    """Start and end offsets of the indented block that follows the paragraph ending ``after``."""
    i = doc_text.index(after) + len(after)
    start = doc_text.index("\n\n", i) + 2
    end = start
    for line in doc_text[start:].splitlines(keepends=True):
        if not line.startswith("    ") and line.strip():
            break
        if not line.strip():
            break
        end += len(line)
    return start, end


def summary_text(metrics: dict) -> str:
    sys.path.insert(0, str(ROOT))
    from hzd_mj.product.run.summary import summary_table

    return "".join("    " + line.strip() + "\n" for line in summary_table(metrics).splitlines())


def problems(runs: dict[str, dict], docs: dict[str, str] | None = None) -> list[str]:
    """Each quote or summary the docs do not show as the runs give it."""
    m = manifest()
    docs = docs if docs is not None else {q["doc"]: (ROOT / q["doc"]).read_text() for q in m["quotes"] + m["summaries"]}
    out = []
    for name in m["sweeps"]:
        if name not in runs:
            out.append(f"docs/numbers/sweeps/{name}.csv: missing (python scripts/regenerate_docs.py --only {name})")
    for name in SCRIPTS:
        if name in m and name not in runs:
            out.append(f"docs/numbers/{name}.json: missing (python scripts/regenerate_docs.py --only {name})")
    for q in m["quotes"]:
        try:
            want = render(q, runs)
        except KeyError as err:
            out.append(f"{q['doc']}: {q['text']!r}: {err}")
            continue
        if want not in docs[q["doc"]]:
            found = quote_pattern(q).findall(docs[q["doc"]])
            out.append(f"{q['doc']}: expected {want!r}" + (f", found {found[0]!r}" if found else ", and no text of that form"))
    for s in m["summaries"]:
        text = docs[s["doc"]]
        a, b = summary_block(text, s["after"])
        if text[a:b] != summary_text(runs[s["run"]]):
            out.append(f"{s['doc']}: the summary after {s['after']!r} is not what {s['run']}'s metrics print")
    for target, source in m["figures"].items():
        if not (ROOT / target).is_file():
            out.append(f"{target}: missing (from {figure_source(source).relative_to(ROOT)})")
    return out


def figure_source(source: str) -> Path:
    """Where a figure of the manifest comes from: ``run/file`` or ``sweeps/sweep/file``."""
    return RUNS / source


def rewrite(runs: dict[str, dict]) -> list[str]:
    """Write the runs' values into the docs; return what changed."""
    m = manifest()
    texts: dict[str, str] = {}
    changed = []
    for q in m["quotes"]:
        text = texts.setdefault(q["doc"], (ROOT / q["doc"]).read_text())
        found = quote_pattern(q).findall(text)
        if len(found) != 1:
            raise SystemExit(f"{q['doc']}: the quote {q['text']!r} matches {len(found)} times (once expected): edit the doc or the manifest")
        try:
            want = render(q, runs)
        except KeyError:
            continue  # a value the runs do not give: problems() names it
        if found[0] != want:
            changed.append(f"{q['doc']}: {found[0]!r} -> {want!r}")
            texts[q["doc"]] = text.replace(found[0], want)
    for s in m["summaries"]:
        text = texts.setdefault(s["doc"], (ROOT / s["doc"]).read_text())
        a, b = summary_block(text, s["after"])
        new = summary_text(runs[s["run"]])
        if text[a:b] != new:
            changed.append(f"{s['doc']}: the summary of {s['run']}")
            texts[s["doc"]] = text[:a] + new + text[b:]
    for doc, text in texts.items():
        if text == (ROOT / doc).read_text():
            continue  # unchanged: not rewritten
        tmp = (ROOT / doc).with_suffix(".md.tmp")
        tmp.write_text(text)
        tmp.replace(ROOT / doc)
    return changed


def walk(name: str, args: list[str], reuse: bool) -> dict:
    out = RUNS / name
    if not (reuse and (out / "metrics.json").is_file()):
        cmd = [sys.executable, "-m", "hzd_mj.run", *args, "--out", str(out), "--quiet"] + (["--force"] if out.exists() else [])
        print(f"== {name}: {' '.join(cmd[1:])}", flush=True)
        proc = subprocess.run(cmd, cwd=ROOT)
        if proc.returncode not in (0, 1):
            raise SystemExit(f"{name}: the run exited {proc.returncode}")
    return json.loads((out / "metrics.json").read_text())


def sweep(name: str, spec: dict, reuse: bool) -> list[dict[str, str]]:
    """Run the sweep into runs/docs/sweeps/<name> (afresh unless ``reuse``: a sweep folder
    continues from its store, so an old one is removed first, once it is known to be a sweep
    folder hzd_mj wrote) and return its rows."""
    sys.path.insert(0, str(ROOT))
    from hzd_mj.folders import folder_kind

    out = SWEEP_RUNS / name
    if not (reuse and (out / "results.csv").is_file()):
        if out.exists():
            if out.is_symlink() or folder_kind(out) != "sweep":
                raise SystemExit(f"{out}: not a sweep folder hzd_mj wrote; move it away")
            shutil.rmtree(out)
        cmd = [sys.executable, "-m", "hzd_mj.sweep", spec["file"], "--out", str(out), "--quiet"]
        print(f"== {name}: {' '.join(cmd[1:])}", flush=True)
        proc = subprocess.run(cmd, cwd=ROOT)
        if proc.returncode != 0:
            raise SystemExit(f"{name}: the sweep exited {proc.returncode}")
    return read_rows(out / "results.csv")


def script(name: str, args: list[str], reuse: bool) -> dict:
    """Run SCRIPTS[name] with ``--json`` into runs/docs/<name>.json (unless ``reuse`` finds it)."""
    out = RUNS / f"{name}.json"
    if not (reuse and out.is_file()):
        RUNS.mkdir(parents=True, exist_ok=True)
        cmd = [sys.executable, SCRIPTS[name], *args, "--json", str(out)]
        print(f"== {name}: {' '.join(cmd[1:])}", flush=True)
        if subprocess.run(cmd, cwd=ROOT).returncode != 0:
            raise SystemExit(f"{name}: {SCRIPTS[name]} failed")
    return json.loads(out.read_text())


def copy_figures(name: str, prefix: str = "") -> None:
    for target, source in manifest()["figures"].items():
        if source.startswith(f"{prefix}{name}/"):
            shutil.copyfile(figure_source(source), ROOT / target)
            print(f"   {target} <- runs/docs/{source}")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python scripts/regenerate_docs.py", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--reuse", action="store_true", help="reuse run and sweep folders under runs/docs/ that exist")
    parser.add_argument("--check", action="store_true", help="run nothing; compare the docs with docs/numbers/")
    parser.add_argument("--only", action="append", help="run only this run or sweep (the others from docs/numbers/)")
    args = parser.parse_args(argv)
    m = manifest()
    unknown = set(args.only or []) - set(m["runs"]) - set(m["sweeps"]) - {n for n in SCRIPTS if n in m}
    if unknown:
        parser.error(f"--only: {', '.join(sorted(unknown))} is not a run or sweep of {MANIFEST.relative_to(ROOT)}")
    if args.check:
        bad = problems(stored())
        print("\n".join(bad) if bad else "every quoted number and summary matches docs/numbers/")
        return 1 if bad else 0
    runs = stored()
    for name, spec in m["runs"].items():
        if args.only and name not in args.only:
            continue
        runs[name] = walk(name, spec["args"], args.reuse)
        (NUMBERS / f"{name}.metrics.json").write_text(json.dumps(runs[name], indent=1) + "\n")
        copy_figures(name)
    for name, spec in m["sweeps"].items():
        if args.only and name not in args.only:
            continue
        runs[name] = sweep(name, spec, args.reuse)
        STORED_SWEEPS.mkdir(exist_ok=True)
        shutil.copyfile(SWEEP_RUNS / name / "results.csv", STORED_SWEEPS / f"{name}.csv")
        copy_figures(name, "sweeps/")
    for name in SCRIPTS:
        if name in m and (not args.only or name in args.only):
            runs[name] = script(name, m[name]["args"], args.reuse)
            (NUMBERS / f"{name}.json").write_text(json.dumps(runs[name], indent=1) + "\n")
    for line in rewrite(runs):
        print("   " + line)
    bad = problems(runs)
    print("\n".join(bad) if bad else "every quoted number and summary matches")
    return 1 if bad else 0


if __name__ == "__main__":
    raise SystemExit(main())
