"""The fleet registry: every MAVLink system we hear, keyed by system id, and its link health.

Sans I/O, like the protocol's state machines: the station feeds it what it
receives (`heard`, `heartbeat`, `position`) with a monotonic time, and asks it
which links went silent (`check_links`). It never assumes a single vehicle and
never decides who flies the mission (that is `gcs.server.roster`); it answers
"who is this, where does it live, is its link up".

One system id lives at one UDP address, and only a HEARTBEAT registers it
there: any other packet of an unknown system id is ignored (`unregistered`).
A packet with a known system id from another address is a second process with
the same id (or a foreign system reusing it); the registry refuses it rather
than let it steal the first one's replies, because `protocol.link` would
otherwise route to whichever spoke last.

Before the mission starts (`freeze`), the first claimant of a system id does
not keep it for good: if it falls silent for the link timeout, the next
address that heartbeats with that id takes it over; while both heartbeat, the
id is `contested` and discovery does not count it (the operator is told who
claims it). From `freeze` on, the registered address keeps its id while its
link is up, because the mission's relays and commands are bound to it; once
the link is lost, a HEARTBEAT of that id from another address rebinds it there
(`Heard.REBOUND`): a vehicle whose source port changed (a NAT rebinding, a
restarted router) comes back. With signing only a holder of the key can.

A silent system is lost after `link_timeout_s` (ground stations use 3.5-5 s);
when it speaks again from its own address its link is up again, and the
caller learns it came back.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import Enum

from protocol.link import Address


class LinkState(Enum):
    """Health of one system's link."""

    CONNECTED = "connected"
    LOST = "lost"


class Heard(Enum):
    """What a received packet meant to the registry."""

    NEW = "new"
    """First packet of this system id: registered at its address."""
    KNOWN = "known"
    """A packet of a registered system from its address."""
    BACK = "back"
    """A packet of a system whose link was lost: the link is up again."""
    DUPLICATE = "duplicate"
    """The system id is registered at another address: refused, ignore the packet."""
    MOVED = "moved"
    """Before the mission, a system id whose address fell silent heartbeats from another
    one: registered there now, as if new."""
    UNREGISTERED = "unregistered"
    """An unknown system id in a packet that is not a HEARTBEAT: ignore the packet."""
    REBOUND = "rebound"
    """After the mission started, a lost system heartbeats from another address: it lives
    there now, and its link is up again (as BACK)."""


@dataclass(slots=True)
class Heartbeat:
    """The last HEARTBEAT of a system, in the fields a ground station shows."""

    mav_type: int
    """MAV_TYPE (1 fixed wing, 6 GCS, ...)."""
    autopilot: int
    """MAV_AUTOPILOT (3 ArduPilot)."""
    custom_mode: int
    """Autopilot-specific mode number (ArduPlane GUIDED = 15)."""
    armed: bool
    """MAV_MODE_FLAG_SAFETY_ARMED is set."""
    system_status: int
    """MAV_STATE."""


@dataclass(slots=True)
class Position:
    """The last GLOBAL_POSITION_INT of a system."""

    lat_deg: float
    """WGS84 latitude."""
    lon_deg: float
    """WGS84 longitude."""
    relative_alt_m: float
    """Altitude above home."""
    heading_deg: float | None
    """Compass heading, None when unknown (65535 on the wire)."""


@dataclass(slots=True)
class VehicleLink:
    """What the registry knows of one system id."""

    sysid: int
    """MAVLink system id."""
    address: Address
    """The UDP address its packets come from; replies go there."""
    first_heard_s: float
    """When its first packet arrived (monotonic seconds)."""
    last_heard_s: float
    """When its latest packet arrived."""
    components: set[int]
    """Component ids seen from it."""
    state: LinkState = LinkState.CONNECTED
    """Link health."""
    lost_s: float | None = None
    """When the link was declared lost (None: never, or it is up again)."""
    heartbeat: Heartbeat | None = None
    """Its latest HEARTBEAT (None: none yet)."""
    position: Position | None = None
    """Its latest GLOBAL_POSITION_INT (None: none yet)."""
    planner_component: int | None = None
    """The component that speaks our dialect (the simulated vehicle's autopilot, 1, or a
    companion computer, 191): the cloud server's assignments go there."""
    packets: int = 0
    """Packets accepted from it."""

    @property
    def connected(self) -> bool:
        """Whether its link is up."""
        return self.state is LinkState.CONNECTED


class FleetRegistry:
    """All systems heard on the ground station's port."""

    def __init__(self, *, link_timeout_s: float) -> None:
        if not link_timeout_s > 0:
            raise ValueError(f"link_timeout_s: must be > 0, got {link_timeout_s}")
        self.link_timeout_s = link_timeout_s
        self._links: dict[int, VehicleLink] = {}
        self.refused: dict[tuple[int, Address], int] = {}
        """(system id, address) of refused duplicates -> packets dropped."""
        self.unregistered = 0
        """Packets of unknown system ids that were not a HEARTBEAT (ignored)."""
        self.frozen = False
        """The mission has started: no system id moves to another address any more."""
        self._rivals: dict[int, dict[Address, float]] = {}

    def __contains__(self, sysid: object) -> bool:
        return sysid in self._links

    def __getitem__(self, sysid: int) -> VehicleLink:
        return self._links[sysid]

    def get(self, sysid: int) -> VehicleLink | None:
        """The record of `sysid`, or None if never heard."""
        return self._links.get(sysid)

    @property
    def sysids(self) -> list[int]:
        """Every registered system id, in order."""
        return sorted(self._links)

    def connected(self) -> list[int]:
        """System ids whose link is up, in order."""
        return [s for s in sorted(self._links) if self._links[s].connected]

    def freeze(self) -> None:
        """The mission starts: every registered system id stays at its address."""
        self.frozen = True

    def heard(
        self,
        sysid: int,
        component: int,
        address: Address,
        now_s: float,
        *,
        heartbeat: bool = True,
    ) -> Heard:
        """Account for one valid packet from (`sysid`, `component`) at `address`.

        `heartbeat`: the packet is a HEARTBEAT, which alone may register a system id.
        """
        link = self._links.get(sysid)
        if link is None:
            if not heartbeat:
                self.unregistered += 1
                return Heard.UNREGISTERED
            self._links[sysid] = self._new_link(sysid, component, address, now_s)
            return Heard.NEW
        if link.address != address:
            if heartbeat and not self.frozen and now_s - link.last_heard_s > self.link_timeout_s:
                self._links[sysid] = self._new_link(sysid, component, address, now_s)
                self._rivals.pop(sysid, None)
                return Heard.MOVED
            if heartbeat and self.frozen and link.state is LinkState.LOST:
                link.address = address
                link.state = LinkState.CONNECTED
                link.lost_s = None
                link.last_heard_s = max(link.last_heard_s, now_s)
                link.components.add(component)
                link.packets += 1
                return Heard.REBOUND
            key = (sysid, address)
            self.refused[key] = self.refused.get(key, 0) + 1
            if heartbeat:
                self._rivals.setdefault(sysid, {})[address] = now_s
            return Heard.DUPLICATE
        link.last_heard_s = max(link.last_heard_s, now_s)
        link.components.add(component)
        link.packets += 1
        if link.state is LinkState.LOST:
            link.state = LinkState.CONNECTED
            link.lost_s = None
            return Heard.BACK
        return Heard.KNOWN

    @staticmethod
    def _new_link(sysid: int, component: int, address: Address, now_s: float) -> VehicleLink:
        return VehicleLink(
            sysid=sysid,
            address=address,
            first_heard_s=now_s,
            last_heard_s=now_s,
            components={component},
            packets=1,
        )

    def contested(self, sysid: int, now_s: float) -> list[Address]:
        """Other addresses that heartbeat with `sysid` within the link timeout (rivals of its
        registered address), in order."""
        rivals = self._rivals.get(sysid, {})
        return sorted(a for a, t in rivals.items() if now_s - t <= self.link_timeout_s)

    def heartbeat(self, sysid: int, beat: Heartbeat) -> None:
        """Store a system's latest HEARTBEAT (after `heard` accepted its packet)."""
        self._links[sysid].heartbeat = beat

    def position(self, sysid: int, position: Position) -> None:
        """Store a system's latest GLOBAL_POSITION_INT (after `heard` accepted it)."""
        self._links[sysid].position = position

    def check_links(self, now_s: float) -> list[int]:
        """Declare lost every connected system silent for longer than the timeout.

        Returns the system ids lost by this call, in order.
        """
        lost = []
        for sysid in sorted(self._links):
            link = self._links[sysid]
            if link.connected and now_s - link.last_heard_s > self.link_timeout_s:
                link.state = LinkState.LOST
                link.lost_s = now_s
                lost.append(sysid)
        return lost

    def next_timeout_s(self) -> float | None:
        """The earliest time a connected link may be declared lost (None: no link up)."""
        times = [
            link.last_heard_s + self.link_timeout_s
            for link in self._links.values()
            if link.connected
        ]
        return min(times, default=None)
