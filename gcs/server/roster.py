"""Who flies the mission: UAV index <-> vehicle key, and who has dropped out, when and why.

A vehicle's key is its system id in network 0 and `NETWORK_KEY` x j + its
system id in network j (a swarm of more than 254 UAVs flies in several
MAVLink networks, `protocol.networks`): the whole ground station names a
vehicle by its key, and only the station's links turn it back into a network
and a system id on the wire.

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

from protocol.networks import (
    NETWORK_KEY,
    SwarmLayout,
    key_name,
    key_network,
    key_sysid,
    vehicle_key,
)

__all__ = [
    "NETWORK_KEY",
    "DropReason",
    "Dropout",
    "Roster",
    "key_name",
    "key_network",
    "key_sysid",
    "vehicle_key",
]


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
    """Its key (its system id in network 0: `key_name`)."""
    step: int
    """First step at which it is reported not alive."""
    reason: DropReason
    """Why."""
    detail: str = ""
    """What happened, in words (empty when the reason says it all)."""
    back: int | None = None
    """First step at which it was in the mission again (None: it stayed out)."""


class Roster:
    """The mission's swarm: `uav_count` UAVs with consecutive system ids from `first_sysid`
    in each of its networks (`network_size` UAVs each; one network when None and they fit)."""

    def __init__(self, uav_count: int, first_sysid: int, network_size: int | None = None) -> None:
        self.layout = SwarmLayout(
            uav_count=uav_count, first_sysid=first_sysid, network_size=network_size
        )
        """Which network and system id each UAV has."""
        self.uav_count = uav_count
        self.first_sysid = first_sysid
        self._out: dict[int, Dropout] = {}
        self._keys = [self.layout.key_of(u) for u in range(uav_count)]
        self._uavs = {key: u for u, key in enumerate(self._keys)}
        self._past: list[Dropout] = []
        self._sealed: set[int] = set()

    @property
    def sysids(self) -> list[int]:
        """Keys of all UAVs of the mission, in UAV order."""
        return list(self._keys)

    def sysid(self, uav: int) -> int:
        """The key of UAV `uav` (its system id in network 0)."""
        if not 0 <= uav < self.uav_count:
            raise ValueError(f"UAV index {uav} outside 0..{self.uav_count - 1}")
        return self._keys[uav]

    def uav(self, sysid: int) -> int | None:
        """UAV index of key `sysid`, or None when it is not part of the mission."""
        return self._uavs.get(sysid)

    def active(self) -> list[int]:
        """UAV indices still flying the mission, in order."""
        return [u for u in range(self.uav_count) if u not in self._out]

    def active_keys(self) -> list[int]:
        """Keys of the UAVs still flying the mission, in order."""
        out = self._out
        return [key for u, key in enumerate(self._keys) if u not in out]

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

    def exits(self) -> tuple[list[Dropout], list[Dropout], list[int]]:
        """The roster's whole state, for a checkpoint (`gcs.server.checkpoint`): the exits
        that stand, those that ended (the UAV came back), and the UAVs out for good."""
        return [self._out[u] for u in sorted(self._out)], list(self._past), sorted(self._sealed)

    def restore(self, out: list[Dropout], past: list[Dropout], sealed: list[int]) -> None:
        """Take the state `exits` gave (a resumed mission)."""
        self._out = {d.uav: d for d in out}
        self._past = list(past)
        self._sealed = set(sealed)

    @property
    def dropouts(self) -> list[Dropout]:
        """Every exit, those that ended included, in the order of steps and UAVs."""
        return sorted([*self._past, *self._out.values()], key=lambda d: (d.step, d.uav))
