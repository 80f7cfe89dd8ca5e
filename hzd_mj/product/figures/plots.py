"""Figures of a run (PNG, SI units on every axis). Pure functions: data in, file out."""

from __future__ import annotations

from pathlib import Path
from typing import Sequence

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from ...hzd import zero_dynamics
from ...hzd.poincare import SECTION_NAMES
from ...model.params import COORDINATES
from ...engine.registry import MUJOCO, Engine
from ...records.base import ABSENT
from ...records.metrics import GaitBudget, Impact

__all__ = [
    "ANALYTIC_SAME_RADPS", "BUDGET_LABELS", "DECAY_FIT_MIN_SAMPLES", "DECAY_FIT_MS", "DPI", "gait_budget", "MAX_POINTS", "NEIGHBOURS", "NOTE_WIDTH", "TITLE_WIDTH",
    "SETTLE_S", "STEP_COLORS", "STEP_PANELS", "foot_height_and_drop",
    "ground_force", "impact_comparison", "impact_forces", "joints_and_torques", "penetration_and_hip", "phase_portrait", "poincare",
    "finite_value", "save_figure", "set_limits", "step_overlay", "wrap_note",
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
    it costs a second draw). A figure made with the constrained layout is saved as it is.

    Args:
      fig: the matplotlib figure (closed once saved).
      path: the PNG written, as a new file (``folders.write_new``), at DPI.
      tight_box: crop to what is drawn.
    Returns:
      ``path``.
    """
    import io

    from ...folders import write_new

    buf = io.BytesIO()  # rendered in memory, then written as a new file: never through a link at the figure's name
    if tight_box:
        fig.savefig(buf, format="png", dpi=DPI, bbox_inches="tight")
    elif fig.get_layout_engine() is not None:
        fig.savefig(buf, format="png", dpi=DPI)
    else:
        fig.tight_layout()
        fig.savefig(buf, format="png", dpi=DPI)
    plt.close(fig)
    write_new(Path(path), buf.getvalue())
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
    no NaN may reach a figure). True if the limits were set.

    Args:
      ax: the matplotlib axes.
      axis: "x" or "y".
      lo, hi: the limits, in the axis' data unit (anything ``finite_value`` accepts).
    """
    lo, hi = finite_value(lo), finite_value(hi)
    if lo is None or hi is None or not lo < hi:
        return False
    (ax.set_xlim if axis == "x" else ax.set_ylim)(lo, hi)
    return True


NEIGHBOURS = ((0.8, "tab:purple", "-."), (1.2, "tab:green", "--"))
"""The zero-dynamics figure's neighbouring steps: (pre-impact speed scale, colour, line style)."""


def zero_dynamics_cycle(zd: zero_dynamics.ZeroDynamics, path: Path) -> Path:
    """The zero-dynamics limit cycle (theta, dtheta) with its impact jump and one step from a pre-impact
    speed 20 % lower and higher (NEIGHBOURS), and V_zero(theta) with K = max V_zero and the post-impact
    levels delta_zero² zeta- of those steps: a step reaches the next impact when its level clears K.

    Args:
      zd: the gait's zero dynamics (theta [rad], dtheta [rad/s], V_zero and zeta [kg² m⁴/s²]).
      path: the PNG written.
    Returns:
      ``path``.
    """
    gait = zd.gait
    s = np.linspace(0.0, 1.0, 400)
    theta = gait.theta(s)
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(11, 4.4))
    v = zd.V(s)
    ax2.plot(theta, v, lw=2, color="C0", label=r"$V_{\rm zero}(\theta)$")
    ax2.axhline(zd.K, color="r", ls=":", label=rf"$K = \max\,V_{{\rm zero}}$ = {zd.K:.1f}")
    if zd.fixed_point_exists:
        ax1.plot(theta, zd.dtheta(s), lw=2, color="C0", label="periodic orbit (swing phase)")
        ax1.plot([gait.theta_minus, gait.theta_plus], [zd.dtheta_minus, zd.dtheta_plus], "r--", lw=1.5, label="impact")
        inert = zero_dynamics.inertia(gait, theta, zd.params)
        level = zd.zeta_plus
        ax2.axhline(level, color="k", lw=1.2, label=rf"$\delta_0^2\,\zeta^{{-*}}$ = {level:.1f}: the orbit's post-impact level")
        for scale, color, ls in NEIGHBOURS:  # neighbouring solutions converging to the cycle
            start = zd.delta_zero**2 * zd.zeta_minus * scale**2  # zeta+ of a step whose dtheta- is scaled
            zeta = start - v
            ok = zeta > 0
            d = np.sign(gait.delta_theta) * np.sqrt(np.where(ok, 2 * zeta, np.nan)) / np.abs(inert)
            ax1.plot(theta, d, color=color, ls=ls, lw=1.2, label=rf"one step from $\dot\theta^- \times {scale:g}$")
            clears = f"clears K by {start - zd.K:.1f}" if start > zd.K else "below K: stops before the next impact"
            ax2.axhline(start, color=color, ls=ls, lw=1.0,
                        label=rf"$\dot\theta^- \times {scale:g}$: $\delta_0^2\,\zeta^-$ = {start:.1f} ({clears})")
        peak = theta[int(np.argmax(v))]
        ax2.annotate("", xy=(peak, zd.K), xytext=(peak, level), arrowprops={"arrowstyle": "<->", "color": "0.3", "lw": 0.8})
        ax2.text(peak, 0.5 * (zd.K + level), f" margin {level - zd.K:.1f}", va="center", fontsize=8, color="0.3",
                 bbox={"facecolor": "white", "edgecolor": "none", "alpha": 0.8, "pad": 1})
        ax1.set_title(rf"Zero-dynamics limit cycle ($\delta_0^2$ = {zd.poincare_eigenvalue:.3f})")
    else:
        ax1.text(0.5, 0.5, "no periodic orbit", ha="center", va="center", transform=ax1.transAxes)
        ax1.set_title("Zero dynamics")
    ax1.set_xlabel(r"$\theta = q_1$ [rad]")
    ax1.set_ylabel(r"$\dot\theta$ [rad/s]")
    ax1.legend(fontsize=8)
    ax1.grid(alpha=0.3)
    ax2.set_xlabel(r"$\theta = q_1$ [rad]")
    ax2.set_ylabel(r"$V_{\rm zero}$, $\zeta = \sigma^2/2$ [kg² m⁴/s²]")
    ax2.set_title(r"Zero-dynamics potential: a step goes on while $\delta_0^2\,\zeta^- > V_{\rm zero}(\theta)$", fontsize=10)
    ax2.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.14), ncol=2)  # below: the levels span the axes
    ax2.grid(alpha=0.3)
    return save_figure(fig, path, tight_box=True)


def _step_colorbar(fig, ax, n: int, label: str = "step"):
    """A colorbar of STEP_COLORS over steps 1..n (what 'colour: step' refers to)."""
    sm = plt.cm.ScalarMappable(cmap=STEP_COLORS, norm=plt.Normalize(1, max(n, 2)))
    bar = fig.colorbar(sm, ax=ax, pad=0.02)
    bar.set_label(label)
    if n <= 12:
        bar.set_ticks(range(1, max(n, 2) + 1))
    return bar


ANALYTIC_SAME_RADPS = 1e-3
"""Analytic steps whose (q1, dq1) curves differ from the last step's by less than this [rad, rad/s],
sampled at the same fraction of the step, are one curve: the phase portrait draws them as one line
(a walk started on the fixed point repeats its step to integration accuracy)."""


def _steps_coincide(q1: np.ndarray, dq1: np.ndarray, step_index: np.ndarray, n: int) -> bool:
    """True if analytic steps 1..n trace the last step's (q1, dq1) curve within ANALYTIC_SAME_RADPS."""
    grid = np.linspace(0.0, 1.0, 200)

    def curve(k):
        sel = np.flatnonzero(step_index == k)
        if len(sel) < 2:
            return None
        u = np.linspace(0.0, 1.0, len(sel))
        return np.interp(grid, u, q1[sel]), np.interp(grid, u, dq1[sel])

    last = curve(n)
    for k in range(1, n):
        c = curve(k)
        if last is None or c is None or max(np.max(np.abs(c[0] - last[0])), np.max(np.abs(c[1] - last[1]))) > ANALYTIC_SAME_RADPS:
            return False
    return True


def phase_portrait(t, q, dq, step_index, zd, path: Path, others=(), *, engine: Engine = MUJOCO) -> Path:
    """q1 vs dq1 of the full-order run over the zero-dynamics orbit.

    The analytic walk is one line when its steps coincide (``_steps_coincide``: a walk from the
    fixed point), else one line per step coloured by step. ``others``: extra (label, segments)
    curves, dashed, each segment a (q1, dq1) or (q1, dq1, step) tuple drawn as its own line (the
    MuJoCo walk's stances: the line breaks at every footstrike). Segments with a step are coloured
    by it, with a colour bar of those steps; the analytic walk is then drawn as its last step alone.

    Args:
      t: (n,) [s] the analytic walk's sample times (not drawn: the axes are q1 and dq1).
      q: (n, 3) [rad] its configurations (q1 is column 0).
      dq: (n, 3) [rad/s] its velocities.
      step_index: (n,) the step (1, 2, ...) of each sample.
      zd: the zero dynamics (their orbit is drawn when it exists).
      path: the PNG written.
      others: extra (label, segments) curves, q1 [rad] and dq1 [rad/s] arrays of equal length.
    Returns:
      ``path``.
    """
    fig, ax = plt.subplots(figsize=(7.6, 5))
    if zd.fixed_point_exists:
        s = np.linspace(0, 1, 300)
        ax.plot(zd.gait.theta(s), zd.dtheta(s), "k-", lw=4, alpha=0.25, label="zero-dynamics orbit")
    n = int(step_index.max()) if len(step_index) else 0
    indexed = [seg for _, segments in others for seg in segments if len(seg) == 3]
    coincide = n >= 1 and _steps_coincide(q[:, 0], dq[:, 0], step_index, n)
    if coincide or (n and indexed):
        sel = np.flatnonzero(step_index == n)
        label = (f"analytic full order: its {n} steps coincide (one line)" if coincide and n > 1
                 else "analytic full order" if coincide else f"analytic full order, step {n} (its last)")
        ax.plot(q[sel, 0], dq[sel, 0], "k-", lw=1.0, label=label)
    elif n:
        for k in range(1, n + 1):
            sel = np.flatnonzero(step_index == k)
            sel = sel[_thin(len(sel) * n)]
            ax.plot(q[sel, 0], dq[sel, 0], color=STEP_COLORS((k - 1) / max(n - 1, 1)), lw=1.2)
        ax.plot([], [], color=STEP_COLORS(1.0), lw=1.2, label="analytic full order (colour: step; the last on top)")
        _step_colorbar(fig, ax, n, "analytic step")
    steps = [seg[2] for seg in indexed]
    norm = plt.Normalize(min(steps, default=1), max(max(steps, default=2), min(steps, default=1) + 1))
    for j, (label, segments) in enumerate(others):
        total = sum(len(seg[0]) for seg in segments) or 1
        for i, seg in enumerate(segments):
            th = _thin(total)
            color = STEP_COLORS(norm(seg[2])) if len(seg) == 3 else f"C{3 + j}"
            ax.plot(seg[0][th], seg[1][th], lw=1, ls="--", color=color, label=label if i == 0 else None)
    if indexed:
        sm = plt.cm.ScalarMappable(cmap=STEP_COLORS, norm=norm)
        bar = fig.colorbar(sm, ax=ax, pad=0.02)
        bar.set_label(f"{engine.label} step")
    ax.set_xlabel(r"$q_1$ [rad]")
    ax.set_ylabel(r"$\dot q_1$ [rad/s]")
    ax.set_title("Phase portrait of the stance-leg angle")
    ax.legend(fontsize=8, loc="best")
    ax.grid(alpha=0.3)
    return save_figure(fig, path)


def joints_and_torques(t, q, motor_torque, step_index, path: Path) -> Path:
    """Joint angles (absolute leg and torso angles) and hip motor torques of the analytic walk over
    time (the MuJoCo walk's are drawn step by step: ``step_overlay``).

    Args:
      t: (n,) [s] sample times.
      q: (n, 3) [rad] configurations in seed coordinates (q1 absolute, q2 and q3 relative).
      motor_torque: (n, 2) [N m] hip motor torques (stance hip, swing hip).
      step_index: (n,) the step of each sample (a grey line where it changes: an impact).
      path: the PNG written.
    Returns:
      ``path``.
    """
    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(10, 6.5), sharex=True)
    th = _thin(len(t))
    t, q, motor_torque = t[th], q[th], motor_torque[th]
    step_index = step_index[th] if len(step_index) else step_index
    names = [f"{name} {what}" for name, what in COORDINATES]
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


NOTE_WIDTH = 58
"""Characters per line of a figure's note beside its legend."""
TITLE_WIDTH = 185
"""Characters per line of a per-step figure's title (its 13 inches at 10 pt)."""


def wrap_note(text: str, width: int = NOTE_WIDTH) -> str:
    """text broken into lines of at most ``width`` characters (its own line breaks kept).

    Args:
      text: the note.
      width: characters per line.
    """
    import textwrap

    return "\n".join(textwrap.fill(part, width) for part in text.split("\n"))


def ground_force(t, force, mu, path: Path, title="Ground reaction force on the stance foot", overlay=None, clip=None, *,
                 mu_label: str | None = None, zero_force=None, note: str | None = None) -> Path:
    """Normal and tangential force with the friction-cone ratio.

    ``mu``: the friction coefficient the ratio is held against, ``mu_label`` what it is (the
    gait's design limit, or the friction of the model MuJoCo walked). ``clip``: boolean mask of
    the samples inside footstrike transients. The force axis is then scaled to the stance force
    outside them, and the footstrike peaks above it are marked at the top edge with their range
    in the title (their heights depend on where the log's samples fall within a transient of a
    few ms). ``zero_force``: boolean mask of stance samples to mark as out of contact (Fn = 0),
    ``note`` the words beside the legend that say why.

    Args:
      t: (n,) [s] sample times.
      force: (n, 2) [N] ground force on the stance foot: tangential Ft, normal Fn.
      mu: the friction coefficient (not finite: no line).
      path: the PNG written.
      title: the upper panel's title.
      overlay: a reference drawn black, ``{"t": (m,) [s], "force": (m, 2) [N], "label": str}``, or None.
      clip: (n,) bool, the samples inside footstrike transients, or None.
      mu_label: what ``mu`` is, in the legend, or None.
      zero_force: (n,) bool, the samples out of contact, or None.
      note: text beside the lower legend, or None.
    Returns:
      ``path``.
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
    if zero_force is not None:
        keep |= zero_force  # and every sample out of contact, so none is thinned away
    t_all, force_all = t, force
    t, force = t_all[keep], force_all[keep]
    ax1.plot(t, force[:, 1], label="normal Fn")
    ax1.plot(t, force[:, 0], label="tangential Ft")
    if overlay is not None:
        ax1.plot(overlay["t"], overlay["force"][:, 1], "k--", lw=0.8, label=f"{overlay['label']} Fn")
        ax1.plot(overlay["t"], overlay["force"][:, 0], "k:", lw=0.8, label=f"{overlay['label']} Ft")
    if zero_force is not None and np.any(zero_force):
        ax1.plot(t_all[zero_force], np.zeros(np.count_nonzero(zero_force)), "x", color="tab:red", ms=6, mew=1.5,
                 label=f"Fn = 0 in a stance: foot out of contact ({np.count_nonzero(zero_force)} samples)")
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
        ax2.axhline(mu, color="r", ls=":", label=f"μ = {mu:g}" + (f" ({mu_label})" if mu_label else ""))
    set_limits(ax2, "y", 0, max(1.5 * mu, 0.1) if finite_value(mu) is not None else 1.0)
    ax2.set_ylabel("friction ratio [-]")
    ax2.set_xlabel("time [s]")
    ax2.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    ax2.grid(alpha=0.3)
    if note:
        ax2.text(1.01, 0.0, wrap_note(note), transform=ax2.transAxes, fontsize=7, va="bottom", ha="left", color="0.2")
    return save_figure(fig, path, tight_box=True)


def _first_step_note(jacobian: np.ndarray | None, eigenvalues: np.ndarray) -> str:
    """Why the distance can grow at k = 1 although every eigenvalue is inside the unit circle."""
    small = np.sort(np.abs(eigenvalues))[::-1][1:2]
    fast = f" (the other |λ| ≤ {small[0]:.1g})" if len(small) else ""
    text = ("k = 1: within one step the controller removes the perturbation's part off the orbit's "
            f"manifold{fast}; what is left lies on the slow mode, along the orbit")
    if jacobian is not None and np.all(np.isfinite(jacobian)):
        w, vecs = np.linalg.eig(jacobian)
        v = np.abs(vecs[:, int(np.argmax(np.abs(w)))])
        big = int(np.argmax(v))
        if v[2] > 0 and big != 2:
            text += (f", where {SECTION_NAMES[big]} moves {v[big] / v[2]:.2g} times as much as dq1 "
                     f"(its eigenvector is {100 * v[big] ** 2 / np.sum(v ** 2):.0f} % {SECTION_NAMES[big]})")
    return (text + ". The distance in z = (q2, q3, dq1, dq2, dq3) therefore grows at k = 1, then shrinks by "
            "δ₀² per step.")


def poincare(eigenvalues: np.ndarray, zd_eigenvalue: float, distances: np.ndarray, path: Path, *, jacobian=None) -> Path:
    """Eigenvalues of the full-order Poincaré map on the unit circle and by magnitude, and a
    perturbation's decay (normalized distance) against delta_zero²^k anchored at the last step.
    ``jacobian``: the map's (5, 5) Jacobian in z (hzd.poincare.PoincareResult.jacobian); with it, a
    rise of the distance at k = 1 is explained by the slow mode's eigenvector.

    Args:
      eigenvalues: (5,) complex eigenvalues of the full-order map (dimensionless).
      zd_eigenvalue: the zero dynamics' delta_zero² (dimensionless).
      distances: (k + 1,) |z_k - z*| of the perturbation test (mixed units [rad, rad/s]; nan
        after a fall), drawn normalized by the first.
      path: the PNG written.
      jacobian: (5, 5) or None.
    Returns:
      ``path``.
    """
    fig, (ax1, ax3, ax2) = plt.subplots(1, 3, figsize=(13, 4.2), gridspec_kw={"width_ratios": [1.05, 0.8, 1.1]})
    phi = np.linspace(0, 2 * np.pi, 300)
    ax1.plot(np.cos(phi), np.sin(phi), "k-", lw=0.8)
    ax1.plot(eigenvalues.real, eigenvalues.imag, "o", ms=7, label="full-order map (finite differences)")
    ax1.plot([zd_eigenvalue], [0.0], "x", ms=10, mew=2, color="r", label=r"zero dynamics $\delta_0^2$")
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
    ax3.axhline(zd_eigenvalue, color="r", ls=":", label=r"$\delta_0^2$")
    ax3.axhline(1.0, color="k", lw=0.8, label=r"$|\lambda| = 1$")
    ax3.set_xticks(np.arange(1, len(mags) + 1))
    ax3.set_xlabel("eigenvalue, by magnitude")
    ax3.set_ylabel(r"$|\lambda|$")
    ax3.set_title("All eigenvalues (the small ones merge\ninto one dot at the circle's centre)")
    ax3.legend(fontsize=7, loc="lower left")
    ax3.grid(alpha=0.3, which="both")
    k = np.arange(len(distances))
    d0 = distances[0] if len(distances) and np.isfinite(distances[0]) and distances[0] > 0 else np.nan
    if np.isfinite(d0):
        ax2.semilogy(k, distances / d0, "o-", label=r"$|z_k - z^*|\,/\,|z_0 - z^*|$")
    else:
        ax2.set_yscale("log")
        ax2.text(0.5, 0.5, "n/a: no finite first distance to normalize by", ha="center", va="center", transform=ax2.transAxes)
    finite = np.flatnonzero(np.isfinite(distances) & (distances > 0))
    if finite.size and np.isfinite(d0) and finite_value(zd_eigenvalue) is not None:
        last = finite[-1]
        ax2.semilogy(k, distances[last] / d0 * zd_eigenvalue ** (k - last), "r:", label=r"$\delta_0^{2k}$ (through the last step)")
    if np.isfinite(d0) and len(distances) > 1 and np.isfinite(distances[1]) and distances[1] > distances[0]:
        ax2.text(0.03, 0.03, wrap_note(_first_step_note(jacobian, eigenvalues), 50), transform=ax2.transAxes, fontsize=6.5,
                 va="bottom", ha="left", color="0.2", bbox={"facecolor": "white", "edgecolor": "0.8", "alpha": 0.9})
    ax2.set_xlabel("step k")
    ax2.set_ylabel("normalized distance to the fixed point [-]")
    ax2.set_title("Return to the orbit after a perturbation")
    if ax2.get_legend_handles_labels()[0]:
        ax2.legend(fontsize=8)
    ax2.grid(alpha=0.3, which="both")
    return save_figure(fig, path)


def foot_height_and_drop(t, swing_height, stance_world_y, path: Path) -> Path:
    """Swing-foot height and the stance foot's world height over time (the seed's sinking).

    Args:
      t: (n,) [s] sample times.
      swing_height: (n,) [m] the swing foot's height above the stance foot.
      stance_world_y: (n,) [m] the stance foot's height in the world.
      path: the PNG written (heights drawn in cm).
    Returns:
      ``path``.
    """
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


DECAY_FIT_MS = (0.05, 0.6)
"""Window of the footstrike force's exponential fit [ms]: from this after its peak to this after
first contact (the velocity-damping mode, before the force levels off at the stance force)."""
DECAY_FIT_MIN_SAMPLES = 5
"""Physics steps the decay fit needs inside its window (fewer: the title gives no time constant)."""


def impact_forces(strikes: list, impacts: Sequence[Impact], params, path: Path, *, engine: Engine = MUJOCO) -> Path:
    """Normal contact force of the new stance foot around each footstrike (left) and its running
    impulse against the ideal impulse plus the weight carried since (right); colour: footstrike.
    The control ticks inside the window (where the hold's torque steps, hence the kinks) are dots.

    Args:
      strikes: the MuJoCo walk's finished ``FootStrike`` records (their per-physics-step samples).
      impacts: the footstrikes' records, in the same order (``records.metrics.Impact``: index,
        impulse_ideal_Ns [N s], impact_duration_s [s]).
      params: the biped (``BipedParams``: the weight M g [N]).
      path: the PNG written.
    Returns:
      ``path``.
    """
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(12, 4.6), layout="constrained")
    norm = plt.Normalize(min((r.index for r in impacts), default=1), max((r.index for r in impacts), default=2))
    ticks_drawn = False
    e_folds: list[float] = []
    for strike, rec in zip(strikes, impacts):
        fine = strike.fine.arrays()
        t = (fine["t"] - strike.t_contact) * 1e3
        f = fine["force"][:, strike.new_leg, 1]
        color = STEP_COLORS(norm(rec.index))
        ax1.plot(t, f, color=color, lw=1)
        fit = (t > t[int(np.argmax(f))] + DECAY_FIT_MS[0]) & (t < DECAY_FIT_MS[1]) & (f > 0)
        if np.count_nonzero(fit) >= DECAY_FIT_MIN_SAMPLES and not engine.capabilities.rigid:  # a rigid impulse has no decay to fit
            e_folds.append(-1.0 / np.polyfit(t[fit], np.log(f[fit]), 1)[0])
        dt = np.diff(fine["t"], prepend=fine["t"][0])
        impulse = np.cumsum(f * dt)
        ax2.plot(t, impulse, color=color, lw=1)
        ctrl = np.asarray(fine.get("ctrl", np.zeros((len(t), 0))))
        if ctrl.ndim == 2 and len(ctrl) == len(t) and ctrl.shape[1]:
            steps_at = np.flatnonzero(np.any(np.diff(ctrl, axis=0) != 0, axis=1)) + 1  # the first sample under the new torque
            steps_at = steps_at[t[steps_at] > 0]
            if len(steps_at):
                label = None if ticks_drawn else "control tick: the held torque steps"
                ax1.plot(t[steps_at], f[steps_at], ".", color="k", ms=4, label=label)
                ax2.plot(t[steps_at], impulse[steps_at], ".", color="k", ms=4, label=label)
                ticks_drawn = True
        weight = params.total_mass * params.g
        ideal_ns = rec.impulse_ideal_Ns
        if isinstance(ideal_ns, (list, tuple, np.ndarray)) and len(ideal_ns) > 1 and finite_value(ideal_ns[1]) is not None:
            ideal = ideal_ns[1] + weight * np.clip(fine["t"] - strike.t_pre, 0, None)
            ax2.plot(t, np.where(t >= 0, ideal, np.nan), color=color, lw=1, ls=":")
        if (duration := finite_value(rec.impact_duration_s)):
            ax1.axvline(duration * 1e3, color=color, lw=0.5, ls="--")
    ax1.set_xlabel("time after first contact [ms]")
    ax1.set_ylabel("normal force on the new foot [N]")
    tau = finite_value(float(np.median(e_folds))) if e_folds else None
    ax1.set_title("Contact force (dashed: end of the transient)"
                  + (f"\nafter its peak it decays as exp(-t / {tau:.2f} ms) (fitted to {DECAY_FIT_MS[1]:g} ms)" if tau and tau > 0 else ""),
                  fontsize=10)
    ax1.grid(alpha=0.3)
    ax2.set_xlabel("time after first contact [ms]")
    ax2.set_ylabel("running normal impulse [N s]")
    ax2.set_title(f"Impulse: {engine.label} (solid), ideal + M g t (dotted)")
    ax2.grid(alpha=0.3)
    if ticks_drawn:
        ax1.legend(fontsize=8, loc="upper right")
        ax2.legend(fontsize=8, loc="lower right")
    sm = plt.cm.ScalarMappable(cmap=STEP_COLORS, norm=norm)
    fig.colorbar(sm, ax=[ax1, ax2], pad=0.01, fraction=0.03).set_label("footstrike")
    return save_figure(fig, path)


def impact_comparison(impacts: Sequence[Impact], path: Path, tolerance: float = 0.01, *, engine: Engine = MUJOCO) -> Path:
    """Per footstrike: velocity error (kinetic-energy metric) against both ideal references, which
    the tolerance applies to (left); in closed loop, which has no tolerance (middle: its own axis,
    so a passing run does not look failed); and the kinetic-energy loss ratio MuJoCo / ideal as a
    deviation from 1 (right).

    Args:
      impacts: the footstrikes' records (``records.metrics.Impact``): index; velocity_error,
        velocity_error_two_contact and velocity_error_closed_loop, fractions; energy_loss_ratio
        (MuJoCo / ideal). A value not computed leaves its point out.
      path: the PNG written.
      tolerance: the velocity error's tolerance, a fraction (0.01: 1 %).
    Returns:
      ``path``.
    """
    from matplotlib.ticker import FuncFormatter, MaxNLocator

    fig, (ax1, ax3, ax2) = plt.subplots(1, 3, figsize=(15, 4.8), layout="constrained")
    k = np.array([i.index for i in impacts])

    def column(field):  # None (not computed) as NaN: matplotlib leaves those points out
        return np.array([np.nan if (v := finite_value(getattr(i, field))) is None else v for i in impacts], dtype=float)

    err = column("velocity_error") * 100
    lcp = column("velocity_error_two_contact") * 100
    closed = column("velocity_error_closed_loop") * 100
    ax1.plot(k, err, "o-", label="vs rigid plastic impact map")
    ax1.plot(k, lcp, "x--", label="vs two-contact rigid impact (LCP)")
    ax1.axhline(100 * tolerance, color="r", lw=0.8, ls=":", label=f"tolerance {100 * tolerance:g} %")
    ax1.set_ylabel("post-impact velocity error [%]")
    ax1.set_title(f"{engine.label} vs the ideal impact, after the contact transient")
    ax1.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.16), ncol=2)
    ax3.plot(k, closed, "s:", ms=4, color="C2", label="closed loop")
    ax3.set_ylabel("closed-loop velocity error [%]")
    ax3.set_title("Closed loop (no tolerance): vs the ideal state carried\nto the transient's end by the control law", fontsize=10)
    if not np.any(np.isfinite(closed)):
        ax3.text(0.5, 0.5, "n/a: not computed", ha="center", va="center", transform=ax3.transAxes)
    ax3.text(0.5, -0.16, "also holds the controller's response over the transient, so it is larger than the\n"
             "impact-map error: most where the first control tick falls early in the impulse (impact_forces.png)",
             transform=ax3.transAxes, fontsize=7, ha="center", va="top", color="0.3")
    for ax in (ax1, ax3):
        ax.set_xlabel("footstrike")
        ax.set_yscale("log")
        ax.yaxis.set_major_formatter(FuncFormatter(lambda v, _: f"{v:g}"))
        ax.yaxis.set_minor_formatter(FuncFormatter(lambda v, _: f"{v:g}" if round(v / 10 ** np.floor(np.log10(v))) in (2, 3, 5) else ""))
        ax.xaxis.set_major_locator(MaxNLocator(integer=True))
        ax.grid(alpha=0.3, which="both")
    dev = (column("energy_loss_ratio") - 1.0) * 100
    ax2.bar(k, dev, color=np.where(dev >= 0, "tab:red", "tab:blue"))  # a ratio not computed: no bar
    ax2.axhline(0.0, color="k", lw=0.8)
    ax2.xaxis.set_major_locator(MaxNLocator(integer=True))
    ax2.set_xlabel("footstrike")
    ax2.set_ylabel(f"kinetic energy lost, {engine.label} / ideal - 1 [%]")
    ax2.set_title("Energy lost in each footstrike (0: as the ideal impact)")
    ax2.grid(alpha=0.3)
    return save_figure(fig, path, tight_box=True)


STEP_PANELS = (
    *(("q", k, f"{name} {what} [rad]") for k, (name, what) in enumerate(COORDINATES)),
    ("torque", 0, "stance hip torque [N m]"), ("torque", 1, "swing hip torque [N m]"), ("force", 1, "stance normal force [N]"),
)
"""The panels of a per-step figure: (key, column, axis label)."""
SETTLE_S = 0.008
"""Samples this long after a footstrike are the stance's: the axes of torque and force panels
are scaled to them, so the footstrike's spikes (clipped, and said so) do not flatten the stance."""


def _scale_to_stance(ax, steps, key, col, ref) -> bool:
    """Scale ax to the stance values (t > SETTLE_S) of steps and ref; True if spikes were clipped."""
    parts = [st[key][st["t"] > SETTLE_S, col] for st in steps] + ([ref[key][:, col]] if ref is not None else [])
    vals = np.concatenate([v for v in parts if len(v)]) if any(len(v) for v in parts) else np.array([])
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


def step_overlay(steps: list[dict], ref: dict | None, path: Path, title: str, colour_by_step: bool = True, *,
                 note: str | None = None, engine: Engine = MUJOCO) -> Path:
    """Joints, hip torques and the stance normal force of every MuJoCo step against the time since
    the footstrike that began it, over one analytic step (black dashed), so that steps of different
    periods stay in phase. ``steps``: dicts with t [s since the footstrike], q (n, 3), torque
    (n, 2), force (n, 2) and index; ``ref`` the same for the analytic step. Stance samples (after
    SETTLE_S) with a zero normal force are marked in its panel (the foot out of contact); ``note``:
    a line under the title that says why.

    Args:
      steps: the MuJoCo steps: t (n,) [s], q (n, 3) [rad], torque (n, 2) [N m], force (n, 2) [N]
        (tangential, normal), index.
      ref: the analytic step (the same keys, and an optional label), or None.
      path: the PNG written.
      title: the figure's title.
      colour_by_step: one colour per step (with a colour bar), else one colour and a legend.
      note: a line under the title, or None.
    Returns:
      ``path``.
    """
    fig, axes = plt.subplots(2, 3, figsize=(13, 6.6), sharex=True, layout="constrained")
    n_hi = max((st["index"] for st in steps), default=1)
    norm = plt.Normalize(min((st["index"] for st in steps), default=1), max(n_hi, 2))
    clipped = []
    for ax, (key, col, label) in zip(axes.ravel(), STEP_PANELS):
        for st in steps:
            th = _thin(len(st["t"]) * max(len(steps), 1))
            color = STEP_COLORS(norm(st["index"])) if colour_by_step else "C0"
            ax.plot(st["t"][th], st[key][th, col], color=color, lw=1.0 if colour_by_step else 1.6,
                    label=f"{engine.label} step {st['index']}" if not colour_by_step else None)
        if ref is not None:
            ax.plot(ref["t"], ref[key][:, col], "k--", lw=1.2, label=ref.get("label", "analytic"))
        if key == "force" and col == 1:
            out = [(st["t"][m], st["index"]) for st in steps if np.any(m := (st["t"] > SETTLE_S) & (st[key][:, col] <= 0))]
            if out:
                tz = np.concatenate([o[0] for o in out])
                ax.plot(tz, np.zeros(len(tz)), "x", color="tab:red", ms=5, mew=1.2, label=f"Fn = 0: out of contact ({len(tz)} tick{'s' if len(tz) > 1 else ''})")
                ax.legend(fontsize=7, loc="lower left", bbox_to_anchor=(0.0, 0.3))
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
        fig.colorbar(sm, ax=axes, pad=0.01, fraction=0.02).set_label(f"{engine.label} step")
    text = ""
    if clipped:
        text = (f"\n{', '.join(clipped)}: scaled to the stance, footstrike spikes at t = 0 clipped "
                "(a control tick that samples the state mid-footstrike)")
    if note:
        text += "\n" + note
    fig.suptitle(wrap_note(title + text, TITLE_WIDTH), fontsize=10)
    return save_figure(fig, path)


def penetration_and_hip(steps: list[dict], ref: dict | None, path: Path, *, engine: Engine = MUJOCO) -> Path:
    """Stance-foot penetration after each footstrike (the impact's, recovering) and hip height, step
    by step against the time since the footstrike, over the analytic step (dashed). ``steps``:
    dicts with t, pen [m], hip [m], index and an optional label (a legend entry for that step: the
    first, which no footstrike began).

    Args:
      steps: the MuJoCo steps: t (n,) [s since the footstrike], pen (n,) [m], hip (n,) [m],
        index, optional label.
      ref: the analytic step (t, hip), or None.
      path: the PNG written (penetration drawn in µm, floored at 1 nm).
    Returns:
      ``path``.
    """
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(12, 4.4), layout="constrained")
    norm = plt.Normalize(min((st["index"] for st in steps), default=1), max(max((st["index"] for st in steps), default=2), 2))
    for st in steps:
        th = _thin(len(st["t"]) * max(len(steps), 1))
        color = STEP_COLORS(norm(st["index"]))
        ax1.semilogy(st["t"][th], np.maximum(st["pen"][th], 1e-9) * 1e6, color=color, lw=0.9, label=st.get("label"))
        ax2.plot(st["t"][th], st["hip"][th], color=color, lw=0.9)
    if ref is not None:
        ax2.plot(ref["t"], ref["hip"], "k--", lw=1.2, label="analytic")
        ax2.legend(fontsize=8)
    if ax1.get_legend_handles_labels()[0]:
        ax1.legend(fontsize=8, loc="upper right")
    ax1.set_ylabel("stance-foot penetration [µm] (1 nm floor)")
    ax1.set_xlabel("time since the footstrike [s]")
    ax1.set_title("Stance-foot penetration after each footstrike")
    ax1.grid(alpha=0.3, which="both")
    ax2.set_ylabel("hip height [m]")
    ax2.set_xlabel("time since the footstrike [s]")
    ax2.set_title("Hip height")
    ax2.grid(alpha=0.3)
    sm = plt.cm.ScalarMappable(cmap=STEP_COLORS, norm=norm)
    fig.colorbar(sm, ax=[ax1, ax2], pad=0.01, fraction=0.03).set_label(f"{engine.label} step")
    return save_figure(fig, path)


BUDGET_LABELS = {
    "impact_transient": "soft footstrike:\nhead start",
    "impact_ratio": "soft footstrike:\nmomentum",
    "stance_contact": "stance on\nsoft contact",
    "control_sampling": "control\nsampling (ZOH)",
    "residual": "residual\n(unexplained)",
}


def gait_budget(budget: GaitBudget, path: Path, *, engine: Engine = MUJOCO) -> Path | None:
    """The gait-level budget as a waterfall: each contribution to the converged period gap
    [%], from 0 (the HZD orbit) to the measured gap of MuJoCo's limit cycle. A budget that was
    not formed (``available`` false: the walk has not converged, or bounces or falls off the
    orbit) or whose measured gap is not finite draws nothing and returns None: the report says
    n/a with the reason instead.

    Args:
      budget: the walk's gait budget (``records.metrics.GaitBudget``: contributions,
        period_gap_measured and its uncertainty, period_gap_predicted, closure: fractions).
      path: the PNG written.
    Returns:
      ``path``, or None when nothing was drawn.
    """
    contributions = budget.contributions
    measured = finite_value(budget.period_gap_measured)
    if budget.available is False or contributions is ABSENT or measured is None:
        return None
    names = [n for n in BUDGET_LABELS if finite_value(getattr(contributions, n)) is not None]
    values = [100.0 * getattr(contributions, n) for n in names]
    measured = 100.0 * measured
    unc = 100.0 * (finite_value(budget.period_gap_measured_uncertainty) or 0.0)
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
    rigid = engine.capabilities.rigid  # a rigid contact: its footstrike and stance are not "soft"
    ax.set_xticklabels([BUDGET_LABELS[n].replace("soft ", "") if rigid else BUDGET_LABELS[n] for n in names]
                       + ["measured\n(converged)"], fontsize=8)
    ax.set_ylabel(f"period gap, {engine.label} vs HZD orbit [%]")
    lo = min([0.0, measured - unc] + list(np.cumsum(values)))
    hi = max([0.0, measured + unc] + list(np.cumsum(values)))
    pad = 0.15 * (hi - lo or 1.0)
    set_limits(ax, "y", lo - pad, hi + pad)
    predicted, closure = finite_value(budget.period_gap_predicted), finite_value(budget.closure)
    explained = (f"predicted {100 * predicted:+.2f} %, closes to {100 * closure:+.2f} points" if predicted is not None and closure is not None
                 else "the budget's prediction is n/a")
    ax.set_title(f"{engine.label}'s limit cycle is {abs(measured):.2f} % {'shorter' if measured < 0 else 'longer'}: the budget model's "
                 f"bookkeeping of it ({explained})\nshares, not causes: the ablation ladder (--ablation) walks without each one",
                 fontsize=9.5)
    ax.grid(alpha=0.3, axis="y")
    return save_figure(fig, path)
