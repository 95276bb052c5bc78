"""When lockstep resends a step's relays and tick to a late vehicle (docs/lockstep.md, Resends).

A resend is for a datagram lost on the way, not for a vehicle that is still
computing: resending to a swarm whose step takes 0.8 s every 0.2 s would put
four copies of every bundle on the network per step and slow the step it is
waiting for. So the first resend of a step waits at least `STEP_FACTOR` times
the longest step of the last `WINDOW` steps (tick to the last complete
report), then the interval doubles up to the larger of `MAX_RESEND_S` and
that bound. A lost datagram still costs at most about two step times; a
slow swarm gets no resend at all. The report timeout stretches the same way
(`REPORT_FACTOR`). Sans I/O: durations in, intervals out.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field

MAX_RESEND_S = 1.0
"""Cap of the doubling resend interval, unless the swarm's steps are slower than that."""

STEP_FACTOR = 2.0
"""The first resend waits this many times the recent step time."""

WINDOW = 8
"""Steps whose durations set the pace (the longest of them counts)."""

REPORT_FACTOR = 10.0
"""A report is overdue after the configured report timeout or this many times the recent
step time, whichever is longer: a swarm whose steps take 2 s on a loaded machine is slow,
not lost."""


@dataclass(slots=True)
class ResendPacer:
    """The resend intervals of lockstep's steps, from the steps' measured durations."""

    base_s: float
    """The configured first interval (`ServeConfig.tick_resend_s`)."""
    recent_s: deque[float] = field(default_factory=lambda: deque(maxlen=WINDOW))
    """Durations of the last steps, tick to the last complete report."""
    bundles: int = 0
    """Resends so far: one per late vehicle per resend."""

    def _step_bound_s(self) -> float:
        return STEP_FACTOR * max(self.recent_s, default=0.0)

    def first_s(self) -> float:
        """How long after a tick the first resend may go."""
        return max(self.base_s, self._step_bound_s())

    def next_s(self, interval_s: float) -> float:
        """The interval after `interval_s`: doubled, up to the cap."""
        return min(interval_s * 2.0, max(MAX_RESEND_S, self._step_bound_s()))

    def report_timeout_s(self, configured_s: float) -> float:
        """How long after a tick a vehicle's report may take before it is lost."""
        return max(configured_s, REPORT_FACTOR * max(self.recent_s, default=0.0))

    def resent(self, vehicles: int) -> None:
        """Count a resend to `vehicles` late vehicles."""
        self.bundles += vehicles

    def step_took(self, duration_s: float) -> None:
        """Record how long a step took from its tick to its last complete report."""
        self.recent_s.append(duration_s)
