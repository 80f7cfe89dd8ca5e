"""Typed records of what hzd_mj writes: ``base`` (the ``Record`` machinery: ``as_dict``,
``from_dict`` with one-line errors naming the key, a JSON Schema from the type hints) and
``metrics`` (metrics.json, one record per section).

Part of the foundation: May import the standard library and the foundation's ``errors`` only,
so that every layer can read and write records.
"""
