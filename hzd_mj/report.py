"""Write the report of a run folder: report.html (one self-contained file) and report.md.

usage: python -m hzd_mj.report RUN_DIR

The report reads RUN_DIR/metrics.json (docs/metrics.md), gait.json, gait_resolved.json and
every PNG figure and MP4 video in the folder. It starts with the verdicts: does the biped
walk (analytically and in MuJoCo), is the zero-dynamics orbit stable, is the full-order
Poincaré map stable, does MuJoCo reproduce the ideal impact map within tolerance, does the
stance foot sink, is the gait physical, and which checks failed. Then it shows what was run,
the gait, the tables, the figures (embedded as base64 PNG in report.html) and the videos
(relative links). report.md has the same content for a terminal or a repository.

Exit codes: 0 written; 2 bad input (a one-line message names the path).
"""

from __future__ import annotations

import base64
import html
import json
import math
import os
import stat
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Iterable

from .errors import SpecError

# ---------------------------------------------------------------------------------------------
# Known files of a run folder

FIGURE_CAPTIONS: dict[str, str] = {
    "zero_dynamics_limit_cycle.png": (
        "Zero dynamics. Left: the periodic orbit (theta = q1 [rad], dtheta/dt [rad/s]) with the impact "
        "jump (red dashed) and one step from a pre-impact speed 20 % lower and higher (grey). "
        "Right: the zero-dynamics potential V_zero(theta) [kg² m⁴/s²] and its maximum K."
    ),
    "phase_portrait_q1.png": (
        "Analytic full-order closed loop: phase portrait of the stance-leg angle q1 [rad] against "
        "dq1/dt [rad/s], coloured by step, over the zero-dynamics orbit (thick grey)."
    ),
    "phase_portrait_q1_mujoco.png": (
        "MuJoCo walk (dashed; gaps are the footstrike transients) over the analytic phase portrait "
        "of q1 [rad] against dq1/dt [rad/s]."
    ),
    "joints_and_torques.png": (
        "Analytic walk: joint angles q1 (absolute), q2, q3 (relative) [rad] and the stance and swing "
        "hip motor torques [N m] over time; grey lines are the impacts."
    ),
    "joints_and_torques_mujoco.png": (
        "MuJoCo walk: joint angles [rad] and hip motor torques [N m] over time, the analytic walk dashed."
    ),
    "ground_force_analytic.png": (
        "Analytic ground reaction force on the stance foot: normal Fn and tangential Ft [N], and the "
        "friction ratio |Ft|/Fn against mu."
    ),
    "ground_force_mujoco.png": (
        "MuJoCo stance-foot contact force: normal and tangential [N] and the friction ratio against "
        "mu, the analytic force dashed."
    ),
    "feet_heights_analytic.png": (
        "Analytic feet heights [cm]: the swing foot above the stance foot, and the stance foot in the "
        "world (below 0 is the seed's sinking)."
    ),
    "poincare.png": (
        "Full-order Poincaré map. Left: eigenvalues of its Jacobian on the unit circle, with the zero "
        "dynamics' delta_zero² (red cross). Right: distance to the fixed point [rad, rad/s] step by "
        "step after a perturbation, against delta_zero²^k."
    ),
    "impact_forces.png": (
        "MuJoCo footstrikes. Left: normal force on the new stance foot [N] against time after first "
        "contact [ms] (dashed: end of the transient). Right: running normal impulse [N s], MuJoCo "
        "(solid) against the ideal impulse plus the weight carried (dotted)."
    ),
    "impact_comparison.png": (
        "MuJoCo against the ideal impact, footstrike by footstrike. Left: post-impact velocity error "
        "[%] (kinetic-energy metric) against the plastic impact map, the two-contact rigid impact and "
        "in closed loop. Right: kinetic energy lost, MuJoCo / ideal."
    ),
    "penetration_and_hip.png": (
        "MuJoCo: stance-foot penetration [mm] (the sinking; grey lines are footstrikes) and hip height "
        "[m] against the analytic walk (dashed)."
    ),
}
"""Caption of every figure the run stage writes; figures not listed here appear under their file name."""

FIGURE_TITLES: dict[str, str] = {
    "zero_dynamics_limit_cycle.png": "Zero-dynamics limit cycle and potential",
    "phase_portrait_q1.png": "Phase portrait of q1, analytic",
    "phase_portrait_q1_mujoco.png": "Phase portrait of q1, MuJoCo vs analytic",
    "joints_and_torques.png": "Joint angles and hip torques, analytic",
    "joints_and_torques_mujoco.png": "Joint angles and hip torques, MuJoCo",
    "ground_force_analytic.png": "Ground reaction force, analytic",
    "ground_force_mujoco.png": "Stance-foot contact force, MuJoCo",
    "feet_heights_analytic.png": "Feet heights, analytic",
    "poincare.png": "Full-order Poincaré eigenvalues and perturbation decay",
    "impact_forces.png": "Contact force and impulse at each footstrike",
    "impact_comparison.png": "MuJoCo vs ideal impact, per footstrike",
    "penetration_and_hip.png": "Stance-foot penetration and hip height, MuJoCo",
}
"""Short titles (alt text, Markdown image text)."""

VIDEO_CAPTIONS: dict[str, str] = {
    "mujoco.mp4": "The MuJoCo walk (track camera).",
    "impact_slowmo.mp4": "A footstrike in slow motion.",
}

TOLERANCE_DEFAULT = 0.01
SINK_TOL_M = 1e-6
"""An analytic stance foot that ends a step more than this below the old one is 'sinking'."""
TINY_M = 1e-12
"""Lengths below this are rounding noise and are shown as 0."""


# ---------------------------------------------------------------------------------------------
# Formatting


def get(d: Any, *keys: str | int, default: Any = None) -> Any:
    """d[k0][k1]... or ``default`` where a level is missing, null or not a container."""
    for k in keys:
        if isinstance(d, dict) and k in d:
            d = d[k]
        elif isinstance(d, list) and isinstance(k, int) and -len(d) <= k < len(d):
            d = d[k]
        else:
            return default
    return default if d is None else d


def _real(v: Any) -> float | None:
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        return None
    v = float(v)
    return v if math.isfinite(v) else None


def num(v: Any, unit: str = "", sig: int = 4) -> str:
    """A number with ``sig`` significant digits and its unit; None: 'n/a'; bool: yes/no."""
    if v is None:
        return "n/a"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, int):
        s = str(v)
    elif isinstance(v, float):
        if not math.isfinite(v):
            return "n/a"
        s = f"{v:.{sig}g}"
    else:
        return str(v)
    return f"{s} {unit}" if unit else s


def pct(v: Any, sig: int = 3) -> str:
    """A ratio as a percentage."""
    x = _real(v)
    return "n/a" if x is None else f"{x * 100:.{sig}g} %"


def mm(v: Any, sig: int = 3) -> str:
    """A length in metres shown in millimetres (rounding noise below 1e-12 m is 0)."""
    x = _real(v)
    if x is None:
        return "n/a"
    if abs(x) < TINY_M:
        return "0 mm"
    return f"{x * 1e3:.{sig}g} mm"


def msec(v: Any, sig: int = 3) -> str:
    """A duration in seconds shown in milliseconds."""
    x = _real(v)
    return "n/a" if x is None else f"{x * 1e3:.{sig}g} ms"


def vec(v: Any, unit: str = "", sig: int = 4) -> str:
    """A list of numbers as (a, b, ...) unit."""
    if not isinstance(v, (list, tuple)):
        return num(v, unit, sig)
    s = "(" + ", ".join(num(x, "", sig) for x in v) + ")"
    return f"{s} {unit}" if unit else s


def mean(values: Any) -> float | None:
    xs = [x for x in (values or []) if _real(x) is not None] if isinstance(values, list) else []
    return sum(xs) / len(xs) if xs else None


def maxabs(values: Any) -> float | None:
    xs = [abs(x) for x in (values or []) if _real(x) is not None] if isinstance(values, list) else []
    return max(xs) if xs else None


# ---------------------------------------------------------------------------------------------
# Document model: built once, rendered to HTML and to Markdown


@dataclass
class Verdict:
    status: str  # ok, bad, warn, na
    label: str
    text: str


@dataclass
class Doc:
    title: str
    blocks: list[tuple] = field(default_factory=list)

    def h(self, level: int, text: str, anchor: str | None = None) -> None:
        self.blocks.append(("h", level, text, anchor))

    def p(self, text: str) -> None:
        self.blocks.append(("p", text))

    def verdicts(self, items: list[Verdict]) -> None:
        self.blocks.append(("verdicts", items))

    def table(self, headers: list[str], rows: list[list[str]], note: str | None = None) -> None:
        self.blocks.append(("table", headers, rows, note))

    def kv(self, rows: list[tuple[str, str]], note: str | None = None) -> None:
        self.table(["quantity", "value"], [list(r) for r in rows], note)

    def figure(self, path: Path, rel: str, caption: str, title: str | None = None) -> None:
        self.blocks.append(("figure", path, rel, caption, title or caption))

    def video(self, rel: str, caption: str) -> None:
        self.blocks.append(("video", rel, caption))

    def link(self, rel: str, text: str) -> None:
        self.blocks.append(("link", rel, text))


BADGE = {"ok": "OK", "bad": "FAIL", "warn": "WARN", "na": "n/a"}

CSS = """
body{font-family:system-ui,-apple-system,"Segoe UI",Roboto,Helvetica,Arial,sans-serif;max-width:1150px;margin:1.5em auto;padding:0 1em;color:#1b1b1b;line-height:1.45}
h1{margin-bottom:.2em}h2{border-bottom:2px solid #ddd;padding-bottom:.15em;margin-top:1.6em}h3{margin-top:1.2em}
p.sub{color:#555;margin-top:0}
ul.verdicts{list-style:none;padding:0}
ul.verdicts li{margin:.35em 0;padding:.35em .6em;border-left:6px solid #999;background:#f6f6f6;border-radius:3px}
ul.verdicts li.ok{border-color:#2e9d43;background:#eef8f0}ul.verdicts li.bad{border-color:#d22f2f;background:#fdeeee}
ul.verdicts li.warn{border-color:#e59400;background:#fff6e5}ul.verdicts li.na{border-color:#999;background:#f3f3f3}
.badge{display:inline-block;min-width:3.2em;text-align:center;font-weight:700;font-size:.8em;color:#fff;border-radius:3px;padding:.05em .35em;margin-right:.5em;background:#888}
li.ok .badge{background:#2e9d43}li.bad .badge{background:#d22f2f}li.warn .badge{background:#e59400}
table{border-collapse:collapse;margin:.5em 0 1em 0;font-size:.92em}
th,td{border:1px solid #ccc;padding:.25em .55em;text-align:left;vertical-align:top}
th{background:#f0f0f0}tr:nth-child(even) td{background:#fafafa}
td.n{text-align:right;font-variant-numeric:tabular-nums}
p.note{color:#555;font-size:.9em;margin-top:-.6em}
figure{margin:1.2em 0}figure img{max-width:100%;border:1px solid #ddd}
figcaption{color:#333;font-size:.92em;margin-top:.3em}figcaption code{font-weight:600}
video{max-width:100%;border:1px solid #ddd}
"""

TITLE_SCRIPT = (
    "window.addEventListener('load',function(){var im=document.images,n=0;"
    "for(var i=0;i<im.length;i++){if(im[i].complete&&im[i].naturalWidth>0){n++;}}"
    "document.title=document.title+' [figures '+n+'/'+im.length+' loaded]';});"
)
"""On window load, the page title ends with ' [figures N/M loaded]' (M images, N decoded)."""


def _is_numeric(cell: str) -> bool:
    head = cell.split(" ")[0].lstrip("+-(")
    return bool(head) and (head[0].isdigit() or head.startswith(".")) and not any(c.isalpha() for c in head.replace("e", ""))


def render_html(doc: Doc) -> str:
    e = html.escape
    out = [
        "<!DOCTYPE html>",
        '<html lang="en"><head><meta charset="utf-8">',
        '<meta name="viewport" content="width=device-width, initial-scale=1">',
        f"<title>{e(doc.title)}</title>",
        f"<style>{CSS}</style>",
        f"<script>{TITLE_SCRIPT}</script>",
        "</head><body>",
    ]
    for b in doc.blocks:
        kind = b[0]
        if kind == "h":
            _, level, text, anchor = b
            ident = f' id="{e(anchor)}"' if anchor else ""
            out.append(f"<h{level}{ident}>{e(text)}</h{level}>")
        elif kind == "p":
            out.append(f"<p>{e(b[1])}</p>")
        elif kind == "verdicts":
            out.append('<ul class="verdicts">')
            for v in b[1]:
                out.append(f'<li class="{v.status}"><span class="badge">{BADGE[v.status]}</span><b>{e(v.label)}</b>: {e(v.text)}</li>')
            out.append("</ul>")
        elif kind == "table":
            _, headers, rows, note = b
            out.append("<table><thead><tr>" + "".join(f"<th>{e(h)}</th>" for h in headers) + "</tr></thead><tbody>")
            for row in rows:
                cells = []
                for j, c in enumerate(row):
                    cls = ' class="n"' if len(headers) > 2 and j > 0 and _is_numeric(c) else ""
                    cells.append(f"<td{cls}>{e(c)}</td>")
                out.append("<tr>" + "".join(cells) + "</tr>")
            out.append("</tbody></table>")
            if note:
                out.append(f'<p class="note">{e(note)}</p>')
        elif kind == "figure":
            _, path, rel, caption, title = b
            data = base64.b64encode(read_regular_file(Path(path))).decode("ascii")
            out.append(
                f'<figure><img src="data:image/png;base64,{data}" alt="{e(title)}">'
                f"<figcaption><code>{e(rel)}</code>: {e(caption)}</figcaption></figure>"
            )
        elif kind == "video":
            _, rel, caption = b
            out.append(
                f'<figure><video controls preload="metadata" src="{e(rel)}"></video>'
                f'<figcaption><a href="{e(rel)}"><code>{e(rel)}</code></a>: {e(caption)}</figcaption></figure>'
            )
        elif kind == "link":
            _, rel, text = b
            out.append(f'<p><a href="{e(rel)}">{e(text)}</a></p>')
    out.append("</body></html>")
    return "\n".join(out) + "\n"


def _md_cell(text: str) -> str:
    return str(text).replace("\\", "\\\\").replace("|", "\\|").replace("\n", " ")


def _md_link_text(text: str) -> str:
    return str(text).replace("[", "(").replace("]", ")").replace("\n", " ")


def render_md(doc: Doc) -> str:
    out: list[str] = []
    for b in doc.blocks:
        kind = b[0]
        if kind == "h":
            out += ["#" * b[1] + " " + b[2], ""]
        elif kind == "p":
            out += [b[1], ""]
        elif kind == "verdicts":
            for v in b[1]:
                out.append(f"- **{BADGE[v.status]}** {v.label}: {v.text}")
            out.append("")
        elif kind == "table":
            _, headers, rows, note = b
            out.append("| " + " | ".join(_md_cell(h) for h in headers) + " |")
            out.append("|" + "|".join("---" for _ in headers) + "|")
            for row in rows:
                out.append("| " + " | ".join(_md_cell(c) for c in row) + " |")
            out.append("")
            if note:
                out += [f"*{note}*", ""]
        elif kind == "figure":
            _, path, rel, caption, title = b
            out += [f"![{_md_link_text(title)}]({rel})", "", f"*`{rel}`*: {caption}", ""]
        elif kind == "video":
            _, rel, caption = b
            out += [f"- [{rel}]({rel}): {caption}"]
        elif kind == "link":
            _, rel, text = b
            out += [f"[{_md_link_text(text)}]({rel})", ""]
    if out and out[-1] != "":
        out.append("")
    return "\n".join(out).rstrip("\n") + "\n"


# ---------------------------------------------------------------------------------------------
# Reading a run folder


@dataclass
class RunFolder:
    path: Path
    metrics: dict
    gait_file: dict  # gait.json (the input), {} if absent or unreadable
    resolved: dict  # gait_resolved.json, {} if absent or unreadable
    figures: list[str]  # PNG file names, known ones first in the run stage's order
    videos: list[str]  # MP4 file names, known ones first

    @property
    def name(self) -> str:
        return str(self.metrics.get("name") or self.path.name)

    @property
    def mujoco(self) -> dict | None:
        """The MuJoCo section when the twin ran; None when it was skipped or not run."""
        mj = self.metrics.get("mujoco")
        return mj if isinstance(mj, dict) and "skipped" not in mj else None


MAX_FIGURE_BYTES = 50_000_000
"""Largest figure embedded in a report [bytes] (the run's own are well under 1 MB)."""


def read_regular_file(path: Path) -> bytes:
    """The bytes of a regular file, opened without following a symbolic link (O_NOFOLLOW): a
    link planted in a run folder is never read through. SpecError otherwise."""
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NOFOLLOW | os.O_CLOEXEC)
    except OSError as err:
        raise SpecError(f"report: cannot read {path} ({err.strerror}); it must be a regular file, not a link") from None
    with os.fdopen(fd, "rb") as f:
        st = os.fstat(f.fileno())
        if not stat.S_ISREG(st.st_mode) or st.st_size > MAX_FIGURE_BYTES:
            raise SpecError(f"report: {path} is not a regular file under {MAX_FIGURE_BYTES} bytes")
        return f.read()


def _own_files(run_dir: Path) -> list[str]:
    """The files of a run folder a report may show: those its marker says the run wrote, else
    (a folder written before the marker) the run stage's own figure and video names; regular
    files only, never a symbolic link."""
    from .outdir import written_files

    listed = written_files(run_dir)
    names = listed if listed is not None else [*FIGURE_CAPTIONS, *VIDEO_CAPTIONS]
    out = []
    for name in names:
        if "/" in name or name.startswith("."):
            continue
        try:
            st = os.lstat(run_dir / name)
        except OSError:
            continue
        if stat.S_ISREG(st.st_mode):
            out.append(name)
    return out


def _read_json(path: Path) -> Any:
    try:
        return json.loads(read_regular_file(path).decode("utf-8"))
    except (OSError, ValueError, SpecError):
        return None


def _ordered(names: Iterable[str], known: dict[str, str]) -> list[str]:
    names = set(names)
    return [n for n in known if n in names] + sorted(n for n in names if n not in known)


def load_run(run_dir: Path | str, what: str = "report") -> RunFolder:
    """Read a run folder. A missing folder or metrics.json raises SpecError naming the path."""
    run_dir = Path(run_dir)
    if not run_dir.exists():
        raise SpecError(f"{what}: run folder {run_dir} does not exist")
    if not run_dir.is_dir():
        raise SpecError(f"{what}: {run_dir} is not a folder; give a run folder written by python -m hzd_mj.run")
    metrics_path = run_dir / "metrics.json"
    if not metrics_path.is_file():
        raise SpecError(f"{what}: {metrics_path} not found; is {run_dir} a run folder written by python -m hzd_mj.run?")
    try:
        metrics = json.loads(read_regular_file(metrics_path).decode("utf-8"))
    except (OSError, ValueError) as err:
        raise SpecError(f"{what}: {metrics_path} is not valid JSON ({str(err).splitlines()[0]})") from None
    if not isinstance(metrics, dict):
        raise SpecError(f"{what}: {metrics_path} does not hold a JSON object")
    gait_file = _read_json(run_dir / "gait.json")
    resolved = _read_json(run_dir / "gait_resolved.json")
    files = _own_files(run_dir)
    return RunFolder(
        path=run_dir,
        metrics=metrics,
        gait_file=gait_file if isinstance(gait_file, dict) else {},
        resolved=resolved if isinstance(resolved, dict) else {},
        figures=_ordered((f for f in files if f.lower().endswith(".png")), FIGURE_CAPTIONS),
        videos=_ordered((f for f in files if f.lower().endswith(".mp4")), VIDEO_CAPTIONS),
    )


# ---------------------------------------------------------------------------------------------
# Verdicts (shared with compare)


def steps_requested(run: RunFolder) -> int | None:
    """Analytic steps the run asked for: from its check "analytic walk completes N steps" (which
    sees --steps), else gait_resolved.json's simulation.steps."""
    for c in run.metrics.get("checks") or []:
        name = str(get(c, "name", default=""))
        if name.startswith("analytic walk completes "):
            try:
                return int(name.split()[3])
            except (IndexError, ValueError):
                pass
    steps = get(run.resolved, "simulation", "steps")
    return steps if isinstance(steps, int) and not isinstance(steps, bool) else None


def analytic_walk_verdict(run: RunFolder) -> Verdict:
    an = run.metrics.get("analytic") or {}
    if not an:
        return Verdict("na", "Analytic walk", "not in metrics.json")
    req = steps_requested(run)
    done = an.get("steps_completed")
    of = f"{num(done)} of {num(req)}" if req is not None else num(done)
    violations = an.get("contact_violations") or []
    if an.get("fell"):
        return Verdict("bad", "Analytic walk", f"falls after {of} steps: {an.get('fall_reason') or 'no reason recorded'}")
    text = f"walks {of} steps (guard {an.get('guard', 'n/a')})"
    if violations:
        return Verdict("warn", "Analytic walk", f"{text}, but with {len(violations)} contact violation(s) recorded; first: {violations[0]}")
    return Verdict("ok", "Analytic walk", text)


def mujoco_walk_verdict(run: RunFolder) -> Verdict:
    mj = run.metrics.get("mujoco")
    if mj is None:
        return Verdict("na", "MuJoCo walk", "not run (--no-mujoco)")
    if isinstance(mj, dict) and "skipped" in mj:
        return Verdict("na", "MuJoCo walk", f"skipped: {mj['skipped']}")
    if not isinstance(mj, dict):
        return Verdict("na", "MuJoCo walk", "no MuJoCo section")
    of = f"{num(mj.get('steps_completed'))} of {num(mj.get('steps_requested'))} footstrikes on the {mj.get('preset', 'n/a')} preset"
    warnings = mj.get("warnings") or {}
    wtext = ""
    if warnings:
        wtext = "; MuJoCo warnings: " + ", ".join(f"{k} x{v}" for k, v in warnings.items()) if isinstance(warnings, dict) else f"; MuJoCo warnings: {warnings}"
    if mj.get("fell"):
        return Verdict("bad", "MuJoCo walk", f"falls after {of}: {mj.get('fall_reason') or 'no reason recorded'}{wtext}")
    return Verdict("warn" if warnings else "ok", "MuJoCo walk", f"walks {of}{wtext}")


def zero_dynamics_verdict(run: RunFolder) -> Verdict:
    zd = run.metrics.get("zero_dynamics") or {}
    if not zd:
        return Verdict("na", "Zero-dynamics fixed point", "not in metrics.json")
    d2 = num(zd.get("poincare_eigenvalue"))
    if not zd.get("fixed_point_exists"):
        return Verdict("bad", "Zero-dynamics fixed point", f"none: no periodic orbit (delta_zero² = {d2}, V_zero⁻ = {num(zd.get('V_zero_minus'))}, K = {num(zd.get('K'))})")
    orbit = f"period {num(zd.get('period_s'), 's')}, step {num(zd.get('step_length_m'), 'm')}, speed {num(zd.get('speed_mps'), 'm/s')}"
    if not zd.get("stable"):
        return Verdict("bad", "Zero-dynamics fixed point", f"exists but unstable: delta_zero² = {d2} ≥ 1 ({orbit})")
    return Verdict("ok", "Zero-dynamics fixed point", f"exists and is stable: delta_zero² = {d2} < 1 ({orbit})")


def largest_eigenvalue(run: RunFolder) -> float | None:
    eig = [abs(x) for x in (get(run.metrics, "analytic", "poincare_eigenvalues", default=[]) or []) if _real(x) is not None]
    return max(eig) if eig else None


def poincare_verdict(run: RunFolder) -> Verdict:
    lam = largest_eigenvalue(run)
    if lam is None:
        why = "not computed"
        for c in run.metrics.get("checks") or []:
            if "Poincaré" in str(get(c, "name", default="")) and not get(c, "passed", default=True):
                why += f": {get(c, 'detail', default=c.get('name'))}"
                break
        else:
            if get(run.metrics, "analytic", "fell"):
                why += " (the analytic walk fell)"
            elif not get(run.metrics, "zero_dynamics", "fixed_point_exists"):
                why += " (no zero-dynamics fixed point)"
        return Verdict("na", "Full-order Poincaré map", why)
    if lam < 1.0:
        return Verdict("ok", "Full-order Poincaré map", f"stable: largest |eigenvalue| = {num(lam)} < 1")
    return Verdict("bad", "Full-order Poincaré map", f"unstable: largest |eigenvalue| = {num(lam)} ≥ 1")


def impact_verdict(run: RunFolder) -> Verdict:
    label = "MuJoCo vs ideal impact"
    mj = run.mujoco
    if mj is None:
        return Verdict("na", label, "no MuJoCo walk to compare")
    impacts = mj.get("impacts") or []
    summ = mj.get("summary") or {}
    worst, med = summ.get("worst_velocity_error"), summ.get("median_velocity_error")
    if not impacts or worst is None:
        return Verdict("na", label, "no completed footstrike to compare")
    tol = _real(mj.get("impact_tolerance")) or TOLERANCE_DEFAULT
    within = mj.get("impacts_within_tolerance")
    if within is None:
        within = worst <= tol
    text = f"post-impact velocity error worst {pct(worst)}, median {pct(med)} over {len(impacts)} footstrike(s)"
    two = summ.get("median_velocity_error_two_contact")
    if two is not None:
        text += f" (two-contact reference: median {pct(two)})"
    if within:
        return Verdict("ok", label, f"within tolerance: {text} ≤ {pct(tol)}")
    return Verdict("bad", label, f"outside tolerance: {text} > {pct(tol)}")


def sinking_verdict(run: RunFolder) -> Verdict:
    drops = get(run.metrics, "analytic", "stance_foot_drop_per_step_m", default=[])
    drop = mean(drops)
    mj = run.mujoco
    steady = get(mj, "summary", "steady_penetration_m")
    drift = get(mj, "summary", "hip_drift_per_step_m")
    parts = [f"analytic stance foot {mm(drop, 4)} lower per step (mean)"]
    if mj is not None:
        parts.append(f"MuJoCo steady stance penetration {mm(steady)}, hip drift {mm(drift)} per step")
    text = "; ".join(parts)
    if drop is None:
        return Verdict("na", "Sinking per step", text)
    if drop > SINK_TOL_M:
        return Verdict("bad", "Sinking per step", f"sinks: {text}")
    return Verdict("ok", "Sinking per step", f"no sinking: {text}")


def physical_reasons(metrics: dict) -> list[str]:
    """Why the zero-dynamics orbit is not physical, from the zero_dynamics section."""
    zd = metrics.get("zero_dynamics") or {}
    mu = _real(zd.get("friction_mu")) or 0.6
    out = []
    fn = _real(zd.get("min_normal_force_N"))
    if fn is not None and fn <= 0:
        out.append(f"normal force down to {num(fn, 'N')} (the stance foot would pull)")
    fr = _real(zd.get("max_friction_ratio"))
    if fr is not None and fr > mu:
        out.append(f"friction ratio up to {num(fr)} > mu = {num(mu)}")
    imp = zd.get("impact_impulse_Ns")
    if isinstance(imp, list) and len(imp) == 2 and _real(imp[0]) is not None and _real(imp[1]) is not None:
        if imp[1] <= 0:
            out.append(f"impact impulse pulls (vertical {num(imp[1], 'N s')})")
        elif abs(imp[0]) > mu * imp[1]:
            out.append(f"impact impulse outside the friction cone ({vec(imp, 'N s')})")
    lift = _real(zd.get("trailing_foot_lift_velocity_mps"))
    if lift is not None and lift <= 0:
        out.append(f"trailing foot does not lift off ({num(lift, 'm/s')})")
    foot = get(metrics, "gait", "swing_foot_at_s1_m") or zd.get("swing_foot_at_s1_m")
    if isinstance(foot, list) and len(foot) == 2 and _real(foot[1]) is not None and abs(foot[1]) >= 1e-9:
        out.append(f"swing foot {mm(abs(foot[1]), 4)} {'below' if foot[1] < 0 else 'above'} the ground at s = 1")
    return out


def physical_verdict(run: RunFolder) -> Verdict:
    phys = get(run.metrics, "zero_dynamics", "physical")
    if phys is None:
        return Verdict("na", "Physical gait", "not evaluated (no zero-dynamics fixed point)")
    if phys:
        return Verdict("ok", "Physical gait", "yes: normal force positive and inside the friction cone, impulse pushing and inside the cone, trailing foot lifts off, foot on the ground at s = 1")
    reasons = physical_reasons(run.metrics)
    return Verdict("bad", "Physical gait", "no: " + ("; ".join(reasons) if reasons else "see the zero-dynamics table"))


def check_verdicts(run: RunFolder) -> list[Verdict]:
    checks = [c for c in (run.metrics.get("checks") or []) if isinstance(c, dict)]
    failed = [c for c in checks if not c.get("passed")]
    if not checks:
        return [Verdict("na", "Checks", "none recorded")]
    if not failed:
        return [Verdict("ok", "Checks", f"all {len(checks)} passed")]
    out = []
    for c in failed:
        detail = c.get("detail")
        out.append(Verdict("bad", "Check failed", f"{c.get('name', '?')}" + (f" ({detail})" if detail else "")))
    return out


def verdicts(run: RunFolder) -> list[Verdict]:
    return [
        analytic_walk_verdict(run),
        mujoco_walk_verdict(run),
        zero_dynamics_verdict(run),
        poincare_verdict(run),
        impact_verdict(run),
        sinking_verdict(run),
        physical_verdict(run),
        *check_verdicts(run),
    ]


# ---------------------------------------------------------------------------------------------
# Sections


def _rows(d: dict, spec: list[tuple[str, str, Callable[[Any], str]]]) -> list[tuple[str, str]]:
    """(label, formatted value) for each key of ``spec`` present in ``d``."""
    return [(label, fmt(d[key])) for key, label, fmt in spec if isinstance(d, dict) and key in d]


def _u(unit: str, sig: int = 4) -> Callable[[Any], str]:
    return lambda v: vec(v, unit, sig) if isinstance(v, list) else num(v, unit, sig)


def _text(v: Any) -> str:
    return "n/a" if v is None else num(v) if isinstance(v, (bool, int, float)) else str(v)


def _torques(v: Any) -> str:
    return f"stance {num(get(v, 'stance'), 'N m')}, swing {num(get(v, 'swing'), 'N m')}" if isinstance(v, dict) else _text(v)


def _gains(v: Any, unit: str) -> str:
    if isinstance(v, list) and len(v) == 2:
        return f"q2: {num(v[0], unit)}, q3: {num(v[1], unit)}"
    return num(v, unit)


def section_what_was_run(doc: Doc, run: RunFolder) -> None:
    m = run.metrics
    doc.h(2, "What was run", "what-was-run")
    model = m.get("model") or {}
    doc.h(3, "Model")
    doc.kv(_rows(model, [
        ("r", "leg length r", _u("m")), ("l", "hip to torso mass l", _u("m")), ("m", "leg mass m (at mid-leg)", _u("kg")),
        ("Mh", "hip mass Mh", _u("kg")), ("Mt", "torso mass Mt", _u("kg")), ("g", "gravity g", _u("m/s²")),
    ]) or [("model", "n/a")])
    ctl = m.get("controller") or {}
    doc.h(3, "Controller (feedback-linearizing PD on the outputs)")
    doc.kv([("kp", _gains(ctl.get("kp"), "1/s²")), ("kd", _gains(ctl.get("kd"), "1/s"))])

    doc.h(3, "Simulation (analytic)")
    sim = get(run.resolved, "simulation", default={})
    start = m.get("start") or {}
    rows = [
        ("steps requested", num(steps_requested(run))),
        ("guard", _text(sim.get("guard") or get(m, "analytic", "guard"))),
        ("start", f"{start.get('from', 'n/a')}, dq1⁻ = {num(start.get('dq1_minus'), 'rad/s')}"),
        ("contact violation", _text(sim.get("contact_violation"))),
        ("friction mu for the checks", num(sim.get("mu", get(m, "zero_dynamics", "friction_mu")))),
        ("max step time", num(sim.get("max_step_time"), "s")),
        ("sample dt", num(sim.get("sample_dt"), "s")),
    ]
    doc.kv(rows, None if sim else "gait_resolved.json is missing or unreadable: only the settings in metrics.json are shown.")

    opt = m.get("optimization")
    if isinstance(opt, dict):
        doc.h(3, "Gait optimization")
        doc.kv(_rows(opt, [
            ("cost_u2", "J = ∫‖u‖² dt at the optimum", _u("N² m² s")),
            ("start_cost_u2", "J at the start", _u("N² m² s")),
            ("start_violation", "constraint violation at the start", _u("")),
            ("iterations", "SLSQP iterations", _text), ("evaluations", "evaluations", _text),
            ("max_constraint_violation", "constraint violation at the optimum", _u("")),
            ("dtheta_minus", "pre-impact dtheta of the optimum", _u("rad/s")),
            ("message", "message", _text),
        ]))

    doc.h(3, "MuJoCo")
    mj = m.get("mujoco")
    if mj is None:
        doc.p("Not run (--no-mujoco).")
    elif isinstance(mj, dict) and "skipped" in mj:
        doc.p(f"Skipped: {mj['skipped']}.")
    elif isinstance(mj, dict):
        st = mj.get("settings") or {}
        rows = [("preset", _text(mj.get("preset") or st.get("preset")))]
        rows += _rows(st, [
            ("timestep", "timestep", _u("s")), ("integrator", "integrator", _text),
            ("solref", "solref", _u("")), ("solimp", "solimp (d0, dwidth, width m, midpoint, power)", _u("")),
            ("cone", "friction cone", _text), ("impratio", "impratio", _u("")), ("friction", "foot friction", _u("")),
            ("foot_radius", "foot radius", lambda v: mm(v)), ("control_dt", "controller period", _u("s")),
            ("old_foot_frictionless", "old foot frictionless (diagnostic)", _text),
        ])
        eff = mj.get("effective_contact") or {}
        if eff:
            rows.append(("effective contact (read back from MuJoCo)",
                         f"solref {vec(eff.get('solref'))}, solimp {vec(eff.get('solimp'))}, friction {num(eff.get('friction'))}, condim {num(eff.get('condim'))}"))
        cons = mj.get("model_consistency") or {}
        if cons:
            rows.append(("model consistency (max relative error)",
                         f"mass matrix {num(cons.get('mass_matrix'), sig=3)}, bias {num(cons.get('bias'), sig=3)}, foot Jacobian {num(cons.get('foot_jacobian'), sig=3)} over {num(cons.get('samples'))} states"))
        rows += _rows(mj, [
            ("steps_requested", "footstrikes requested", _text),
            ("simulated_s", "simulated time", _u("s")), ("physics_steps", "physics steps", _text),
        ])
        w = mj.get("warnings")
        rows.append(("MuJoCo warnings", ", ".join(f"{k} x{v}" for k, v in w.items()) if isinstance(w, dict) and w else ("none" if not w else str(w))))
        doc.kv(rows)

    env = m.get("environment") or {}
    doc.h(3, "Versions")
    rows = [(k, _text(v)) for k, v in env.items()] if isinstance(env, dict) else []
    if "hzd_mj" not in env and m.get("hzd_mj_version"):
        rows.insert(0, ("hzd_mj", str(m["hzd_mj_version"])))
    doc.kv(rows or [("environment", "n/a")])


def section_gait(doc: Doc, run: RunFolder) -> None:
    g = run.metrics.get("gait") or {}
    doc.h(2, "The gait", "gait")
    foot = g.get("swing_foot_at_s1_m")
    foot_text = "n/a"
    if isinstance(foot, list) and len(foot) == 2:
        y = _real(foot[1])
        height = "n/a" if y is None else f"{mm(y, 4)} high" if y >= 0 else f"{mm(-y, 4)} below the ground"
        foot_text = f"{num(foot[0], 'm')} ahead, {height}"
    rows = [
        ("gait form", _text(run.metrics.get("gait_form"))),
        ("theta⁺ (q1 at s = 0)", num(g.get("theta_plus"), "rad")),
        ("theta⁻ (q1 at s = 1)", num(g.get("theta_minus"), "rad")),
        ("Bézier degree M", num(g.get("degree"))),
        ("swing foot at s = 1 (relative to the stance foot)", foot_text),
        ("impact invariant", f"{num(g.get('impact_invariant'))} (residual {num(g.get('impact_invariance_residual'), sig=3)})"),
        ("nominal dq1⁻ of the gait file", num(g.get("dq1_minus_nominal"), "rad/s")),
    ]
    doc.kv(rows)
    q2, q3 = g.get("q2") or [], g.get("q3") or []
    if q2 or q3:
        n = max(len(q2), len(q3))
        doc.table(["k", "q2 coefficient a_k [rad]", "q3 coefficient g_k [rad]"],
                  [[str(k), num(get(q2, k), sig=6), num(get(q3, k), sig=6)] for k in range(n)],
                  "Bézier coefficients of the virtual constraints q2 = h2(s), q3 = h3(s), s from 0 to 1.")


ZD_SPEC = [
    ("fixed_point_exists", "fixed point exists", _text), ("stable", "stable", _text),
    ("delta_zero", "delta_zero = sigma⁺/sigma⁻", _u("")), ("poincare_eigenvalue", "delta_zero² (restricted Poincaré map)", _u("")),
    ("V_zero_minus", "V_zero(theta⁻)", _u("kg² m⁴/s²")), ("K", "K = max V_zero", _u("kg² m⁴/s²")),
    ("dtheta_minus", "dtheta⁻ (before impact)", _u("rad/s")), ("dtheta_plus", "dtheta⁺ (after impact)", _u("rad/s")),
    ("period_s", "period", _u("s")), ("step_length_m", "step length", _u("m")), ("speed_mps", "speed", _u("m/s")),
    ("cost_u2_per_step", "∫‖u‖² dt per step", _u("N² m² s")), ("mechanical_cot", "mechanical cost of transport", _u("")),
    ("min_normal_force_N", "min normal force", _u("N")), ("max_friction_ratio", "max |Ft|/Fn", _u("")),
    ("friction_mu", "mu", _u("")), ("impact_impulse_Ns", "impact impulse (horizontal, vertical)", _u("N s")),
    ("impact_energy_loss_J", "kinetic energy lost at impact", _u("J")),
    ("trailing_foot_lift_velocity_mps", "trailing-foot lift velocity", _u("m/s")),
    ("peak_hip_torque_Nm", "peak hip torque", _torques),
    ("min_swing_height_after_midstance_m", "min swing height after mid-stance", lambda v: mm(v)),
    ("max_swing_penetration_before_midstance_m", "max swing penetration before mid-stance (scuff)", lambda v: mm(v)),
    ("physical", "physical", _text),
]


def section_tables(doc: Doc, run: RunFolder) -> None:
    m = run.metrics
    doc.h(2, "Tables", "tables")
    doc.h(3, "Zero dynamics")
    doc.kv(_rows(m.get("zero_dynamics") or {}, ZD_SPEC) or [("zero dynamics", "n/a")])

    doc.h(3, "Analytic walk (full-order closed loop)")
    an = m.get("analytic") or {}
    eig = an.get("poincare_eigenvalues") or []
    dist = an.get("perturbation_distances") or []
    drops = an.get("stance_foot_drop_per_step_m")
    viol = an.get("contact_violations") or []
    rows = [
        ("guard", _text(an.get("guard"))),
        ("steps completed", f"{num(an.get('steps_completed'))} of {num(steps_requested(run))}"),
        ("fell", _text(an.get("fell"))),
        ("fall reason", _text(an.get("fall_reason")) if an.get("fall_reason") else "none"),
        ("contact violations", f"{len(viol)}" + (f"; first: {viol[0]}" if viol else "")),
        ("Poincaré |eigenvalues|", ", ".join(num(x, sig=3) for x in eig) if eig else "n/a"),
        ("Poincaré fixed-point residual", num(an.get("poincare_fixed_point_residual"), sig=3)),
        ("perturbation distance, first → last", f"{num(get(dist, 0), sig=3)} → {num(get(dist, -1), sig=3)} over {len(dist)} samples" if dist else "n/a"),
        ("stance-foot drop per step, mean / max", f"{mm(mean(drops), 4)} / {mm(maxabs(drops), 4)}"),
        ("step duration, mean", num(mean(an.get("step_duration_s")), "s")),
        ("energy lost per impact, mean", num(mean(an.get("energy_loss_per_impact_J")), "J")),
        ("∫‖u‖² dt per step, mean", num(mean(an.get("cost_u2_per_step")), "N² m² s")),
        ("peak hip torque", _torques(an.get("peak_hip_torque_Nm"))),
        ("min normal force", num(an.get("min_normal_force_N"), "N")),
        ("max output error |y|", num(an.get("max_output_error_rad"), "rad", 3)),
        ("deepest mid-stance scuff", mm(maxabs(an.get("scuff_depth_per_step_m")))),
    ]
    doc.kv(rows)
    if len(viol) > 1:
        doc.table(["#", "contact violation"], [[str(i + 1), str(v)] for i, v in enumerate(viol[:20])],
                  f"{len(viol)} violations; the first 20 are listed." if len(viol) > 20 else None)

    doc.h(3, "MuJoCo summary")
    mj = m.get("mujoco")
    if run.mujoco is None:
        doc.p("No MuJoCo walk: " + ("not run (--no-mujoco)." if mj is None else f"skipped ({get(mj, 'skipped', default='?')})."))
        return
    mj = run.mujoco
    s = mj.get("summary") or {}
    rows = [
        ("footstrikes completed", f"{num(mj.get('steps_completed'))} of {num(mj.get('steps_requested'))}"),
        ("fell", f"{num(mj.get('fell'))}" + (f" ({mj.get('fall_reason')})" if mj.get("fell") else "")),
        ("velocity error, median / worst", f"{pct(s.get('median_velocity_error'))} / {pct(s.get('worst_velocity_error'))} (tolerance {pct(mj.get('impact_tolerance'))})"),
        ("velocity error vs two-contact reference, median", pct(s.get("median_velocity_error_two_contact"))),
        ("energy loss MuJoCo / ideal, median", num(s.get("energy_loss_ratio"))),
        ("restitution, median", num(s.get("median_restitution"), sig=3)),
        ("impact duration, median", msec(s.get("median_impact_duration_s"))),
        ("max penetration (any foot)", mm(s.get("max_penetration_m"))),
        ("steady stance penetration, median", mm(s.get("steady_penetration_m"))),
        ("hip drift per step", mm(s.get("hip_drift_per_step_m"))),
        ("period, MuJoCo / analytic", f"{num(s.get('period_s'), 's')} / {num(s.get('analytic_period_s'), 's')}"),
        ("step length, MuJoCo / analytic", f"{num(s.get('step_length_m'), 'm')} / {num(s.get('analytic_step_length_m'), 'm')}"),
        ("speed, MuJoCo / analytic", f"{num(s.get('speed_mps'), 'm/s')} / {num(s.get('analytic_speed_mps'), 'm/s')}"),
        ("rebounds", num(s.get("rebounds"))),
        ("grazes (mid-stance scuffs), max depth", f"{num(s.get('grazes'))}, {mm(s.get('max_graze_depth_m'))}"),
        ("pre-impact state MuJoCo (q rad, dq rad/s)", vec(s.get("pre_impact_state_mujoco"), sig=4)),
        ("pre-impact state analytic (q rad, dq rad/s)", vec(s.get("pre_impact_state_analytic"), sig=4)),
        ("pre-impact state error (max)", num(s.get("pre_impact_state_error"), sig=3)),
    ]
    doc.kv(rows)

    impacts = [i for i in (mj.get("impacts") or []) if isinstance(i, dict)]
    doc.h(3, "MuJoCo footstrikes")
    if impacts:
        doc.table(
            ["#", "leg", "velocity error", "vs two-contact", "energy loss ratio", "restitution", "impact duration", "peak penetration", "old foot lift-off after"],
            [[
                num(i.get("index")), _text(i.get("new_stance_leg")),
                pct(i.get("velocity_error")), pct(i.get("velocity_error_two_contact")),
                num(i.get("energy_loss_ratio")), num(i.get("restitution"), sig=3),
                msec(i.get("impact_duration_s")) + (" (capped)" if i.get("transient_capped") else ""),
                mm(i.get("peak_penetration_m")), msec(i.get("old_foot_liftoff_after_s")),
            ] for i in impacts],
            "Velocity errors in the kinetic-energy metric after the contact transient; energy loss ratio = MuJoCo / ideal; "
            "restitution = separating / approach normal speed of the new foot.",
        )
    else:
        doc.p("No footstrike completed.")

    stances = [x for x in (mj.get("stances") or []) if isinstance(x, dict)]
    if stances:
        doc.h(3, "MuJoCo stance phases")
        doc.table(
            ["step", "leg", "steady penetration", "max penetration", "normal force RMS error", "tangential force RMS error", "slip"],
            [[num(x.get("step")), _text(x.get("stance_leg")), mm(x.get("steady_penetration_m")), mm(x.get("max_penetration_m")),
              pct(x.get("normal_force_rms_error")), pct(x.get("tangential_force_rms_error")), mm(x.get("slip_m"))] for x in stances],
            "Force errors: RMS of (MuJoCo - analytic) at the same phase s, relative to M g.",
        )


def section_figures(doc: Doc, run: RunFolder) -> None:
    doc.h(2, "Figures", "figures")
    if not run.figures:
        doc.p("No PNG figure in the run folder.")
    for name in run.figures:
        doc.figure(run.path / name, name, FIGURE_CAPTIONS.get(name, name), FIGURE_TITLES.get(name, name))


def section_videos(doc: Doc, run: RunFolder) -> None:
    doc.h(2, "Videos", "videos")
    if not run.videos:
        doc.p("No video in the run folder (mujoco.mp4, impact_slowmo.mp4 are written when the run makes videos).")
        return
    for name in run.videos:
        doc.video(name, VIDEO_CAPTIONS.get(name, name))


def build(run: RunFolder, folder_name: str | None = None) -> Doc:
    folder_name = folder_name or run.path.name
    m = run.metrics
    doc = Doc(title=f"hzd_mj report: {run.name}")
    doc.h(1, f"hzd_mj run report: {run.name}")
    engine = get(m, "environment", "mujoco")
    sub = (f"Gait form: {m.get('gait_form', 'n/a')} · run folder: {folder_name} · hzd_mj {m.get('hzd_mj_version', 'n/a')}"
           f" · MuJoCo {engine or 'n/a'}" + ("" if m.get("mujoco") else " (installed; no MuJoCo stage ran)"))
    doc.p(sub)
    desc = run.gait_file.get("description")
    if isinstance(desc, str) and desc.strip():
        doc.p(desc.strip())
    doc.h(2, "Verdicts", "verdicts")
    doc.verdicts(verdicts(run))
    section_what_was_run(doc, run)
    section_gait(doc, run)
    section_tables(doc, run)
    section_figures(doc, run)
    section_videos(doc, run)
    return doc


def _write(path: Path, text: str) -> None:
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_text(text, encoding="utf-8")
    os.replace(tmp, path)


def write_report(run_dir: Path | str, folder_name: str | None = None) -> tuple[Path, Path]:
    """Write ``run_dir/report.html`` (self-contained) and ``run_dir/report.md``; return their paths.

    ``folder_name``: the name the folder will have (the run stage writes into a temporary folder
    and renames it at the end). Raises SpecError (one line naming the path) if run_dir or its
    metrics.json is missing.
    """
    run = load_run(run_dir)
    doc = build(run, folder_name or run.path.name)
    html_path, md_path = run.path / "report.html", run.path / "report.md"
    _write(html_path, render_html(doc))
    _write(md_path, render_md(doc))
    return html_path, md_path


def main(argv: list[str] | None = None) -> int:
    from . import cli

    parser = cli.OneLineParser(prog="python -m hzd_mj.report", description=__doc__, formatter_class=cli.RawDescription)
    parser.add_argument("run_dir", help="run folder written by python -m hzd_mj.run")
    args = parser.parse_args(argv)

    def body(stage) -> int:
        from .outdir import folder_kind

        stage("report")
        run_dir = Path(args.run_dir)
        load_run(run_dir)  # one-line errors for a missing folder or metrics.json
        if folder_kind(run_dir) != "run":
            raise SpecError(f"report: {run_dir} is not a run folder hzd_mj wrote (no .hzd_mj marker, or other files in it);"
                            " the report is only written into a run folder")
        html_path, md_path = write_report(run_dir)
        print(f"{html_path}\n{md_path}")
        return 0

    return cli.guarded("report", body, "interrupted: the report files are unchanged")


if __name__ == "__main__":
    sys.exit(main())
