"""The engine twin: the biped in MuJoCo with real ground contact. The MJCF builder and its
settings, the coordinate maps, the walk (one simulation or a fleet on ``mujoco.batch``), the
footstrike records, the comparison with the ideal impact map, and the contact model's own
formulas. Everything that imports mujoco lives here, rendering aside.

Studies see the engine through ``engine.api`` only: the seam a second engine would implement.

May import: ``hzd_mj.hzd``, ``hzd_mj.model``, the foundation, numpy, scipy, mujoco.
"""
