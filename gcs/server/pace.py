"""The autopilots' own clocks: real time paced by what the aircraft have flown.

Charter: a SITL instance asked for ``--speedup 10`` may run at 6.9x; a
ground station that ticks on its own wall clock then gives the aircraft less
time per step than the scenario's ``dt_s`` and they fall behind the plan.
`AutopilotClocks` reads the ``time_boot_ms`` every autopilot stamps on its
GLOBAL_POSITION_INT and SYSTEM_TIME (ArduPilot's SITL counts simulated time
there) and says how much mission time has passed since the mission clock
started: the least of the active autopilots', so a step ends only when the
slowest aircraft had its ``dt_s``. A vehicle that never stamps a time
(a simulated vehicle of an older build, a fake) is counted on the wall clock
times the configured speed-up. Sans I/O: times come in, seconds go out.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

TIMED_MESSAGES = frozenset({"GLOBAL_POSITION_INT", "SYSTEM_TIME"})
"""Messages whose ``time_boot_ms`` is the autopilot's clock."""

_WRAP_MS = 2**32
"""time_boot_ms is a uint32: it wraps after 49.7 days."""


@dataclass(slots=True)
class _Stamp:
    boot_s: float
    """The autopilot's latest time since boot."""
    base_s: float | None = None
    """Its time since boot when the mission clock started (None: not started)."""


class AutopilotClocks:
    """Mission time from each autopilot's time_boot_ms, or the wall clock for the silent."""

    def __init__(self, *, speedup: float) -> None:
        self.speedup = speedup
        """Simulated seconds per wall second assumed for a vehicle that stamps no time."""
        self._stamps: dict[int, _Stamp] = {}
        self._start_wall_s: float | None = None

    def heard(self, sysid: int, time_boot_ms: int) -> None:
        """An autopilot's message stamped ``time_boot_ms``."""
        boot_s = time_boot_ms / 1000.0
        stamp = self._stamps.get(sysid)
        if stamp is None:
            self._stamps[sysid] = _Stamp(boot_s)
            return
        if boot_s + 1.0 < stamp.boot_s and stamp.boot_s * 1000.0 > _WRAP_MS - 60_000:
            boot_s += _WRAP_MS / 1000.0  # the counter wrapped
        if boot_s < stamp.boot_s:
            if stamp.base_s is not None and stamp.boot_s - boot_s > 1.0:
                # a reboot: keep the mission time it had reached
                stamp.base_s = boot_s - (stamp.boot_s - stamp.base_s)
                stamp.boot_s = boot_s
            return  # an older packet arriving late
        stamp.boot_s = boot_s

    def start(self, now_wall_s: float) -> None:
        """Mission time 0 is now, for every autopilot heard so far and any heard later."""
        self._start_wall_s = now_wall_s
        for stamp in self._stamps.values():
            stamp.base_s = stamp.boot_s

    def elapsed_s(self, sysids: Iterable[int], now_wall_s: float) -> float:
        """Mission time since `start`: the least of the autopilots of ``sysids``."""
        assert self._start_wall_s is not None, "start the mission clock first"
        wall_s = (now_wall_s - self._start_wall_s) * self.speedup
        times = []
        for sysid in sysids:
            stamp = self._stamps.get(sysid)
            if stamp is None:
                times.append(wall_s)
                continue
            if stamp.base_s is None:  # first heard after the start
                stamp.base_s = stamp.boot_s
            times.append(stamp.boot_s - stamp.base_s)
        return min(times, default=wall_s)

    def stamped(self, sysid: int) -> bool:
        """Whether ``sysid`` stamps its messages with its own clock."""
        return sysid in self._stamps
