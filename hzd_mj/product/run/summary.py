"""The run's environment record and the short summary table a run prints at its end."""

from __future__ import annotations

import platform
import sys
from typing import Any

import numpy as np

from ... import __version__
from ...engine import registry, versions
from ...records.base import ABSENT
from ...records.metrics import Ablation, GaitBudget, Metrics, RoundoffEnsemble, Skipped, Video, WalkSection
from ..report.document import real
from ...tolerances import MUJOCO_SINK_TOL_M
from ..report.verdicts import BUDGET_SHORT, budget_available, budget_unavailable_text, convergence_text

__all__ = ["BIT_KEYS", "CPU_FLAGS", "blas_kernel", "cpu_flags", "cpu_id", "cpu_model", "environment", "summary_table"]

CPU_FLAGS = ("avx2", "avx512f", "fma")
"""The processor features that change which kernels numpy's BLAS and MuJoCo run (and so the last
bits of a run): two machines with the same model name can differ in them."""
BIT_KEYS = ("mujoco", "numpy", "scipy", "python", "cpu", "cpu_flags", "blas")
"""The environment's keys that determine a run's last bits: the versions, the CPU model and
flags, and the BLAS kernel in use. Two runs agree to the bit only where all of them agree (a
folder written before ``cpu_flags`` and ``blas`` existed cannot be said to)."""


def cpu_model() -> str:
    """The processor's model name: numpy's BLAS and MuJoCo pick their kernels by CPU, so the last
    bits of a run (and, through the optimizer and the contact, its printed digits) depend on it."""
    try:
        with open("/proc/cpuinfo", encoding="utf-8", errors="replace") as f:
            for line in f:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def cpu_id() -> str:
    """The processor's family, model, stepping and microcode as /proc/cpuinfo gives them ("family
    25 model 1 stepping 1 microcode 0x1000065"), or "" when it cannot be read: a model name like
    "AMD EPYC" covers several generations, whose kernels differ."""
    keys = {"cpu family": "family", "model": "model", "stepping": "stepping", "microcode": "microcode"}
    found: dict[str, str] = {}
    try:
        with open("/proc/cpuinfo", encoding="utf-8", errors="replace") as f:
            for line in f:
                key, _, value = line.partition(":")
                key = key.strip()
                if key in keys and keys[key] not in found:
                    found[keys[key]] = value.strip()
                if not line.strip() and found:  # the first processor's block is enough
                    break
    except OSError:
        return ""
    return " ".join(f"{name} {found[name]}" for name in keys.values() if name in found)


def cpu_flags() -> str:
    """The ``CPU_FLAGS`` this processor has, space-separated ("avx2 avx512f fma"), or "" when
    /proc/cpuinfo cannot be read."""
    try:
        with open("/proc/cpuinfo", encoding="utf-8", errors="replace") as f:
            for line in f:
                if line.startswith("flags"):
                    have = set(line.split(":", 1)[1].split())
                    return " ".join(flag for flag in CPU_FLAGS if flag in have)
    except OSError:
        pass
    return ""


def blas_kernel() -> str | None:
    """The BLAS numpy runs, as the library itself says (OpenBLAS's ``get_config``: its version,
    build options and the core it chose, which ``OPENBLAS_CORETYPE`` can force), or None when no
    OpenBLAS is loaded or it cannot be asked (another BLAS, another platform). Read from the
    library numpy has loaded (/proc/self/maps), with ctypes; nothing is installed for it."""
    import ctypes

    try:
        with open("/proc/self/maps", encoding="utf-8", errors="replace") as f:
            libs = sorted({line.split()[-1] for line in f if "openblas" in line.lower() and line.split()[-1].startswith("/")})
    except OSError:
        return None
    for path in libs:
        try:
            lib = ctypes.CDLL(path)
        except OSError:
            continue
        for name in ("scipy_openblas_get_config64_", "scipy_openblas_get_config", "openblas_get_config64_", "openblas_get_config"):
            fn = getattr(lib, name, None)
            if fn is not None:
                fn.restype = ctypes.c_char_p
                text = fn()
                return " ".join(text.decode("utf-8", "replace").split()) if text else None
    return None


def environment() -> dict:
    """Versions and platform, so a run can be reproduced: and what decides its last bits
    (``BIT_KEYS``): the CPU's model and flags and the BLAS kernel besides the versions."""
    import scipy

    env = {"python": platform.python_version(), "platform": platform.platform(), "cpu": cpu_model(), "cpu_id": cpu_id(),
           "cpu_flags": cpu_flags(),
           "blas": blas_kernel(), "numpy": np.__version__, "scipy": scipy.__version__, "hzd_mj": __version__}
    mj = sys.modules.get("mujoco")  # the engine this process ran, else the installed one
    env["mujoco"] = getattr(mj, "__version__", None) or versions.installed_mujoco()
    return env


def _micro(v) -> str:
    """A length in µm; below TINY_M (round-off) it is 0, and says so."""
    from ..report.document import TINY_M

    if v is None:
        return "n/a"
    if abs(v) < TINY_M:
        return f"0 µm (|x| < {TINY_M:g} m)"
    return f"{v * 1e6:.4g} µm"


def _budget_row(b: GaitBudget, label: str = "MuJoCo", roundoff: Any = None) -> tuple[str, str]:
    """The summary's line on the gait budget: the engine's (``label``'s) limit cycle and its
    budget, or, for a walk that has not converged (or whose budget cannot be formed), why not
    and the extrapolation. With a round-off ensemble (``roundoff``, a ``RoundoffEnsemble``) the
    gap's ± is the larger of the fit's and the ensemble's spread, named."""
    if not budget_available(b):
        return (f"{label} convergence", budget_unavailable_text(b))

    def points(v) -> str:
        x = real(v)
        return "n/a" if x is None else f"{100 * x:+.2f}"

    contributions = b.contributions.as_dict() if b.contributions is not ABSENT else {}
    parts = ", ".join(f"{BUDGET_SHORT.get(k, k)} {points(v)}" for k, v in contributions.items())
    unc = real(b.period_gap_measured_uncertainty or None)
    source = ""
    if isinstance(roundoff, RoundoffEnsemble) and real(roundoff.uncertainty) is not None:
        unc, source = real(roundoff.uncertainty), f" ({roundoff.uncertainty_source}, {roundoff.walks} walks)"
    conv = convergence_text(b) if b.converged is not ABSENT else "converged"
    return (f"{label} limit cycle", f"period {points(b.period_gap_measured or None)}" + (f" ± {100 * unc:.2f}" if unc is not None else "")
            + f" %{source}, speed {points(b.speed_gap_measured or None)} %, {conv}; budget [points]: {parts}")


def _ablation_row(a: Ablation) -> tuple[str, str]:
    """The summary's line on the ablation ladder: each ingredient's measured effect on the gap."""
    def pp(v) -> str:
        x = real(v)
        return "n/a" if x is None else f"{100 * x:+.2f}"

    effects = ", ".join(f"{ABLATION_SHORT[n]} {pp(getattr(a, n).effect or None)}" for n in ABLATION_SHORT)
    note = "" if a.all_converged else " (some walks did not converge: see the report)"
    limit, d_limit = real(a.rigid_limit), real(a.rigid_limit_uncertainty)
    limit_text = "n/a" if limit is None else f"{100 * limit:+.3f}" + ("" if d_limit is None else f" ± {100 * d_limit:.3f}") + " %"
    return ("by experiment [points]", f"{effects}; interaction {pp(a.interaction)}; rigid limit {limit_text}{note}")


ABLATION_SHORT = {"rigid_impact": "soft footstrike (tau -> 0)", "small_foot": "rolling foot", "law_through_footstrike": "law's reaction to the impact",
                  "fine_timestep": "timestep", "control_every_step": "control sampling"}
"""The ablations as the summary names what each takes out (largest effect first on the shipped gaits)."""


def summary_table(m: dict | Metrics) -> str:
    """A short human-readable table of the main results.

    Args:
      m: metrics.json's content, or its record (``records.metrics.Metrics``); a dict that does
        not fit the records is a ``RecordError`` naming the key.
    """
    r = m if isinstance(m, Metrics) else Metrics.from_dict(m, "metrics.json: ")
    zd, an, gait = r.zero_dynamics, r.analytic, r.gait

    def fmt(v, spec=".4g"):
        return "n/a" if v is None else format(v, spec) if isinstance(v, (int, float)) and not isinstance(v, bool) else str(v)

    drops = an.stance_foot_drop_per_step_m
    rows = [
        ("zero-dynamics fixed point", f"{zd.fixed_point_exists} (stable: {zd.stable}, delta_zero^2 = {fmt(zd.poincare_eigenvalue)})"),
        ("period / step / speed", f"{fmt(zd.period_s)} s / {fmt(zd.step_length_m)} m / {fmt(zd.speed_mps)} m/s"),
        ("swing foot at s = 1", f"{fmt(gait.swing_foot_at_s1_m[0])} m ahead, {fmt(gait.swing_foot_at_s1_m[1])} m high"),
        ("analytic walk", f"{an.steps_completed} steps, fell: {an.fell}" + (f" ({an.fall_reason})" if an.fell else "")),
        ("Poincaré |eigenvalues|", ", ".join(fmt(v, ".3g") for v in an.poincare_eigenvalues) if an.poincare_eigenvalues else "n/a"),
        ("stance-foot drop per step", _micro(float(np.mean(np.asarray(drops, dtype=float))) if drops else None)),
    ]
    walk = r.walk
    engine = registry.get(r.engine.name) if r.engine is not ABSENT and r.engine.name in registry.names() else None
    label = engine.label if engine is not None else r.engine.name if r.engine is not ABSENT else registry.MUJOCO.label
    if isinstance(walk, WalkSection):
        s = walk.summary
        if r.engine is ABSENT:  # MuJoCo's walk: its preset, and what the gait file overrides
            on = walk.preset_label or f"{walk.preset or 'n/a'} preset"
        else:
            on = r.engine.version or label
        rows.append((f"{label} walk", f"{on}: {walk.steps_completed} footstrikes, fell: {walk.fell}" + (f" ({walk.fall_reason})" if walk.fell else "")))
        if s.median_velocity_error is not None:
            rows.append((f"{label} vs impact map", f"velocity error median {100 * s.median_velocity_error:.2f} %, "
                                                   f"worst {100 * (s.worst_velocity_error or 0.0):.2f} %, energy loss ratio {fmt(s.energy_loss_ratio)}"))
        where = rows.index(next(row for row in rows if row[0] == f"{label} walk")) + 1
        if isinstance(walk.gait_budget, GaitBudget):
            rows.insert(where, _budget_row(walk.gait_budget, label, walk.roundoff))
            where += 1
        if isinstance(walk.ablation, Ablation):
            rows.insert(where, _ablation_row(walk.ablation))
        growth = s.end_penetration_growth_per_step_m
        sinks = "n/a" if growth is None else ("sinks" if growth > MUJOCO_SINK_TOL_M else "no sinking")
        rows.append((f"{label} penetration", f"peak {_micro(s.max_penetration_m)} (footstrike), mid-stance {_micro(s.steady_penetration_m)}, "
                                           f"end of stance {_micro(s.end_penetration_m)} growing {_micro(growth)} per step ({sinks}); "
                                           f"hip drift {_micro(s.hip_drift_per_step_m)} per step"))
    video = r.video
    if isinstance(video, Skipped):
        rows.append(("video", video.skipped))
    elif isinstance(video, Video):
        frames = video.mujoco_mp4.frames if video.mujoco_mp4 is not ABSENT else "no"
        rows.append(("video", f"mujoco.mp4 ({frames} frames)" + (", impact_slowmo.mp4" if video.impact_slowmo_mp4 is not ABSENT else "")))
    failed = [c.name for c in r.checks if not c.passed]
    rows.append(("checks", "all passed" if not failed else "FAILED: " + "; ".join(failed)))
    width = max(len(row[0]) for row in rows)
    return "\n".join(f"  {k.ljust(width)}  {v}" for k, v in rows)
