"""The walk: the biped with real ground contact under the control law, one simulation or a
fleet, on any engine (``walker``, the walk's one implementation; ``engine_stepper`` puts a
``ContactSim`` behind a fleet stepper's arrays), its feet's contact switches (``feet``) and its
footstrike records (``footstrike``); a described robot's walk on MuJoCo (``robot_walker``, a
second walk loop until the walker takes any robot).

May import: ``engine.mujoco``, ``engine.contact``, ``engine.settings``, ``hzd_mj.hzd``,
``hzd_mj.model``, the foundation, numpy, mujoco.
"""
