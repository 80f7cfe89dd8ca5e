"""Figures of a run (PNG, SI units on every axis). Pure functions: data in, file out."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from ..hzd import zero_dynamics

__all__ = [
    "BUDGET_LABELS", "DPI", "gait_budget", "MAX_POINTS", "STEP_COLORS", "foot_height_and_drop", "ground_force", "impact_comparison",
    "impact_forces", "joints_and_torques", "penetration_and_hip", "phase_portrait", "poincare", "save_figure",
    "zero_dynamics_cycle",
]

DPI = 110
STEP_COLORS = plt.cm.viridis


MAX_POINTS = 2500
"""Points per plotted line: time series are thinned to this (figures stay readable; saving
a 20-step log point by point costs seconds)."""


def _thin(n: int) -> slice:
    return slice(None, None, max(1, n // MAX_POINTS))


def save_figure(fig, path: Path) -> Path:
    fig.tight_layout()
    fig.savefig(path, dpi=DPI)
    plt.close(fig)
    return path


def zero_dynamics_cycle(zd: zero_dynamics.ZeroDynamics, path: Path) -> Path:
    """The zero-dynamics limit cycle (theta, dtheta) with its impact jump, and V_zero(theta)."""
    gait = zd.gait
    s = np.linspace(0.0, 1.0, 400)
    theta = gait.theta(s)
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(10, 4))
    if zd.fixed_point_exists:
        dth = zd.dtheta(s)
        ax1.plot(theta, dth, lw=2, label="periodic orbit (swing phase)")
        ax1.plot([gait.theta_minus, gait.theta_plus], [zd.dtheta_minus, zd.dtheta_plus], "r--", lw=1.5, label="impact")
        for scale in (0.8, 1.2):  # neighbouring solutions converging to the cycle
            zeta_minus = zd.zeta_minus * scale**2
            zeta = zd.delta_zero**2 * zeta_minus - zd.V(s)
            ok = zeta > 0
            inert = zero_dynamics.inertia(gait, theta, zd.params)
            d = np.sign(gait.delta_theta) * np.sqrt(np.where(ok, 2 * zeta, np.nan)) / np.abs(inert)
            ax1.plot(theta, d, color="0.6", lw=1, label=f"one step from dtheta- x {scale:g}")
        ax1.set_title(f"Zero-dynamics limit cycle (delta_zero^2 = {zd.poincare_eigenvalue:.3f})")
    else:
        ax1.text(0.5, 0.5, "no periodic orbit", ha="center", va="center", transform=ax1.transAxes)
        ax1.set_title("Zero dynamics")
    ax1.set_xlabel("theta = q1 [rad]")
    ax1.set_ylabel("dtheta/dt [rad/s]")
    ax1.legend(fontsize=8)
    ax1.grid(alpha=0.3)
    ax2.plot(theta, zd.V(s), lw=2)
    ax2.axhline(zd.K, color="r", ls=":", label=f"K = max V_zero = {zd.K:.1f}")
    ax2.set_xlabel("theta = q1 [rad]")
    ax2.set_ylabel("V_zero [kg^2 m^4 / s^2]")
    ax2.set_title("Zero-dynamics potential")
    ax2.legend(fontsize=8)
    ax2.grid(alpha=0.3)
    return save_figure(fig, path)


def phase_portrait(t, q, dq, step_index, zd, path: Path, others=()) -> Path:
    """q1 vs dq1 of the full-order run, step by step, over the zero-dynamics orbit.

    ``others``: extra (label, q1, dq1) curves (the MuJoCo walk).
    """
    fig, ax = plt.subplots(figsize=(6.5, 5))
    if zd.fixed_point_exists:
        s = np.linspace(0, 1, 300)
        ax.plot(zd.gait.theta(s), zd.dtheta(s), "k-", lw=3, alpha=0.3, label="zero-dynamics orbit")
    n = int(step_index.max()) if len(step_index) else 0
    for k in range(1, n + 1):
        sel = np.flatnonzero(step_index == k)
        sel = sel[_thin(len(sel) * n)]
        ax.plot(q[sel, 0], dq[sel, 0], color=STEP_COLORS(k / max(n, 1)), lw=1.2, label="analytic full order" if k == 1 else None)
    for label, q1, dq1 in others:
        th = _thin(len(q1))
        ax.plot(q1[th], dq1[th], lw=1, ls="--", label=label)
    ax.set_xlabel("q1 [rad]")
    ax.set_ylabel("dq1/dt [rad/s]")
    ax.set_title("Phase portrait of the stance-leg angle (colour: step)")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    return save_figure(fig, path)


def joints_and_torques(t, q, motor_torque, step_index, path: Path, overlay=None) -> Path:
    """Joint angles (absolute leg and torso angles) and hip motor torques over time.

    ``overlay``: optional dict with t, q, motor_torque of a second run (drawn dashed).
    """
    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(10, 6.5), sharex=True)
    th = _thin(len(t))
    t, q, motor_torque = t[th], q[th], motor_torque[th]
    step_index = step_index[th] if len(step_index) else step_index
    if overlay is not None:
        ot = _thin(len(overlay["t"]))
        overlay = {**overlay, "t": overlay["t"][ot], "q": overlay["q"][ot], "motor_torque": overlay["motor_torque"][ot]}
    names = ["q1 stance leg (abs)", "q2 swing leg (rel)", "q3 torso (rel)"]
    for i, name in enumerate(names):
        ax1.plot(t, q[:, i], lw=1.2, label=name)
    ax2.plot(t, motor_torque[:, 0], lw=1.2, label="stance hip")
    ax2.plot(t, motor_torque[:, 1], lw=1.2, label="swing hip")
    if overlay is not None:
        for i in range(3):
            ax1.plot(overlay["t"], overlay["q"][:, i], "k--", lw=0.8, label=overlay["label"] if i == 0 else None)
        ax2.plot(overlay["t"], overlay["motor_torque"][:, 0], "k--", lw=0.8, label=overlay["label"])
        ax2.plot(overlay["t"], overlay["motor_torque"][:, 1], "k:", lw=0.8)
    for k in np.flatnonzero(np.diff(step_index)) if len(step_index) else []:
        ax1.axvline(t[k + 1], color="0.8", lw=0.6)
        ax2.axvline(t[k + 1], color="0.8", lw=0.6)
    ax1.set_ylabel("angle [rad]")
    ax1.legend(fontsize=8, ncol=4)
    ax1.grid(alpha=0.3)
    ax1.set_title("Joint angles (seed coordinates; grey lines: impacts)")
    ax2.set_ylabel("hip motor torque [N m]")
    ax2.set_xlabel("time [s]")
    ax2.legend(fontsize=8)
    ax2.grid(alpha=0.3)
    return save_figure(fig, path)


def ground_force(t, force, mu, path: Path, title="Ground reaction force on the stance foot", overlay=None) -> Path:
    """Normal and tangential force with the friction-cone ratio."""
    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(10, 5.5), sharex=True)
    th = _thin(len(t))
    t, force = t[th], force[th]
    if overlay is not None:
        ot = _thin(len(overlay["t"]))
        overlay = {**overlay, "t": overlay["t"][ot], "force": overlay["force"][ot]}
    ax1.plot(t, force[:, 1], label="normal Fn")
    ax1.plot(t, force[:, 0], label="tangential Ft")
    if overlay is not None:
        ax1.plot(overlay["t"], overlay["force"][:, 1], "k--", lw=0.8, label=f"{overlay['label']} Fn")
        ax1.plot(overlay["t"], overlay["force"][:, 0], "k:", lw=0.8, label=f"{overlay['label']} Ft")
    ax1.axhline(0, color="k", lw=0.5)
    ax1.set_ylabel("force [N]")
    ax1.legend(fontsize=8)
    ax1.grid(alpha=0.3)
    ax1.set_title(title)
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = np.where(force[:, 1] > 0, np.abs(force[:, 0]) / force[:, 1], np.nan)
    ax2.plot(t, ratio, label="|Ft| / Fn")
    ax2.axhline(mu, color="r", ls=":", label=f"mu = {mu:g}")
    ax2.set_ylabel("friction ratio [-]")
    ax2.set_xlabel("time [s]")
    ax2.legend(fontsize=8)
    ax2.grid(alpha=0.3)
    return save_figure(fig, path)


def poincare(eigenvalues: np.ndarray, zd_eigenvalue: float, distances: np.ndarray, path: Path) -> Path:
    """Eigenvalues of the full-order Poincaré map on the unit circle, and a perturbation decay."""
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(10, 4.2))
    phi = np.linspace(0, 2 * np.pi, 300)
    ax1.plot(np.cos(phi), np.sin(phi), "k-", lw=0.8)
    ax1.plot(eigenvalues.real, eigenvalues.imag, "o", ms=7, label="full-order map (finite differences)")
    ax1.plot([zd_eigenvalue], [0.0], "x", ms=10, mew=2, color="r", label="zero dynamics delta_zero^2")
    ax1.set_aspect("equal")
    ax1.set_xlim(-1.2, 1.2)
    ax1.set_ylim(-1.2, 1.2)
    ax1.set_xlabel("Re")
    ax1.set_ylabel("Im")
    ax1.set_title("Poincaré eigenvalues")
    ax1.legend(fontsize=8, loc="lower left")
    ax1.grid(alpha=0.3)
    k = np.arange(len(distances))
    ax2.semilogy(k, distances, "o-", label="|z_k - z*|")
    if np.isfinite(distances[0]):
        ax2.semilogy(k, distances[0] * zd_eigenvalue**k, "r:", label="delta_zero^2 ^ k")
    ax2.set_xlabel("step k")
    ax2.set_ylabel("distance to the fixed point [rad, rad/s]")
    ax2.set_title("Return to the orbit after a perturbation")
    ax2.legend(fontsize=8)
    ax2.grid(alpha=0.3, which="both")
    return save_figure(fig, path)


def foot_height_and_drop(t, swing_height, stance_world_y, path: Path) -> Path:
    """Swing-foot height and the stance foot's world height over time (the seed's sinking)."""
    fig, ax = plt.subplots(figsize=(10, 3.8))
    th = _thin(len(t))
    t, swing_height, stance_world_y = t[th], swing_height[th], stance_world_y[th]
    ax.plot(t, swing_height * 100, label="swing-foot height above the stance foot")
    ax.plot(t, stance_world_y * 100, label="stance-foot height in the world")
    ax.axhline(0, color="k", lw=0.5)
    ax.set_xlabel("time [s]")
    ax.set_ylabel("height [cm]")
    ax.set_title("Feet heights (a stance foot below 0 is the seed's 'sinking')")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    return save_figure(fig, path)


def impact_forces(strikes: list, impacts: list[dict], params, path: Path) -> Path:
    """Normal contact force of the new stance foot around each footstrike (left) and its running
    impulse against the ideal impulse plus the weight carried since (right)."""
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(11, 4.2))
    n = max(len(strikes), 1)
    for k, (strike, rec) in enumerate(zip(strikes, impacts)):
        fine = strike.fine.arrays()
        t = (fine["t"] - strike.t_contact) * 1e3
        f = fine["force"][:, strike.new_leg, 1]
        color = STEP_COLORS(k / n)
        ax1.plot(t, f, color=color, lw=1, label=f"strike {rec['index']}" if k < 6 else None)
        dt = np.diff(fine["t"], prepend=fine["t"][0])
        ax2.plot(t, np.cumsum(f * dt), color=color, lw=1)
        weight = params.total_mass * params.g
        ideal = rec["impulse_ideal_Ns"][1] + weight * np.clip(fine["t"] - strike.t_pre, 0, None)
        ax2.plot(t, np.where(t >= 0, ideal, np.nan), color=color, lw=1, ls=":")
        if rec.get("impact_duration_s"):
            ax1.axvline(rec["impact_duration_s"] * 1e3, color=color, lw=0.5, ls="--")
    ax1.set_xlabel("time after first contact [ms]")
    ax1.set_ylabel("normal force on the new stance foot [N]")
    ax1.set_title("Contact force around each footstrike (dashed: transient end)")
    ax1.legend(fontsize=7)
    ax1.grid(alpha=0.3)
    ax2.set_xlabel("time after first contact [ms]")
    ax2.set_ylabel("running normal impulse [N s]")
    ax2.set_title("MuJoCo (solid) vs ideal impulse + M g t (dotted, weight only)")
    ax2.grid(alpha=0.3)
    return save_figure(fig, path)


def impact_comparison(impacts: list[dict], path: Path, tolerance: float = 0.01) -> Path:
    """Per footstrike: velocity error (kinetic-energy metric) against both ideal references,
    and the kinetic-energy loss ratio MuJoCo / ideal."""
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(11, 4))
    k = np.array([i["index"] for i in impacts])
    err = np.array([i["velocity_error"] for i in impacts]) * 100
    lcp = np.array([np.nan if i["velocity_error_two_contact"] is None else i["velocity_error_two_contact"] for i in impacts]) * 100
    closed = np.array([np.nan if i["velocity_error_closed_loop"] is None else i["velocity_error_closed_loop"] for i in impacts]) * 100
    ax1.plot(k, err, "o-", label="vs rigid plastic impact map")
    ax1.plot(k, lcp, "x--", label="vs two-contact rigid impact (LCP)")
    ax1.plot(k, closed, "s:", ms=4, label="closed loop (ideal carried by the control law)")
    ax1.axhline(100 * tolerance, color="r", lw=0.8, ls=":", label=f"tolerance {100 * tolerance:g} %")
    ax1.set_xlabel("footstrike")
    ax1.set_ylabel("post-impact velocity error [%]")
    ax1.set_yscale("log")
    ax1.set_title("MuJoCo vs ideal, after the contact transient")
    ax1.legend(fontsize=7)
    ax1.grid(alpha=0.3, which="both")
    ratio = np.array([np.nan if i["energy_loss_ratio"] is None else i["energy_loss_ratio"] for i in impacts])
    ax2.bar(k, ratio, color="tab:orange")
    ax2.axhline(1.0, color="k", lw=0.8)
    ax2.set_xlabel("footstrike")
    ax2.set_ylabel("kinetic energy lost: MuJoCo / ideal")
    ax2.set_title("Energy lost in each footstrike")
    ax2.grid(alpha=0.3)
    return save_figure(fig, path)


def penetration_and_hip(t, pen_stance, hip_z, strikes_t, path: Path, analytic=None) -> Path:
    """Stance-foot penetration (the sinking) and hip height over the MuJoCo walk."""
    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(10, 5.5), sharex=True)
    ax1.semilogy(t, np.maximum(pen_stance, 1e-9) * 1e3, lw=0.8, rasterized=True)
    for ts in strikes_t:
        ax1.axvline(ts, color="0.8", lw=0.6)
    ax1.set_ylabel("stance-foot penetration [mm]")
    ax1.set_title("Sinking of the stance foot into the ground (grey: footstrikes)")
    ax1.grid(alpha=0.3, which="both")
    th = _thin(len(t))
    ax2.plot(t[th], hip_z[th], lw=1, label="MuJoCo")
    if analytic is not None:
        at = _thin(len(analytic[0]))
        ax2.plot(analytic[0][at], analytic[1][at], "k--", lw=0.8, label="analytic")
    ax2.set_ylabel("hip height [m]")
    ax2.set_xlabel("time [s]")
    ax2.legend(fontsize=8)
    ax2.grid(alpha=0.3)
    return save_figure(fig, path)


BUDGET_LABELS = {
    "impact_transient": "soft footstrike:\nhead start",
    "impact_ratio": "soft footstrike:\nmomentum",
    "stance_contact": "stance on\nsoft contact",
    "control_sampling": "control\nsampling (ZOH)",
    "residual": "residual\n(unexplained)",
}


def gait_budget(budget: dict, path: Path) -> Path:
    """The gait-level budget as a waterfall: each contribution to the converged period gap
    [%], from 0 (the HZD orbit) to the measured gap of MuJoCo's limit cycle."""
    contributions = budget["contributions"]
    names = [n for n in BUDGET_LABELS if n in contributions]
    values = [100.0 * contributions[n] for n in names]
    measured = 100.0 * budget["period_gap_measured"]
    unc = 100.0 * (budget.get("period_gap_measured_uncertainty") or 0.0)
    fig, ax = plt.subplots(figsize=(9.5, 4.6))
    level = 0.0
    colors = {True: "#c0392b", False: "#2e86c1"}
    for k, (n, v) in enumerate(zip(names, values)):
        ax.bar(k, v, bottom=level, color="0.6" if n == "residual" else colors[v < 0], width=0.6)
        ax.text(k, level + v + (0.08 if v >= 0 else -0.08), f"{v:+.2f} %", ha="center", va="bottom" if v >= 0 else "top", fontsize=9)
        if k + 1 < len(names):
            ax.plot([k + 0.3, k + 0.7], [level + v, level + v], color="0.4", lw=0.8)
        level += v
    k = len(names)
    ax.bar(k, measured, color="0.15", width=0.6, yerr=unc, capsize=4)
    ax.text(k, measured - 0.08 if measured < 0 else measured + 0.08, f"{measured:+.2f} %", ha="center",
            va="top" if measured < 0 else "bottom", fontsize=9, fontweight="bold")
    ax.axhline(0.0, color="k", lw=0.8)
    ax.set_xticks(range(k + 1))
    ax.set_xticklabels([BUDGET_LABELS[n] for n in names] + ["measured\n(converged)"], fontsize=8)
    ax.set_ylabel("period gap, MuJoCo vs HZD orbit [%]")
    lo = min([0.0, measured - unc] + list(np.cumsum(values)))
    hi = max([0.0, measured + unc] + list(np.cumsum(values)))
    pad = 0.15 * (hi - lo or 1.0)
    ax.set_ylim(lo - pad, hi + pad)
    ax.set_title(f"Why MuJoCo's limit cycle is {abs(measured):.2f} % {'shorter' if measured < 0 else 'longer'}: "
                 f"predicted {100 * budget['period_gap_predicted']:+.2f} %, closes to {100 * budget['closure']:+.2f} points",
                 fontsize=10)
    ax.grid(alpha=0.3, axis="y")
    return save_figure(fig, path)
