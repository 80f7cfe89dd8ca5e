"""A finished sweep's report: its tables, figures and verdicts, and the per-point budget figures.
(The sweep's command line is ``product.sweep_cli``; running the points is the study layer's.)

May import: the foundation, ``study``, and the product's ``report.document`` and ``figures``.
"""
