"""One run of a gait: the ``python -m hzd_mj.run`` command, the pipeline that walks the gait on
the analytic model and in the engine, the stages it runs in (with the video in the background),
metrics.json and the summary table.

May import: the foundation, the layers below the product (the engine only through
``engine.api``, ``engine.settings``, ``engine.versions``), and the other rooms of the product.
"""
