"""hzd_mj: Hybrid Zero Dynamics reference model of the seed's planar three-link biped, and a
MuJoCo twin to validate physics-engine contact against it.

The analytic modules (params, kinematics, dynamics, impact, bezier, gait, zero_dynamics,
controller, simulate, poincare, optimize) never import mujoco.
"""

__version__ = "0.1.0"

from .controller import ControlLaw, ControllerParams, control  # noqa: E402
from .dynamics import (  # noqa: E402
    B,
    MOTOR_FROM_U,
    U_FROM_MOTOR,
    angular_momentum_about_stance_foot,
    coriolis_matrix,
    extended_foot_jacobian,
    extended_mass_matrix,
    forward_dynamics,
    gravity_vector,
    ground_reaction_force,
    kinetic_energy,
    mass_matrix,
    potential_energy,
)
from .errors import HzdError, InfeasibleImpactError, NoFixedPointError, OptimizationError, SpecError  # noqa: E402
from .gait import BezierGait, complete_impact_invariant, from_seed_f, from_step_length  # noqa: E402
from .impact import R, impact_details, impact_map, impact_matrices, relabel  # noqa: E402
from .kinematics import center_of_mass, jacobians, points, swing_foot  # noqa: E402
from .params import BipedParams  # noqa: E402
from .zero_dynamics import ZeroDynamics, analyze  # noqa: E402

__all__ = [
    "B", "MOTOR_FROM_U", "U_FROM_MOTOR", "BezierGait", "BipedParams", "ControlLaw", "ControllerParams",
    "HzdError", "InfeasibleImpactError", "NoFixedPointError", "OptimizationError", "R", "SpecError", "ZeroDynamics",
    "analyze", "angular_momentum_about_stance_foot", "center_of_mass", "complete_impact_invariant", "control",
    "coriolis_matrix", "extended_foot_jacobian", "extended_mass_matrix", "forward_dynamics", "from_seed_f",
    "from_step_length", "gravity_vector", "ground_reaction_force", "impact_details", "impact_map", "impact_matrices",
    "jacobians", "kinetic_energy", "mass_matrix", "points", "potential_energy", "relabel", "swing_foot",
]
