"""Drive a `Companion` over real UDP links: the autopilot's, and the ground station's.

One task reads each link into one queue; the loop feeds the companion every
message with the side it came from, polls it up to its deadline and sends
what it packs. With one link (no ``--gcs``: a router such as mavlink-router
or MAVProxy delivers both the autopilot's and the ground station's traffic
on it) the side of a message is told by its system id: the ground station's
(SYSID_MYGCS) or not.

On a link that dials out (udpout) only its remote is heard: a packet from any
other address is dropped and counted (`refused`), so nobody but the autopilot
and the ground station (or the router carrying them) reaches the planner.
With a signing key both links sign and accept only signed packets.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import time
from dataclasses import dataclass
from pathlib import Path

from protocol.connection import ConnectionSpec
from protocol.link import LinkClosedError, MavlinkLink, Received, open_link
from protocol.peerlog import PeerWarnings
from protocol.processes import stop_on_signals
from protocol.signing import SigningKey
from vehicles.companion.config import CompanionConfig
from vehicles.companion.core import Companion, Outbox, Phase, Side

_log = logging.getLogger("vehicles.companion")
_warnings = PeerWarnings(_log)

IDLE_WAIT_S = 1.0
MIN_WAIT_S = 0.001
EXIT_CHECKS_FAILED = 1
STOP_DEADLINE_S = 1.0
"""A stop signal ends the companion this soon at the latest, however busy it is."""


@dataclass(frozen=True, kw_only=True, slots=True)
class CompanionLaunch:
    """One companion to run."""

    config: CompanionConfig
    autopilot: ConnectionSpec
    """The autopilot's link (or a router's, carrying the ground station's traffic too)."""
    gcs: ConnectionSpec | None = None
    """The ground station's link; with it the companion forwards between the two."""
    tlog_path: Path | None = None
    """A .tlog of the autopilot link's traffic (the ground station link's goes to
    ``<stem>-gcs.tlog`` beside it)."""
    signing_key: SigningKey | None = None
    """MAVLink 2 signing on both links (the autopilot must hold the key too)."""


async def _pump(
    link: MavlinkLink,
    side: Side,
    queue: asyncio.Queue[tuple[Side, Received]],
    refused: list[int],
) -> None:
    remote = link.remote_address
    with contextlib.suppress(LinkClosedError):
        async for received in link:
            if remote is not None and received.addr != remote:
                refused[0] += 1  # not the peer this link dials: nobody we talk to
                continue
            queue.put_nowait((side, received))


async def _open_links(launch: CompanionLaunch) -> tuple[MavlinkLink, MavlinkLink | None]:
    """The link to the autopilot and, with `launch.gcs`, the one to the ground station."""
    tlog = launch.tlog_path

    async def one(connection: ConnectionSpec, tlog_path: Path | None, link_id: int) -> MavlinkLink:
        return await open_link(
            connection,
            source_system=0,
            source_component=launch.config.component,
            tlog_path=tlog_path,
            signing_key=launch.signing_key,
            link_id=link_id,
        )

    autopilot = await one(launch.autopilot, tlog, 0)
    if launch.gcs is None:
        return autopilot, None
    gcs_tlog = None if tlog is None else tlog.with_name(f"{tlog.stem}-gcs{tlog.suffix}")
    return autopilot, await one(launch.gcs, gcs_tlog, 1)


async def run_companion(launch: CompanionLaunch) -> int:
    """Run until SIGINT, SIGTERM or SIGHUP (0), or until the start checks fail (1)."""
    config = launch.config
    autopilot, gcs = await _open_links(launch)
    _log.info(
        "companion: autopilot on %s%s",
        launch.autopilot,
        "" if launch.gcs is None else f", ground station on {launch.gcs}",
    )
    stop = asyncio.Event()
    restore = stop_on_signals(
        asyncio.get_running_loop(), lambda _: stop.set(), deadline_s=STOP_DEADLINE_S
    )
    queue: asyncio.Queue[tuple[Side, Received]] = asyncio.Queue()
    refused = [0]
    pumps = [asyncio.create_task(_pump(autopilot, Side.AUTOPILOT, queue, refused))]
    if gcs is not None:
        pumps.append(asyncio.create_task(_pump(gcs, Side.GCS, queue, refused)))
    companion = Companion(config, now_s=time.monotonic(), forward=gcs is not None)

    def send(out: Outbox) -> None:
        for data in out.autopilot:
            autopilot.send(data)
        for data in out.gcs:
            (autopilot if gcs is None else gcs).send(data)

    stopper = asyncio.create_task(stop.wait())
    try:
        while not stop.is_set():
            send(companion.poll(time.monotonic()))
            if companion.phase is Phase.FAILED:
                return EXIT_CHECKS_FAILED
            deadline = companion.deadline_s
            wait_s = IDLE_WAIT_S if deadline is None else deadline - time.monotonic()
            getter = asyncio.create_task(queue.get())
            done, _ = await asyncio.wait(
                {getter, stopper},
                timeout=min(IDLE_WAIT_S, max(MIN_WAIT_S, wait_s)),
                return_when=asyncio.FIRST_COMPLETED,
            )
            if getter not in done:
                getter.cancel()
                continue
            side, received = getter.result()
            if gcs is None and received.message.get_srcSystem() == config.gcs_sysid:
                side = Side.GCS
            try:
                send(companion.receive(side, received.message, time.monotonic()))
            except Exception as exc:  # one bad message must not take the planner down
                _warnings.warn(
                    "error",
                    "companion: ignored a %s it could not handle: %s",
                    received.message.get_type(),
                    f"{type(exc).__name__}: {exc}",
                )
                _log.debug("companion: the error", exc_info=True)
        return 0
    finally:
        restore()
        stopper.cancel()
        for task in pumps:
            task.cancel()
        autopilot.close()
        if gcs is not None:
            gcs.close()
        s = companion.stats
        steering = companion.steering
        _log.info(
            "companion stopped: %d assignments, %d targets sent (%d refused), "
            "%d position fixes, %d packets up, %d down, %d refused (foreign address)",
            s.assignments,
            0 if steering is None else steering.sent,
            0 if steering is None else steering.refused_total,
            companion.hooks.fixes,
            s.forwarded_up,
            s.forwarded_down,
            refused[0],
        )
