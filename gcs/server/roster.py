"""Who flies the mission: UAV index <-> system id, and who has dropped out, when and why.

The fleet registry (`gcs.server.fleet`) knows links; the roster knows the
mission. A UAV leaves the mission by a scenario failure (commanded at its
step, as in the simulator), by a lost link, a scenario outage, or by refusing
a command. Only one that left as lost may come back (`readmit`: its link is up
again, or its outage is over), from a later step, with the swarm's knowledge
sent again (`gcs.server.rejoin`); its exit then says when it came back
(`Dropout.back`). A failure or a refusal is for good, and so is a lost UAV
whose scenario failure came while it was out (`drop` seals it).
"""

from __future__ import annotations

from dataclasses import dataclass, replace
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
    back: int | None = None
    """First step at which it was in the mission again (None: it stayed out)."""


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
        self._past: list[Dropout] = []
        self._sealed: set[int] = set()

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
        """Take UAV `uav` out from `step` on; None if it was out already (a failure of a UAV
        that is out keeps it out for good)."""
        if uav in self._out:
            if reason is DropReason.FAILURE:
                self._sealed.add(uav)
            return None
        out = Dropout(uav=uav, sysid=self.sysid(uav), step=step, reason=reason, detail=detail)
        self._out[uav] = out
        return out

    def dropout(self, uav: int) -> Dropout | None:
        """How UAV `uav` is out of the mission now, or None if it is in."""
        return self._out.get(uav)

    def may_return(self, uav: int) -> bool:
        """Whether UAV `uav` is out as lost, after step 0, and may so come back."""
        out = self._out.get(uav)
        return (
            out is not None
            and out.reason is DropReason.LOST
            and out.step >= 1
            and uav not in self._sealed
        )

    def readmit(self, uav: int, step: int) -> Dropout | None:
        """UAV `uav` is in again from `step`: its exit, now with `back`; None if it may not."""
        if not self.may_return(uav) or step <= self._out[uav].step:
            return None
        out = replace(self._out.pop(uav), back=step)
        self._past.append(out)
        return out

    def returnable(self) -> list[Dropout]:
        """The exits of the UAVs that may still come back, in order."""
        return [self._out[u] for u in sorted(self._out) if self.may_return(u)]

    @property
    def dropouts(self) -> list[Dropout]:
        """Every exit, those that ended included, in the order of steps and UAVs."""
        return sorted([*self._past, *self._out.values()], key=lambda d: (d.step, d.uav))
