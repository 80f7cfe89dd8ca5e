"""Studies over the twin: a sweep's plan (experiment and points), the experiments that
evaluate points as fleets (footstrike, walk, Poincaré map), the driver that runs them on the
local, serial or Ray executor, and the result store (SQLite, results.csv exported).

May import: ``hzd_mj.engine.api`` (the engine seam) and ``hzd_mj.engine.settings`` (its
settings, pure data), ``hzd_mj.hzd``, ``hzd_mj.model``, the foundation, numpy. Never mujoco
directly, never the product.
"""
