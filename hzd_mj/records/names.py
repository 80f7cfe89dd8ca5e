"""One name per quantity, and how each layer spells it.

A quantity is known by one name (``Quantity.name``: the identifier code uses for it) and one
label (``Quantity.label``: how figures and reports write it); the stored formats keep the
spellings they have always had, so that every gait file, run folder and sweep already written
still reads, and this table says which spelling each layer uses: the gait file's key, the path
in metrics.json, the sweep axis that varies it and the sweep results' column that stores it.
tests/test_names.py holds every spelling to its layer (the gait-file schema, the metrics
records, the sweep's axes and columns), and docs/metrics.md's naming table is ``markdown()``.

The walk's section of metrics.json is ``mujoco`` on MuJoCo and the engine's name on another
engine (``<walk>`` below); another engine's gait-file keys are ``engine.<key>``
(``engine.timestep``, ``engine.friction``, ``engine.foot_radius``: ``engine.registry.COMMON_KEYS``).
"""

from __future__ import annotations

import re
import sys
from dataclasses import dataclass
from pathlib import Path

__all__ = ["QUANTITIES", "Quantity", "axis_columns", "get", "markdown", "with_table"]

WALK = "<walk>"
"""Stands for the walk's section of metrics.json (``mujoco``, or the engine's name)."""


@dataclass(frozen=True)
class Quantity:
    """A quantity of a run, and its spelling in each layer (None: the layer does not have it)."""

    name: str
    """The one name code uses (a variable, a field, a sweep's axis where it has one)."""
    meaning: str
    unit: str
    """SI unit, "-" for a pure number, "" for a name or a flag."""
    label: str
    """How figures and reports write it (an axis label)."""
    gait_file: str | None
    """Its key in the gait file (dotted path; ``[i]`` an element of a list)."""
    metrics: str | None
    """Its path in metrics.json (``<walk>``: the walk's section)."""
    sweep_axis: str | None
    """The sweep axis that varies it (sweep files' ``grid`` and ``points`` keys)."""
    sweep_column: str | None
    """The column of a sweep's results that stores it (``records.sweep.SweepRow``)."""


def _setting(name: str, meaning: str, unit: str, label: str, column: str | None = None, *, gait: str | None = None,
             metrics: str | None = None, axis: str | None = "") -> Quantity:
    """A MuJoCo setting: ``mujoco.<name>`` in the gait file, ``<walk>.settings.<name>`` in
    metrics.json, the sweep axis ``<name>`` and the column ``column`` (default ``<name>``)."""
    return Quantity(name, meaning, unit, label, gait or f"mujoco.{name}", metrics or f"{WALK}.settings.{name}",
                    name if axis == "" else axis, column if column is not None else name)


QUANTITIES: tuple[Quantity, ...] = (
    _setting("timestep", "physics timestep h (the walk's step; the fine step of a multi-rate walk)", "s", "timestep [s]", "timestep_s"),
    _setting("control_dt", "control period: the law is evaluated and its torque held this long (a whole number of timesteps)", "s",
             "control period [s]", "control_dt_s"),
    _setting("timeconst", "solref's time constant τ (solref's standard form)", "s", "solref time constant [s]", "solref_0",
             gait="mujoco.solref[0]", metrics=f"{WALK}.settings.solref[0]"),
    _setting("dampratio", "solref's damping ratio ζ (solref's standard form)", "-", "solref damping ratio", "solref_1",
             gait="mujoco.solref[1]", metrics=f"{WALK}.settings.solref[1]"),
    _setting("solimp", "the contact's impedance function (d0, dwidth, width [m], midpoint, power)", "-", "solimp"),
    _setting("integrator", "MuJoCo's integrator", "", "integrator"),
    _setting("cone", "friction cone: pyramidal or elliptic", "", "friction cone"),
    _setting("impratio", "MuJoCo's ratio of frictional to normal impedance", "-", "impratio"),
    _setting("friction", "Coulomb coefficient of a foot on the floor", "-", "foot friction coefficient"),
    _setting("foot_radius", "sphere foot radius", "m", "foot radius [m]", "foot_radius_m"),
    _setting("preset", "the MuJoCo settings' preset (validation or mujoco_default)", "", "preset"),
    _setting("coarse_timestep", "multi-rate walk: the physics step between footstrikes", "s", "coarse timestep [s]",
             "coarse_timestep_s"),
    Quantity("footstrikes_requested", "footstrikes the physical walk is asked for (mujoco.steps, else simulation.steps; --steps "
             "caps it)", "", "footstrikes requested", "mujoco.steps", f"{WALK}.steps_requested", None, None),
    Quantity("footstrikes_completed", "footstrikes of the physical walk whose transient finished", "", "footstrikes completed", None,
             f"{WALK}.steps_completed", None, "steps_completed"),
    Quantity("steps_requested", "steps the analytic walk is asked for (--steps caps it)", "", "steps requested", "simulation.steps",
             "simulation.steps", None, None),
    Quantity("steps_completed", "steps of the analytic walk that ended at the guard", "", "steps completed", None,
             "analytic.steps_completed", None, "analytic_steps_completed"),
    Quantity("mu", "friction coefficient the analytic checks hold the ground force to", "-", "friction mu for the checks",
             "simulation.mu", "simulation.mu", None, None),
)
"""Every quantity whose name differs between layers, or that more than one layer stores."""


def get(name: str) -> Quantity:
    """The quantity called ``name`` (KeyError naming the known ones otherwise)."""
    for q in QUANTITIES:
        if q.name == name:
            return q
    raise KeyError(f"no quantity {name!r}; known: {', '.join(q.name for q in QUANTITIES)}")


def axis_columns() -> dict[str, str]:
    """Each sweep axis's column in a sweep's results (the axes that are a stored setting)."""
    return {q.sweep_axis: q.sweep_column for q in QUANTITIES if q.sweep_axis is not None and q.sweep_column is not None}


def markdown() -> str:
    """docs/metrics.md's naming table."""

    def cell(v: str | None) -> str:
        return "-" if v is None else f"`{v}`"

    rows = ["| name | meaning | unit | gait file | metrics.json | sweep axis | sweep column |",
            "|---|---|---|---|---|---|---|"]
    rows += [f"| `{q.name}` | {q.meaning} | {q.unit or '-'} | {cell(q.gait_file)} | {cell(q.metrics)} | {cell(q.sweep_axis)} "
             f"| {cell(q.sweep_column)} |" for q in QUANTITIES]
    return "\n".join(rows) + "\n"


TABLE = re.compile(r"(<!-- names: begin[^>]*-->\n)(.*?)(<!-- names: end -->)", flags=re.S)
"""The naming table in a document: between its two markers."""


def with_table(text: str) -> str:
    """``text`` (docs/metrics.md) with its naming table made ``markdown()``; ValueError where it
    has no table's markers."""
    if TABLE.search(text) is None:
        raise ValueError("no naming table: put <!-- names: begin --> and <!-- names: end --> on lines of their own")
    return TABLE.sub(lambda m: m.group(1) + markdown() + m.group(3), text, count=1)


def main(argv: list[str] | None = None) -> int:
    """``python -m hzd_mj.records.names --write DOC``: rewrite DOC's naming table (whole, by a
    rename); without arguments, print the table."""
    argv = sys.argv[1:] if argv is None else argv
    if not argv:
        print(markdown(), end="")
        return 0
    if len(argv) != 2 or argv[0] != "--write":
        print("usage: python -m hzd_mj.records.names [--write docs/metrics.md]", file=sys.stderr)
        return 2
    doc = Path(argv[1])
    try:
        new = with_table(doc.read_text(encoding="utf-8"))
    except (OSError, ValueError) as err:
        print(f"{doc}: {err}", file=sys.stderr)
        return 2
    tmp = doc.with_name(f".{doc.name}.names.tmp")
    tmp.write_text(new, encoding="utf-8")
    tmp.replace(doc)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
