"""The MuJoCo walk's figures, step by step against the time since each footstrike (so that steps
of a different period stay in phase), over the analytic walk's converged step."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from . import plots

__all__ = ["MUJOCO_FIGURES", "analytic_step", "mujoco_figures", "skip_reason"]


MUJOCO_FIGURES = ("phase_portrait_q1_mujoco.png", "joints_and_torques_mujoco.png", "converged_step.png",
                  "penetration_and_hip.png", "ground_force_mujoco.png")
"""The figures of the MuJoCo walk (none, and one line in the report instead, when it fell before its first step)."""


def analytic_step(analytic, params) -> dict | None:
    """The analytic walk's last complete step (its converged step), against the time since its impact."""
    done = [st for st in analytic.steps if st.q_minus is not None]
    if not done:
        return None
    k = done[-1].index
    sel = analytic.step_index == k
    hip = analytic.stance_foot_world[sel, 1] + params.r * np.cos(analytic.q[sel, 0])
    return {"t": analytic.t[sel] - analytic.t[sel][0], "q": analytic.q[sel], "torque": analytic.motor_torque[sel],
            "force": analytic.ground_force[sel], "hip": hip, "label": f"analytic step {k}"}


def skip_reason(log, strikes, zd, result) -> str | None:
    """Why a walk gets no figures (it fell before its first footstrike: the report shows this
    line instead), or None."""
    t = log["t"]
    if not strikes and (len(t) < 2 or t[-1] < 0.25 * zd.period_s):
        return (f"No figures of the MuJoCo walk: it fell after {1e3 * float(t[-1]) if len(t) else 0.0:.0f} ms, before its first "
                f"footstrike ({result.fall_reason}).")
    return None


def mujoco_figures(log, strikes, q_seed, dq_seed, idx, analytic, zd, params, mu, out_dir: Path) -> None:
    """The MuJoCo walk's figures: step by step against the time since each footstrike, over the
    analytic walk's converged step, so that steps of a different period stay in phase."""
    t = log["t"]
    stance = log["stance"]
    motor = np.column_stack([np.where(stance == 0, log["ctrl"][:, 0], log["ctrl"][:, 1]), np.where(stance == 0, log["ctrl"][:, 1], log["ctrl"][:, 0])])
    force = np.where((stance == 0)[:, None], log["force_a"], log["force_b"])
    pen = np.where(stance == 0, log["pen_a"], log["pen_b"])
    hip_z = log["qpos"][:, idx.qpos[1]] + idx.hip_offset[1]
    starts = [0.0] + [s.t_contact for s in strikes]
    ends = [s.t_contact for s in strikes] + [float(t[-1]) + 1.0]
    steps, segments = [], []
    for k, (a, b) in enumerate(zip(starts, ends)):
        sel = (t >= a) & (t < b)
        if np.count_nonzero(sel) >= 3:
            steps.append({"index": k + 1, "t": t[sel] - a, "q": q_seed[sel], "torque": motor[sel], "force": force[sel],
                          "pen": pen[sel], "hip": hip_z[sel]})
        stance_only = sel & (t > (strikes[k - 1].t_transient_end if k > 0 else -1.0))  # without the footstrike transient
        if np.count_nonzero(stance_only) >= 2:
            segments.append((q_seed[stance_only, 0], dq_seed[stance_only, 0]))
    ref = analytic_step(analytic, params)
    plots.phase_portrait(analytic.t, analytic.q, analytic.dq, analytic.step_index, zd, out_dir / "phase_portrait_q1_mujoco.png",
                         others=[("MuJoCo (line breaks: footstrikes)", segments)])
    plots.step_overlay(steps, ref, out_dir / "joints_and_torques_mujoco.png",
                       f"MuJoCo, all {len(steps)} steps (colour: step), over the analytic walk's converged step (black dashed)")
    if steps:
        last = steps[-2] if len(steps) >= 2 else steps[0]  # the last complete step (the final one is cut by the walk's end)
        gap = (last["t"][-1] / ref["t"][-1] - 1.0) * 100 if ref is not None and len(steps) >= 2 and ref["t"][-1] > 0 else None
        gap = plots.finite_value(gap)  # no NaN in a title
        plots.step_overlay([last], ref, out_dir / "converged_step.png",
                           f"The converged step: MuJoCo step {last['index']} (blue) over the analytic walk's converged step (black dashed)"
                           + (f"; duration {gap:+.2f} % against the analytic step" if gap is not None else ""), colour_by_step=False)
    plots.penetration_and_hip(steps, ref, out_dir / "penetration_and_hip.png")
    in_strike = np.zeros(len(t), bool)
    for s in strikes:
        in_strike |= (t >= s.t_contact - 1e-9) & (t <= (s.t_transient_end or s.t_contact) + 2e-3)
    overlay = None
    if ref is not None:  # the analytic converged step laid at every MuJoCo footstrike, so it stays in phase
        pieces_t, pieces_f = [], []
        for a, b in zip(starts, ends):
            keep = ref["t"] < b - a
            pieces_t += [a + ref["t"][keep], [np.nan]]
            pieces_f += [ref["force"][keep], [[np.nan, np.nan]]]
        overlay = {"t": np.concatenate(pieces_t), "force": np.concatenate(pieces_f), "label": "analytic step"}
    plots.ground_force(t, force, mu, out_dir / "ground_force_mujoco.png",
                       title="MuJoCo stance-foot contact force (dashed: the analytic converged step, from each footstrike)",
                       overlay=overlay, clip=in_strike)
