"""Speed per step: the aircraft reaches its planned cell when the next tick comes.

Charter: the planner's steps are one cell each, straight or diagonal, in
``dt_s``; an aircraft at one cruise speed covers a straight step (1 cell) and
falls 41 % of a cell behind on a diagonal one (issue 20: 350 m per diagonal
step, then position fixes). `SpeedControl` sets the airspeed with
MAV_CMD_DO_CHANGE_SPEED (airspeed, ArduPlane's SPEED_TYPE_AIRSPEED) so that
the remaining distance to the planned cell's centre is flown in the time left
of the step, by the autopilot's own clock (GLOBAL_POSITION_INT.time_boot_ms),
and revises it `updates_per_step` times a step. The speed stays within
`min_m_s..max_m_s` (ArduPlane refuses a speed outside AIRSPEED_MIN..AIRSPEED_MAX
with FAILED). A change smaller than `deadband_m_s` is not sent. ArduPlane
forgets the speed on every mode change (`Mode::enter`), so the first command
of a step is always sent. Sans I/O.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

from protocol import codec
from protocol.codec import MavlinkMessage
from protocol.command import CommandDone, CommandLong, CommandManager
from protocol.sansio import RetryPolicy, Send

SPEED_TYPE_AIRSPEED = 0
"""DO_CHANGE_SPEED param1: airspeed (ArduPlane: new_airspeed_cm, used in AUTO and GUIDED)."""
NO_THROTTLE_CHANGE = -1.0
"""DO_CHANGE_SPEED param3: leave the throttle alone."""


@dataclass(frozen=True, kw_only=True, slots=True)
class SpeedLimits:
    """The airspeeds the companion may ask for, and how often it revises them."""

    min_m_s: float
    """Never slower (at or above the autopilot's AIRSPEED_MIN)."""
    max_m_s: float
    """Never faster (at or below AIRSPEED_MAX)."""
    updates_per_step: int = 5
    """Revise the speed this many times a step (by the autopilot's clock)."""
    deadband_m_s: float = 0.5
    """A revision smaller than this is not sent."""

    def __post_init__(self) -> None:
        if not (math.isfinite(self.min_m_s) and 0 < self.min_m_s <= self.max_m_s):
            raise ValueError(
                f"speed limits: need 0 < min <= max, got {self.min_m_s}..{self.max_m_s}"
            )
        if not (self.updates_per_step >= 1 and self.deadband_m_s >= 0):
            raise ValueError("speed limits: updates_per_step must be >= 1, deadband_m_s >= 0")

    @classmethod
    def around(cls, cruise_m_s: float) -> SpeedLimits:
        """Half to one and a half times the scenario's speed (SITL's plane: 10..30 at 20)."""
        return cls(min_m_s=0.5 * cruise_m_s, max_m_s=1.5 * cruise_m_s)


@dataclass(frozen=True, slots=True)
class SpeedSet:
    """Event: the autopilot accepted (or refused) an airspeed."""

    speed_m_s: float
    accepted: bool
    outcome: str


class SpeedControl:
    """The airspeed of one aircraft, step by step."""

    def __init__(
        self,
        *,
        sysid: int,
        autopilot_component: int,
        source_component: int,
        limits: SpeedLimits,
        ack_policy: RetryPolicy,
    ) -> None:
        self.sysid = sysid
        self.autopilot_component = autopilot_component
        self.limits = limits
        self._commands = CommandManager(
            policy=ack_policy, source_system=sysid, source_component=source_component
        )
        self._goal_km: tuple[float, float] | None = None
        self._arrive_s: float | None = None
        self._next_update_s: float | None = None
        self._dt_s = 0.0
        self.asked_m_s: float | None = None
        """The latest airspeed sent this step (None: none yet)."""
        self.sent = 0
        """DO_CHANGE_SPEED commands submitted (resends not counted)."""
        self._events: list[SpeedSet] = []

    @property
    def deadline_s(self) -> float | None:
        """When `poll` next has work (the companion's monotonic clock)."""
        return self._commands.deadline_s

    def take_events(self) -> list[SpeedSet]:
        """Acceptances and refusals since the last call."""
        events, self._events = self._events, []
        return events

    def step(self, goal_km: tuple[float, float], boot_s: float | None, dt_s: float) -> None:
        """A step began at the autopilot's ``boot_s``: reach ``goal_km`` ``dt_s`` later."""
        self._goal_km = goal_km
        self._arrive_s = None if boot_s is None else boot_s + dt_s
        self._dt_s = dt_s
        self._next_update_s = None
        self.asked_m_s = None

    def stop(self) -> None:
        """No more speed commands (mission over, aircraft down)."""
        self._goal_km = None

    def position(self, here_km: tuple[float, float], boot_s: float, now_s: float) -> list[Send]:
        """A position at the autopilot's ``boot_s``: revise the speed when due."""
        if self._goal_km is None:
            return []
        if self._arrive_s is None:  # the step began before any stamped position
            self._arrive_s = boot_s + self._dt_s
        if self._next_update_s is not None and boot_s < self._next_update_s:
            return []
        self._next_update_s = boot_s + self._dt_s / self.limits.updates_per_step
        # late (the next tick waits for a slower aircraft): what is left, in one update
        left_s = max(self._arrive_s - boot_s, self._dt_s / self.limits.updates_per_step)
        distance_m = 1000.0 * math.dist(here_km, self._goal_km)
        lim = self.limits
        wanted = distance_m / left_s
        speed = min(lim.max_m_s, max(lim.min_m_s, wanted))
        if self.asked_m_s is not None and abs(speed - self.asked_m_s) < lim.deadband_m_s:
            return []
        self.asked_m_s = speed
        self.sent += 1
        request = CommandLong(
            target_system=self.sysid,
            target_component=self.autopilot_component,
            command=codec.mavlink_module().MAV_CMD_DO_CHANGE_SPEED,
            param1=SPEED_TYPE_AIRSPEED,
            param2=round(speed, 1),
            param3=NO_THROTTLE_CHANGE,
        )
        return self._handle(self._commands.submit(request, now_s))

    def receive(self, msg: MavlinkMessage, now_s: float) -> list[Send]:
        """A message from the autopilot (its COMMAND_ACKs matter)."""
        return self._handle(self._commands.receive(msg, now_s))

    def poll(self, now_s: float) -> list[Send]:
        """Resends of an unacknowledged speed."""
        return self._handle(self._commands.poll(now_s))

    def _handle(self, actions: Sequence[object]) -> list[Send]:
        out: list[Send] = []
        for action in actions:
            if isinstance(action, Send):
                out.append(action)
            elif isinstance(action, CommandDone) and action.outcome.name != "SUPERSEDED":
                speed = float(getattr(action.request, "param2", math.nan))
                self._events.append(SpeedSet(speed, action.outcome.accepted, action.outcome.name))
        return out
