"""The product's input files: gait files (parsed, validated, resolved and written back as the
run's resolved copy), sweep files, and the JSON schemas that document both.

May import: the foundation, the layers below the product, ``engine.settings``, and
``figures.render_settings`` (the render block of a gait file).
"""
