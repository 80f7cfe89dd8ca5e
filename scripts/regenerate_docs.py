"""Regenerate the numbers and figures that README.md and docs/ quote, from the shipped gaits.

    python scripts/regenerate_docs.py            # walk every run, rewrite the numbers, copy the figures
    python scripts/regenerate_docs.py --reuse    # reuse the run folders under runs/docs/ that exist
    python scripts/regenerate_docs.py --check    # walk nothing: say which quoted number is not what the stored runs give

docs/numbers/manifest.json says what is quoted where:
- ``runs``: the runs the docs quote (``python -m hzd_mj.run`` arguments), written to
  runs/docs/<name>/; each run's metrics.json is kept as docs/numbers/<name>.metrics.json;
- ``figures``: docs/img/<file> <- runs/docs/<run>/<file>;
- ``quotes``: a text in a doc with placeholders, e.g. ``"within {worst:.2f} %"``, and where each
  placeholder's value comes from (``"optimized:mujoco.summary.worst_velocity_error*100"``);
- ``summaries``: an indented block of a doc that is a run's summary table, as the run prints it.

Regenerating finds each quote in its doc (its text with any numbers where the placeholders
are, exactly once) and writes the new values in; a quote that is not found is an error naming
it. tests/test_docs_numbers.py checks that every quote and summary in the docs is what the
stored metrics give (fast), and that a fresh run gives the stored metrics (slow; to the last
bit on the stored runs' CPU and versions, within each quote's tolerance elsewhere).
"""

from __future__ import annotations

import argparse
import json
import re
import shutil
import string
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
NUMBERS = ROOT / "docs" / "numbers"
MANIFEST = NUMBERS / "manifest.json"
RUNS = ROOT / "runs" / "docs"
NUMBER = r"[-+−]?(?:\d+(?:\.\d*)?|\.\d+)(?:e[-+]?\d+)?"
"""What a number looks like in a doc (a formatted placeholder)."""


def manifest() -> dict:
    return json.loads(MANIFEST.read_text())


def stored_metrics(name: str) -> dict:
    return json.loads((NUMBERS / f"{name}.metrics.json").read_text())


def lookup(metrics: dict, path: str):
    """``a.b[2].c`` in a metrics dict."""
    value = metrics
    for part in re.findall(r"[^.\[\]]+|\[\d+\]", path):
        value = value[int(part[1:-1])] if part.startswith("[") else value[part]
    return value


def value_of(spec: str, runs: dict[str, dict]) -> float:
    """``run:path`` or ``run:path*scale`` (or ``|abs`` at the end) from the runs' metrics."""
    name, rest = spec.split(":", 1)
    absolute = rest.endswith("|abs")
    rest = rest.removesuffix("|abs")
    path, _, scale = rest.partition("*")
    v = lookup(runs[name], path)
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
    from hzd_mj.product.summary import summary_table

    return "".join("    " + line.strip() + "\n" for line in summary_table(metrics).splitlines())


def problems(runs: dict[str, dict], docs: dict[str, str] | None = None) -> list[str]:
    """Each quote or summary the docs do not show as the runs give it."""
    m = manifest()
    docs = docs if docs is not None else {q["doc"]: (ROOT / q["doc"]).read_text() for q in m["quotes"] + m["summaries"]}
    out = []
    for q in m["quotes"]:
        want = render(q, runs)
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
            out.append(f"{target}: missing (from runs/docs/{source})")
    return out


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
        want = render(q, runs)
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


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python scripts/regenerate_docs.py", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--reuse", action="store_true", help="reuse run folders under runs/docs/ that exist")
    parser.add_argument("--check", action="store_true", help="run nothing; compare the docs with docs/numbers/*.metrics.json")
    parser.add_argument("--only", action="append", help="walk only this run (the others from docs/numbers/)")
    args = parser.parse_args(argv)
    m = manifest()
    if args.check:
        bad = problems({n: stored_metrics(n) for n in m["runs"]})
        print("\n".join(bad) if bad else "every quoted number and summary matches docs/numbers/")
        return 1 if bad else 0
    runs = {}
    for name, spec in m["runs"].items():
        if args.only and name not in args.only:
            runs[name] = stored_metrics(name)
            continue
        runs[name] = walk(name, spec["args"], args.reuse)
        (NUMBERS / f"{name}.metrics.json").write_text(json.dumps(runs[name], indent=1) + "\n")
        for target, source in m["figures"].items():
            run, file = source.split("/", 1)
            if run == name:
                shutil.copyfile(RUNS / run / file, ROOT / target)
                print(f"   {target} <- runs/docs/{source}")
    for line in rewrite(runs):
        print("   " + line)
    bad = problems(runs)
    print("\n".join(bad) if bad else "every quoted number and summary matches")
    return 1 if bad else 0


if __name__ == "__main__":
    raise SystemExit(main())
