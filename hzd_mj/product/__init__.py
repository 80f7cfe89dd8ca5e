"""The product around the layers below: the command lines (run, sweep, compare, report) and
their edge (exit codes, one-line errors, signals), input files (gait files, sweep files),
the run pipeline, metrics.json, figures, videos, reports and comparisons, and output folders
that never destroy what is not hzd_mj's.

May import: every layer below (``study``, ``engine``, ``hzd``, ``model``) and the foundation.
Nothing imports the product, except the ``hzd_mj.run``/``sweep``/``compare``/``report`` entry
modules that keep the commands' names.
"""
