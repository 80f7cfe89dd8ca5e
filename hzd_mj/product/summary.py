"""The run's environment record and the short summary table a run prints at its end."""

from __future__ import annotations

import platform
import sys

import numpy as np

from .. import __version__
from ..engine import versions
from .run_folder import BUDGET_SHORT

__all__ = ["environment", "summary_table"]


def environment() -> dict:
    """Versions and platform, so a run can be reproduced."""
    import scipy

    env = {"python": platform.python_version(), "platform": platform.platform(), "numpy": np.__version__, "scipy": scipy.__version__, "hzd_mj": __version__}
    mj = sys.modules.get("mujoco")  # the engine this process ran, else the installed one
    env["mujoco"] = getattr(mj, "__version__", None) or versions.installed_mujoco()
    return env


def _micro(v) -> str:
    """A length in µm; below TINY_M (round-off) it is 0, and says so."""
    from .document import TINY_M

    if v is None:
        return "n/a"
    if abs(v) < TINY_M:
        return f"0 µm (|x| < {TINY_M:g} m)"
    return f"{v * 1e6:.4g} µm"


def summary_table(m: dict) -> str:
    """A short human-readable table of the main results."""
    zd, an = m["zero_dynamics"], m["analytic"]

    def fmt(v, spec=".4g"):
        return "n/a" if v is None else format(v, spec) if isinstance(v, (int, float)) and not isinstance(v, bool) else str(v)

    rows = [
        ("zero-dynamics fixed point", f"{zd['fixed_point_exists']} (stable: {zd['stable']}, delta_zero^2 = {fmt(zd['poincare_eigenvalue'])})"),
        ("period / step / speed", f"{fmt(zd['period_s'])} s / {fmt(zd['step_length_m'])} m / {fmt(zd['speed_mps'])} m/s"),
        ("swing foot at s = 1", f"{fmt(m['gait']['swing_foot_at_s1_m'][0])} m ahead, {fmt(m['gait']['swing_foot_at_s1_m'][1])} m high"),
        ("analytic walk", f"{an['steps_completed']} steps, fell: {an['fell']}" + (f" ({an['fall_reason']})" if an["fell"] else "")),
        ("Poincaré |eigenvalues|", ", ".join(fmt(v, ".3g") for v in an["poincare_eigenvalues"]) if an["poincare_eigenvalues"] else "n/a"),
        ("stance-foot drop per step", _micro(np.mean(an["stance_foot_drop_per_step_m"]) if an["stance_foot_drop_per_step_m"] else None)),
    ]
    mj = m.get("mujoco")
    if mj and "summary" in mj:
        s = mj["summary"]
        rows.append(("MuJoCo walk", f"{mj['preset']} preset: {mj['steps_completed']} footstrikes, fell: {mj['fell']}" + (f" ({mj['fall_reason']})" if mj["fell"] else "")))
        if s["median_velocity_error"] is not None:
            rows.append(("MuJoCo vs impact map", f"velocity error median {100 * s['median_velocity_error']:.2f} %, worst {100 * s['worst_velocity_error']:.2f} %, energy loss ratio {fmt(s['energy_loss_ratio'])}"))
        b = mj.get("gait_budget")
        if b:
            parts = ", ".join(f"{BUDGET_SHORT.get(k, k)} {100 * v:+.2f}" for k, v in b["contributions"].items())
            rows.insert(rows.index(next(r for r in rows if r[0] == "MuJoCo walk")) + 1,
                        ("MuJoCo limit cycle", f"period {100 * b['period_gap_measured']:+.2f} % (converged), speed "
                                               f"{100 * b['speed_gap_measured']:+.2f} %; budget [points]: {parts}"))
        rows.append(("MuJoCo sinking", f"mid-stance penetration {_micro(s['steady_penetration_m'])}, peak {_micro(s['max_penetration_m'])}, "
                                       f"hip drift {_micro(s['hip_drift_per_step_m'])} per step"))
    video = m.get("video")
    if video:
        rows.append(("video", video.get("skipped") or f"mujoco.mp4 ({video['mujoco_mp4']['frames']} frames)" + (", impact_slowmo.mp4" if "impact_slowmo_mp4" in video else "")))
    failed = [c["name"] for c in m["checks"] if not c["passed"]]
    rows.append(("checks", "all passed" if not failed else "FAILED: " + "; ".join(failed)))
    width = max(len(r[0]) for r in rows)
    return "\n".join(f"  {k.ljust(width)}  {v}" for k, v in rows)
