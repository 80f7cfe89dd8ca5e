"""Progress from inside a sweep chunk: a line at most every HEARTBEAT_S with the footstrikes
walked so far, so that a long chunk (a poincare point: minutes) is never silent."""

from __future__ import annotations

import threading
import time

__all__ = ["HEARTBEAT_S", "Heartbeat"]

HEARTBEAT_S = 5.0
"""Inside a chunk, a progress line at most this often (footstrikes walked so far)."""


class Heartbeat:
    """Progress inside a chunk: footstrikes done over all walks of the fleets it runs."""

    def __init__(self, say, label: str):
        self.say, self.label = say, label
        self.lock = threading.Lock()
        self.last = time.perf_counter()
        self.t0 = self.last
        self.fleet = 0

    def for_fleet(self, starts):
        self.fleet += 1
        done = [0] * len(starts)
        total = sum(max(1, int(s.steps)) for s in starts)
        fleet = self.fleet

        def report(i: int, k: int, _steps: int) -> None:
            with self.lock:
                done[i] = k
                now = time.perf_counter()
                if now - self.last >= HEARTBEAT_S:
                    self.last = now
                    self.say(f"    {self.label}: fleet {fleet}, {sum(done)}/{total} footstrikes of {len(starts)} walks "
                             f"({now - self.t0:.0f} s into the chunk)")
        return report
