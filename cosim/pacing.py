"""The stepping loop's wall clock (`LoopClock`: what the real-time factor divides by) and its pacing at
real time (`cosim run --realtime [FACTOR]`).

Sample k is released at a wall time and has `dt / factor` wall seconds for its work (measure,
control, record, step); the loop then sleeps until the next release. A sample whose work ends after
its deadline is a deadline miss: it is counted, and the next sample is released at once, the
schedule starting again from there (a late sample delays the ones after it, which do not count as
missed for that). Factor 1 is real time, 2 twice as fast, 0.5 half as fast.

    pacer = Pacer(dt=0.01, factor=1.0)
    for k in pacer.paced(steps):
        ...  # one sample
    pacer.misses  # samples that missed their deadline
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Iterator


class LoopClock:
    """The wall time of a run's loop: from the start of sample 0 (`start`, which the loop calls once its
    set-up is done: FMUs open, the first plant read, the servo hold before t = 0, the C loop's struct)
    to `elapsed`. Without a `start` it runs from its creation (a loop that failed in its set-up)."""

    def __init__(self, clock: Callable[[], float] = time.perf_counter) -> None:
        self._clock = clock
        self._t0 = clock()

    def start(self) -> None:
        self._t0 = self._clock()

    def elapsed(self) -> float:
        return self._clock() - self._t0


class Pacer:
    """Releases the samples of one run at `dt / factor` wall seconds apart and counts the misses."""

    def __init__(
        self,
        dt: float,
        factor: float = 1.0,
        clock: Callable[[], float] = time.perf_counter,
        sleep: Callable[[float], None] = time.sleep,
    ) -> None:
        if not (factor > 0 and math.isfinite(factor)):
            raise ValueError(f"real-time factor: expected a positive number but found {factor!r}")
        self.period = dt / factor
        self.misses = 0
        self._clock = clock
        self._sleep = sleep

    def paced(self, steps: int) -> Iterator[int]:
        """0 .. steps - 1, each yielded at its release time; the work of a sample is what the caller
        does until it asks for the next one (the last sample is waited for too)."""
        release = self._clock()
        for k in range(steps):
            yield k
            deadline = release + self.period
            now = self._clock()
            if now > deadline:
                self.misses += 1
                release = now
            else:
                self._sleep(deadline - now)
                release = deadline
