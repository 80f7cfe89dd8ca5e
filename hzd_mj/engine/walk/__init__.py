"""The walk: the biped with real ground contact under the control law, one simulation or a
fleet, on any engine (``walker``, the walk's one implementation; ``engine_stepper`` puts a
``ContactSim`` behind a fleet stepper's arrays), its feet's contact switches (``feet``) and its
footstrike records (``footstrike``).

May import: ``engine.mujoco``, ``engine.contact``, ``engine.settings``, ``hzd_mj.hzd``,
``hzd_mj.model``, the foundation, numpy, mujoco.
"""
