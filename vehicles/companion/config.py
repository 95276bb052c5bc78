"""What one companion is and how it behaves; defaults are those of `vehicles attach`."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from enum import Enum

from protocol.sansio import RetryPolicy
from scenarios.model import Scenario
from vehicles.companion.speed import SpeedLimits
from vehicles.mavlink.failsafe import FailsafeParams

ONBOARD_COMPUTER = 191
"""MAV_COMP_ID_ONBOARD_COMPUTER: the companion's component id on the autopilot's system."""


class DetectionSource(Enum):
    """Where the companion's detections come from."""

    SIM = "sim"
    """The scenario's simulated truth at the aircraft's cell (SITL and HIL tests)."""
    PAYLOAD = "payload"
    """HLAPF_TARGET_DETECTION / HLAPF_THREAT_DETECTION from another component (a real payload)."""


def _ack_policy() -> RetryPolicy:
    # The autopilot is beside us (serial or loopback): an ack comes in milliseconds.
    return RetryPolicy(timeout_s=0.25, backoff=2.0, max_timeout_s=1.0, max_attempts=4)


def _refusal_policy() -> RetryPolicy:
    # A refusal (wrong mode, disarmed) lasts until someone changes the autopilot's
    # state: retry soon, then slower, and never give up while the target stands.
    return RetryPolicy(timeout_s=0.25, backoff=2.0, max_timeout_s=2.0, max_attempts=1000)


@dataclass(frozen=True, kw_only=True)
class CompanionConfig:
    """One companion beside one autopilot."""

    scenario: Scenario
    """The mission's scenario, as the ground station's (its hash must match)."""
    sysid: int | None = None
    """Insist on this autopilot system id (None: the first autopilot heard)."""
    component: int = ONBOARD_COMPUTER
    """Our component id on the autopilot's system."""
    detections: DetectionSource = DetectionSource.SIM
    """Where detections come from."""
    gcs_sysid: int = 255
    """Only this system may start a mission (SYSID_MYGCS)."""
    tolerance_cells: int = 1
    """The aircraft is on the plan while within this many cells (Chebyshev) of it; farther,
    the planner takes the aircraft's own position instead of its plan."""
    lookahead_cells: int = 1
    """The guided target lies this many cells beyond the planned cell along its heading, so
    that the aircraft flies through the cell instead of circling in it."""
    speed_control: bool = True
    """Set the airspeed each step (DO_CHANGE_SPEED) so that the aircraft reaches its planned
    cell at the next tick, diagonals included (`vehicles.companion.speed`)."""
    min_speed_m_s: float | None = None
    """The slowest airspeed asked for (None: half the scenario's uavs.speed_m_s)."""
    max_speed_m_s: float | None = None
    """The fastest airspeed asked for (None: 1.5 times uavs.speed_m_s; keep it at or below
    the autopilot's AIRSPEED_MAX, which refuses faster)."""
    position_rate_hz: float = 10.0
    """GLOBAL_POSITION_INT rate asked of the autopilot (SET_MESSAGE_INTERVAL)."""
    check_timeout_s: float = 10.0
    """How long the start checks wait for the autopilot's answers."""
    ready_timeout_s: float = 120.0
    """How long the start checks wait for a 3-D GPS fix, a healthy EKF and a position after
    the fix (SITL needs tens of seconds after boot) before they judge."""
    progress_period_s: float = 5.0
    """While the start checks wait, they say what is missing this often."""
    stale_s: float = 5.0
    """The autopilot's position or heartbeat older than this is not believed."""
    ack_policy: RetryPolicy = field(default_factory=_ack_policy)
    """Resends of a command the autopilot has not acknowledged."""
    refusal_policy: RetryPolicy = field(default_factory=_refusal_policy)
    """Back-off between attempts of a guided target the autopilot refused."""
    heartbeat_period_s: float = 1.0
    """Our HEARTBEAT period."""
    failsafe: FailsafeParams = field(default_factory=FailsafeParams)
    """Loss of the ground station: the autopilot is put in CIRCLE after the short timeout
    and RTL after the long one (`vehicles.companion.failsafe`); `enabled=0` turns it off."""

    def speed_limits(self) -> SpeedLimits:
        """The airspeeds `SpeedControl` may ask for."""
        around = SpeedLimits.around(self.scenario.uavs.speed_m_s)
        return SpeedLimits(
            min_m_s=around.min_m_s if self.min_speed_m_s is None else self.min_speed_m_s,
            max_m_s=around.max_m_s if self.max_speed_m_s is None else self.max_speed_m_s,
        )

    def __post_init__(self) -> None:
        if self.sysid is not None and not 1 <= self.sysid <= 254:
            raise ValueError(f"sysid: must be in 1..254, got {self.sysid}")
        if not 1 <= self.component <= 255:
            raise ValueError(f"component: must be in 1..255, got {self.component}")
        if self.tolerance_cells < 0 or self.lookahead_cells < 0:
            raise ValueError("tolerance_cells and lookahead_cells: must be >= 0")
        for name in (
            "position_rate_hz",
            "check_timeout_s",
            "ready_timeout_s",
            "progress_period_s",
            "stale_s",
            "heartbeat_period_s",
        ):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"{name}: must be > 0, got {value}")
        self.speed_limits()  # raises on a bad range
