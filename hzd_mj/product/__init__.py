"""The product around the layers below: the command lines (run, sweep, compare, report, replay)
and their edge here (``cli``: exit codes, one-line errors, saved tracebacks; ``interrupts``:
signals; ``outdir``: output folders that never destroy what is not hzd_mj's; ``sweep_cli``),
and five rooms by job: ``input`` (gait and sweep files, their schemas), ``run`` (one run:
pipeline, stages, metrics.json, summary), ``sweep`` (a finished sweep's report), ``figures``
(plots and videos) and ``report`` (a run folder read back, its verdicts, the report,
comparisons, replay). docs/architecture.md has what each room may import.

May import: every layer below (``study``, ``hzd``, ``model``) and the foundation; of the
engine only its one door, ``engine.api``, with ``engine.settings`` (pure data) and
``engine.versions`` (tests/test_layers.py holds it to that).
Nothing imports the product, except the ``hzd_mj.run``/``sweep``/``compare``/``report`` entry
modules that keep the commands' names.
"""
