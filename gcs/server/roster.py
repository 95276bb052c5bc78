"""Who flies the mission: UAV index <-> vehicle key, and who has dropped out, when and why.

A vehicle's key is its system id in network 0 and `NETWORK_KEY` x j + its
system id in network j (a swarm of more than 254 UAVs flies in several
MAVLink networks, `protocol.networks`): the whole ground station names a
vehicle by its key, and only the station's links turn it back into a network
and a system id on the wire.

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

    @property
    def sysids(self) -> list[int]:
        """Keys of all UAVs of the mission, in UAV order."""
        return [self.sysid(u) for u in range(self.uav_count)]

    def sysid(self, uav: int) -> int:
        """The key of UAV `uav` (its system id in network 0)."""
        if not 0 <= uav < self.uav_count:
            raise ValueError(f"UAV index {uav} outside 0..{self.uav_count - 1}")
        return self.layout.key_of(uav)

    def uav(self, sysid: int) -> int | None:
        """UAV index of key `sysid`, or None when it is not part of the mission."""
        return self.layout.uav_of_key(sysid)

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
