"""The ground station's I/O shell: its UDP links, receive loops, heartbeats, link watch.

Everything the server does over the network goes through here, and nothing
here knows what a mission is. The receive loop dispatches each packet once:
to the fleet registry (who sent it, is it a refused duplicate), to the
commander (COMMAND_ACK), and to the current `Listener` (private messages,
STATUSTEXT, links lost and back), which is the mission. Background tasks
heartbeat at 1 Hz, declare silent links lost and drive command retries; they
run in one TaskGroup with the mission, so an error in any of them ends the
mission and every task with it.

A swarm of more than 254 vehicles flies in several MAVLink networks, one link
(UDP port) each (`protocol.networks`); the station names every vehicle by its
key (`gcs.server.roster`: the system id, plus 256 x its network), and only
here does a key become a link, an address and a system id on the wire.

Sends are addressed by the registry's address of a system id, never by
`protocol.link`'s peer table: the link learns a peer from every packet, so a
second process with the same system id would otherwise capture the first
one's traffic.

What peers say reaches stderr through `protocol.peerlog.PeerWarnings`:
escaped (a STATUSTEXT may hold terminal escapes) and rate-limited (a flood of
refused packets is a count, not a screenful).
"""

from __future__ import annotations

import asyncio
import logging
import time
from collections.abc import Awaitable, Callable, Coroutine, Iterable, Iterator, Sequence
from dataclasses import dataclass
from typing import Any, Protocol, TypeVar

from gcs.server.commands import Commander
from gcs.server.config import GCS_SYSTEM_ID, ServeConfig
from gcs.server.errors import MissionError
from gcs.server.fleet import FleetRegistry, Heard, Heartbeat, Position
from gcs.server.pace import TIMED_MESSAGES, AutopilotClocks
from gcs.server.params import ParamValues
from gcs.server.roster import NETWORK_KEY, key_name, key_network, key_sysid, vehicle_key
from protocol import ardupilot, encoding
from protocol.codec import MavlinkMessage
from protocol.geo import e7_to_deg
from protocol.link import Address, LinkClosedError, MavlinkLink, Received, join_packets
from protocol.messages import PlannerStatus, PrivateMessage, SquadronStatus
from protocol.peerlog import PeerWarnings
from protocol.statustext import StatustextAssembler

_log = logging.getLogger("gcs.server")

MAX_TEXTS_PER_SYSTEM = 64
"""Distinct STATUSTEXTs remembered per system (to show each once); beyond, rate-limited only."""

T = TypeVar("T")

UNREAD_MESSAGES = frozenset({1, 24, 30, 42, 74})
"""SYS_STATUS, GPS_RAW_INT, ATTITUDE, MISSION_CURRENT, VFR_HUD: telemetry the station has
no use for, logged but not decoded (`MavlinkLink.skip_msgids`); five of the eight messages
a vehicle streams by default, so most of a large swarm's receive cost."""

_ARMED_FLAG = 128
"""MAV_MODE_FLAG_SAFETY_ARMED."""

_SEVERITY_WARNING = 4
"""MAV_SEVERITY_WARNING: texts this severe or worse are logged as warnings."""

_AUTOPILOT_INVALID = 8
"""MAV_AUTOPILOT_INVALID: the HEARTBEAT of a component that is not an autopilot."""


class Listener(Protocol):
    """What the mission wants to hear of the traffic."""

    def private(self, sysid: int, message: PrivateMessage) -> None:
        """A private message from an accepted system."""

    def statustext(self, sysid: int, severity: int, text: str) -> None:
        """A STATUSTEXT from an accepted system."""

    def lost(self, sysid: int) -> None:
        """A system's link was declared lost."""

    def arrived(self, sysid: int) -> None:
        """A system was heard for the first time."""

    def back(self, sysid: int) -> None:
        """A lost system spoke again (from its own address, or rebound to a new one)."""


@dataclass(slots=True)
class StationStats:
    """What the station counted beyond `protocol.link.LinkStats`."""

    refused_packets: int = 0
    """Packets dropped because their system id is registered at another address."""
    bad_private: int = 0
    """Private messages of our dialect whose values our types refuse."""
    unregistered_packets: int = 0
    """Packets of system ids not registered (by a HEARTBEAT) yet: ignored."""
    foreign_entries: int = 0
    """HLAPF_SQUADRON_STATUS entries for a vehicle not registered at the message's address."""


class Station:
    """The UDP links of a fleet, one per MAVLink network."""

    def __init__(
        self,
        links: MavlinkLink | Sequence[MavlinkLink],
        config: ServeConfig,
        *,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self.links = [links] if isinstance(links, MavlinkLink) else list(links)
        """Network j's link is `links[j]`."""
        for link in self.links:
            link.skip_msgids = UNREAD_MESSAGES
        self.config = config
        self.clock = clock
        self.fleet = FleetRegistry(link_timeout_s=config.link_timeout_s)
        self.commander = Commander(
            self.send_to,
            policy=config.command_policy,
            source_system=GCS_SYSTEM_ID,
            source_component=ardupilot.GCS_COMPONENT,
            clock=clock,
        )
        self.listener: Listener | None = None
        """Who hears private messages and link events; the mission sets itself."""
        self.changed = asyncio.Event()
        """Set whenever a system is registered, lost or back; waiters clear it."""
        self.stats = StationStats()
        self.clocks = AutopilotClocks(speedup=config.speedup)
        """Each autopilot's time_boot_ms: real time is paced by it (`gcs.server.pace`)."""
        self.params = ParamValues()
        """PARAM_VALUEs the vehicles sent (the take-off reads TKOFF_ALT)."""
        self._said: dict[int, set[str]] = {}
        self._peer_log = PeerWarnings(_log)
        self._texts = StatustextAssembler()
        self._greet: set[tuple[int, Address]] = set()
        """(network, address) of systems heard first since the messages in hand came in: each
        gets one HEARTBEAT of ours once they are dispatched (`_greet_new`)."""

    @property
    def link(self) -> MavlinkLink:
        """Network 0's link (the only one of a swarm of up to 254)."""
        return self.links[0]

    # --- sending ----------------------------------------------------------------

    def send_to(self, sysid: int, message: MavlinkMessage) -> None:
        """Send a message to the registered address of vehicle key `sysid` (dropped if unknown);
        a `target_system` is the key's system id on the wire."""
        link = self.fleet.get(sysid)
        if link is None:
            _log.debug("no address for %s; message %s dropped", key_name(sysid), message)
            return
        if getattr(message, "target_system", 0) == sysid and sysid >= NETWORK_KEY:
            message.target_system = key_sysid(sysid)  # type: ignore[attr-defined]
        self.links[key_network(sysid)].send(message, link.address)

    def planner_component(self, sysid: int) -> int:
        """Where `sysid`'s onboard planner listens: the component its reports come from."""
        link = self.fleet.get(sysid)
        if link is None or link.planner_component is None:
            return ardupilot.AUTOPILOT_COMPONENT
        return link.planner_component

    def send_bundle(self, sysids: Iterable[int], messages: Sequence[PrivateMessage]) -> None:
        """Send the same packets to each of `sysids`, packed once, in as few datagrams as fit.

        Vehicles behind one bridge share its address: they get one copy, as the
        packets carry no target and the bridge passes them to every vehicle.
        """
        by_network: dict[int, list[int]] = {}
        for sysid in sysids:
            by_network.setdefault(key_network(sysid), []).append(sysid)
        built: list[MavlinkMessage] | None = None  # once for every network's link
        for network, keys in sorted(by_network.items()):
            link = self.links[network]
            addresses = self._addresses(keys)
            if not addresses:
                continue
            if built is None:
                built = [encoding.to_mavlink(m) for m in messages]
            datagrams = join_packets(link.pack(m) for m in built)
            for address in addresses:
                for data in datagrams:
                    link.send(data, address)

    def cork(self) -> None:
        """Hold every link's sends until `uncork` (`MavlinkLink.cork`): one datagram per
        address for a burst sent in several calls."""
        for link in self.links:
            link.cork()

    def uncork(self) -> None:
        """Send what `cork` held."""
        for link in self.links:
            link.uncork()

    def _addresses(self, sysids: Iterable[int]) -> list[Address]:
        found = (self.fleet.get(s) for s in sysids)
        return list(dict.fromkeys(link.address for link in found if link is not None))

    # --- receiving --------------------------------------------------------------

    def dispatch(self, received: Received, network: int = 0) -> None:
        """Handle one received message (on `network`'s link)."""
        msg = received.message
        sysid = vehicle_key(network, msg.get_srcSystem())
        kind = msg.get_type()
        verdict = self.fleet.heard(
            sysid,
            msg.get_srcComponent(),
            received.addr,
            self.clock(),
            heartbeat=kind == "HEARTBEAT",
        )
        if self._admitted(sysid, verdict, received):
            self._absorb(sysid, kind, msg, received.addr)

    def _admitted(self, sysid: int, verdict: Heard, received: Received) -> bool:
        """Whether the fleet's `verdict` on a packet lets it in; arrivals and returns told."""
        if verdict is Heard.UNREGISTERED:
            self.stats.unregistered_packets += 1
            return False
        if verdict is Heard.DUPLICATE:
            self._refuse(sysid, received)
            return False
        if verdict is Heard.MOVED:
            _log.warning(
                "%s: its first address fell silent before the mission; now at %s:%d",
                key_name(sysid),
                *received.addr,
            )
        if verdict in (Heard.NEW, Heard.MOVED):
            _log.info("%s heard at %s:%d", key_name(sysid), *received.addr)
            # our HEARTBEAT at once, not up to a period later: its GCS failsafe is armed from
            # now on (it tracks us from our first HEARTBEAT, as ArduPilot does); one to an
            # address for all the systems heard first there in the same burst, which share
            # it (a process of 250 vehicles got 250, each delivered to all 250)
            if not self._greet:
                asyncio.get_running_loop().call_soon(self._greet_new)
            self._greet.add((key_network(sysid), received.addr))
            self.changed.set()
            if self.listener is not None:
                self.listener.arrived(sysid)
        elif verdict in (Heard.BACK, Heard.REBOUND):
            if verdict is Heard.REBOUND:
                _log.warning(
                    "%s: link lost at its first address, back from %s:%d",
                    key_name(sysid),
                    *received.addr,
                )
            self.changed.set()
            if self.listener is not None:
                self.listener.back(sysid)
        return True

    def _greet_new(self) -> None:
        """One HEARTBEAT of ours to each address where systems were heard first just now."""
        greet, self._greet = self._greet, set()
        for network, address in sorted(greet):
            self.links[network].send(ardupilot.gcs_heartbeat(), address)

    def _absorb(self, sysid: int, kind: str, msg: Any, address: Address) -> None:
        """What one admitted message of `sysid` tells the fleet, the commander or the listener."""
        if kind in TIMED_MESSAGES:
            self.clocks.heard(sysid, int(msg.time_boot_ms))
        if kind == "HEARTBEAT" and msg.autopilot != _AUTOPILOT_INVALID:
            # the autopilot's, not a companion's or a gimbal's on the same system
            self.fleet.heartbeat(
                sysid,
                Heartbeat(
                    mav_type=msg.type,
                    autopilot=msg.autopilot,
                    custom_mode=msg.custom_mode,
                    armed=bool(msg.base_mode & _ARMED_FLAG),
                    system_status=msg.system_status,
                ),
            )
        elif kind == "GLOBAL_POSITION_INT":
            self.fleet.position(
                sysid,
                Position(
                    lat_deg=e7_to_deg(msg.lat),
                    lon_deg=e7_to_deg(msg.lon),
                    relative_alt_m=msg.relative_alt / 1000.0,
                    heading_deg=None if msg.hdg == 65535 else msg.hdg / 100.0,
                ),
            )
        elif kind == "COMMAND_ACK":
            self.commander.receive(msg, source=sysid)
        elif kind == "PARAM_VALUE":
            self.params.heard(sysid, _param_id(msg.param_id), float(msg.param_value))
        elif kind == "STATUSTEXT":
            text = self._texts.add(msg)  # None until the last chunk of a long text
            if text is not None:
                self._say(sysid, int(msg.severity), text)
                if self.listener is not None:
                    self.listener.statustext(sysid, int(msg.severity), text)
        elif msg.get_msgId() in encoding.PRIVATE_MESSAGE_IDS:
            self._private(sysid, kind, msg, address)

    def _private(self, sysid: int, kind: str, msg: Any, address: Address) -> None:
        """One of our HLAPF_* messages, decoded and checked, to the listener (a squadron's
        status as its vehicles' own, `_squadron`)."""
        if kind == "HLAPF_PLANNER_STATUS":  # the planner's own (a payload's are not)
            self.fleet[sysid].planner_component = msg.get_srcComponent()
        try:
            typed = encoding.from_mavlink(msg)
        except ValueError as exc:
            self.stats.bad_private += 1
            self._peer_log.warn(
                f"bad-private:{sysid}", "%s sent a bad %s: %s", key_name(sysid), kind, str(exc)
            )
            return
        if typed is None or self.listener is None:
            return
        if isinstance(typed, SquadronStatus):
            for key, status in self._squadron(sysid, typed, address, msg.get_srcComponent()):
                self.listener.private(key, status)
        else:
            self.listener.private(sysid, typed)

    def _squadron(
        self, sysid: int, squadron: SquadronStatus, address: Address, component: int
    ) -> Iterator[tuple[int, PlannerStatus]]:
        """The entries of `sysid`'s HLAPF_SQUADRON_STATUS, each as its vehicle's own status:
        only those of vehicles registered at `address`, the endpoint they all share (the
        trust a packet of theirs gets), and only when `sysid` is one of them (as `gcs check`
        reads the log); the others counted and said (rate-limited, per sender)."""
        network = key_network(sysid)
        sender_named = key_sysid(sysid) in squadron.vehicle_ids
        for status in squadron.statuses():
            key = vehicle_key(network, status.vehicle_id)
            link = self.fleet.get(key)
            if not sender_named or link is None or link.address != address:
                self.stats.foreign_entries += 1
                self._peer_log.warn(
                    f"foreign-entry:{sysid}",
                    "%s reported for %s, not registered at %s:%d: its entry ignored",
                    key_name(sysid),
                    key_name(key),
                    *address,
                )
                continue
            link.planner_component = component
            yield key, status

    def _say(self, sysid: int, severity: int, text: str) -> None:
        # A vehicle repeats itself (e.g. answering each repeated announcement):
        # show each distinct text once per system (up to a bound), escaped, rate-limited.
        said = self._said.setdefault(sysid, set())
        if text in said:
            return
        if len(said) < MAX_TEXTS_PER_SYSTEM:
            said.add(text)
        level = logging.WARNING if severity <= _SEVERITY_WARNING else logging.INFO
        self._peer_log.warn(f"text:{sysid}", "%s says: %s", key_name(sysid), text, level=level)

    def _refuse(self, sysid: int, received: Received) -> None:
        self.stats.refused_packets += 1
        key = (sysid, received.addr)
        if self.fleet.refused.get(key) == 1:  # say it once per address
            owner = self.fleet[sysid].address
            when = "the mission has started" if self.fleet.frozen else "it is alive"
            self._peer_log.warn(
                "duplicate",
                "refused %s from %s:%d: that id is registered at %s:%d and %s "
                "(two systems with one system id: a misconfigured vehicle, or someone "
                "else's; signing (--signing-key) keeps the latter out)",
                key_name(sysid),
                *received.addr,
                *owner,
                when,
                level=logging.ERROR,
            )

    async def receive_loop(self, network: int = 0) -> None:
        """Background task: dispatch every message `network`'s link receives until it closes."""
        try:
            async for received in self.links[network]:
                self.dispatch(received, network)
        except LinkClosedError:
            return

    async def heartbeat_loop(self) -> None:
        """Background task: our HEARTBEAT to every connected system, at 1 Hz."""
        while True:
            connected = self.fleet.connected()
            for network, link in enumerate(self.links):
                beat = ardupilot.gcs_heartbeat()
                addresses = self._addresses(s for s in connected if key_network(s) == network)
                remote = link.remote_address
                if remote is not None and remote not in addresses:
                    addresses.append(remote)  # dialled out (--connect): the bridge learns of us
                for address in addresses:
                    link.send(beat, address)
            await asyncio.sleep(self.config.heartbeat_period_s)

    async def link_watch(self) -> None:
        """Background task: declare silent links lost, as soon as they time out."""
        while True:
            now = self.clock()
            for sysid in self.fleet.check_links(now):
                _log.warning(
                    "%s: link lost (silent for more than %g s)",
                    key_name(sysid),
                    self.config.link_timeout_s,
                )
                self.commander.abandon(sysid)
                self.changed.set()
                if self.listener is not None:
                    self.listener.lost(sysid)
            due = self.fleet.next_timeout_s()
            wait_s = 0.25 if due is None else min(0.25, max(0.01, due - now + 0.001))
            await asyncio.sleep(wait_s)

    # --- lifecycle ----------------------------------------------------------------

    async def run(
        self,
        body: Callable[[], Awaitable[T]],
        watchers: Sequence[Callable[[], Coroutine[Any, Any, None]]] = (),
    ) -> T:
        """Run `body` with the background tasks; the first error of any ends them all.

        `watchers` run beside it (e.g. the spawned vehicles' exit watch); an
        error from one aborts the mission, their normal return does not.
        """
        result: list[T] = []

        async def main() -> None:
            try:
                result.append(await body())
            finally:
                for task in background:
                    task.cancel()

        try:
            async with asyncio.TaskGroup() as group:
                background = [
                    *(
                        group.create_task(self.receive_loop(j), name=f"gcs-receive-{j}")
                        for j in range(len(self.links))
                    ),
                    group.create_task(self.heartbeat_loop(), name="gcs-heartbeat"),
                    group.create_task(self.link_watch(), name="gcs-link-watch"),
                    group.create_task(self.commander.timers(), name="gcs-command-timers"),
                    *(group.create_task(w(), name="gcs-watcher") for w in watchers),
                ]
                group.create_task(main(), name="gcs-mission")
        except BaseExceptionGroup as group_error:
            raise _first_error(group_error) from None
        return result[0]


def _param_id(raw: object) -> str:
    if isinstance(raw, bytes | bytearray):
        raw = bytes(raw).split(b"\0", 1)[0].decode("ascii", "replace")
    return str(raw).rstrip("\0")


def _first_error(group: BaseExceptionGroup[BaseException]) -> BaseException:
    """The error to report from a TaskGroup: a MissionError first, else the first one."""
    errors = list(_leaves(group))
    for error in errors:
        if isinstance(error, MissionError):
            return error
    return errors[0]


def _leaves(group: BaseExceptionGroup[BaseException]) -> Iterable[BaseException]:
    for error in group.exceptions:
        if isinstance(error, BaseExceptionGroup):
            yield from _leaves(error)
        else:
            yield error
