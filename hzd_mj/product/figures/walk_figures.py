"""The MuJoCo walk's figures, step by step against the time since each footstrike (so that steps
of a different period stay in phase), over the analytic walk's converged step."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ...engine.registry import MUJOCO, Engine
from . import plots

__all__ = ["EDGE_RUN_TICKS", "MUJOCO_FIGURES", "analytic_step", "contact_dropouts", "dropout_note", "mujoco_figures", "skip_reason", "steps_title"]


MUJOCO_FIGURES = ("phase_portrait_q1_mujoco.png", "joints_and_torques_mujoco.png", "converged_step.png",
                  "penetration_and_hip.png", "ground_force_mujoco.png")
"""The figures of the MuJoCo walk (none, and one line in the report instead, when it fell before its first step)."""


def analytic_step(analytic, params) -> dict | None:
    """The analytic walk's last complete step (its converged step), against the time since its impact.

    Args:
      analytic: the analytic full-order walk (``HybridResult``).
      params: the biped (the leg length r [m], for the hip height).
    Returns:
      ``step_overlay``'s reference: t (n,) [s since the impact], q (n, 3) [rad], torque (n, 2)
      [N m], force (n, 2) [N], hip (n,) [m] and label; None when no step finished.
    """
    done = [st for st in analytic.steps if st.q_minus is not None]
    if not done:
        return None
    k = done[-1].index
    sel = analytic.step_index == k
    hip = analytic.stance_foot_world[sel, 1] + params.r * np.cos(analytic.q[sel, 0])
    return {"t": analytic.t[sel] - analytic.t[sel][0], "q": analytic.q[sel], "torque": analytic.motor_torque[sel],
            "force": analytic.ground_force[sel], "hip": hip, "label": f"analytic step {k}"}


def skip_reason(log, strikes, zd, result, *, engine: Engine = MUJOCO) -> str | None:
    """Why a walk gets no figures (it fell before its first footstrike: the report shows this
    line instead), or None.

    Args:
      log: the walk's tick log (``t`` (n,) [s]).
      strikes: its finished footstrikes.
      zd: the zero dynamics (``period_s`` [s]: a walk shorter than a quarter of it without a
        footstrike gets none).
      result: the walk (``fall_reason``).
    """
    t = log["t"]
    if not strikes and (len(t) < 2 or t[-1] < 0.25 * zd.period_s):
        return (f"No figures of the {engine.label} walk: it fell after {1e3 * float(t[-1]) if len(t) else 0.0:.0f} ms, before its first "
                f"footstrike ({result.fall_reason}).")
    return None


EDGE_RUN_TICKS = 2
"""A run of at most this many stance ticks at 0 N that ends on a loaded tick (or at the step's end)
is the foot at the edge of contact; a longer run is the foot off the ground (a fall, a bounce)."""


def contact_dropouts(steps: list[dict]) -> list[tuple[int, np.ndarray, np.ndarray]]:
    """(step index, edge, off) for each step with stance samples (after plots.SETTLE_S) at zero
    normal force: their times since its footstrike [s], split into those at the edge of contact
    (short runs, EDGE_RUN_TICKS) and those off the ground (longer runs)."""
    out = []
    for st in steps:
        fn = st["force"][:, 1]
        with np.errstate(invalid="ignore"):
            zero = np.flatnonzero((st["t"] > plots.SETTLE_S) & (fn <= 0.0))
            loaded = fn > 0.0
        if not len(zero):
            continue
        edge = np.zeros(len(fn), bool)
        for run in np.split(zero, np.flatnonzero(np.diff(zero) > 1) + 1):
            if len(run) <= EDGE_RUN_TICKS and (run[-1] + 1 == len(fn) or loaded[run[-1] + 1]):
                edge[run] = True
        out.append((st["index"], st["t"][zero[edge[zero]]], st["t"][zero[~edge[zero]]]))
    return out


def _where(drops: list[tuple[int, np.ndarray]]) -> str:
    """'step 1: 13 ticks, 0.18-0.74 s into it; steps 5, 8: one tick each, 0.68-0.70 s into them'."""
    many = [(k, t) for k, t in drops if len(t) > 1]
    once = [(k, t) for k, t in drops if len(t) == 1]
    where = [f"step {k}: {len(t)} ticks, {t.min():.2f}-{t.max():.2f} s into it" for k, t in many]
    if len(once) == 1:
        where.append(f"step {once[0][0]}: one tick, {once[0][1][0]:.2f} s into it")
    elif once:
        t1 = np.concatenate([t for _, t in once])
        where.append(f"steps {', '.join(str(k) for k, _ in once)}: one tick each, {t1.min():.2f}-{t1.max():.2f} s into them")
    return "; ".join(where)


def dropout_note(drops: list[tuple[int, np.ndarray, np.ndarray]]) -> str | None:
    """Why a stance foot's normal force is 0 N at some ticks (docs/validation.md section 4 for the
    edge of contact), with where it is; None when it never is."""
    edge = [(k, e) for k, e, _ in drops if len(e)]
    off = [(k, o) for k, _, o in drops if len(o)]
    parts = []
    if edge:
        n = sum(len(t) for _, t in edge)
        cases = (["all through step 1, which starts on the analytic fixed point exactly on the ground"] if edge[0][0] == 1 else []) + \
            (["in a later stance once its footstrike's penetration has recovered"] if any(k > 1 for k, _ in edge) else [])
        parts.append(f"Fn = 0 at {n} stance tick{'s' if n > 1 else ''} ({_where(edge)}): the foot is out of contact there. MuJoCo's "
                     "contact leaves out the rolling foot's centripetal acceleration (dJ/dt) v, so a loaded foot with no impact "
                     f"penetration left hovers at the edge of contact, nanometres deep (docs/validation.md section 4): {', and '.join(cases)}. "
                     "Elsewhere the footstrike's penetration keeps the contact closed.")
    if off:
        n = sum(len(t) for _, t in off)
        parts.append(f"Fn = 0 for {n} tick{'s' if n > 1 else ''} in longer runs ({_where(off)}): the stance foot is off the ground "
                     "there (lifting or bouncing, as in a fall), not at the edge of contact.")
    return " ".join(parts) or None


def steps_title(steps: list[dict], strikes: list, ref: dict | None, *, engine: Engine = MUJOCO) -> str:
    """The per-step figure's title: how many steps and footstrikes, and which step the walk's end cuts.

    Args:
      steps: ``step_overlay``'s steps (index, t [s since the footstrike]).
      strikes: the walk's finished footstrikes.
      ref: the analytic step (``analytic_step``), or None.
    """
    if not steps:
        return f"{engine.label}: no step"
    first, last = steps[0]["index"], steps[-1]["index"]
    span = f"step {first}" if first == last else f"steps {first}-{last}"
    text = f"{engine.label}, {span} (colour: step): step 1 from the analytic fixed point"
    if strikes:
        text += f", one more after each of the {len(strikes)} footstrikes"
    cut = steps[-1]["t"][-1]
    if len(steps) > 1 and ref is not None and ref["t"][-1] > 0 and cut < 0.9 * ref["t"][-1]:
        text += f" (step {last} cut {1e3 * cut:.0f} ms after its footstrike by the walk's end)"
    return text + ", over the analytic walk's converged step (black dashed)"


def mujoco_figures(log, strikes, q_seed, dq_seed, idx, analytic, zd, params, mu, out_dir: Path, *, engine: Engine = MUJOCO) -> None:
    """The MuJoCo walk's figures: step by step against the time since each footstrike, over the
    analytic walk's converged step, so that steps of a different period stay in phase. ``mu``: the
    friction coefficient of the model walked (the foot on the floor, as MuJoCo mixes them).

    Args:
      log: the walk's tick log: t (n,) [s], stance (n,) (0 or 1: leg a or b), ctrl (n, 2) [N m],
        force_a, force_b (n, 2) [N], pen_a, pen_b (n,) [m], qpos (n, nq).
      strikes: its finished ``FootStrike`` records.
      q_seed: (n, 3) [rad] the tick log's configurations in seed coordinates.
      dq_seed: (n, 3) [rad/s] their velocities.
      idx: the model's ``Indices``.
      analytic: the analytic full-order walk (``HybridResult``).
      zd: the zero dynamics.
      params: the biped.
      mu: the friction coefficient.
      out_dir: the folder the MUJOCO_FIGURES are written into.
    """
    t = log["t"]
    stance = log["stance"]
    motor = np.column_stack([np.where(stance == 0, log["ctrl"][:, 0], log["ctrl"][:, 1]), np.where(stance == 0, log["ctrl"][:, 1], log["ctrl"][:, 0])])
    force = np.where((stance == 0)[:, None], log["force_a"], log["force_b"])
    pen = np.where(stance == 0, log["pen_a"], log["pen_b"])
    hip_z = log["qpos"][:, idx.qpos[1]] + idx.hip_offset[1]
    starts = [0.0] + [s.t_contact for s in strikes]
    ends = [s.t_contact for s in strikes] + [float(t[-1]) + 1.0]
    steps, segments = [], []
    zero_force = np.zeros(len(t), bool)
    for k, (a, b) in enumerate(zip(starts, ends)):
        sel = (t >= a) & (t < b)
        if np.count_nonzero(sel) >= 3:
            steps.append({"index": k + 1, "t": t[sel] - a, "q": q_seed[sel], "torque": motor[sel], "force": force[sel],
                          "pen": pen[sel], "hip": hip_z[sel]})
        with np.errstate(invalid="ignore"):
            zero_force |= sel & (t - a > plots.SETTLE_S) & (force[:, 1] <= 0.0)
        stance_only = sel & (t > (strikes[k - 1].t_transient_end if k > 0 else -1.0))  # without the footstrike transient
        if np.count_nonzero(stance_only) >= 2:
            segments.append((q_seed[stance_only, 0], dq_seed[stance_only, 0], k + 1))
    if steps and steps[0]["index"] == 1 and len(steps) > 1:
        steps[0]["label"] = "step 1: from the analytic fixed point, no footstrike"
    ref = analytic_step(analytic, params)
    note = dropout_note(contact_dropouts(steps))
    plots.phase_portrait(analytic.t, analytic.q, analytic.dq, analytic.step_index, zd, out_dir / "phase_portrait_q1_mujoco.png",
                         others=[(f"{engine.label} (colour: step; line breaks: footstrikes)", segments)], engine=engine)
    plots.step_overlay(steps, ref, out_dir / "joints_and_torques_mujoco.png", steps_title(steps, strikes, ref, engine=engine),
                       note=note, engine=engine)
    if steps:
        last = steps[-2] if len(steps) >= 2 else steps[0]  # the last complete step (the final one is cut by the walk's end)
        gap = (last["t"][-1] / ref["t"][-1] - 1.0) * 100 if ref is not None and len(steps) >= 2 and ref["t"][-1] > 0 else None
        gap = plots.finite_value(gap)  # no NaN in a title
        plots.step_overlay([last], ref, out_dir / "converged_step.png",
                           f"The last complete step: {engine.label} step {last['index']} (blue) over the analytic walk's converged step (black dashed)"
                           + (f"; duration {gap:+.2f} % against the analytic step" if gap is not None else ""), colour_by_step=False,
                           note=dropout_note(contact_dropouts([last])), engine=engine)
    plots.penetration_and_hip(steps, ref, out_dir / "penetration_and_hip.png", engine=engine)
    in_strike = np.zeros(len(t), bool)
    for s in strikes:
        in_strike |= (t >= s.t_contact - 1e-9) & (t <= (s.t_transient_end or s.t_contact) + 2e-3)
    overlay = None
    if ref is not None and len(t):  # the analytic converged step laid at every MuJoCo footstrike, so it stays in phase
        pieces_t, pieces_f = [], []
        for a, b in zip(starts, ends):
            keep = (ref["t"] < b - a) & (ref["t"] <= float(t[-1]) - a)  # to the next footstrike, never past the walk's last sample
            pieces_t += [a + ref["t"][keep], [np.nan]]
            pieces_f += [ref["force"][keep], [[np.nan, np.nan]]]
        overlay = {"t": np.concatenate(pieces_t), "force": np.concatenate(pieces_f), "label": "analytic step"}
    plots.ground_force(t, force, mu, out_dir / "ground_force_mujoco.png",
                       title=f"{engine.label} stance-foot contact force (dashed: the analytic converged step, from each footstrike)",
                       overlay=overlay, clip=in_strike, mu_label="the friction of the model walked", zero_force=zero_force & ~in_strike,
                       note=note)
