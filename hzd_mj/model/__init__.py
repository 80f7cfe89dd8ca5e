"""The biped (seed sections 1-3.2): its parameters, kinematics, Lagrangian dynamics (pinned
and unpinned) and the rigid impact map. Pure functions of (params, state) -> arrays. Any planar
biped as a description (``robot``) and its exact analytic model derived from it (``planar``).

May import: numpy, and hzd_mj's foundation (``errors``, ``limits``, ``jsonfile``). Never mujoco.
"""
