"""The start checks: what the companion relies on of its autopilot, checked before it flies.

Charter: `StartChecks` asks the autopilot for what the checks need and judges
its answers, once, before the companion takes part in a mission. It relies on
and therefore requires (an ERROR stops the companion):

- an ArduPilot autopilot (MAV_AUTOPILOT_ARDUPILOTMEGA) on a plane (MAV_TYPE
  fixed wing or VTOL): GUIDED is Plane's custom mode 15, which the commands
  and the mode checks assume;
- COMMAND_INT among its AUTOPILOT_VERSION capabilities (DO_REPOSITION goes as
  COMMAND_INT) when it answers; silence is only a warning, older firmware;
- a GLOBAL_POSITION_INT inside the scenario's area: otherwise the scenario's
  origin is not where the aircraft is (SITL's home is CMAC, the paper
  scenario's origin) and every cell would be wrong.

It reports, without stopping (the ground station's set-up or the pilot changes
them): the mode and arming state, whether the GLOBAL_POSITION_INT rate could be
set, and the geofence (FENCE_ENABLE). Sans I/O.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from enum import Enum

from protocol import codec
from protocol.codec import MavlinkMessage
from protocol.command import CommandDone, CommandLong, CommandManager
from protocol.sansio import RetryPolicy, RetryTimer, Send
from scenarios.model import Scenario
from vehicles.companion.autopilot import AutopilotView

PLANE_TYPES = frozenset({1, *range(19, 26)})
"""MAV_TYPE fixed wing and the VTOL types ArduPlane (QuadPlane) reports."""
ARDUPILOT = 3
"""MAV_AUTOPILOT_ARDUPILOTMEGA."""
GLOBAL_POSITION_INT = 33
GPS_RAW_INT = 24
SYS_STATUS = 1
AUTOPILOT_VERSION = 148
READINESS_RATE_HZ = 2.0
"""GPS_RAW_INT and SYS_STATUS are asked for at this rate while the checks wait on them."""
FENCE_PARAM = "FENCE_ENABLE"
_PARAM_POLICY = RetryPolicy(timeout_s=1.0, backoff=1.0, max_timeout_s=1.0, max_attempts=3)


class Level(Enum):
    """How a finding bears on flying."""

    OK = "ok"
    NOTE = "note"
    WARNING = "warning"
    ERROR = "error"


@dataclass(frozen=True, slots=True)
class Finding:
    """One result of the start checks."""

    level: Level
    text: str


class StartChecks:
    """Ask, wait, judge: the autopilot as the companion needs it."""

    def __init__(
        self,
        *,
        scenario: Scenario,
        view: AutopilotView,
        component: int,
        rate_hz: float,
        timeout_s: float,
        ack_policy: RetryPolicy,
        ready_timeout_s: float = 120.0,
        progress_period_s: float = 5.0,
    ) -> None:
        assert view.sysid is not None and view.component is not None
        self.scenario = scenario
        self.view = view
        self.rate_hz = rate_hz
        self.timeout_s = timeout_s
        self.ready_timeout_s = ready_timeout_s
        """How long to wait for a 3-D fix, a healthy EKF and a position after the fix."""
        self.progress_period_s = progress_period_s
        """While waiting for them, say what is missing this often."""
        self.progress: list[str] = []
        """What the checks are waiting for, said every `progress_period_s` (taken by the
        companion)."""
        self._intervals = [(GPS_RAW_INT, READINESS_RATE_HZ), (SYS_STATUS, READINESS_RATE_HZ)]
        """Asked for after GLOBAL_POSITION_INT, one at a time, unless they stream already."""
        self._interval_of: int | None = GLOBAL_POSITION_INT
        """The message whose SET_MESSAGE_INTERVAL is in flight (None: none)."""
        self._interval_results: dict[int, CommandDone] = {}
        self._started_s = 0.0
        self._ready_deadline_s: float | None = None
        self._next_progress_s: float | None = None
        self._target = (view.sysid, view.component)
        self._commands = CommandManager(
            policy=ack_policy, source_system=view.sysid, source_component=component
        )
        self._param = RetryTimer(_PARAM_POLICY)
        self._deadline_s: float | None = None
        self._outcomes: dict[int, CommandDone] = {}
        self.fence: float | None = None
        """FENCE_ENABLE as the autopilot answered it (None: no answer)."""
        self.findings: list[Finding] = []
        self.done = False

    @property
    def passed(self) -> bool:
        """Done, and nothing the companion relies on is missing."""
        return self.done and not any(f.level is Level.ERROR for f in self.findings)

    @property
    def deadline_s(self) -> float | None:
        """When `poll` next has work."""
        if self.done:
            return None
        times = (
            self._commands.deadline_s,
            self._param.deadline_s,
            self._deadline_s,
            self._ready_deadline_s,
            self._next_progress_s,
        )
        return min((t for t in times if t is not None), default=None)

    def start(self, now_s: float) -> list[Send]:
        """Send the requests: position rate, AUTOPILOT_VERSION, FENCE_ENABLE."""
        m = codec.mavlink_module()
        system, component = self._target
        self._started_s = now_s
        self._deadline_s = now_s + self.timeout_s
        self._ready_deadline_s = now_s + self.ready_timeout_s
        self._next_progress_s = now_s + self.progress_period_s
        out: list[Send] = []
        first = self._next_interval()
        assert first is not None
        for request in (
            first,
            CommandLong(
                target_system=system,
                target_component=component,
                command=m.MAV_CMD_REQUEST_MESSAGE,
                param1=AUTOPILOT_VERSION,
            ),
        ):
            out.extend(self._sends(self._commands.submit(request, now_s), now_s))
        read = codec.message(
            "param_request_read", system, component, FENCE_PARAM.encode("ascii"), -1
        )
        out.append(self._param.send(Send(read, system, component), now_s))
        return out

    def _next_interval(self) -> CommandLong | None:
        """SET_MESSAGE_INTERVAL of the next message to ask for (one transaction at a time)."""
        m = codec.mavlink_module()
        if self._interval_of == GLOBAL_POSITION_INT and not self._interval_results:
            msg_id, rate_hz = GLOBAL_POSITION_INT, self.rate_hz
        else:
            heard = {GPS_RAW_INT: self.view.gps_fix_type, SYS_STATUS: self.view.sensors_health}
            waiting = [(i, r) for i, r in self._intervals if heard[i] is None]
            self._intervals = waiting[1:]
            if not waiting:
                self._interval_of = None
                return None
            msg_id, rate_hz = waiting[0]
        self._interval_of = msg_id
        system, component = self._target
        return CommandLong(
            target_system=system,
            target_component=component,
            command=m.MAV_CMD_SET_MESSAGE_INTERVAL,
            param1=msg_id,
            param2=1e6 / rate_hz,
        )

    def receive(self, msg: MavlinkMessage, now_s: float) -> list[Send]:
        """An autopilot message: acks of the requests, the parameter's value."""
        if self.done:
            return []
        out = self._sends(self._commands.receive(msg, now_s), now_s)
        if msg.get_type() == "PARAM_VALUE" and _param_id(msg) == FENCE_PARAM:
            self.fence = float(msg.param_value)
            self._param.stop()
        self._maybe_finish(now_s)
        return out

    def poll(self, now_s: float) -> list[Send]:
        """Resends, and the verdict once everything is in or the time is up."""
        if self.done:
            return []
        out = self._sends(self._commands.poll(now_s), now_s)
        if self._param.expired(now_s):
            if self._param.exhausted:
                self._param.stop()
            else:
                out.append(self._param.resend(now_s))
        self._maybe_finish(now_s)
        return out

    def _sends(self, actions: Sequence[object], now_s: float) -> list[Send]:
        m = codec.mavlink_module()
        out = []
        for action in actions:
            if isinstance(action, Send):
                out.append(action)
            elif isinstance(action, CommandDone):
                command = action.request.command
                if command == m.MAV_CMD_SET_MESSAGE_INTERVAL:
                    if self._interval_of is not None:
                        self._interval_results[self._interval_of] = action
                    following = self._next_interval()
                    if following is not None:
                        out.extend(self._sends(self._commands.submit(following, now_s), now_s))
                    continue
                self._outcomes[command] = action
        return out

    def _maybe_finish(self, now_s: float) -> None:
        if self._ready_deadline_s is None:
            return  # not started
        missing = self.not_ready()
        if missing and self._next_progress_s is not None and now_s >= self._next_progress_s:
            waited_s = now_s - self._started_s
            self.progress.append(f"waited {waited_s:.0f} s for: {', '.join(missing)}")
            self._next_progress_s = now_s + self.progress_period_s
        if self._deadline_s is not None:  # the requests
            if self._asking() and now_s < self._deadline_s:
                return
            self._deadline_s = None
        if missing and now_s < self._ready_deadline_s and not self._unflyable():
            return
        self.done = True
        self._ready_deadline_s = self._next_progress_s = None
        self.findings = self._judge()

    def _unflyable(self) -> bool:
        """Not an ArduPilot plane: no fix would make it one, so judge without waiting."""
        beat = self.view.beat
        return beat is not None and (
            beat.autopilot != ARDUPILOT or beat.mav_type not in PLANE_TYPES
        )

    def _asking(self) -> bool:
        """Some request is still unanswered."""
        m = codec.mavlink_module()
        version = self._outcomes.get(m.MAV_CMD_REQUEST_MESSAGE)
        return (
            self._interval_of is not None
            or version is None
            or (version.outcome.accepted and self.view.capabilities is None)
            or self._param.deadline_s is not None
            or self.view.position is None
        )

    def not_ready(self) -> list[str]:
        """What the aircraft still lacks before its position can be judged (empty: ready)."""
        view, out = self.view, []
        fix = view.gps_fix_type
        if fix is None:
            out.append("GPS_RAW_INT")
        elif view.fix_s is None:
            out.append(f"3-D GPS fix (fix type {fix})")
        ekf = view.ekf_healthy()
        if ekf is None:
            out.append("SYS_STATUS")
        elif not ekf:
            out.append("healthy EKF (SYS_STATUS AHRS)")
        if view.fix_s is not None and not view.position_after_fix():
            out.append("position after the fix")
        return out

    def _judge(self) -> list[Finding]:
        view, out = self.view, []
        beat = view.beat
        assert beat is not None  # the view adopted the autopilot on its HEARTBEAT
        if beat.autopilot != ARDUPILOT:
            out.append(_error(f"autopilot type {beat.autopilot} is not ArduPilot (3): its modes"))
        if beat.mav_type not in PLANE_TYPES:
            out.append(_error(f"vehicle type {beat.mav_type} is not a plane (1, or VTOL 19-25)"))
        else:
            out.append(Finding(Level.OK, f"ArduPilot plane, system id {view.sysid}"))
        command_int = view.has_capability("COMMAND_INT")
        if command_int is None:
            out.append(_warning("no AUTOPILOT_VERSION: COMMAND_INT support not confirmed"))
        elif not command_int:
            out.append(_error("AUTOPILOT_VERSION lacks COMMAND_INT: DO_REPOSITION cannot be sent"))
        position = view.position
        missing = self.not_ready()
        if missing:
            out.append(
                _error(
                    f"not ready after {self.ready_timeout_s:g} s: no {', '.join(missing)} "
                    "(the position is not believed before)"
                )
            )
        elif position is None:
            out.append(
                _error("no GLOBAL_POSITION_INT: set SRn_POSITION or allow SET_MESSAGE_INTERVAL")
            )
        elif not position.in_area:
            origin = self.scenario.origin
            out.append(
                _error(
                    f"the aircraft at {position.lat_deg:.6f}, {position.lon_deg:.6f} is outside "
                    f"the scenario's area (south-west corner {origin.lat_deg}, {origin.lon_deg})"
                )
            )
        else:
            out.append(Finding(Level.OK, f"position in cell {position.cell}"))
        interval = self._interval_results.get(GLOBAL_POSITION_INT)
        if interval is None or not interval.outcome.accepted:
            said = "no answer" if interval is None else interval.outcome.name
            out.append(_warning(f"GLOBAL_POSITION_INT rate not set ({said}): set SRn_POSITION"))
        if self.fence is None:
            out.append(_warning(f"no {FENCE_PARAM} parameter: the autopilot's geofence is unknown"))
        elif self.fence < 0.5:
            out.append(
                _warning(f"{FENCE_PARAM}=0: geofence off; the scenario's area is not enforced")
            )
        else:
            out.append(Finding(Level.OK, f"{FENCE_PARAM}={self.fence:g}"))
        state = f"mode {beat.mode_name}, {'armed' if beat.armed else 'disarmed'}"
        out.append(
            Finding(
                Level.NOTE,
                f"{state}: steering starts when the autopilot accepts it (GUIDED and armed); "
                "the companion never changes the mode",
            )
        )
        return out


def _param_id(msg: MavlinkMessage) -> str:
    raw = msg.param_id
    if isinstance(raw, bytes | bytearray):
        raw = bytes(raw).decode("ascii", "replace")
    return str(raw).rstrip("\0")


def _error(text: str) -> Finding:
    return Finding(Level.ERROR, text)


def _warning(text: str) -> Finding:
    return Finding(Level.WARNING, text)
