"""Drive vehicles over real UDP links: one link (socket) per vehicle process.

The vehicles of a process (one, or K with ``vehicles run --count K`` /
``vehicles spawn --per-process K``) are one `vehicles.mavlink.squadron.Squadron`
on one `protocol.link.MavlinkLink`: one task polls them up to their next
deadline, feeds them every message that arrives and sends what each answers
from its own system id. Each is still its own MAVLink system (system id,
heartbeat, telemetry, parameters); the ground station relays a step once to
the process and the vehicles decide it in one call.

What arrives passes the vehicle's source check first (`vehicles.mavlink.sources`):
only its ground station, from the address it joined, is obeyed; with a signing
key the link itself drops every packet not signed with it. A message the
vehicle fails on is counted and named in a rate-limited warning, never a
traceback: no packet may stop an autopilot.
"""

from __future__ import annotations

import asyncio
import logging
import time
from dataclasses import dataclass
from pathlib import Path

from protocol.connection import ConnectionSpec, LinkMode
from protocol.link import Address, LinkClosedError, MavlinkLink, open_link
from protocol.peerlog import PeerWarnings
from protocol.processes import stop_on_signals
from protocol.signing import SigningKey
from vehicles.mavlink.sources import GcsGate
from vehicles.mavlink.squadron import Sent, Squadron
from vehicles.mavlink.vehicle import AUTOPILOT_COMPONENT, VehicleConfig

_log = logging.getLogger("vehicles")
_warnings = PeerWarnings(_log)

IDLE_WAIT_S = 1.0
"""Longest wait for a message when the vehicle has nothing scheduled."""
MIN_WAIT_S = 0.001
"""Shortest wait: a zero timeout would not even look at messages already queued."""
MAX_BATCH = 256
"""At most this many messages already received are handled before their answers go out (a
flood is answered in bursts, and the vehicles' own schedule still runs between them)."""
SILENCE_WARNING_S = 5.0
"""Nothing heard for this long: say so, then every SILENCE_REPEAT_S (a vehicle waits for
its ground station forever, heartbeating, and would otherwise wait in silence)."""
SILENCE_REPEAT_S = 60.0
"""How often a lasting silence is said again."""
STOP_DEADLINE_S = 1.0
"""A stop signal ends the process this soon at the latest, even one busy starting up (a
supervisor gives its children 1.5 s before SIGKILL)."""


@dataclass(kw_only=True, slots=True)
class SilenceWatch:
    """Says when a vehicle has heard nothing for a while, and when it hears again."""

    name: str
    """The vehicles' system ids (``3`` or ``1..10``)."""
    connection: ConnectionSpec
    heard_s: float
    """When something last arrived (or the vehicle started)."""
    warned_s: float | None = None
    """When the last warning was given; None: not silent."""

    def heard(self, now_s: float) -> None:
        """Something arrived."""
        if self.warned_s is not None:
            _log.info("vehicle %s: hearing %s again", self.name, self.connection)
        self.heard_s, self.warned_s = now_s, None

    def check(self, now_s: float) -> None:
        """Warn when silent for SILENCE_WARNING_S, again every SILENCE_REPEAT_S."""
        silent_s = now_s - self.heard_s
        if self.warned_s is None:
            due, since = SILENCE_WARNING_S, self.heard_s
        else:
            due, since = SILENCE_REPEAT_S, self.warned_s
        if now_s - since < due:
            return
        self.warned_s = now_s
        hint = (
            "waiting for a ground station to send to it"
            if self.connection.mode is LinkMode.UDPIN
            else "is a ground station (gcs serve) listening there?"
        )
        _log.warning(
            "vehicle %s: nothing heard on %s for %d s: %s",
            self.name,
            self.connection,
            int(silent_s),
            hint,
        )


@dataclass(frozen=True, kw_only=True, slots=True)
class VehicleLaunch:
    """Vehicles to run on one link: what they are, where their ground station is, the log."""

    configs: tuple[VehicleConfig, ...]
    """One vehicle, or the vehicles of one process (`vehicles.mavlink.squadron`)."""
    connection: ConnectionSpec
    """The ground-station link (``udpout:`` to it, or ``udpin:`` to wait for it)."""
    tlog_path: Path | None = None
    """Where to write the .tlog of all their traffic, if anywhere."""
    signing_key: SigningKey | None = None
    """MAVLink 2 signing: sign everything, accept only what is signed with this key."""
    bind_host: str | None = None
    """udpout: the local address to send from (another host's, on a multi-homed machine)."""

    @property
    def name(self) -> str:
        """The vehicles' system ids for the log (``3`` or ``1..10``)."""
        ids = [c.sysid for c in self.configs]
        return str(ids[0]) if len(ids) == 1 else f"{ids[0]}..{ids[-1]}"


def preload() -> None:
    """Load what a process of vehicles runs on beyond its modules, for the processes forked
    after to share: numpy's random generators (a vehicle draws the mission's truth with them
    when it accepts the mission: imported then, they held up the announcement) and the
    MAVLink codec module."""
    import numpy.random  # noqa: F401

    from protocol import codec

    codec.mavlink_module()


def _send_all(link: MavlinkLink, messages: list[Sent], to: Address | None) -> None:
    # a listening vehicle answers its ground station only, not whoever spoke last
    if to is None and link.remote_address is None:
        return  # nobody to talk to yet
    if messages:  # a squadron's burst (telemetry of K vehicles) in few datagrams
        link.send_many([(msg, (sysid, AUTOPILOT_COMPONENT)) for sysid, msg in messages], to)


async def run_vehicle(launch: VehicleLaunch) -> None:
    """Run the vehicles of `launch` on one link until cancelled."""
    first = launch.configs[0]
    name = launch.name
    link = await open_link(
        launch.connection,
        source_system=first.sysid,
        source_component=AUTOPILOT_COMPONENT,
        tlog_path=launch.tlog_path,
        signing_key=launch.signing_key,
        bind_host=launch.bind_host,
    )
    host, port = link.local_address
    signed = "" if launch.signing_key is None else f", signing key {launch.signing_key.fingerprint}"
    _log.info("vehicle %s on %s (local %s:%d%s)", name, launch.connection, host, port, signed)
    squadron = Squadron(launch.configs, now_s=time.monotonic())
    gate = GcsGate.dialling(squadron.sysids, link.remote_address)
    silence = SilenceWatch(name=name, connection=launch.connection, heard_s=time.monotonic())
    errors = 0

    def to() -> Address | None:
        return None if gate.fixed else gate.address

    try:
        while True:
            silence.check(time.monotonic())
            _send_all(link, squadron.poll(time.monotonic()), to())
            deadline = squadron.deadline_s
            if deadline is None:
                wait_s = IDLE_WAIT_S
            else:
                wait_s = max(MIN_WAIT_S, deadline - time.monotonic())
            try:
                # not asyncio.wait_for: in Python 3.11 it drops a cancellation that comes
                # with a message, and a flooded vehicle would then ignore SIGTERM
                async with asyncio.timeout(wait_s):
                    arrived = await link.recv()
            except TimeoutError:
                continue
            # The rest of its datagram too (a step's relays, commands and tick), answered in
            # one burst: one datagram back (acknowledgements and reports), not one per message.
            answers: list[Sent] = []
            for received in [arrived, *link.drain(MAX_BATCH)]:
                now = time.monotonic()
                if not gate.admit(
                    received.message,
                    received.addr,
                    now,
                    gcs_sysid=squadron.lockstep.gcs_sysid,  # SYSID_MYGCS
                    in_mission=squadron.in_mission,
                ):
                    continue
                silence.heard(now)
                try:
                    answers.extend(squadron.receive(received.message, now))
                except Exception as exc:  # a vehicle survives any message, as an autopilot must
                    errors += 1
                    _warnings.warn(
                        f"{name}:error",
                        "vehicle %s: ignored a %s it could not handle: %s",
                        name,
                        received.message.get_type(),
                        f"{type(exc).__name__}: {exc}",
                    )
                    _log.debug("vehicle %s: the error", name, exc_info=True)
            _send_all(link, answers, to())
    except LinkClosedError:
        _log.info("vehicle %s: link closed", name)
    finally:
        link.close()
        _log.info(
            "vehicle %s stopped: %d messages in, %d out, %d malformed datagrams, %d errors, "
            "%d refused (not its ground station), %d refused (signing)",
            name,
            link.stats.messages_in,
            link.stats.messages_out,
            link.stats.malformed_datagrams,
            errors,
            gate.stats.refused,
            0 if link.signing is None else link.signing.stats.refused,
        )


async def run_vehicles(launches: list[VehicleLaunch]) -> int:
    """Run vehicles until SIGINT, SIGTERM or SIGHUP; 0 after a clean stop, 1 if one failed."""
    stop = asyncio.Event()
    restore = stop_on_signals(
        asyncio.get_running_loop(), lambda _: stop.set(), deadline_s=STOP_DEADLINE_S
    )
    try:
        return await _run_until(stop, launches)
    finally:
        restore()


async def _run_until(stop: asyncio.Event, launches: list[VehicleLaunch]) -> int:
    tasks = {
        asyncio.create_task(run_vehicle(launch), name=f"vehicle-{launch.name}"): launch
        for launch in launches
    }

    async def stopped() -> None:
        await stop.wait()

    stopper = asyncio.create_task(stopped(), name="stop")
    failed = False
    pending = set(tasks)
    while pending and not stop.is_set():
        done, _ = await asyncio.wait({*pending, stopper}, return_when=asyncio.FIRST_COMPLETED)
        for task in done - {stopper}:
            pending.discard(task)
            exc = task.exception()
            if exc is not None:
                failed = True
                launch = tasks[task]
                _log.error("vehicle %s on %s failed: %s", launch.name, launch.connection, exc)
    for task in pending:
        task.cancel()
    await asyncio.gather(*pending, return_exceptions=True)
    stopper.cancel()
    return 1 if failed or not stop.is_set() else 0
