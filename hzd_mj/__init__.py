"""hzd_mj: Hybrid Zero Dynamics reference model of the seed's planar three-link biped, and a
MuJoCo twin to validate physics-engine contact against it.

The analytic modules (params, kinematics, dynamics, impact, bezier, gait, zero_dynamics,
controller, simulate, poincare, optimize) never import mujoco.

The public names below are imported on first use (PEP 562), so that ``import hzd_mj`` and the
command lines start with the standard library alone: Ctrl-C while numpy loads is then an
interruption like any other, not a traceback.
"""

__version__ = "0.1.0"

_PUBLIC = {
    "hzd.controller": ("ControlLaw", "ControllerParams", "control"),
    "model.dynamics": ("B", "MOTOR_FROM_U", "U_FROM_MOTOR", "angular_momentum_about_stance_foot", "coriolis_matrix",
                 "extended_foot_jacobian", "extended_mass_matrix", "forward_dynamics", "gravity_vector",
                 "ground_reaction_force", "kinetic_energy", "mass_matrix", "potential_energy"),
    "errors": ("HzdError", "InfeasibleImpactError", "NoFixedPointError", "OptimizationError", "ParameterError", "SpecError"),
    "hzd.gait": ("BezierGait", "complete_impact_invariant", "from_seed_f", "from_step_length"),
    "model.impact": ("R", "impact_details", "impact_map", "impact_matrices", "relabel"),
    "model.kinematics": ("center_of_mass", "jacobians", "points", "swing_foot"),
    "model.params": ("BipedParams",),
    "hzd.zero_dynamics": ("ZeroDynamics", "analyze"),
}
_WHERE = {name: module for module, names in _PUBLIC.items() for name in names}

__all__ = sorted(_WHERE)


def __getattr__(name: str):
    """PEP 562: import a public name's module on first use, and keep the name here."""
    module = _WHERE.get(name)
    if module is None:
        raise AttributeError(f"module 'hzd_mj' has no attribute {name!r}")
    import importlib

    value = getattr(importlib.import_module(f".{module}", __name__), name)
    globals()[name] = value
    return value


def __dir__():
    """The module's globals and every public name, loaded or not."""
    return sorted(list(globals()) + __all__)
