"""The biped in MuJoCo: the MJCF built from the model's parameters (``mjcf``), the map between
MuJoCo's coordinates and the seed's (``coordinates``, which every engine's state uses), the
steppers that advance a fleet (``steppers``: ``mujoco.batch`` or one MjData each;
``warp_stepper``: MuJoCo Warp), and MuJoCo's soft-contact formulas (``contact_theory``).

May import: ``engine.settings``, ``hzd_mj.hzd``, ``hzd_mj.model``, the foundation, numpy, scipy, mujoco.
"""
