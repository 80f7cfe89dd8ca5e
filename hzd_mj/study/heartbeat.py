"""Progress from inside a sweep chunk: a line at most every HEARTBEAT_S with the footstrikes
walked so far, so that a long chunk (a poincare point: minutes) is never silent."""

from __future__ import annotations

import threading
import time

__all__ = ["HEARTBEAT_S", "Heartbeat"]

HEARTBEAT_S = 5.0
"""Inside a chunk, a progress line at most this often (footstrikes walked so far)."""


class Heartbeat:
    """Progress inside a chunk: footstrikes done over all walks of the fleets it runs.

    Args (constructor):
      say: ``say(line)`` prints one progress line.
      label: what the lines name (``"point 3"``, ``"points 0-15"``).
    """

    def __init__(self, say, label: str):
        self.say, self.label = say, label
        self.lock = threading.Lock()
        self.last = time.perf_counter()
        self.t0 = self.last
        self.fleet = 0

    def for_fleet(self, starts):
        """``report(i, k, steps)`` for one fleet of walks ``starts`` (each with ``.steps``
        footstrikes): walk i has done k footstrikes."""
        done = [0] * len(starts)
        total = sum(max(1, int(s.steps)) for s in starts)
        beat = self._beat(lambda fleet, now: f"fleet {fleet}, {sum(done)}/{total} footstrikes of {len(starts)} walks")

        def report(i: int, k: int, _steps: int) -> None:
            done[i] = k
            beat()
        return report

    def for_count(self, total: int):
        """``report(done, total)`` for a ladder that counts its footstrikes over all its walks itself."""
        done = [0]
        beat = self._beat(lambda fleet, now: f"ablation ladder {fleet}, {done[0]}/{total} footstrikes")

        def report(k: int, _total: int) -> None:
            done[0] = k
            beat()
        return report

    def _beat(self, what):
        """A function that says ``what(fleet, now)`` at most every HEARTBEAT_S (a new fleet's number)."""
        self.fleet += 1
        fleet = self.fleet

        def beat() -> None:
            with self.lock:
                now = time.perf_counter()
                if now - self.last >= HEARTBEAT_S:
                    self.last = now
                    self.say(f"    {self.label}: {what(fleet, now)} ({now - self.t0:.0f} s into the chunk)")
        return beat
