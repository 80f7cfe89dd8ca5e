"""Contact and integration settings of the MuJoCo twin, and the two shipped presets.

Pure data (no mujoco import), so gait files can be validated without the engine.

* ``validation`` (the default): stiff, strongly overdamped contact on a fine timestep, chosen
  by measurement (docs/mujoco.md) so that every footstrike of the optimized example matches
  the rigid plastic impact map within 1 %. The contact is solref (0.001, 10): a 1 ms time
  constant, forty timesteps of 2.5e-5 s, with damping ratio 10. solimp has d0 = dw = 0.99
  (constant impedance), so MuJoCo's steady-penetration formula applies to a single contact (a
  dropped foot: tests/test_mjcf.py). The cone
  is elliptic with friction 1, the solver Newton at tolerance 1e-10, the integrator
  implicitfast. A soft contact comes back out of its impact penetration at about
  approach speed / (4 dampratio^2). That residual motion sets the floor of the comparison, and
  the large damping ratio keeps it small. The short time constant keeps the steady
  penetration small (~10 um by MuJoCo's resting formula; a walking foot rests shallower,
  docs/validation.md section 4), so the old stance foot lets go within a step or two. The foot
  sphere has radius 2 mm. MuJoCo's limit cycle on this preset is about 4.6 % shorter in period
  than the HZD orbit's. Walked without each ingredient (``engine.experiments.ablation``), most of that is
  the soft footstrike's finite duration (-3.9 points as tau -> 0: it leaves the robot further
  along its stance, which the fixed point amplifies), the rolling foot -0.5, the timestep and
  the control sampling -0.1 each, the control law's reaction to the soft impact +0.4; with all
  of them ablated -0.08 % is left (docs/validation.md section 1).
* ``mujoco_default``: what MuJoCo gives out of the box. The contact is solref (0.02, 1), with
  solimp (0.9, 0.95, 0.001, 0.5, 2), a 2 ms timestep, Euler, a pyramidal cone and friction 1.
  It shows the restitution-like rebound and the velocity error a user gets without tuning.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, replace
from typing import Any, ClassVar, Protocol

from .. import limits
from ..errors import SpecError

__all__ = ["ABLATION_SUBSETS", "CONES", "DART_SOLVERS", "DRAKE_DEFAULT_DISSIPATION", "DRAKE_DEFAULT_STIFFNESS", "DRAKE_SOLVERS", "INTEGRATORS", "PRESETS", "DartSettings",
           "DrakeSettings", "EngineSettings", "MujocoSettings", "overridden", "preset_label", "resolution_warning",
           "settings_from", "walk_settings"]

INTEGRATORS = ("Euler", "implicit", "implicitfast", "RK4")
ABLATION_SUBSETS = ("singles", "all")
"""The ablation ladder's walks (``engine.experiments.ablation``): ``singles``, the base, each ablation alone
and all together; ``all``, every subset too (Shapley shares)."""
CONES = ("pyramidal", "elliptic")


@dataclass(frozen=True)
class MujocoSettings:
    """Everything the MuJoCo twin lets a gait file set (SI units).

    solref: (timeconst [s], dampratio) when both are positive, or the direct form
      (-stiffness [1/s^2], -damping [1/s]) when both are negative (MuJoCo's convention).
    solimp: (d0, dwidth, width [m], midpoint, power).
    friction: sliding friction coefficient of the feet (the floor has 0; MuJoCo uses the max).
    control_dt: controller period [s]; the torque is held between updates (zero-order hold).
    coarse_timestep: multi-rate stepping [s]: the physics step between footstrikes, while
      ``timestep`` is kept from the swing foot's approach through the footstrike's transient and
      the old foot's lift-off (the walker's fine mode). None: ``timestep`` throughout. It must
      be a whole fraction of control_dt, at least ``timestep``, and, with solref's standard form,
      at most half its time constant (below that MuJoCo would stiffen nothing: it clamps the time
      constant to two timesteps, and the stance contact would change).
    fine_before_s, fine_after_s: multi-rate only: the fine step also from this long before the
      swing foot would reach the ground (at its descent speed), and this long after the
      footstrike's transient has ended and the old foot has left [s].
    old_foot_frictionless: diagnostic switch: the old stance foot has no friction from the new
      foot's first contact until it leaves the ground.
    old_foot_released: counterfactual switch, on every engine: the old stance foot's contact is
      switched off at the new foot's first contact, so the floor cannot push on it during the
      footstrike (the rigid impact map's own assumption: the old foot leaves without an impulse).
    hold_torque_through_footstrike: ablation switch (``engine.experiments.ablation``): from the swing foot's
      first contact until the footstrike's transient ends, the hip motors keep the torque of the
      last control update before the contact instead of the control law's response to the soft
      impact (the law runs again from the first update after the transient).
    """

    preset: str = "validation"
    timestep: float = 2.5e-5
    integrator: str = "implicitfast"
    solref: tuple[float, float] = (0.001, 10.0)
    solimp: tuple[float, float, float, float, float] = (0.99, 0.99, 0.001, 0.5, 2.0)
    cone: str = "elliptic"
    impratio: float = 1.0
    friction: float = 1.0
    foot_radius: float = 0.002
    control_dt: float = 1e-3
    old_foot_frictionless: bool = False
    hold_torque_through_footstrike: bool = False
    old_foot_released: bool = False
    coarse_timestep: float | None = None
    fine_before_s: float = 0.003
    fine_after_s: float = 0.0

    def __post_init__(self) -> None:
        p = "mujoco"
        for name in ("timestep", "impratio", "foot_radius", "control_dt"):
            _positive(getattr(self, name), f"{p}.{name}")
        for name in ("timestep", "control_dt", "impratio"):  # the timestep first: control_dt is checked against it
            limits.check(getattr(self, name), f"{p}.{name}")
        if not (isinstance(self.friction, (int, float)) and math.isfinite(self.friction) and self.friction >= 0):
            raise SpecError(f"{p}.friction: must be a non-negative number, got {self.friction!r}")
        limits.check(self.friction, f"{p}.friction")
        if self.integrator not in INTEGRATORS:
            raise SpecError(f"{p}.integrator: must be one of {', '.join(INTEGRATORS)}, got {self.integrator!r}")
        if self.cone not in CONES:
            raise SpecError(f"{p}.cone: must be one of {', '.join(CONES)}, got {self.cone!r}")
        ref = tuple(float(v) for v in self.solref)
        if len(ref) != 2 or not all(math.isfinite(v) for v in ref) or not (
            (ref[0] > 0 and ref[1] > 0) or (ref[0] < 0 and ref[1] <= 0)
        ):
            raise SpecError(
                f"{p}.solref: two positive numbers (timeconst [s], dampratio) or two negative numbers"
                f" (-stiffness, -damping), got {list(self.solref)}"
            )
        if ref[0] > 0:
            limits.check(ref[0], "mujoco.timeconst", f"{p}.solref[0] (timeconst)")
            limits.check(ref[1], "mujoco.dampratio", f"{p}.solref[1] (dampratio)")
        else:
            limits.check(-ref[0], "mujoco.stiffness", f"{p}.solref[0] (-stiffness)")
            limits.check(-ref[1], "mujoco.damping", f"{p}.solref[1] (-damping)")
        imp = tuple(float(v) for v in self.solimp)
        if len(imp) != 5 or not all(math.isfinite(v) for v in imp):
            raise SpecError(f"{p}.solimp: five numbers (d0, dwidth, width, midpoint, power), got {list(self.solimp)}")
        if not (0 < imp[0] < 1 and 0 < imp[1] < 1 and imp[2] > 0 and 0 < imp[3] < 1 and imp[4] >= 1):
            raise SpecError(f"{p}.solimp: need 0 < d0, dwidth < 1, width > 0, 0 < midpoint < 1, power >= 1, got {list(imp)}")
        limits.check(imp[2], "mujoco.solimp_width", f"{p}.solimp[2] (width)")
        limits.check(imp[4], "mujoco.solimp_power", f"{p}.solimp[4] (power)")
        if self.foot_radius >= 0.2:
            raise SpecError(f"{p}.foot_radius: must be small against the leg (< 0.2 m), got {self.foot_radius}")
        ratio = self.control_dt / self.timestep
        if abs(ratio - round(ratio)) > 1e-6 * ratio or round(ratio) < 1:
            raise SpecError(
                f"{p}.control_dt: must be a whole number of timesteps ({self.timestep:g} s), got {self.control_dt:g} s"
            )
        if round(ratio) > limits.MAX_SUBSTEPS:
            raise SpecError(f"{p}.control_dt: {round(ratio)} timesteps per control period; the limit is {limits.MAX_SUBSTEPS}"
                            f" (a larger mujoco.timestep or a shorter control_dt)")
        if self.coarse_timestep is not None:
            h = self.coarse_timestep
            _positive(h, f"{p}.coarse_timestep")
            if h < self.timestep * (1 - 1e-9):
                raise SpecError(f"{p}.coarse_timestep: must be at least mujoco.timestep ({self.timestep:g} s), got {h:g} s")
            n = self.control_dt / h
            if abs(n - round(n)) > 1e-6 * n or round(n) < 1:
                raise SpecError(f"{p}.coarse_timestep: control_dt ({self.control_dt:g} s) must be a whole number of coarse "
                                f"timesteps, got {h:g} s")
            for name in ("fine_before_s", "fine_after_s"):
                v = getattr(self, name)
                if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v < 0 or v > 1.0:
                    raise SpecError(f"{p}.{name}: must be a duration in [0, 1] s, got {v!r}")
            if ref[0] > 0 and h > 0.5 * ref[0] * (1 + 1e-9):
                raise SpecError(f"{p}.coarse_timestep: at most half the contact's time constant (solref[0] = {ref[0]:g} s), "
                                f"so that MuJoCo resolves the stance contact; got {h:g} s")
        object.__setattr__(self, "solref", ref)
        object.__setattr__(self, "solimp", imp)

    @property
    def substeps(self) -> int:
        """Physics steps per control update."""
        return int(round(self.control_dt / self.timestep))

    @property
    def coarse_substeps(self) -> int:
        """Physics steps per control update between footstrikes (``substeps`` without multi-rate)."""
        return self.substeps if self.coarse_timestep is None else int(round(self.control_dt / self.coarse_timestep))

    def as_dict(self) -> dict:
        """The settings as JSON-ready data; ``coarse_timestep`` only when multi-rate is on (so a
        fixed-step run's records are what they were before multi-rate existed)."""
        d = asdict(self)
        for switch in ("hold_torque_through_footstrike", "old_foot_released"):
            if not d[switch]:  # off: the records of runs from before the switch existed
                del d[switch]
        if d["coarse_timestep"] is None:
            for key in ("coarse_timestep", "fine_before_s", "fine_after_s"):
                del d[key]
        d["solref"], d["solimp"] = list(self.solref), list(self.solimp)
        return d


def _positive(value, path: str) -> None:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) or value <= 0:
        raise SpecError(f"{path}: must be a positive number, got {value!r}")


PRESETS: dict[str, MujocoSettings] = {
    "validation": MujocoSettings(),
    "mujoco_default": MujocoSettings(
        preset="mujoco_default",
        timestep=0.002,
        integrator="Euler",
        solref=(0.02, 1.0),
        solimp=(0.9, 0.95, 0.001, 0.5, 2.0),
        cone="pyramidal",
        impratio=1.0,
        friction=1.0,
        foot_radius=0.002,
        control_dt=0.002,
    ),
}


def settings_from(preset: str, **overrides) -> MujocoSettings:
    """A preset with some settings overridden (validated again)."""
    if preset not in PRESETS:
        raise SpecError(f"mujoco.preset: must be one of {', '.join(PRESETS)}, got {preset!r}")
    return replace(PRESETS[preset], preset=preset, **overrides)


def overridden(settings: MujocoSettings) -> list[str]:
    """The settings a gait file changed against its preset, by name (``preset`` aside)."""
    base = PRESETS.get(settings.preset)
    if base is None:
        return []
    a, b = asdict(base), asdict(settings)
    return [k for k in a if k != "preset" and a[k] != b[k]]


def preset_label(settings: MujocoSettings) -> str:
    """'validation preset', or 'validation preset, solref and timestep overridden'."""
    names = overridden(settings)
    return f"{settings.preset} preset" + (f", {' and '.join(names) if len(names) < 3 else ', '.join(names)} overridden" if names else "")


def resolution_warning(settings: MujocoSettings) -> str | None:
    """One line when the timestep resolves solref's time constant more coarsely than the preset
    does (its timestep / time constant), the rule that keeps the footstrike's error where the
    preset has it (docs/validation.md section 2: timestep at most tau / 40 for 1 %); else None."""
    base = PRESETS.get(settings.preset)
    if base is None or settings.solref[0] <= 0 or base.solref[0] <= 0:
        return None
    ratio, ref = settings.timestep / settings.solref[0], base.timestep / base.solref[0]
    if ratio <= ref * (1 + 1e-9):
        return None
    return (f"mujoco.timestep: {settings.timestep:g} s is tau / {1 / ratio:.3g} of solref's time constant {settings.solref[0]:g} s, "
            f"coarser than the {settings.preset} preset's tau / {1 / ref:.3g}; the timestep must follow tau "
            f"(mujoco.timestep = {settings.solref[0] * ref:g} s) for the preset's footstrike accuracy")


# ---------------------------------------------------------------------------------------------
# The other contact families: Drake (compliant point contact) and DART (rigid LCP); the
# engines themselves are entries of ``engine.registry``

DRAKE_SOLVERS = ("sap", "tamsi", "lagged", "similar", "continuous")
"""Drake's discrete contact approximations (``MultibodyPlantConfig.discrete_contact_approximation``),
and ``continuous``: the continuous-time plant (``time_step = 0``), its compliant point contact
integrated with error control (Radau3 at ``DrakeSettings.accuracy``)."""
DART_SOLVERS = ("dantzig",)
"""DART's boxed LCP solvers reachable from Python (``PgsBoxedLcpSolver`` has no constructor there)."""


def _check_positive(value, path: str) -> None:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) or value <= 0:
        raise SpecError(f"{path}: must be a positive number, got {value!r}")


DRAKE_DEFAULT_STIFFNESS = 1e8
"""[N/m] The point-contact stiffness every Drake geometry gets unless a setting says otherwise
(set on the feet and the floor, combined by Drake in series: 5e7 N/m foot to floor). Drake's
own fallback for a geometry without one is a heuristic from the plant's penetration allowance,
which no published row uses."""
DRAKE_DEFAULT_DISSIPATION = 500.0
"""[s/m] The Hunt-Crossley dissipation every Drake geometry gets (kLagged, kSimilar, TAMSI and the
continuous plant use it; SAP ignores it and uses ``relaxation_time``)."""


@dataclass(frozen=True)
class DrakeSettings:
    """The biped in Drake (pydrake's MultibodyPlant loaded from the run's MJCF; SI units).

    The defaults are the configuration Drake documents as preferred (``DiscreteContactApproximation``:
    "kLagged is the preferred approximation when strong transients are not expected or don't need
    to be accurately resolved"; kSap and kSimilar "introduce a spurious effect of 'gliding' in
    sliding contact"), at Drake's own ``MultibodyPlantConfig`` values for the SAP threshold and the
    stiction tolerance, with the contact's stiffness and dissipation set explicitly (docs/engines.md).

    timestep: the discrete plant's step [s]; with ``solver = "continuous"``, the interval the
      caller steps by (and the integrator's largest step). solver: one of ``DRAKE_SOLVERS``.
    accuracy: ``continuous`` only: the error-controlled integrator's target accuracy.
    stiffness: point-contact stiffness [N/m] of each foot and of the floor (Drake combines the
      two in series). dissipation: Hunt-Crossley dissipation [s/m] (not SAP's).
      relaxation_time: SAP's [s] (None: Drake's default; 0 bounces; the other approximations
      ignore it). near_rigid_threshold: ``MultibodyPlantConfig.sap_near_rigid_threshold`` (the
      SAP solver's, which kSap, kSimilar and kLagged all run on; above it stiffness saturates; 0
      removes the softening). stiction_tolerance: ``MultibodyPlantConfig.stiction_tolerance``
      [m/s], the regularized friction's slip at the stiction limit (kTamsi, kSimilar, kLagged and
      the continuous plant; SAP sets its own).
    friction: the Coulomb coefficient of a foot on the floor (both given it, so Drake's
      combination 2 mu1 mu2 / (mu1 + mu2) is mu). foot_radius: the feet's spheres [m].
    """

    timestep: float = 1e-4
    solver: str = "lagged"
    stiffness: float = DRAKE_DEFAULT_STIFFNESS
    dissipation: float = DRAKE_DEFAULT_DISSIPATION
    relaxation_time: float | None = None
    near_rigid_threshold: float = 1.0
    stiction_tolerance: float = 1e-4
    friction: float = 1.0
    foot_radius: float = 0.002
    accuracy: float = 1e-4

    def __post_init__(self) -> None:
        _check_positive(self.timestep, "drake.timestep")
        _check_positive(self.accuracy, "drake.accuracy")
        if self.accuracy >= 1:
            raise SpecError(f"drake.accuracy: a relative accuracy below 1, got {self.accuracy!r}")
        _check_positive(self.friction, "drake.friction")
        _check_positive(self.foot_radius, "drake.foot_radius")
        if self.solver not in DRAKE_SOLVERS:
            raise SpecError(f"drake.solver: must be one of {', '.join(DRAKE_SOLVERS)}, got {self.solver!r}")
        for name in ("stiffness", "dissipation"):
            if getattr(self, name) is None:
                raise SpecError(f"drake.{name}: a number is needed (Drake's penetration-allowance heuristic is not used: "
                                f"docs/engines.md); the default is {getattr(DrakeSettings, name)!r}")
            _check_positive(getattr(self, name), f"drake.{name}")
        _check_positive(self.stiction_tolerance, "drake.stiction_tolerance")
        for name in ("relaxation_time", "near_rigid_threshold"):
            v = getattr(self, name)
            if v is None and name == "relaxation_time":
                continue
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v < 0:
                raise SpecError(f"drake.{name}: must be a non-negative number, got {v!r}")


@dataclass(frozen=True)
class DartSettings:
    """The biped in DART (dartpy; the skeleton built in code from the model's parameters; SI units).

    timestep [s]; solver: one of ``DART_SOLVERS``; restitution: the feet's and the floor's
    (0: a plastic impact); split_impulse: DART's position correction kept out of the velocities
    (without it a foot leaves the floor at about 1 mm/s after an impact); friction: the Coulomb
    coefficient; foot_radius: the feet's spheres [m].
    """

    timestep: float = 1e-4
    solver: str = "dantzig"
    restitution: float = 0.0
    split_impulse: bool = True
    friction: float = 1.0
    foot_radius: float = 0.002

    def __post_init__(self) -> None:
        _check_positive(self.timestep, "dart.timestep")
        _check_positive(self.friction, "dart.friction")
        _check_positive(self.foot_radius, "dart.foot_radius")
        if self.solver not in DART_SOLVERS:
            raise SpecError(f"dart.solver: must be one of {', '.join(DART_SOLVERS)}, got {self.solver!r}")
        e = self.restitution
        if isinstance(e, bool) or not isinstance(e, (int, float)) or not (0.0 <= e <= 1.0):
            raise SpecError(f"dart.restitution: must be a number from 0 to 1, got {e!r}")
        if not isinstance(self.split_impulse, bool):
            raise SpecError(f"dart.split_impulse: must be true or false, got {self.split_impulse!r}")


class EngineSettings(Protocol):
    """The settings of a walk on another engine than MuJoCo (``DrakeSettings``, ``DartSettings``,
    or any registered engine's record, ``engine.registry``): what the walk loop's bookkeeping
    model is built at (``walk_settings``). A frozen dataclass (``registry.Engine`` checks it)."""

    __dataclass_fields__: ClassVar[dict[str, Any]]

    @property
    def timestep(self) -> float:
        """The physics step [s]."""

    @property
    def friction(self) -> float:
        """The Coulomb coefficient of a foot on the floor."""

    @property
    def foot_radius(self) -> float:
        """The feet's spheres [m]."""


def walk_settings(mujoco: MujocoSettings, engine: EngineSettings, name: str = "engine") -> MujocoSettings:
    """The MuJoCo settings of a walk whose physics is ``engine`` (``engine_stepper``): the run's
    control period, the engine's timestep, friction and foot radius; MuJoCo's own switches
    (multi-rate, the old foot's friction, the held torque) off; ``old_foot_released``, a switch
    of the walk loop and so every engine's, as the run has it. Its model is the walk's
    bookkeeping (indices, foot switches, sensors, energies), not its physics.

    Args:
      mujoco: the run's MuJoCo settings; engine: the engine's settings record.
      name: the section the engine's settings are read from, for the messages (``engine`` in a
        gait file, the engine's name elsewhere).
    Raises:
      SpecError: the run's control period is not a whole number of the engine's timesteps
        (the message names ``<name>.timestep``).
    """
    ratio = mujoco.control_dt / engine.timestep
    if abs(ratio - round(ratio)) > 1e-6 * ratio or round(ratio) < 1:
        raise SpecError(f"{name}.timestep: the control period (mujoco.control_dt = {mujoco.control_dt:g} s) must be a whole "
                        f"number of timesteps, got {engine.timestep:g} s")
    if round(ratio) > limits.MAX_SUBSTEPS:
        raise SpecError(f"{name}.timestep: {round(ratio)} timesteps per control period; the limit is {limits.MAX_SUBSTEPS}")
    return replace(mujoco, timestep=engine.timestep, friction=engine.friction, foot_radius=engine.foot_radius,
                   coarse_timestep=None, fine_before_s=0.0, fine_after_s=0.0, old_foot_frictionless=False,
                   hold_torque_through_footstrike=False)
