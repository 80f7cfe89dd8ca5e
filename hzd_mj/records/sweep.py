"""A sweep's result rows as records: one ``SweepRow`` per point, each column a typed field.

A sweep writes its rows as text cells (the result store, results.csv; ``study.store.cell``);
``SweepRow.from_cells`` reads one back, each cell by its field's type: a number column as a
float (every number, counts and ids too, as the sweep reports have always read them), a flag
as true or false, a text column as it is, an empty cell as None; ``values`` is the point's
varied settings (its ``key``, as JSON). A cell that does not fit its type, or a column this
record does not have, is one ``RecordError`` naming the row and the column. A column a row
leaves out is None, as an empty cell is: the experiments write different columns
(``study.experiments.COLUMNS``, which tests/test_records.py holds to these fields).

Only the standard library: every layer can read a record.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field, fields
from functools import cache
from typing import Any, Mapping

from .base import Record, RecordError, doc

__all__ = ["SweepRow"]

Num = float | None
"""A number that may be empty (None)."""


@dataclass(frozen=True, kw_only=True)
class SweepRow(Record):
    """One point of a sweep: its settings and what its experiment measured (docs/validation.md
    lists each experiment's columns)."""

    values: dict[str, Any] = field(default_factory=dict, metadata={"doc": "the point's varied settings, by axis (its key)", "unit": ""})
    # the point and its settings (settings_columns)
    point_id: Num = doc("the point's number in the sweep", default=None)
    key: str | None = doc("the point's varied settings as JSON (values)", default=None)
    preset: str | None = doc("MuJoCo preset", default=None)
    timestep_s: Num = doc("physics timestep", "s", default=None)
    coarse_timestep_s: Num = doc("multi-rate: the step between footstrikes (null: none)", "s", default=None)
    integrator: str | None = doc("MuJoCo's integrator", default=None)
    solref_0: Num = doc("solref's first number: the time constant [s], or -stiffness", default=None)
    solref_1: Num = doc("solref's second: the damping ratio, or -damping", default=None)
    solimp: str | None = doc("solimp, as text", default=None)
    cone: str | None = doc("friction cone", default=None)
    impratio: Num = doc("MuJoCo's impratio", default=None)
    friction: Num = doc("sliding friction of the feet", default=None)
    foot_radius_m: Num = doc("sphere foot radius", "m", default=None)
    control_dt_s: Num = doc("control period", "s", default=None)
    old_foot_frictionless: bool | None = doc("diagnostic: the old stance foot frictionless", default=None)
    engine: str | None = doc("the point's engine (engine axis)", default=None)
    engine_settings: str | None = doc("its settings record, as JSON", default=None)
    engine_version: str | None = doc("its name and version", default=None)
    old_foot_released: bool | None = doc("counterfactual: the old foot released at the footstrike", default=None)
    # every experiment
    status: str | None = doc("ok or failed", default=None)
    failure: str | None = doc("why the point failed or fell", default=None)
    cost_s_per_sim_s: Num = doc("wall time per simulated second (varies with the machine's load)", "s", default=None)
    simulated_s: Num = doc("simulated time", "s", default=None)
    physics_steps: Num = doc("physics steps taken", default=None)
    wall_share_s: Num = doc("its share of the chunk's wall time", "s", default=None)
    wall_per_sim_s: Num = doc("wall time per simulated second", "s", default=None)
    mujoco_warnings: str | None = doc("MuJoCo warnings by name", default=None)
    mujoco_version: str | None = doc("the engine that computed the row", default=None)
    # footstrike
    velocity_error: Num = doc("", default=None)
    velocity_error_two_contact: Num = doc("", default=None)
    velocity_error_closed_loop: Num = doc("", default=None)
    restitution: Num = doc("", default=None)
    peak_penetration_m: Num = doc("", "m", default=None)
    impact_duration_s: Num = doc("", "s", default=None)
    energy_loss_ratio: Num = doc("", default=None)
    slip_transient_m: Num = doc("", "m", default=None)
    impulse_total_error: Num = doc("", default=None)
    old_foot_liftoff_after_s: Num = doc("", "s", default=None)
    transient_capped: bool | None = doc("", default=None)
    approach_speed_mps: Num = doc("", "m/s", default=None)
    random_states: Num = doc("", default=None)
    random_completed: Num = doc("", default=None)
    random_velocity_error_median: Num = doc("", default=None)
    random_velocity_error_max: Num = doc("", default=None)
    # walk
    walked: bool | None = doc("the walk completed its footstrikes", default=None)
    steps_completed: Num = doc("footstrikes completed", default=None)
    median_velocity_error: Num = doc("", default=None)
    worst_velocity_error: Num = doc("", default=None)
    median_restitution: Num = doc("", default=None)
    max_penetration_m: Num = doc("", "m", default=None)
    steady_penetration_m: Num = doc("", "m", default=None)
    hip_drift_per_step_m: Num = doc("", "m", default=None)
    period_s: Num = doc("", "s", default=None)
    speed_mps: Num = doc("", "m/s", default=None)
    step_length_m: Num = doc("", "m", default=None)
    median_impact_duration_s: Num = doc("", "s", default=None)
    rebounds: Num = doc("", default=None)
    grazes: Num = doc("", default=None)
    pre_impact_state_error: Num = doc("", default=None)
    speed_error: Num = doc("", default=None)
    stance_slip_median_m: Num = doc("", "m", default=None)
    stance_slip_max_m: Num = doc("", "m", default=None)
    steady_penetration_formula_m: Num = doc("", "m", default=None)
    recovery_time_s: Num = doc("", "s", default=None)
    stance_regularization_mps2: Num = doc("", "m/s^2", default=None)
    stance_pivot_mps2: Num = doc("", "m/s^2", default=None)
    contact_work_per_step_J: Num = doc("", "J", default=None)
    contact_work_fraction: Num = doc("", default=None)
    period_gap_measured: Num = doc("converged period gap vs the HZD orbit", default=None)
    period_gap_measured_uncertainty: Num = doc("", default=None)
    period_gap_predicted: Num = doc("", default=None)
    budget_closure: Num = doc("measured - predicted gap", default=None)
    gap_impact_transient: Num = doc("", default=None)
    gap_impact_ratio: Num = doc("", default=None)
    gap_stance_contact: Num = doc("", default=None)
    gap_control_sampling: Num = doc("", default=None)
    gap_residual: Num = doc("", default=None)
    gap_control_sampling_alone: Num = doc("", default=None)
    converged_period_s: Num = doc("", "s", default=None)
    converged_speed_mps: Num = doc("", "m/s", default=None)
    steps_to_converge: Num = doc("", default=None)
    theta_offset_rad: Num = doc("", "rad", default=None)
    momentum_ratio: Num = doc("", default=None)
    head_start_s: Num = doc("", "s", default=None)
    zeta_gain_transient_per_step: Num = doc("", default=None)
    zeta_gain_ratio_per_step: Num = doc("", default=None)
    zeta_gain_old_foot_per_step: Num = doc("", default=None)
    zeta_gain_sampling_per_step: Num = doc("", default=None)
    zeta_gain_stance_per_step: Num = doc("", default=None)
    analytic_walked: bool | None = doc("", default=None)
    analytic_steps_completed: Num = doc("", default=None)
    analytic_failure: str | None = doc("", default=None)
    # ladder
    pinned_stance_gap: Num = doc("", default=None)
    pinned_zeta_gain: Num = doc("", default=None)
    contact_stance_gap: Num = doc("", default=None)
    contact_zeta_gain: Num = doc("", default=None)
    footstrike_theta_offset_rad: Num = doc("", "rad", default=None)
    footstrike_momentum_ratio: Num = doc("", default=None)
    footstrike_zeta_gain: Num = doc("", default=None)
    footstrike_velocity_error: Num = doc("", default=None)
    # ablation
    base_gap: Num = doc("", default=None)
    base_gap_uncertainty: Num = doc("", default=None)
    base_converged: bool | None = doc("", default=None)
    control_every_step_gap: Num = doc("", default=None)
    control_every_step_effect: Num = doc("", default=None)
    control_every_step_effect_uncertainty: Num = doc("", default=None)
    control_every_step_converged: bool | None = doc("", default=None)
    small_foot_gap: Num = doc("", default=None)
    small_foot_effect: Num = doc("", default=None)
    small_foot_effect_uncertainty: Num = doc("", default=None)
    small_foot_converged: bool | None = doc("", default=None)
    rigid_impact_gap: Num = doc("", default=None)
    rigid_impact_effect: Num = doc("", default=None)
    rigid_impact_effect_uncertainty: Num = doc("", default=None)
    rigid_impact_converged: bool | None = doc("", default=None)
    fine_timestep_gap: Num = doc("", default=None)
    fine_timestep_effect: Num = doc("", default=None)
    fine_timestep_effect_uncertainty: Num = doc("", default=None)
    fine_timestep_converged: bool | None = doc("", default=None)
    law_through_footstrike_gap: Num = doc("", default=None)
    law_through_footstrike_effect: Num = doc("", default=None)
    law_through_footstrike_effect_uncertainty: Num = doc("", default=None)
    law_through_footstrike_converged: bool | None = doc("", default=None)
    ideal_gap: Num = doc("", default=None)
    ideal_effect: Num = doc("", default=None)
    ideal_effect_uncertainty: Num = doc("", default=None)
    ideal_converged: bool | None = doc("", default=None)
    rigid_limit: Num = doc("", default=None)
    rigid_limit_uncertainty: Num = doc("", default=None)
    sum_of_single_effects: Num = doc("", default=None)
    interaction: Num = doc("", default=None)
    all_converged: bool | None = doc("", default=None)
    shapley_control_every_step: Num = doc("", default=None)
    shapley_small_foot: Num = doc("", default=None)
    shapley_rigid_impact: Num = doc("", default=None)
    shapley_fine_timestep: Num = doc("", default=None)
    shapley_law_through_footstrike: Num = doc("", default=None)
    ablation_walks: Num = doc("", default=None)
    ablation_wall_s: Num = doc("", "s", default=None)
    # poincare
    settle_steps_completed: Num = doc("", default=None)
    settle_failure: str | None = doc("", default=None)
    dominant_eigenvalue_settling_walk: Num = doc("", default=None)
    start_from: str | None = doc("", default=None)
    fixed_point_residual: Num = doc("", default=None)
    eig1_abs: Num = doc("", default=None)
    eig1_spread: Num = doc("", default=None)
    eig2_abs: Num = doc("", default=None)
    eig2_spread: Num = doc("", default=None)
    eig3_abs: Num = doc("", default=None)
    eig3_spread: Num = doc("", default=None)
    eig4_abs: Num = doc("", default=None)
    eig4_spread: Num = doc("", default=None)
    eig5_abs: Num = doc("", default=None)
    eig5_spread: Num = doc("", default=None)
    eig1: str | None = doc("", default=None)
    fixed_point_z: str | None = doc("", default=None)
    fixed_point_offset_from_analytic: Num = doc("", default=None)
    analytic_eig1_abs: Num = doc("", default=None)
    analytic_eig2_abs: Num = doc("", default=None)
    analytic_eig3_abs: Num = doc("", default=None)
    analytic_eig4_abs: Num = doc("", default=None)
    analytic_eig5_abs: Num = doc("", default=None)

    @property
    def point(self) -> int:
        """The point's number (``point_id``; every stored row has one, -1 for a row without)."""
        return int(self.point_id) if self.point_id is not None else -1

    @classmethod
    def from_cells(cls, cells: Mapping[str, str | None], where: str = "") -> SweepRow:
        """A stored row (cells as text) read by its fields' types.

        Args:
          cells: column -> cell text ("" or None: empty).
          where: the row, for the messages ("results.sqlite: point 3: ").
        Raises:
          RecordError: a column this record does not have, or a cell that does not fit its type.
        """
        kinds = _kinds()
        out: dict[str, Any] = {}
        for name, text in cells.items():
            if name not in kinds:
                raise RecordError(f"{where}{name}: a column SweepRow does not have (records/sweep.py)")
            out[name] = _cell(kinds[name], text, f"{where}{name}")
        key = out.get("key")
        if isinstance(key, str):
            try:
                values = json.loads(key)
            except ValueError:
                raise RecordError(f"{where}key: not JSON ({key[:40]!r})") from None
            if not isinstance(values, dict):
                raise RecordError(f"{where}key: expected a JSON object of the point's settings")
            out["values"] = values
        return cls(**out)


@cache
def _kinds() -> dict[str, str]:
    """Each column's cell type ("num", "flag" or "text"), from ``SweepRow``'s type hints."""
    hints = SweepRow.hints()
    return {f.name: _kind(hints[f.name]) for f in fields(SweepRow) if f.name != "values"}


def _kind(tp: Any) -> str:
    """The cell type of a field: "num", "flag" or "text"."""
    names = {getattr(a, "__name__", str(a)) for a in getattr(tp, "__args__", (tp,))}
    return "flag" if "bool" in names else "text" if "str" in names else "num"


def _cell(kind: str, text: str | None, where: str) -> Any:
    """One cell read as its kind; an empty cell is None."""
    if text is None or text == "":
        return None
    if kind == "text":
        return text
    if kind == "flag":
        if text in ("true", "false"):
            return text == "true"
        raise RecordError(f"{where}: expected true or false, got {text[:40]!r}")
    try:
        return float(text)
    except ValueError:
        raise RecordError(f"{where}: expected a number, got {text[:40]!r}") from None
