"""What a finished run folder says: reading it back (the reader only reads), its verdicts, the
report (Markdown and HTML) with its sections, comparisons of several runs, and replay.

May import: the foundation, the layers below the product (the engine only through
``engine.api`` and ``engine.versions``), ``run.metrics`` (the tolerances the verdicts apply),
``figures``; ``replay`` also imports mujoco for its viewer.
"""
