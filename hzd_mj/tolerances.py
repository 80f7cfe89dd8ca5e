"""The project's tolerances: one home for each, imported where it is used.

Standard library only (the command lines' help and argument errors import nothing heavy).
"""

from __future__ import annotations

__all__ = ["IMPACT_TOLERANCE"]

IMPACT_TOLERANCE = 0.01
"""A footstrike matches the rigid impact map when MuJoCo's post-impact velocity is within this
fraction of the ideal one in the kinetic-energy metric (``velocity_error``, docs/mujoco.md): the
run's check and verdict, the report's and compare's default, the sweep's "within 1 %"."""
