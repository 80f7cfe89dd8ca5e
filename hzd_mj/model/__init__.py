"""The biped (seed sections 1-3.2): its parameters, kinematics, Lagrangian dynamics (pinned
and unpinned) and the rigid impact map. Pure functions of (params, state) -> arrays.

May import: numpy, and hzd_mj's foundation (``errors``, ``limits``). Never mujoco.
"""
