"""The project's tolerances: one home for each, imported where it is used.

Standard library only (the command lines' help and argument errors import nothing heavy).
"""

from __future__ import annotations

__all__ = ["BUDGET_CLOSURE_TOL", "IMPACT_TOLERANCE", "MUJOCO_SINK_TOL_M", "SINK_TOL_M"]

IMPACT_TOLERANCE = 0.01
"""A footstrike matches the rigid impact map when MuJoCo's post-impact velocity is within this
fraction of the ideal one in the kinetic-energy metric (``velocity_error``, docs/mujoco.md): the
run's check and verdict, the report's and compare's default, the sweep's "within 1 %"."""

BUDGET_CLOSURE_TOL = 0.002
"""The budget explains the gap when predicted and measured converged period gaps differ by at
most this (0.2 percentage points): the run's verdict, the sweep's budget figures."""

SINK_TOL_M = 1e-6
"""An analytic stance foot that ends a step more than this below the old one is 'sinking' [m]."""

MUJOCO_SINK_TOL_M = 1e-6
"""A MuJoCo stance foot whose end-of-stance penetration grows more than this per step is
'sinking'; a hip that drifts more than this per step without it is a gait still changing [m]."""
