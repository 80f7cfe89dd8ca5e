"""HZD theory on the biped (seed sections 3-4): Bézier virtual constraints and impact-invariant
gaits, the zero dynamics and their restricted Poincaré map, the feedback-linearizing PD
controller, the full-order hybrid simulation, the full-order Poincaré map, the convergence of a walk's
periods (``convergence``), the gait budget's engine-free model (``budget_model``: stance time,
the fixed point in E, Shapley shares), and gait optimization; the same theory for any robot
described by a file (``robot_gait``, ``robot_zero_dynamics``, ``robot_walk``, ``robot_optimize``).

May import: ``hzd_mj.model``, the foundation (``errors``, ``limits``), numpy and scipy.
Never mujoco: the theory is engine-agnostic.
"""
