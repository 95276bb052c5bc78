"""Who flies the mission: UAV index <-> system id, and who has dropped out, when and why.

The fleet registry (`gcs.server.fleet`) knows links; the roster knows the
mission. A UAV leaves the mission once and for all: by a scenario failure
(commanded at its step, as in the simulator), by a lost link, or by refusing
a command. It does not come back within the mission even if its link does,
because it missed relays that every other vehicle's knowledge holds
(docs/lockstep.md, Faults); re-admitting it would corrupt the lockstep.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import Enum


class DropReason(Enum):
    """Why a UAV left the mission."""

    FAILURE = "failure"
    """A scenario failure (`failures:` / `--fail`), commanded by the ground station."""
    LOST = "lost"
    """Its link went silent for longer than the link timeout, or it heartbeats but did not
    answer (a report, an acknowledgement) within the report timeout."""
    REFUSED = "refused"
    """It refused the mission or a command, or sent a report the ground station refused."""


@dataclass(frozen=True, slots=True)
class Dropout:
    """A UAV's exit from the mission."""

    uav: int
    """UAV index."""
    sysid: int
    """Its system id."""
    step: int
    """First step at which it is reported not alive."""
    reason: DropReason
    """Why."""
    detail: str = ""
    """What happened, in words (empty when the reason says it all)."""


class Roster:
    """The mission's swarm: `uav_count` UAVs with consecutive system ids from `first_sysid`."""

    def __init__(self, uav_count: int, first_sysid: int) -> None:
        if uav_count < 1 or first_sysid < 1 or first_sysid + uav_count - 1 > 254:
            raise ValueError(
                f"{uav_count} UAVs from system id {first_sysid} do not fit system ids 1..254"
            )
        self.uav_count = uav_count
        self.first_sysid = first_sysid
        self._out: dict[int, Dropout] = {}

    @property
    def sysids(self) -> range:
        """System ids of all UAVs of the mission."""
        return range(self.first_sysid, self.first_sysid + self.uav_count)

    def sysid(self, uav: int) -> int:
        """System id of UAV `uav`."""
        if not 0 <= uav < self.uav_count:
            raise ValueError(f"UAV index {uav} outside 0..{self.uav_count - 1}")
        return self.first_sysid + uav

    def uav(self, sysid: int) -> int | None:
        """UAV index of `sysid`, or None when it is not part of the mission."""
        u = sysid - self.first_sysid
        return u if 0 <= u < self.uav_count else None

    def active(self) -> list[int]:
        """UAV indices still flying the mission, in order."""
        return [u for u in range(self.uav_count) if u not in self._out]

    def is_active(self, uav: int) -> bool:
        """Whether UAV `uav` still flies the mission."""
        return uav not in self._out

    def drop(self, uav: int, step: int, reason: DropReason, detail: str = "") -> Dropout | None:
        """Take UAV `uav` out from `step` on; None if it was out already."""
        if uav in self._out:
            return None
        out = Dropout(uav=uav, sysid=self.sysid(uav), step=step, reason=reason, detail=detail)
        self._out[uav] = out
        return out

    def dropout(self, uav: int) -> Dropout | None:
        """How UAV `uav` left the mission, or None if it has not."""
        return self._out.get(uav)

    @property
    def dropouts(self) -> list[Dropout]:
        """Every exit, in the order of steps and UAVs."""
        return sorted(self._out.values(), key=lambda d: (d.step, d.uav))
