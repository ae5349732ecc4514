"""The actuation delay of a loop: the plant gets the current the controller computed some samples earlier.

`cosim run` steps the controller first and then the plant (Gauss-Seidel): the current computed from
y_k drives the plant over [t_k, t_k+1]. A master that steps the plant and the controller in parallel
and only then exchanges their values (Jacobi; libcosim, for the exported system) delays it by one
sample: the plant gets u_(k-1) at sample k, and the first computed current u_0 over the first two
samples (the controller FMU computes u_0 in initialization mode). `--actuation-delay 1` runs that
loop here, so that both masters can be compared sample by sample; it is also a drive's computation
delay (a current computed from y_k applied at t_k+1).
"""

from __future__ import annotations

from collections import deque

__all__ = ["ActuationDelay", "MAX_DELAY"]

MAX_DELAY = 100
"""The longest delay accepted, in samples (more is no longer a model of a loop)."""


class ActuationDelay:
    """Call with each computed current, in sample order: returns the current the plant gets now."""

    def __init__(self, samples: int) -> None:
        if not 0 <= samples <= MAX_DELAY:
            raise ValueError(f"actuation delay: expected 0 to {MAX_DELAY} samples but found {samples}")
        self.samples = samples
        self._queue: deque[float] = deque()

    def __call__(self, computed: float) -> float:
        if not self.samples:
            return computed
        queue = self._queue
        queue.append(computed)
        return queue.popleft() if len(queue) > self.samples else queue[0]
