"""One biped in one physics engine, one physics step at a time: the interface every contact
family implements (``contact_sim.ContactSim``, with MuJoCo's ``MujocoSim``), Drake's and
DART's implementations (``drake_sim``, ``dart_sim``: their libraries imported only when built),
the drop tests against the rigid impact map (``drop``) and the model-consistency check of any
engine against the analytic model (``model_check``).

May import: ``engine.mujoco``, ``engine.settings``, ``hzd_mj.hzd``, ``hzd_mj.model``, the
foundation, numpy, mujoco (pydrake and dartpy inside their own modules).
"""
