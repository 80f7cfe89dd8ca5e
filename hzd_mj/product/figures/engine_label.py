"""Which engine the figures and videos of the physical walk name ("MuJoCo", "Drake", "DART").

A run walks one engine; its figure titles, legends and video banners say which, and a rigid
contact's figures do not call its footstrike "soft". The run sets the engine (its registry
entry, ``engine.registry``) for the duration of its figure and video stages
(``naming(engine)``); outside a run it is MuJoCo, the walk every folder written before other
engines existed shows.
"""

from __future__ import annotations

import contextlib
import threading
from collections.abc import Iterator

from ...engine import registry

__all__ = ["current", "current_engine", "naming"]

_LOCK = threading.Lock()
_ENGINE = [registry.MUJOCO]


def current() -> str:
    """The label of the engine the physical walk's figures name now ("MuJoCo")."""
    return _ENGINE[0].label


def current_engine() -> registry.Engine:
    """The registry entry of the engine the physical walk's figures name now."""
    return _ENGINE[0]


@contextlib.contextmanager
def naming(engine: registry.Engine) -> Iterator[None]:
    """Name ``engine`` in every figure and video drawn meanwhile (from any thread), then MuJoCo again."""
    with _LOCK:
        previous, _ENGINE[0] = _ENGINE[0], engine
    try:
        yield
    finally:
        with _LOCK:
            _ENGINE[0] = previous
