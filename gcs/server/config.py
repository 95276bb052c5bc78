"""The ground station's run-time settings, one documented attribute each.

Kept apart from the scenario: the scenario says what mission is flown and is
hashed into the run's identity; these say how this ground station talks to its
vehicles (timeouts, clocks, retries) and never change a lockstep result.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from enum import Enum

from protocol.ardupilot import MAX_STREAM_RATE_HZ
from protocol.networks import MAX_VEHICLE_SYSID
from protocol.sansio import RetryPolicy
from protocol.signing import SigningKey
from scenarios.schema import MAX_UAVS

GCS_SYSTEM_ID = 255
"""Our MAVLink system id (docs/lockstep.md: the ground station is system 255)."""


class Takeoff(Enum):
    """How the set-up gets the aircraft into the air (`gcs.server.takeoff`)."""

    MODE = "mode"
    """ArduPlane: mode TAKEOFF, arm, climb to TKOFF_ALT, then GUIDED."""
    COMMAND = "command"
    """GUIDED, arm, MAV_CMD_NAV_TAKEOFF: a QuadPlane (`vehicles spawn --takeoff-command`)."""
    NONE = "none"
    """Airborne already: GUIDED and arm only (ACCEPTED when armed)."""


def _command_policy() -> RetryPolicy:
    # Loopback answers in well under a millisecond; a radio link in tens of ms.
    # Resending after 0.25 s, capped at 1 s, keeps a lost packet cheap while the
    # link timeout (seconds) stays the judge of a vehicle that is really gone.
    return RetryPolicy(timeout_s=0.25, backoff=2.0, max_timeout_s=1.0, max_attempts=10)


@dataclass(frozen=True, kw_only=True)
class ServeConfig:
    """How `gcs serve` runs a mission; defaults are those of the command line."""

    listen: str = "udpin:0.0.0.0:14550"
    """Connection string of our UDP socket (vehicles send to it)."""
    connect: str | None = None
    """udpout:HOST:PORT: dial out to a MAVLink bridge (MAVProxy's ``--out=udpin:``, a
    mavlink-router UDP server) instead of listening; every vehicle is behind that address."""
    expect: int | None = None
    """Vehicles to wait for before the mission starts; None: the scenario's uavs.count."""
    first_sysid: int = 1
    """System id of UAV 0; UAV u is first_sysid + u (in each network, from its first UAV)."""
    network_size: int | None = None
    """UAVs per MAVLink network (`protocol.networks`); None: as many as the system ids from
    `first_sysid` allow (254 from 1). Network j is one more link, on the port + j."""
    link_timeout_s: float = 5.0
    """A vehicle silent this long is lost (ground stations use 3.5-5 s)."""
    discovery_timeout_s: float = 60.0
    """How long to wait for every expected vehicle's first HEARTBEAT."""
    setup_timeout_s: float = 30.0
    """How long the mission announcement, priors and take-off may take."""
    heartbeat_period_s: float = 1.0
    """Our own HEARTBEAT period (1 Hz, as ground stations send)."""
    announce_period_s: float = 1.0
    """HLAPF_MISSION_START is repeated this often until every vehicle answered."""
    tick_resend_s: float = 0.2
    """Lockstep: a vehicle whose report is incomplete this long after the tick gets the
    relays and the tick again (doubling up to 1 s)."""
    command_policy: RetryPolicy = field(default_factory=_command_policy)
    """Resend timing of COMMAND_LONG/COMMAND_INT (mode, arm, take-off, reposition)."""
    realtime: bool = False
    """Real-time mode: tick on the wall clock, never wait for a report beyond the period."""
    takeoff: Takeoff = Takeoff.MODE
    """How the set-up takes off (ArduPlane's way by default)."""
    takeoff_timeout_s: float = 300.0
    """`Takeoff.MODE`: how long arming (waiting for the pre-arm checks) and the climb to
    TKOFF_ALT may take, for every aircraft together."""
    progress_period_s: float = 5.0
    """While waiting for the aircraft (the climb), say how far each got this often."""
    step_s: float = 1.0
    """Real-time mode: mission time of one step (the scenario's dt in flight)."""
    speedup: float = 1.0
    """Real-time mode: wall-clock speed-up; a step lasts step_s / speedup seconds."""
    mission_id: int | None = None
    """Mission id to announce; None draws a fresh one, so packets of an earlier run
    cannot enter this one."""
    report_timeout_s: float = 10.0
    """Lockstep: a vehicle whose report of a step (or acknowledgement of an assignment)
    is not complete this long after the tick is out of the mission as lost, even if it
    heartbeats: a vehicle that talks but does not fly the mission must not hang it."""
    rejoin: bool = True
    """A vehicle that comes back after its link was lost is re-admitted at the next step,
    the swarm's knowledge sent again (`gcs.server.rejoin`); False: it stays out."""
    stream_rate_hz: int | None = None
    """After the take-off, ask every vehicle to stream its telemetry at this rate
    (REQUEST_DATA_STREAM, all groups; 0: heartbeats only), as MAVProxy's `set streamrate`
    does; None: the vehicles' own rates. The lockstep mission needs none of it; a swarm of
    hundreds spends most of its CPU on it otherwise (docs/lockstep.md, Scale)."""
    lockstep_cpu: int | None = None
    """Lockstep: the CPU the ground station runs the steps on, beside its one vehicle process
    (`protocol.affinity`); None: wherever the scheduler puts it."""
    signing_key: SigningKey | None = field(default=None, repr=False)
    """MAVLink 2 signing: sign every packet and accept only packets signed with this key
    (None: signing off)."""

    def __post_init__(self) -> None:
        for name in (
            "link_timeout_s",
            "discovery_timeout_s",
            "setup_timeout_s",
            "heartbeat_period_s",
            "announce_period_s",
            "tick_resend_s",
            "takeoff_timeout_s",
            "progress_period_s",
            "report_timeout_s",
            "step_s",
            "speedup",
        ):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"ServeConfig.{name}: must be > 0, got {value}")
        if self.expect is not None and not 1 <= self.expect <= MAX_UAVS:
            raise ValueError(f"ServeConfig.expect: must be in 1..{MAX_UAVS}, got {self.expect}")
        if not 1 <= self.first_sysid <= MAX_VEHICLE_SYSID:
            raise ValueError(
                f"ServeConfig.first_sysid: must be in 1..{MAX_VEHICLE_SYSID}, "
                f"got {self.first_sysid}"
            )
        room = MAX_VEHICLE_SYSID - self.first_sysid + 1
        if self.network_size is not None and not 1 <= self.network_size <= room:
            raise ValueError(
                f"ServeConfig.network_size: must be in 1..{room} (system ids "
                f"{self.first_sysid}..{MAX_VEHICLE_SYSID}), got {self.network_size}"
            )
        if self.stream_rate_hz is not None and not 0 <= self.stream_rate_hz <= MAX_STREAM_RATE_HZ:
            raise ValueError(
                f"ServeConfig.stream_rate_hz: must be in 0..{MAX_STREAM_RATE_HZ}, "
                f"got {self.stream_rate_hz}"
            )
        if self.realtime and self.stream_rate_hz == 0:
            raise ValueError(
                "ServeConfig.stream_rate_hz: 0 stops the telemetry real time paces the steps by "
                "(the autopilots' time_boot_ms)"
            )
        if self.lockstep_cpu is not None and self.lockstep_cpu < 0:
            raise ValueError(f"ServeConfig.lockstep_cpu: must be >= 0, got {self.lockstep_cpu}")
        if self.mission_id is not None and not 0 <= self.mission_id < 2**32:
            raise ValueError(f"ServeConfig.mission_id: must be a uint32, got {self.mission_id}")

    @property
    def connection(self) -> str:
        """The connection string our link is opened with: `connect`, else `listen`."""
        return self.listen if self.connect is None else self.connect

    @property
    def period_s(self) -> float:
        """Real-time mode: wall seconds between two ticks."""
        return self.step_s / self.speedup
