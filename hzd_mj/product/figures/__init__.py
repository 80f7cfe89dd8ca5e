"""Everything drawn: the run's plots, the walk figures, the ablation figure, and the videos
rendered offscreen with MuJoCo (with their settings).

May import: the foundation, the layers below the product (the engine only through
``engine.api`` and ``engine.settings``); ``render`` also imports mujoco for its offscreen
renderer.
"""
