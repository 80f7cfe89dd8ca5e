"""Which engine the figures and videos of the physical walk name ("MuJoCo", "Drake", "DART").

A run walks one engine; its figure titles, legends and video banners say which. The run sets it
for the duration of its figure and video stages (``naming(label)``); outside a run it is MuJoCo,
the walk every folder written before other engines existed shows.
"""

from __future__ import annotations

import contextlib
import threading
from collections.abc import Iterator

__all__ = ["current", "naming"]

_LOCK = threading.Lock()
_LABEL = ["MuJoCo"]


def current() -> str:
    """The engine the physical walk's figures name now."""
    return _LABEL[0]


@contextlib.contextmanager
def naming(label: str) -> Iterator[None]:
    """Name ``label`` in every figure and video drawn meanwhile (from any thread), then MuJoCo again."""
    with _LOCK:
        previous, _LABEL[0] = _LABEL[0], label
    try:
        yield
    finally:
        with _LOCK:
            _LABEL[0] = previous
