"""The engine twin: the biped in a physics engine with real ground contact, walked by the same
controller, and everything measured on the walk. Everything that imports mujoco (or pydrake,
dartpy) lives here, rendering and replay aside. Its rooms, bottom to top (each imports only
the rooms below it; tests/test_architecture.py holds them to it):

* ``mujoco/``: the MJCF, the coordinate maps, the steppers, MuJoCo's contact formulas;
* ``contact/``: one biped in one engine a step at a time (``ContactSim``: MuJoCo, Drake,
  DART), the drop tests, the model-consistency check;
* ``walk/``: the walk loop on any engine, the feet, the footstrike records;
* ``experiments/``: the comparison with the ideal impact map, the budget, the ablation
  ladder, the ladder of control experiments, the contact analyses;

and, at the top, its door and its pure data: ``api`` (the one door above the engine),
``settings`` (MuJoCo's and the other engines' settings records), ``registry`` (the engines:
what each is and can do) and ``versions`` (the supported MuJoCo releases).

Studies and the product see the engine through ``engine.api``, ``engine.settings``,
``engine.registry`` (and the product ``engine.versions``) only.

May import: ``hzd_mj.hzd``, ``hzd_mj.model``, the foundation, numpy, scipy, mujoco.
"""
