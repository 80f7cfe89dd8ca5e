"""A described robot's run figures and video (``product.run.robot_pipeline``), for any number of
links: every coordinate and every motor gets its panel.

* robot_phase_portrait.png: the phase variable's (theta, dtheta) on the zero dynamics' periodic
  orbit, the analytic closed loop's steps and MuJoCo's;
* robot_joints.png: every coordinate against the phase s on the orbit (Phi(theta)), and MuJoCo's
  steps over it;
* robot_torques.png: every motor's torque against s on the orbit, the analytic walk's and
  MuJoCo's, with the description's limits;
* robot_footstrikes.png: each footstrike's velocity error against the impact map with the
  tolerance, and each step's period against the orbit's with the converged value's band;
* robot_budget.png: the zero dynamics' energy E at each footstrike's four states (the engine's
  pre-impact state, its rigid impact, the ideal and the engine at the transient's end) against the
  orbit's zeta+ and the budget's fixed point (``budget_figure``);
(mujoco.mp4, MuJoCo's walk from the tracking camera, is ``render.render_robot_walk``'s.)
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ...engine import registry

__all__ = ["ROBOT_FIGURES", "budget_figure", "transient_mask", "write_all"]

ROBOT_FIGURES = ("robot_phase_portrait.png", "robot_joints.png", "robot_torques.png", "robot_footstrikes.png", "robot_budget.png",
                 "robot_ablation.png")
ORBIT = dict(color="black", lw=2.2, label="periodic orbit (zero dynamics)")


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def transient_mask(mj_walk) -> np.ndarray:
    """Which of MuJoCo's control ticks lie inside a footstrike's transient (from its last
    pre-contact step to its end): there the law sees a velocity the soft impact has only partly
    changed, which the rigid impact map has no time for."""
    t = mj_walk.log["t"]
    inside = np.zeros(len(t), dtype=bool)
    for f in mj_walk.footstrikes:
        inside |= (t >= f.t_pre) & (t <= f.t_end)
    return inside


def _mujoco_steps(model, zd, mj_walk):
    """MuJoCo's control ticks outside the footstrikes' transients, cut into steps (between stance
    switches): [(s, q, dq, tau)], in the stance side's coordinates; and the ticks inside them
    (the same tuple, or None)."""
    if mj_walk is None or not mj_walk.log or len(mj_walk.log["t"]) == 0:
        return [], None
    log = mj_walk.log
    inside = transient_mask(mj_walk)
    stance = log["stance"]
    cuts = np.flatnonzero(np.diff(stance) != 0) + 1
    out = []
    for a, b in zip(np.r_[0, cuts], np.r_[cuts, len(stance)]):
        keep = np.arange(a, b)[~inside[a:b]]
        if len(keep) < 3:
            continue
        out.append((zd.gait.phase(log["theta"][keep]), log["q"][keep], log["dq"][keep], log["tau"][keep]))
    sel = np.flatnonzero(inside)
    transient = (zd.gait.phase(log["theta"][sel]), log["q"][sel], log["dq"][sel], log["tau"][sel]) if len(sel) else None
    return out, transient


def _transient(ax, x, y, lo: float, hi: float) -> None:
    """The ticks inside footstrikes as grey crosses, the axis kept to [lo, hi] (the rest counted)."""
    ax.set_ylim(lo, hi)
    outside = int(np.sum((y < lo) | (y > hi)))
    ax.plot(x, np.clip(y, lo, hi), "x", color="gray", ms=4,
            label="MuJoCo inside a footstrike's transient" + (f" ({outside} off the scale, drawn at its edge)" if outside else ""))


def _grid(plt, panels: int, most_cols: int, width: float):
    """A figure of ``panels`` axes in rows of at most ``most_cols`` (the spare ones hidden)."""
    cols = min(most_cols, panels)
    rows = -(-panels // cols)
    fig, axs = plt.subplots(rows, cols, figsize=(width * cols, 2.9 * rows), squeeze=False)
    flat = [a for row in axs for a in row]
    for ax in flat[panels:]:
        ax.axis("off")
    return fig, flat[:panels]


def _limits(*arrays) -> tuple[float, float]:
    v = np.concatenate([np.ravel(a) for a in arrays])
    lo, hi = float(np.min(v)), float(np.max(v))
    pad = 0.15 * max(hi - lo, 1e-6)
    return lo - pad, hi + pad


def write_all(out_dir: Path, model, zd, orbit, walk, mj_walk, footstrikes_requested: int, tolerance: float) -> list[str]:
    """Write ``ROBOT_FIGURES`` (those with something to show) into ``out_dir``; return their names."""
    plt = _plt()
    robot, gait = model.robot, zd.gait
    names = [c.name for c in robot.coordinates]
    steps, transient = _mujoco_steps(model, zd, mj_walk)
    c = gait.outputs.c
    written = []

    fig, ax = plt.subplots(figsize=(7.5, 5.2))
    ax.plot(gait.theta(orbit.s), orbit.dq @ c, **ORBIT)
    for i, st in enumerate(walk.steps):
        ax.plot(st.q @ c, st.dq @ c, color="tab:green", lw=1.0, alpha=0.8, label="analytic closed loop" if i == 0 else None)
    for i, (_s, q, dq, _tau) in enumerate(steps):
        ax.plot(q @ c, dq @ c, color="tab:red", lw=0.8, alpha=0.35 + 0.6 * (i + 1) / len(steps), label="MuJoCo" if i == 0 else None)
    if transient is not None:
        _transient(ax, transient[1] @ c, transient[2] @ c, *_limits(orbit.dq @ c, *[dq @ c for _s, _q, dq, _t in steps]))
    ax.set_xlabel("phase variable theta [rad]")
    ax.set_ylabel("dtheta/dt [rad/s]")
    ax.set_title(f"{robot.name}: the phase variable's portrait (delta^2 = {zd.delta_zero**2:.3f})")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out_dir / "robot_phase_portrait.png", dpi=110)
    plt.close(fig)
    written.append("robot_phase_portrait.png")

    fig, axs = _grid(plt, len(names), 3, 4.2)
    for j, (name, ax) in enumerate(zip(names, axs)):
        ax.plot(orbit.s, orbit.q[:, j], color="black", lw=2.0, label="orbit")
        for i, (s, q, _dq, _tau) in enumerate(steps):
            ax.plot(s, q[:, j], color="tab:red", lw=0.7, alpha=0.5, label="MuJoCo steps" if i == 0 else None)
        ax.set_title(name, fontsize=10)
        ax.set_xlabel("phase s")
        ax.set_ylabel("[rad]")
        ax.grid(alpha=0.3)
        if j == 0:
            ax.legend(fontsize=7)
    fig.suptitle(f"{robot.name}: every coordinate over the step", fontsize=11)
    fig.tight_layout()
    fig.savefig(out_dir / "robot_joints.png", dpi=100)
    plt.close(fig)
    written.append("robot_joints.png")

    motors = robot.actuated
    fig, axs = _grid(plt, len(motors), 2, 5.2)
    for j, (joint, ax) in enumerate(zip(motors, axs)):
        ax.plot(orbit.s, orbit.torque[:, j], color="black", lw=2.0, label="orbit")
        for i, st in enumerate(walk.steps):
            ax.plot(gait.phase(st.q @ c), st.torque[:, j], color="tab:green", lw=0.8, alpha=0.7,
                    label="analytic closed loop" if i == 0 else None)
        for i, (s, _q, _dq, tau) in enumerate(steps):
            ax.plot(s, tau[:, j], color="tab:red", lw=0.6, alpha=0.4, label="MuJoCo" if i == 0 else None)
        if transient is not None:
            _transient(ax, transient[0], transient[3][:, j], *_limits(orbit.torque[:, j], *[t[:, j] for _s, _q, _d, t in steps],
                                                                       *[st.torque[:, j] for st in walk.steps]))
        if joint.torque_limit is not None and joint.torque_limit < 3 * max(1e-9, float(np.max(np.abs(orbit.torque[:, j])))):
            for sign in (1, -1):
                ax.axhline(sign * joint.torque_limit, color="gray", ls="--", lw=0.8)
        ax.set_title(f"motor role {j + 1}: {joint.name} (stance side's labels)", fontsize=9)
        ax.set_xlabel("phase s")
        ax.set_ylabel("[N m]")
        ax.grid(alpha=0.3)
        if j == 0:
            ax.legend(fontsize=7)
    fig.suptitle(f"{robot.name}: the law's torques (limits dashed where within 3x the orbit's peak)", fontsize=11)
    fig.tight_layout()
    fig.savefig(out_dir / "robot_torques.png", dpi=100)
    plt.close(fig)
    written.append("robot_torques.png")

    if mj_walk is not None and mj_walk.footstrikes:
        from ...hzd.convergence import converged

        fig, (a1, a2) = plt.subplots(1, 2, figsize=(12, 4.2))
        k = [f.index for f in mj_walk.footstrikes]
        a1.plot(k, [100 * f.velocity_error for f in mj_walk.footstrikes], "o-", color="tab:red", label="MuJoCo")
        a1.axhline(100 * tolerance, color="gray", ls="--", label=f"tolerance {100 * tolerance:g} %")
        from matplotlib.ticker import MaxNLocator

        a1.xaxis.set_major_locator(MaxNLocator(integer=True))
        a2.xaxis.set_major_locator(MaxNLocator(integer=True))
        a1.set_xlabel("footstrike")
        a1.set_ylabel("velocity error against the impact map [%]")
        a1.set_ylim(bottom=0)
        a1.set_title(f"{len(k)} of {footstrikes_requested} footstrikes")
        a1.grid(alpha=0.3)
        a1.legend(fontsize=8)
        periods = list(mj_walk.periods_s)
        a2.axhline(1e3 * zd.period_s, **{**ORBIT, "label": f"orbit {1e3 * zd.period_s:.2f} ms"})
        if periods:
            a2.plot(range(1, len(periods) + 1), [1e3 * p for p in periods], "o-", color="tab:red", label="MuJoCo step")
        if len(periods) >= 3:
            cv = converged(periods, rate=zd.delta_zero**2)
            v, u = 1e3 * cv["value"], 1e3 * cv["uncertainty"]
            known = bool(np.isfinite(u))
            if known:
                a2.axhspan(v - u, v + u, color="tab:red", alpha=0.15)
            a2.axhline(v, color="tab:red", ls=":", label=f"converged {v:.2f} ± {f'{u:.2g}' if known else 'n/a (too few steps)'} ms "
                       f"({100 * (cv['value'] / zd.period_s - 1):+.2f} %)")
        a2.set_xlabel("step (between footstrikes k and k + 1)")
        a2.set_ylabel("period [ms]")
        a2.grid(alpha=0.3)
        a2.legend(fontsize=8)
        fig.suptitle(f"{robot.name} on {registry.get(mj_walk.engine).label} {mj_walk.engine_version}: footstrikes against the rigid impact map, periods against the orbit",
                     fontsize=10)
        fig.tight_layout()
        fig.savefig(out_dir / "robot_footstrikes.png", dpi=100)
        plt.close(fig)
        written.append("robot_footstrikes.png")
    return written


def budget_figure(budget: dict, label: str, path: Path) -> Path | None:
    """robot_budget.png from metrics.json's ``budget`` section (module docstring); None when
    the walk has no footstrikes to show."""
    n = len(budget.get("e_pre") or [])
    if n == 0:
        return None
    plt = _plt()
    k = np.arange(1, n + 1)
    fig, (ax, bx) = plt.subplots(1, 2, figsize=(11.5, 4.4), gridspec_kw={"width_ratios": [3, 2]})
    series = (("e_pre", "pre-impact (engine)", "tab:blue", "o"), ("e_plus_rigid", "its rigid impact", "tab:gray", "s"),
              ("e_end_ideal", "transient's end, ideal", "tab:green", "^"), ("e_end", "transient's end, engine", "tab:red", "v"))
    for key, text, color, marker in series:
        ax.plot(k, budget[key], marker=marker, ms=4, lw=1.0, color=color, label=text)
    ax.axhline(budget["zeta_plus"], color="black", lw=1.5, label="the orbit's E (zeta+)")
    if budget.get("available"):
        ax.axhline(budget["fixed_point_energy"], color="tab:red", ls="--", lw=1.0, label="the gains' fixed point (transient's end)")
        ax.axvspan(n - budget["steps_used"] + 0.5, n + 0.5, color="tab:orange", alpha=0.08, label="converged half (the gains' mean)")
    ax.xaxis.get_major_locator().set_params(integer=True)
    ax.set_xlabel("footstrike")
    ax.set_ylabel("E = sigma^2/2 + V_zero(theta) [kg^2 m^4/s^2]")
    ax.set_title(f"{label}: the zero dynamics' energy at each footstrike")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    if budget.get("available"):
        names = ["map", "carry", "footstrike", "stance"]
        vals = [100 * budget["alone"][g] for g in names] + [100 * budget["interaction"], 100 * budget["head_start_gap"]]
        labels = names + ["interaction", "head start"]
        bx.barh(labels[::-1], vals[::-1], color=["tab:purple", "tab:olive", "tab:red", "tab:green", "tab:gray", "tab:blue"][::-1])
        pred, meas = 100 * budget["period_gap_predicted"], 100 * budget["period_gap_measured"]
        bx.axvline(pred, color="black", ls="--", lw=1.0, label=f"predicted {pred:+.3f} %")
        bx.axvline(meas, color="tab:red", lw=1.5, label=f"measured {meas:+.3f} %")
        bx.set_xlabel("period gap each predicts alone [points]")
        bx.set_title("energy-equivalents (not causes: see the ablation ladder)", fontsize=9)
        bx.grid(alpha=0.3, axis="x")
        bx.legend(fontsize=7, loc="lower right")
    else:
        bx.axis("off")
        bx.text(0.5, 0.5, f"no budget: {budget.get('reason')}", ha="center", va="center", wrap=True)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path
