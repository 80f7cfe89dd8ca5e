"""What is measured on the walks: every footstrike and stance against the HZD ideal
(``comparison``), the gait-level budget of the converged gap (``budget``), the ablation ladder
of counterfactual walks (``ablation``), the ladder of control experiments (``ladder``), and
MuJoCo-specific measurements of a walk's contact and cost (``analysis``).

May import: ``engine.walk``, ``engine.contact``, ``engine.mujoco``, ``engine.settings``,
``hzd_mj.hzd``, ``hzd_mj.model``, the foundation, numpy, mujoco.
"""
