"""A run folder, read back: its metrics, gait files and own figures and videos. The reader only
reads: what a run folder says is judged in ``verdicts``, drawn in ``report`` and ``compare``."""

from __future__ import annotations

import json
import os
import stat
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path
from typing import Any, Iterable

from ...engine import registry
from ...errors import SpecError
from ...records.base import ABSENT
from ...records.metrics import Metrics, Skipped, WalkSection
from .captions import FIGURE_CAPTIONS, VIDEO_CAPTIONS
from .document import get, read_regular_file

__all__ = ["RunFolder", "engine_label", "engine_of", "load_run", "walk_section", "walk_section_raw"]

def engine_of(metrics: Metrics) -> str:
    """The engine of the run's physical walk: metrics.json's ``engine.name`` ("drake", "dart", or
    another engine's, registered in this process or not), else "mujoco" (a MuJoCo run, or a
    folder written before the key existed, when MuJoCo was the only one)."""
    return metrics.engine.name if metrics.engine is not ABSENT else "mujoco"


def engine_label(metrics: Metrics) -> str:
    """The physical walk's engine as the report writes it (the registry's label: "MuJoCo",
    "Drake", "DART"; an engine not registered here by its name)."""
    name = engine_of(metrics)
    return registry.get(name).label if name in registry.names() else name


def walk_section_raw(metrics: Metrics) -> WalkSection | Skipped | None:
    """The physical walk's section as stored (under the engine's name: ``mujoco``, ``drake``,
    ``dart``), whichever engine walked; ``Skipped`` when it was skipped, None when no walk stage ran."""
    walk = metrics.walk
    return None if walk is ABSENT else walk


def walk_section(metrics: Metrics) -> WalkSection | None:
    """The physical walk's section when it ran; None when it was skipped or not run."""
    walk = walk_section_raw(metrics)
    return walk if isinstance(walk, WalkSection) else None


@dataclass
class RunFolder:
    """A run folder as ``load_run`` read it: its path, metrics.json, gait files and the names of
    its own figures and videos."""

    path: Path
    metrics: dict
    gait_file: dict  # gait.json (the input), {} if absent or unreadable
    resolved: dict  # gait_resolved.json, {} if absent or unreadable
    figures: list[str]  # PNG file names, known ones first in the run stage's order
    videos: list[str]  # MP4 file names, known ones first

    @cached_property
    def record(self) -> Metrics:
        """metrics.json as its record (``records.metrics.Metrics``), read on first use: a folder
        that does not fit is one ``RecordError`` (exit 2) naming the file and the key."""
        return Metrics.from_dict(self.metrics, f"{self.path / 'metrics.json'}: ")

    @property
    def name(self) -> str:
        """The run's name: metrics.json's ``name``, else the folder's."""
        return self.record.name or self.path.name

    @property
    def walk(self) -> WalkSection | None:
        """The physical walk's section (MuJoCo's, or another engine's: ``walk_section``) when it
        ran; None when it was skipped or not run."""
        return walk_section(self.record)

    @property
    def steps_requested(self) -> int | None:
        """Analytic steps the run asked for: metrics.json's ``analytic.steps_requested``, else (a
        folder written before the key) gait_resolved.json's simulation.steps, which --steps sets."""
        steps = self.record.analytic.steps_requested
        if steps is ABSENT:
            steps = get(self.resolved, "simulation", "steps")
        return steps if isinstance(steps, int) and not isinstance(steps, bool) else None


def _own_files(run_dir: Path) -> list[str]:
    """The files of a run folder a report may show: those its marker says the run wrote, else
    (a folder written before the marker) the run stage's own figure and video names; regular
    files with one name only. A listed name that is a symbolic link or a hard link (a file with
    a second name, possibly a user's) is a one-line SpecError: never read through."""
    from ...folders import written_files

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
        if stat.S_ISLNK(st.st_mode) or (stat.S_ISREG(st.st_mode) and st.st_nlink > 1):
            what = "a symbolic link" if stat.S_ISLNK(st.st_mode) else f"a hard link ({st.st_nlink} names)"
            raise SpecError(f"report: {run_dir / name} is {what}; a report reads only the run's own files, never"
                            " through a link: move it away")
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


def load_run(run_dir: Path | str, what: str = "report", robots: bool = False) -> RunFolder:
    """Read a run folder. A missing folder or metrics.json raises SpecError naming the path.

    Args:
      run_dir: the run folder.
      what: the command the messages name ("report", "compare").
      robots: a described robot's run is read too (the report and compare read both kinds).
    """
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
    from ...records.robot_metrics import is_robot_metrics

    if what != "report" and not robots and is_robot_metrics(metrics):
        raise SpecError(f"{what}: {run_dir} is a described robot's run ({metrics['robot'].get('name')}); {what} reads the three-link "
                        "biped's runs only in this version (docs/robots.md); its report is report.md")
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
