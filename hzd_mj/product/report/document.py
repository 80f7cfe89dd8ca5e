"""The report's document model and its two renderings: a ``Doc`` of headings, paragraphs,
verdicts, tables, figures, videos and links, rendered as one self-contained HTML file
(figures embedded) or as Markdown; the number formatting every report shares; and reading
and writing files safely (never through a link, always atomically)."""

from __future__ import annotations

import base64
import html
import math
import os
import re
import stat
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ...errors import SpecError
from ...records.base import ABSENT

__all__ = [
    "BADGE", "CSS", "MAX_FIGURE_BYTES", "TINY_M", "TITLE_SCRIPT", "Doc", "get", "maxabs", "mean", "mm", "msec",
    "num", "pct", "read_regular_file", "real", "render_html", "render_md", "slug", "TOC_MIN", "vec", "Verdict",
    "write_text_atomic",
]

TINY_M = 1e-12
"""Lengths below this are rounding noise and are shown as 0."""

# ---------------------------------------------------------------------------------------------
# Formatting


def get(d: Any, *keys: str | int, default: Any = None) -> Any:
    """d[k0][k1]... or ``default`` where a level is missing, null or not a container.

    Args:
      d: nested dicts and lists (metrics.json).
      keys: a dict key or a list index per level (a negative index counts from the end).
      default: what a missing or null value gives.
    """
    for k in keys:
        if isinstance(d, dict) and k in d:
            d = d[k]
        elif isinstance(d, list) and isinstance(k, int) and -len(d) <= k < len(d):
            d = d[k]
        else:
            return default
    return default if d is None else d


def real(v: Any) -> float | None:
    """``v`` as a float when it is a finite int or float (not a bool), else None."""
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        return None
    v = float(v)
    return v if math.isfinite(v) else None


def num(v: Any, unit: str = "", sig: int = 4) -> str:
    """A number with ``sig`` significant digits and its unit; None: 'n/a'; bool: yes/no.

    Args:
      v: the value (an int as it is, a float to ``sig`` digits, not finite, None or ABSENT: 'n/a', anything else
        as ``str``).
      unit: appended after a space ("" for none).
      sig: significant digits of a float.
    """
    if v is None or v is ABSENT:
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
    """A ratio as a percentage.

    Args:
      v: the ratio (0.01 is "1 %"; not a finite number: 'n/a').
      sig: significant digits.
    """
    x = real(v)
    return "n/a" if x is None else f"{x * 100:.{sig}g} %"


def mm(v: Any, sig: int = 3) -> str:
    """A length in metres shown in millimetres (rounding noise below 1e-12 m is 0).

    Args:
      v: the length [m] (not a finite number: 'n/a').
      sig: significant digits.
    """
    x = real(v)
    if x is None:
        return "n/a"
    if abs(x) < TINY_M:
        return "0 mm"
    return f"{x * 1e3:.{sig}g} mm"


def msec(v: Any, sig: int = 3) -> str:
    """A duration in seconds shown in milliseconds.

    Args:
      v: the duration [s] (not a finite number: 'n/a').
      sig: significant digits.
    """
    x = real(v)
    return "n/a" if x is None else f"{x * 1e3:.{sig}g} ms"


def vec(v: Any, unit: str = "", sig: int = 4) -> str:
    """A list of numbers as (a, b, ...) unit.

    Args:
      v: a list or tuple (each entry as ``num`` shows it), or one value (``num``).
      unit: appended after a space ("" for none).
      sig: significant digits of each float.
    """
    if not isinstance(v, (list, tuple)):
        return num(v, unit, sig)
    s = "(" + ", ".join(num(x, "", sig) for x in v) + ")"
    return f"{s} {unit}" if unit else s


def mean(values: Any) -> float | None:
    """The mean of a list's (or tuple's) finite numbers; None for no such number, or not a sequence."""
    xs = [x for x in values if real(x) is not None] if isinstance(values, (list, tuple)) else []
    return sum(xs) / len(xs) if xs else None


def maxabs(values: Any) -> float | None:
    """The largest magnitude among a list's (or tuple's) finite numbers; None for no such number, or not a sequence."""
    xs = [abs(x) for x in values if real(x) is not None] if isinstance(values, (list, tuple)) else []
    return max(xs) if xs else None


# ---------------------------------------------------------------------------------------------
# Document model: built once, rendered to HTML and to Markdown


@dataclass
class Verdict:
    """One line of a report's verdict list: ``status`` (its badge, BADGE), ``label`` and ``text``."""

    status: str  # ok, bad, warn, na
    label: str
    text: str


@dataclass
class Doc:
    """A report: its ``title`` (the HTML page's) and its ``blocks`` in order, each a tuple whose
    first entry names its kind; built with the methods below, rendered by ``render_html`` and
    ``render_md``."""

    title: str
    blocks: list[tuple] = field(default_factory=list)

    def h(self, level: int, text: str, anchor: str | None = None) -> None:
        """A heading.

        Args:
          level: 1 (the title), 2 (a section: in the table of contents), 3, ...
          text: its words.
          anchor: its HTML id (None: ``slug(text)`` for a section, none otherwise).
        """
        self.blocks.append(("h", level, text, anchor))

    def p(self, text: str) -> None:
        """A paragraph."""
        self.blocks.append(("p", text))

    def verdicts(self, items: list[Verdict]) -> None:
        """The verdict list; ``items`` is kept, not copied: verdicts appended later still show."""
        self.blocks.append(("verdicts", items))

    def table(self, headers: list[str], rows: list[list[str]], note: str | None = None) -> None:
        """A table.

        Args:
          headers: the column headings.
          rows: the cells, as text (numeric cells of a table of three or more columns are
            right-aligned in HTML).
          note: a line under it, or None.
        """
        self.blocks.append(("table", headers, rows, note))

    def kv(self, rows: list[tuple[str, str]], note: str | None = None) -> None:
        """A two-column "quantity, value" table.

        Args:
          rows: (quantity, value) pairs.
          note: a line under it, or None.
        """
        self.table(["quantity", "value"], [list(r) for r in rows], note)

    def figure(self, path: Path, rel: str, caption: str, title: str | None = None) -> None:
        """A figure, embedded in the HTML (read when rendered), linked in the Markdown.

        Args:
          path: the PNG read.
          rel: its path relative to the report, shown with the caption.
          caption: what it shows.
          title: its alt text and Markdown link text (None: the caption).
        """
        self.blocks.append(("figure", path, rel, caption, title or caption))

    def video(self, rel: str, caption: str) -> None:
        """A video, linked (not embedded).

        Args:
          rel: its path relative to the report.
          caption: what it shows.
        """
        self.blocks.append(("video", rel, caption))

    def link(self, rel: str, text: str) -> None:
        """A link on its own line.

        Args:
          rel: the target, relative to the report.
          text: the link's words.
        """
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
nav.toc{background:#f6f6f6;border:1px solid #ddd;border-radius:3px;padding:.4em 1em;margin:.8em 0;display:inline-block}
nav.toc ol{margin:.3em 0;padding-left:1.4em}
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


TOC_MIN = 3
"""A document with at least this many level-2 sections gets a table of contents after its title."""


def slug(text: str) -> str:
    """GitHub's heading anchor: lower case, punctuation dropped, spaces to hyphens."""
    return re.sub(r"\s", "-", re.sub(r"[^\w\- ]", "", text.strip().lower()))


def _sections(doc: Doc) -> list[tuple[str, str]]:
    """(text, anchor) of every level-2 heading, anchors unique (GitHub's -1, -2 suffixes)."""
    seen: dict[str, int] = {}
    out = []
    for b in doc.blocks:
        if b[0] == "h" and b[1] == 2:
            base = b[3] or slug(b[2])
            n = seen.get(base, 0)
            seen[base] = n + 1
            out.append((b[2], base if n == 0 else f"{base}-{n}"))
    return out


def render_html(doc: Doc) -> str:
    """``doc`` as one self-contained HTML page: CSS inline, figures embedded as base64 PNG
    (``read_regular_file``), a table of contents with TOC_MIN sections or more."""
    e = html.escape
    sections = _sections(doc)
    anchors = iter(a for _, a in sections)
    toc_done = len(sections) < TOC_MIN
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
            if level == 2:
                anchor = next(anchors)
            ident = f' id="{e(anchor)}"' if anchor else ""
            out.append(f"<h{level}{ident}>{e(text)}</h{level}>")
            if level == 1 and not toc_done:
                toc_done = True
                out.append('<nav class="toc"><b>Contents</b><ol>' + "".join(f'<li><a href="#{e(a)}">{e(t)}</a></li>' for t, a in sections)
                           + "</ol></nav>")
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
    """``doc`` as Markdown: figures and videos linked by their relative paths, a table of
    contents with TOC_MIN sections or more."""
    out: list[str] = []
    sections = _sections(doc)
    toc_done = len(sections) < TOC_MIN
    for b in doc.blocks:
        kind = b[0]
        if kind == "h":
            out += ["#" * b[1] + " " + b[2], ""]
            if b[1] == 1 and not toc_done:
                toc_done = True
                out += ["**Contents**", ""] + [f"{k}. [{_md_link_text(t)}](#{a})" for k, (t, a) in enumerate(sections, 1)] + [""]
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


MAX_FIGURE_BYTES = 50_000_000
"""Largest figure embedded in a report [bytes] (the run's own are well under 1 MB)."""


def read_regular_file(path: Path) -> bytes:
    """The bytes of a regular file with one name, opened without following a symbolic link
    (O_NOFOLLOW): a link planted in a run folder is never read through, and a hard link (a
    file with a second name, st_nlink > 1: possibly a user's file) is refused too. SpecError
    otherwise."""
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NOFOLLOW | os.O_CLOEXEC)
    except OSError as err:
        raise SpecError(f"report: cannot read {path} ({err.strerror}); it must be a regular file, not a link") from None
    with os.fdopen(fd, "rb") as f:
        st = os.fstat(f.fileno())
        if not stat.S_ISREG(st.st_mode) or st.st_size > MAX_FIGURE_BYTES:
            raise SpecError(f"report: {path} is not a regular file under {MAX_FIGURE_BYTES} bytes")
        if st.st_nlink > 1:
            raise SpecError(f"report: {path} is a hard link (it has {st.st_nlink} names); a report reads only the"
                            " run's own files: move it away")
        return f.read()


def write_text_atomic(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` through a temporary file created exclusively without following a
    link, renamed in (never half-written, never written through a link: ``folders.write_new``).
    In a finished folder of hzd_mj's, a file there that is not the one hzd_mj wrote is refused
    (``folders.check_overwrite``), and the marker's manifest is updated for the new one
    (``folders.record_written``).

    Args:
      path: the file written.
      text: its content, written as UTF-8 (surrogate escapes kept as their bytes).
    """
    from ...folders import check_overwrite, record_written, write_new

    check_overwrite(path)
    write_new(path, text.encode("utf-8", errors="surrogateescape"))  # a path decoded under LC_ALL=C
    record_written(path)
