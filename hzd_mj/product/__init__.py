"""The product around the layers below: the command lines (run, sweep, compare, report) and
their edge (exit codes, one-line errors, signals), input files (gait files, sweep files),
the run pipeline, metrics.json, figures, videos, reports and comparisons, and output folders
that never destroy what is not hzd_mj's.

May import: every layer below (``study``, ``hzd``, ``model``) and the foundation; of the
engine only its one door, ``engine.api``, with ``engine.settings`` (pure data) and
``engine.versions`` (tests/test_layers.py holds it to that).
Nothing imports the product, except the ``hzd_mj.run``/``sweep``/``compare``/``report`` entry
modules that keep the commands' names.
"""
