"""Figures of a run (PNG, SI units on every axis). Pure functions: data in, file out."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from ..hzd import zero_dynamics

__all__ = [
    "BUDGET_LABELS", "DPI", "gait_budget", "MAX_POINTS", "SETTLE_S", "STEP_COLORS", "STEP_PANELS", "foot_height_and_drop",
    "ground_force", "impact_comparison", "impact_forces", "joints_and_torques", "penetration_and_hip", "phase_portrait", "poincare",
    "finite_value", "save_figure", "set_limits", "step_overlay",
    "zero_dynamics_cycle",
]

DPI = 110
STEP_COLORS = plt.cm.viridis


MAX_POINTS = 2500
"""Points per plotted line: time series are thinned to this (figures stay readable; saving
a 20-step log point by point costs seconds)."""


def _thin(n: int) -> slice:
    return slice(None, None, max(1, n // MAX_POINTS))


def save_figure(fig, path: Path, tight_box: bool = False) -> Path:
    """Save and close a figure (every figure of a run ends here; tests replace it to inspect the
    figure itself). ``tight_box``: crop to what is drawn (figures with legends outside the axes;
    it costs a second draw). A figure made with the constrained layout is saved as it is."""
    if tight_box:
        fig.savefig(path, dpi=DPI, bbox_inches="tight")
    elif fig.get_layout_engine() is not None:
        fig.savefig(path, dpi=DPI)
    else:
        fig.tight_layout()
        fig.savefig(path, dpi=DPI)
    plt.close(fig)
    return path


def finite_value(v) -> float | None:
    """v as a float when it is a finite number, else None (None, NaN, inf, not a number)."""
    if isinstance(v, bool) or not isinstance(v, (int, float, np.integer, np.floating)):
        return None
    v = float(v)
    return v if np.isfinite(v) else None


def set_limits(ax, axis: str, lo, hi) -> bool:
    """ax.set_xlim / set_ylim (``axis`` "x" or "y") when both limits are finite and ordered;
    otherwise the axis keeps its autoscaled limits (matplotlib refuses NaN or inf limits, and
    no NaN may reach a figure). True if the limits were set."""
    lo, hi = finite_value(lo), finite_value(hi)
    if lo is None or hi is None or not lo < hi:
        return False
    (ax.set_xlim if axis == "x" else ax.set_ylim)(lo, hi)
    return True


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


def _step_colorbar(fig, ax, n: int, label: str = "step"):
    """A colorbar of STEP_COLORS over steps 1..n (what 'colour: step' refers to)."""
    sm = plt.cm.ScalarMappable(cmap=STEP_COLORS, norm=plt.Normalize(1, max(n, 2)))
    bar = fig.colorbar(sm, ax=ax, pad=0.02)
    bar.set_label(label)
    if n <= 12:
        bar.set_ticks(range(1, max(n, 2) + 1))
    return bar


def phase_portrait(t, q, dq, step_index, zd, path: Path, others=()) -> Path:
    """q1 vs dq1 of the full-order run, step by step, over the zero-dynamics orbit.

    ``others``: extra (label, segments) curves, each segment a (q1, dq1) pair of arrays drawn as
    its own line (the MuJoCo walk's stances: the line breaks at every footstrike).
    """
    fig, ax = plt.subplots(figsize=(7.2, 5))
    if zd.fixed_point_exists:
        s = np.linspace(0, 1, 300)
        ax.plot(zd.gait.theta(s), zd.dtheta(s), "k-", lw=3, alpha=0.3, label="zero-dynamics orbit")
    n = int(step_index.max()) if len(step_index) else 0
    for k in range(1, n + 1):
        sel = np.flatnonzero(step_index == k)
        sel = sel[_thin(len(sel) * n)]
        ax.plot(q[sel, 0], dq[sel, 0], color=STEP_COLORS((k - 1) / max(n - 1, 1)), lw=1.2)
    if n:
        ax.plot([], [], color=STEP_COLORS(1.0), lw=1.2, label="analytic full order (colour: step; the last on top)")
    for j, (label, segments) in enumerate(others):
        color = f"C{3 + j}"
        total = sum(len(a) for a, _ in segments) or 1
        for i, (q1, dq1) in enumerate(segments):
            th = _thin(total)
            ax.plot(q1[th], dq1[th], lw=1, ls="--", color=color, label=label if i == 0 else None)
    if n:
        _step_colorbar(fig, ax, n, "analytic step")
    ax.set_xlabel("q1 [rad]")
    ax.set_ylabel("dq1/dt [rad/s]")
    ax.set_title("Phase portrait of the stance-leg angle")
    ax.legend(fontsize=8, loc="best")
    ax.grid(alpha=0.3)
    return save_figure(fig, path)


def joints_and_torques(t, q, motor_torque, step_index, path: Path) -> Path:
    """Joint angles (absolute leg and torso angles) and hip motor torques of the analytic walk over
    time (the MuJoCo walk's are drawn step by step: ``step_overlay``)."""
    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(10, 6.5), sharex=True)
    th = _thin(len(t))
    t, q, motor_torque = t[th], q[th], motor_torque[th]
    step_index = step_index[th] if len(step_index) else step_index
    names = ["q1 stance leg (abs)", "q2 swing leg (rel)", "q3 torso (rel)"]
    for i, name in enumerate(names):
        ax1.plot(t, q[:, i], lw=1.2, label=name)
    ax2.plot(t, motor_torque[:, 0], lw=1.2, label="stance hip")
    ax2.plot(t, motor_torque[:, 1], lw=1.2, label="swing hip")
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


def ground_force(t, force, mu, path: Path, title="Ground reaction force on the stance foot", overlay=None, clip=None) -> Path:
    """Normal and tangential force with the friction-cone ratio.

    ``clip``: boolean mask of the samples inside footstrike transients. The force axis is then
    scaled to the stance force outside them, and the footstrike peaks above it are marked at the
    top edge with their range in the title (their heights depend on where the log's samples fall
    within a transient of a few ms).
    """
    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(11, 5.5), sharex=True, layout="constrained")
    peaks = None
    if clip is not None and np.any(~clip) and np.any(clip) and np.any(np.isfinite(force[~clip])):
        stance_f = force[~clip]
        finite = stance_f[np.isfinite(stance_f)]
        normal = stance_f[:, 1][np.isfinite(stance_f[:, 1])]
        hi = 1.3 * max(float(normal.max()) if len(normal) else 1.0, 1.0)
        lo = min(0.0, 1.3 * float(finite.min()))
        with np.errstate(invalid="ignore"):
            above = np.flatnonzero(clip & (force[:, 1] > hi))
        peaks = (t[above], force[above, 1])
    th = _thin(len(t))
    keep = np.zeros(len(t), bool)
    keep[th] = True
    if peaks is not None:
        keep[np.flatnonzero(clip)] = True  # every transient sample, so no peak is thinned away
    t_all, force_all = t, force
    t, force = t_all[keep], force_all[keep]
    ax1.plot(t, force[:, 1], label="normal Fn")
    ax1.plot(t, force[:, 0], label="tangential Ft")
    if overlay is not None:
        ax1.plot(overlay["t"], overlay["force"][:, 1], "k--", lw=0.8, label=f"{overlay['label']} Fn")
        ax1.plot(overlay["t"], overlay["force"][:, 0], "k:", lw=0.8, label=f"{overlay['label']} Ft")
    ax1.axhline(0, color="k", lw=0.5)
    ax1.set_ylabel("force [N]")
    if peaks is not None and set_limits(ax1, "y", lo, hi):
        if len(peaks[0]):
            ax1.plot(peaks[0], np.full(len(peaks[0]), hi), "v", color="tab:red", ms=5, clip_on=False,
                     label=f"footstrike peaks, clipped ({peaks[1].min() / 1e3:.2g}-{peaks[1].max() / 1e3:.3g} kN)")
    ax1.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    ax1.grid(alpha=0.3)
    ax1.set_title(title)
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = np.where(force[:, 1] > 0, np.abs(force[:, 0]) / force[:, 1], np.nan)
    ax2.plot(t, ratio, label="|Ft| / Fn")
    if finite_value(mu) is not None:
        ax2.axhline(mu, color="r", ls=":", label=f"mu = {mu:g}")
    set_limits(ax2, "y", 0, max(1.5 * mu, 0.1) if finite_value(mu) is not None else 1.0)
    ax2.set_ylabel("friction ratio [-]")
    ax2.set_xlabel("time [s]")
    ax2.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    ax2.grid(alpha=0.3)
    return save_figure(fig, path, tight_box=True)


def poincare(eigenvalues: np.ndarray, zd_eigenvalue: float, distances: np.ndarray, path: Path) -> Path:
    """Eigenvalues of the full-order Poincaré map on the unit circle and by magnitude, and a
    perturbation's decay (normalized distance) against delta_zero²^k anchored at the last step."""
    fig, (ax1, ax3, ax2) = plt.subplots(1, 3, figsize=(13, 4.2), gridspec_kw={"width_ratios": [1.05, 0.8, 1.1]})
    phi = np.linspace(0, 2 * np.pi, 300)
    ax1.plot(np.cos(phi), np.sin(phi), "k-", lw=0.8)
    ax1.plot(eigenvalues.real, eigenvalues.imag, "o", ms=7, label="full-order map (finite differences)")
    ax1.plot([zd_eigenvalue], [0.0], "x", ms=10, mew=2, color="r", label="zero dynamics delta_zero²")
    ax1.set_aspect("equal")
    ax1.set_xlim(-1.2, 1.2)
    ax1.set_ylim(-1.2, 1.2)
    ax1.set_xlabel("Re")
    ax1.set_ylabel("Im")
    ax1.set_title("Poincaré eigenvalues")
    ax1.legend(fontsize=7, loc="lower left")
    ax1.grid(alpha=0.3)
    mags = np.sort(np.abs(eigenvalues))[::-1]
    ax3.semilogy(np.arange(1, len(mags) + 1), np.maximum(mags, 1e-16), "o", ms=7)
    ax3.axhline(zd_eigenvalue, color="r", ls=":", label="delta_zero²")
    ax3.axhline(1.0, color="k", lw=0.8, label="|lambda| = 1")
    ax3.set_xticks(np.arange(1, len(mags) + 1))
    ax3.set_xlabel("eigenvalue, by magnitude")
    ax3.set_ylabel("|lambda|")
    ax3.set_title("All eigenvalues (the small ones\nmerge into one dot on the left)")
    ax3.legend(fontsize=7, loc="lower left")
    ax3.grid(alpha=0.3, which="both")
    k = np.arange(len(distances))
    d0 = distances[0] if len(distances) and np.isfinite(distances[0]) and distances[0] > 0 else np.nan
    if np.isfinite(d0):
        ax2.semilogy(k, distances / d0, "o-", label="|z_k - z*| / |z_0 - z*|")
    else:
        ax2.set_yscale("log")
        ax2.text(0.5, 0.5, "n/a: no finite first distance to normalize by", ha="center", va="center", transform=ax2.transAxes)
    finite = np.flatnonzero(np.isfinite(distances) & (distances > 0))
    if finite.size and np.isfinite(d0) and finite_value(zd_eigenvalue) is not None:
        last = finite[-1]
        ax2.semilogy(k, distances[last] / d0 * zd_eigenvalue ** (k - last), "r:", label="delta_zero²^k (through the last step)")
    ax2.set_xlabel("step k")
    ax2.set_ylabel("normalized distance to the fixed point [-]")
    ax2.set_title("Return to the orbit after a perturbation")
    if ax2.get_legend_handles_labels()[0]:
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
    impulse against the ideal impulse plus the weight carried since (right); colour: footstrike."""
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(12, 4.4), layout="constrained")
    norm = plt.Normalize(min((r["index"] for r in impacts), default=1), max((r["index"] for r in impacts), default=2))
    for strike, rec in zip(strikes, impacts):
        fine = strike.fine.arrays()
        t = (fine["t"] - strike.t_contact) * 1e3
        f = fine["force"][:, strike.new_leg, 1]
        color = STEP_COLORS(norm(rec["index"]))
        ax1.plot(t, f, color=color, lw=1)
        dt = np.diff(fine["t"], prepend=fine["t"][0])
        ax2.plot(t, np.cumsum(f * dt), color=color, lw=1)
        weight = params.total_mass * params.g
        ideal_ns = rec.get("impulse_ideal_Ns")
        if isinstance(ideal_ns, (list, tuple, np.ndarray)) and len(ideal_ns) > 1 and finite_value(ideal_ns[1]) is not None:
            ideal = ideal_ns[1] + weight * np.clip(fine["t"] - strike.t_pre, 0, None)
            ax2.plot(t, np.where(t >= 0, ideal, np.nan), color=color, lw=1, ls=":")
        if finite_value(rec.get("impact_duration_s")):
            ax1.axvline(rec["impact_duration_s"] * 1e3, color=color, lw=0.5, ls="--")
    ax1.set_xlabel("time after first contact [ms]")
    ax1.set_ylabel("normal force on the new foot [N]")
    ax1.set_title("Contact force (dashed: end of the transient)")
    ax1.grid(alpha=0.3)
    ax2.set_xlabel("time after first contact [ms]")
    ax2.set_ylabel("running normal impulse [N s]")
    ax2.set_title("Impulse: MuJoCo (solid), ideal + M g t (dotted)")
    ax2.grid(alpha=0.3)
    sm = plt.cm.ScalarMappable(cmap=STEP_COLORS, norm=norm)
    fig.colorbar(sm, ax=[ax1, ax2], pad=0.01, fraction=0.03).set_label("footstrike")
    return save_figure(fig, path)


def impact_comparison(impacts: list[dict], path: Path, tolerance: float = 0.01) -> Path:
    """Per footstrike: velocity error (kinetic-energy metric) against both ideal references and
    in closed loop, and the kinetic-energy loss ratio MuJoCo / ideal as a deviation from 1."""
    from matplotlib.ticker import MaxNLocator

    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(12, 4.6))
    k = np.array([i["index"] for i in impacts])
    def column(key):  # None (not computed) as NaN: matplotlib leaves those points out
        return np.array([np.nan if finite_value(i.get(key)) is None else float(i[key]) for i in impacts], dtype=float)

    err = column("velocity_error") * 100
    lcp = column("velocity_error_two_contact") * 100
    closed = column("velocity_error_closed_loop") * 100
    ax1.plot(k, err, "o-", label="vs rigid plastic impact map")
    ax1.plot(k, lcp, "x--", label="vs two-contact rigid impact (LCP)")
    ax1.plot(k, closed, "s:", ms=4, label="closed loop: vs the ideal state carried\nto the transient's end by the control law")
    ax1.axhline(100 * tolerance, color="r", lw=0.8, ls=":", label=f"tolerance {100 * tolerance:g} % (on the impact map)")
    ax1.set_xlabel("footstrike")
    ax1.set_ylabel("post-impact velocity error [%]")
    ax1.set_yscale("log")
    ax1.xaxis.set_major_locator(MaxNLocator(integer=True))
    ax1.set_title("MuJoCo vs ideal, after the contact transient")
    ax1.grid(alpha=0.3, which="both")
    if np.any(np.isfinite(closed)):
        ax1.text(0.01, 0.01, "closed loop also holds the controller's\nresponse over the transient (no tolerance)",
                 transform=ax1.transAxes, fontsize=7, va="bottom", color="0.3")
    ax1.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.16), ncol=2)
    dev = (column("energy_loss_ratio") - 1.0) * 100
    ax2.bar(k, dev, color=np.where(dev >= 0, "tab:red", "tab:blue"))  # a ratio not computed: no bar
    ax2.axhline(0.0, color="k", lw=0.8)
    ax2.xaxis.set_major_locator(MaxNLocator(integer=True))
    ax2.set_xlabel("footstrike")
    ax2.set_ylabel("kinetic energy lost, MuJoCo / ideal - 1 [%]")
    ax2.set_title("Energy lost in each footstrike (0: as the ideal impact)")
    ax2.grid(alpha=0.3)
    return save_figure(fig, path, tight_box=True)


STEP_PANELS = (
    ("q", 0, "q1 stance leg (abs) [rad]"), ("q", 1, "q2 swing leg (rel) [rad]"), ("q", 2, "q3 torso (rel) [rad]"),
    ("torque", 0, "stance hip torque [N m]"), ("torque", 1, "swing hip torque [N m]"), ("force", 1, "stance normal force [N]"),
)
"""The panels of a per-step figure: (key, column, axis label)."""
SETTLE_S = 0.008
"""Samples this long after a footstrike are the stance's: the axes of torque and force panels
are scaled to them, so the footstrike's spikes (clipped, and said so) do not flatten the stance."""


def _scale_to_stance(ax, steps, key, col, ref) -> bool:
    """Scale ax to the stance values (t > SETTLE_S) of steps and ref; True if spikes were clipped."""
    vals = [st[key][st["t"] > SETTLE_S, col] for st in steps] + ([ref[key][:, col]] if ref is not None else [])
    vals = np.concatenate([v for v in vals if len(v)]) if any(len(v) for v in vals) else np.array([])
    vals = vals[np.isfinite(vals)]  # a NaN sample (a step that fell) does not take the scale with it
    if not len(vals):
        return False
    lo, hi = float(vals.min()), float(vals.max())
    pad = 0.15 * max(hi - lo, 1e-9)
    if not set_limits(ax, "y", lo - pad, hi + pad):
        return False
    every = np.concatenate([st[key][:, col] for st in steps]) if steps else np.array([])
    with np.errstate(invalid="ignore"):
        return bool(np.any((every < lo - pad) | (every > hi + pad)))


def step_overlay(steps: list[dict], ref: dict | None, path: Path, title: str, colour_by_step: bool = True) -> Path:
    """Joints, hip torques and the stance normal force of every MuJoCo step against the time since
    the footstrike that began it, over one analytic step (black dashed), so that steps of different
    periods stay in phase. ``steps``: dicts with t [s since the footstrike], q (n, 3), torque
    (n, 2), force (n, 2) and index; ``ref`` the same for the analytic step."""
    fig, axes = plt.subplots(2, 3, figsize=(13, 6.4), sharex=True, layout="constrained")
    n_hi = max((st["index"] for st in steps), default=1)
    norm = plt.Normalize(min((st["index"] for st in steps), default=1), max(n_hi, 2))
    clipped = []
    for ax, (key, col, label) in zip(axes.ravel(), STEP_PANELS):
        for st in steps:
            th = _thin(len(st["t"]) * max(len(steps), 1))
            color = STEP_COLORS(norm(st["index"])) if colour_by_step else "C0"
            ax.plot(st["t"][th], st[key][th, col], color=color, lw=1.0 if colour_by_step else 1.6,
                    label=f"MuJoCo step {st['index']}" if not colour_by_step else None)
        if ref is not None:
            ax.plot(ref["t"], ref[key][:, col], "k--", lw=1.2, label=ref.get("label", "analytic"))
        if key != "q" and _scale_to_stance(ax, steps, key, col, ref):
            clipped.append(label.split(" [")[0])
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    for ax in axes[1]:
        ax.set_xlabel("time since the footstrike [s]")
    if axes[0, 0].get_legend_handles_labels()[0]:
        axes[0, 0].legend(fontsize=8, loc="best")
    if colour_by_step:
        sm = plt.cm.ScalarMappable(cmap=STEP_COLORS, norm=norm)
        fig.colorbar(sm, ax=axes, pad=0.01, fraction=0.02).set_label("MuJoCo step")
    note = ""
    if clipped:
        note = (f"\n{', '.join(clipped)}: scaled to the stance, footstrike spikes at t = 0 clipped "
                "(a control tick that samples the state mid-footstrike)")
    fig.suptitle(title + note, fontsize=10)
    return save_figure(fig, path)


def penetration_and_hip(steps: list[dict], ref: dict | None, path: Path) -> Path:
    """Stance-foot penetration (the sinking) and hip height, step by step against the time since
    the footstrike, over the analytic step (dashed). ``steps``: dicts with t, pen [m], hip [m], index."""
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(12, 4.4), layout="constrained")
    norm = plt.Normalize(min((st["index"] for st in steps), default=1), max(max((st["index"] for st in steps), default=2), 2))
    for st in steps:
        th = _thin(len(st["t"]) * max(len(steps), 1))
        color = STEP_COLORS(norm(st["index"]))
        ax1.semilogy(st["t"][th], np.maximum(st["pen"][th], 1e-9) * 1e6, color=color, lw=0.9)
        ax2.plot(st["t"][th], st["hip"][th], color=color, lw=0.9)
    if ref is not None:
        ax2.plot(ref["t"], ref["hip"], "k--", lw=1.2, label="analytic")
        ax2.legend(fontsize=8)
    ax1.set_ylabel("stance-foot penetration [µm]")
    ax1.set_xlabel("time since the footstrike [s]")
    ax1.set_title("Sinking of the stance foot into the ground")
    ax1.grid(alpha=0.3, which="both")
    ax2.set_ylabel("hip height [m]")
    ax2.set_xlabel("time since the footstrike [s]")
    ax2.set_title("Hip height")
    ax2.grid(alpha=0.3)
    sm = plt.cm.ScalarMappable(cmap=STEP_COLORS, norm=norm)
    fig.colorbar(sm, ax=[ax1, ax2], pad=0.01, fraction=0.03).set_label("MuJoCo step")
    return save_figure(fig, path)


BUDGET_LABELS = {
    "impact_transient": "soft footstrike:\nhead start",
    "impact_ratio": "soft footstrike:\nmomentum",
    "stance_contact": "stance on\nsoft contact",
    "control_sampling": "control\nsampling (ZOH)",
    "residual": "residual\n(unexplained)",
}


def gait_budget(budget: dict, path: Path) -> Path | None:
    """The gait-level budget as a waterfall: each contribution to the converged period gap
    [%], from 0 (the HZD orbit) to the measured gap of MuJoCo's limit cycle. A budget that was
    not formed (``available`` false: the walk has not converged, or bounces or falls off the
    orbit) or whose measured gap is not finite draws nothing and returns None: the report says
    n/a with the reason instead."""
    contributions = budget.get("contributions")
    measured = finite_value(budget.get("period_gap_measured"))
    if budget.get("available", True) is False or not isinstance(contributions, dict) or measured is None:
        return None
    names = [n for n in BUDGET_LABELS if n in contributions and finite_value(contributions[n]) is not None]
    values = [100.0 * contributions[n] for n in names]
    measured = 100.0 * measured
    unc = 100.0 * (finite_value(budget.get("period_gap_measured_uncertainty")) or 0.0)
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
    set_limits(ax, "y", lo - pad, hi + pad)
    predicted, closure = finite_value(budget.get("period_gap_predicted")), finite_value(budget.get("closure"))
    explained = (f"predicted {100 * predicted:+.2f} %, closes to {100 * closure:+.2f} points" if predicted is not None and closure is not None
                 else "the budget's prediction is n/a")
    ax.set_title(f"Why MuJoCo's limit cycle is {abs(measured):.2f} % {'shorter' if measured < 0 else 'longer'}: {explained}", fontsize=10)
    ax.grid(alpha=0.3, axis="y")
    return save_figure(fig, path)
