"""One companion: the onboard planner beside an autopilot that has none, sans I/O.

Charter: `Companion` is the program `vehicles attach` runs on a companion
computer. It is its own MAVLink component (191, MAV_COMP_ID_ONBOARD_COMPUTER)
on the autopilot's system, whose id it learns from the autopilot's HEARTBEAT.
Once the start checks pass (`checks`), it is the vehicle of docs/lockstep.md
to the ground station: the same `LockstepPlanner` as the simulated vehicles
decides every step (no second copy of the planning), with `AircraftHooks`
taking the aircraft's own position when it is off the plan and sensing where
the aircraft is; each step's next cell becomes a guided target for the
autopilot (`steering`); the ground station's assignment (DO_REPOSITION to our
component) becomes eq. (14)'s goal; the reports and statuses go to the ground
station under the autopilot's system id and our component id.

Everything comes in through `receive(side, msg, now_s)` and `poll(now_s)` and
goes out as packed bytes in an `Outbox`, to the autopilot or to the ground
station. With two links the companion also forwards between them
(`routing`); with one (a router such as mavlink-router does the routing) it
does not.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field
from enum import Enum
from typing import Any

from protocol import codec, encoding
from protocol.codec import MavlinkMessage
from protocol.geo import scenario_geo
from protocol.messages import PrivateMessage
from protocol.sansio import Send
from scenarios.load import scenario_hash
from vehicles.companion import routing
from vehicles.companion.autopilot import AutopilotView
from vehicles.companion.checks import Finding, Level, StartChecks
from vehicles.companion.config import CompanionConfig, DetectionSource
from vehicles.companion.detections import PayloadDetections, Sensor, TruthDetections
from vehicles.companion.failsafe import CompanionFailsafe, ModeRefused
from vehicles.companion.speed import SpeedControl
from vehicles.companion.steering import Accepted, Refused, Steering, guided_target
from vehicles.companion.tracking import AircraftHooks
from vehicles.mavlink.commands import AMSL_FRAMES, RELATIVE_FRAMES, CommandRequest
from vehicles.mavlink.failsafe import Entered, Stage
from vehicles.mavlink.lockstep import LockstepPlanner, StatusText

_log = logging.getLogger("vehicles.companion")

STATUSTEXT_CHUNK = 50
MAV_SEVERITY = {"error": 3, "warning": 4, "notice": 5, "info": 6}
_LEVEL_SEVERITY = {
    Level.ERROR: MAV_SEVERITY["error"],
    Level.WARNING: MAV_SEVERITY["warning"],
    Level.NOTE: MAV_SEVERITY["notice"],
    Level.OK: MAV_SEVERITY["info"],
}


class Side(Enum):
    """Which way a message came, or goes."""

    AUTOPILOT = "autopilot"
    GCS = "gcs"


class Phase(Enum):
    """Where the companion stands."""

    WAITING = "waiting for the autopilot"
    CHECKING = "checking the autopilot"
    READY = "ready"
    FAILED = "start checks failed"


@dataclass
class Outbox:
    """Packed packets to send, by side."""

    autopilot: list[bytes] = field(default_factory=list)
    gcs: list[bytes] = field(default_factory=list)

    def extend(self, other: Outbox) -> None:
        self.autopilot.extend(other.autopilot)
        self.gcs.extend(other.gcs)

    def __bool__(self) -> bool:
        return bool(self.autopilot or self.gcs)


@dataclass
class CompanionStats:
    """What the companion counted."""

    forwarded_up: int = 0
    """Packets passed from the autopilot's side to the ground station."""
    forwarded_down: int = 0
    """Packets passed from the ground station to the autopilot."""
    assignments: int = 0
    """DO_REPOSITION assignments accepted from the ground station (each once)."""
    resent_assignments: int = 0
    """Copies of an assignment already taken (the ground station's resends)."""
    bad_private: int = 0
    """Private messages whose values our types refuse."""


class Companion:
    """The planner of one aircraft, beside its autopilot."""

    def __init__(self, config: CompanionConfig, *, now_s: float, forward: bool) -> None:
        self.config = config
        self.scenario = config.scenario
        self.geo = scenario_geo(config.scenario)
        self.forward = forward
        """Pass traffic between the two links (False: one link, a router routes)."""
        self.view = AutopilotView(self.geo, sysid=config.sysid, stale_s=config.stale_s)
        self.sensor: Sensor = (
            PayloadDetections()
            if config.detections is DetectionSource.PAYLOAD
            else TruthDetections()
        )
        self._now_s = now_s
        self.hooks = AircraftHooks(
            self.view, self.sensor, tolerance_cells=config.tolerance_cells, clock=self.now
        )
        self.phase = Phase.WAITING
        self.planner: LockstepPlanner | None = None
        self.steering: Steering | None = None
        self.speed: SpeedControl | None = None
        self.failsafe: CompanionFailsafe | None = None
        """The ground-station failsafe, once the autopilot is known (None: turned off)."""
        self._assigned: tuple[tuple[int, int], int] | None = None
        """The latest assignment taken: its cell, and the step the planner had run then."""
        self.checks: StartChecks | None = None
        self.findings: list[Finding] = []
        self.stats = CompanionStats()
        self._mav: Any = None
        if config.sysid is not None:
            # heartbeat at once: a router's UDP server (or an autopilot listening on
            # udpin) learns of us only from a first packet
            self._mav = codec.make_mavlink(config.sysid, config.component)
        self._next_beat_s = now_s
        self._text_id = 0
        self._last_mode: tuple[str, bool] | None = None

    def now(self) -> float:
        """Monotonic time of the message or poll being handled."""
        return self._now_s

    @property
    def sysid(self) -> int | None:
        """Our system id: the autopilot's."""
        return self.view.sysid

    @property
    def deadline_s(self) -> float | None:
        """When `poll` next has work."""
        times = [self._next_beat_s if self._mav is not None else None]
        if self.checks is not None:
            times.append(self.checks.deadline_s)
        if self.steering is not None:
            times.append(self.steering.deadline_s)
        if self.speed is not None:
            times.append(self.speed.deadline_s)
        if self.failsafe is not None:
            times.append(self.failsafe.deadline_s)
        return min((t for t in times if t is not None), default=None)

    # --- driving ------------------------------------------------------------------

    def receive(self, side: Side, msg: MavlinkMessage, now_s: float) -> Outbox:
        """Everything one message makes the companion send."""
        self._now_s = max(self._now_s, now_s)
        out = Outbox()
        if side is Side.AUTOPILOT:
            self._from_autopilot(msg, out)
        else:
            self._from_gcs(msg, out)
        out.extend(self.poll(now_s))
        return out

    def poll(self, now_s: float) -> Outbox:
        """Heartbeats, resends and retries due by ``now_s``; the verdict of the checks."""
        self._now_s = max(self._now_s, now_s)
        out = Outbox()
        if self._mav is None:
            return out
        if now_s >= self._next_beat_s:
            beat = self._heartbeat()
            out.autopilot.append(beat)  # ArduPilot learns the route to our component from it
            out.gcs.append(beat)
            self._next_beat_s = now_s + self.config.heartbeat_period_s
        if self.checks is not None and self.phase is Phase.CHECKING:
            self._to_autopilot(self.checks.poll(now_s), out)
            self._check_verdict(out)
        if self.steering is not None:
            self._to_autopilot(self.steering.poll(now_s), out)
            self._steering_events(out)
        if self.speed is not None:
            self._to_autopilot(self.speed.poll(now_s), out)
            self._speed_events()
        if self.failsafe is not None and self.phase is Phase.READY:
            self._to_autopilot(self.failsafe.poll(now_s, self._autopilot_mode()), out)
            self._failsafe_events(out)
        return out

    # --- the autopilot's side -----------------------------------------------------------

    def _from_autopilot(self, msg: MavlinkMessage, out: Outbox) -> None:
        ours = self.view.receive(msg, self._now_s)
        if ours and self.planner is None:
            self._adopt(out)
        sysid = self.view.sysid
        if sysid is None:
            return
        if self.forward and routing.up(msg, sysid=sysid, component=self.config.component):
            out.gcs.append(bytes(msg.get_msgbuf()))
            self.stats.forwarded_up += 1
        if not ours:
            self._payload(msg)
            return
        if self.checks is not None and self.phase is Phase.CHECKING:
            self._to_autopilot(self.checks.receive(msg, self._now_s), out)
            self._check_verdict(out)
        if self.steering is not None:
            self._to_autopilot(self.steering.receive(msg, self._now_s), out)
            self._steering_events(out)
        if self.speed is not None:
            self._to_autopilot(self.speed.receive(msg, self._now_s), out)
            if msg.get_type() == "GLOBAL_POSITION_INT":
                self._pace(out)
            self._speed_events()
        if self.failsafe is not None:
            self._to_autopilot(self.failsafe.receive(msg, self._now_s), out)
            self._failsafe_events(out)
        if msg.get_type() == "HEARTBEAT":
            self._watch_state(out)

    def _adopt(self, out: Outbox) -> None:
        """The autopilot's first HEARTBEAT: take its system id, start the checks."""
        sysid, component = self.view.sysid, self.view.component
        assert sysid is not None and component is not None
        _log.info("autopilot: system id %d, component %d", sysid, component)
        cfg = self.config
        self._mav = codec.make_mavlink(sysid, cfg.component)
        self.planner = LockstepPlanner(
            scenario=self.scenario,
            geo=self.geo,
            sysids=[sysid],
            scenario_digest=bytes.fromhex(scenario_hash(self.scenario)),
            hooks=self.hooks,
            realtime=True,
        )
        self.planner.gcs_sysid = cfg.gcs_sysid
        self.steering = Steering(
            geo=self.geo,
            sysid=sysid,
            autopilot_component=component,
            source_component=cfg.component,
            alt_m=self.scenario.uavs.altitude_m,
            ack_policy=cfg.ack_policy,
            refusal_policy=cfg.refusal_policy,
        )
        if cfg.speed_control:
            self.speed = SpeedControl(
                sysid=sysid,
                autopilot_component=component,
                source_component=cfg.component,
                limits=cfg.speed_limits(),
                ack_policy=cfg.ack_policy,
            )
        if cfg.failsafe.enabled:
            self.failsafe = CompanionFailsafe(
                params=cfg.failsafe,
                sysid=sysid,
                autopilot_component=component,
                source_component=cfg.component,
                ack_policy=cfg.ack_policy,
            )
        self.checks = StartChecks(
            scenario=self.scenario,
            view=self.view,
            component=cfg.component,
            rate_hz=cfg.position_rate_hz,
            timeout_s=cfg.check_timeout_s,
            ack_policy=cfg.ack_policy,
            ready_timeout_s=cfg.ready_timeout_s,
            progress_period_s=cfg.progress_period_s,
        )
        self.phase = Phase.CHECKING
        self._to_autopilot(self.checks.start(self._now_s), out)

    def _check_verdict(self, out: Outbox) -> None:
        checks = self.checks
        if checks is None or self.phase is not Phase.CHECKING:
            return
        for text in checks.progress:
            _log.info("start checks: %s", text)
            self._text(out, MAV_SEVERITY["info"], f"Companion: {text}")
        checks.progress.clear()
        if not checks.done:
            return
        self.findings = checks.findings
        for finding in checks.findings:
            level = logging.ERROR if finding.level is Level.ERROR else logging.INFO
            if finding.level is Level.WARNING:
                level = logging.WARNING
            _log.log(level, "start check %s: %s", finding.level.value, finding.text)
            if finding.level in (Level.ERROR, Level.WARNING):
                self._text(out, _LEVEL_SEVERITY[finding.level], f"Companion: {finding.text}")
        self.phase = Phase.READY if checks.passed else Phase.FAILED
        _log.log(
            logging.INFO if checks.passed else logging.ERROR,
            "companion of system id %s: %s",
            self.sysid,
            self.phase.value,
        )

    def _watch_state(self, out: Outbox) -> None:
        """The autopilot's mode, arming and termination, as its HEARTBEAT says."""
        beat = self.view.beat
        if beat is None:
            return
        state = (beat.mode_name, beat.armed)
        if self._last_mode is not None and state != self._last_mode:
            _log.info(
                "autopilot %d: mode %s, %s",
                self.sysid,
                state[0],
                "armed" if state[1] else "disarmed",
            )
        self._last_mode = state
        run = self.planner.run if self.planner is not None else None
        seat = run.only if run is not None else None
        if beat.terminated and seat is not None and seat.alive and not seat.terminate_pending:
            _log.warning("autopilot %d: flight termination; the UAV leaves the mission", self.sysid)
            seat.terminate()
            if self.steering is not None:
                self.steering.stop()
            if self.speed is not None:
                self.speed.stop()

    def _autopilot_mode(self) -> int | None:
        beat = self.view.beat
        return None if beat is None else beat.custom_mode

    def _failsafe_events(self, out: Outbox) -> None:
        """Stages of the ground-station failsafe: said, and steering paused or given up."""
        assert self.failsafe is not None
        for event in self.failsafe.take_events():
            if isinstance(event, ModeRefused):
                _log.error(
                    "autopilot %d refused the failsafe's mode %s (%s)",
                    self.sysid,
                    event.mode.name,
                    event.outcome,
                )
                continue
            _log.warning("autopilot %d: %s", self.sysid, event.text)
            self._text(out, MAV_SEVERITY["warning"], event.text)
            if not isinstance(event, Entered):
                continue  # heard again: the next step steers as before
            if event.stage is Stage.LONG and self.planner is not None:
                self.planner.abandon("ground-station failsafe")
            if event.mode is None:
                continue  # the autopilot goes on as it was
            # it flies the failsafe's mode: no guided target may take it back
            if self.steering is not None:
                self.steering.stop()
            if self.speed is not None:
                self.speed.stop()

    def _payload(self, msg: MavlinkMessage) -> None:
        """A private message from another component of our system: a payload's detection."""
        if msg.get_msgId() not in encoding.PRIVATE_MESSAGE_IDS:
            return
        if msg.get_srcSystem() != self.sysid or msg.get_srcComponent() == self.config.component:
            return
        typed = self._decode(msg)
        if typed is not None and self.sensor.offer(typed):
            _log.debug("payload detection from component %d: %s", msg.get_srcComponent(), typed)

    # --- the ground station's side --------------------------------------------------

    def _from_gcs(self, msg: MavlinkMessage, out: Outbox) -> None:
        sysid = self.view.sysid
        if sysid is None:
            return  # until the autopilot is known we are nobody
        component = self.config.component
        if self.forward and routing.down(msg, sysid=sysid, component=component):
            out.autopilot.append(bytes(msg.get_msgbuf()))
            self.stats.forwarded_down += 1
        if msg.get_srcSystem() == sysid:
            self._payload(msg)
            return
        if self.phase is not Phase.READY:
            return  # the ground station repeats its announcement; we answer once ready
        kind = msg.get_type()
        if (
            kind == "HEARTBEAT"
            and self.failsafe is not None
            and msg.get_srcSystem() == self.config.gcs_sysid
        ):
            self._to_autopilot(self.failsafe.heard(self._now_s, self._autopilot_mode()), out)
            self._failsafe_events(out)
        if msg.get_msgId() in encoding.PRIVATE_MESSAGE_IDS:
            self._private(msg, out)
        elif kind in ("COMMAND_LONG", "COMMAND_INT") and (
            int(msg.target_system),
            int(msg.target_component),
        ) == (sysid, component):
            self._command(msg, out)

    def _private(self, msg: MavlinkMessage, out: Outbox) -> None:
        planner = self.planner
        assert planner is not None
        typed = self._decode(msg)
        if typed is None:
            return
        run_before = planner.run
        step_before = run_before.last_step if run_before is not None else None
        for _, answer in planner.receive(typed, msg.get_srcSystem()):
            if isinstance(answer, StatusText):
                self._text(out, answer.severity, answer.text)
            else:
                out.gcs.append(self._pack(encoding.to_mavlink(answer)))
        run = planner.run
        if run is None:
            return
        if run is not run_before:
            _log.info("mission %d accepted", run.start.mission_id)
            self._assigned = None
            if self.steering is not None:
                self.steering.stop()
            if self.speed is not None:
                self.speed.stop()
        elif run.last_step != step_before:
            self._after_step(out)

    def _after_step(self, out: Outbox) -> None:
        """A step ran: steer the autopilot to its cell (step 0: circle the start cell)."""
        planner, steering = self.planner, self.steering
        assert planner is not None and planner.run is not None and steering is not None
        run = planner.run
        seat = run.only
        if not seat.alive:
            steering.stop()
            if self.speed is not None:
                self.speed.stop()
            return
        if run.last_step == 0:  # no move yet: hold the aircraft over its start cell
            self._to_autopilot(steering.steer(seat.cell, self._now_s), out)
            self._steering_events(out)
            return
        target = guided_target(
            self.scenario, run.knowledge, seat.cell, seat.heading, self.config.lookahead_cells
        )
        self._to_autopilot(steering.steer(target, self._now_s), out)
        self._steering_events(out)
        if self.speed is not None and run.finished:
            self.speed.stop()
        elif self.speed is not None:
            fix = self.view.fix(self._now_s)
            goal_km = self.geo.cell_to_km(*seat.cell)
            self.speed.step(goal_km, None if fix is None else fix.boot_s, self.scenario.dt_s)
            self._pace(out)

    def _pace(self, out: Outbox) -> None:
        """The latest position to the speed control: the airspeed for the rest of the step."""
        fix = self.view.fix(self._now_s)
        if self.speed is None or fix is None:
            return
        here_km = self.geo.latlon_to_km(fix.lat_deg, fix.lon_deg)
        self._to_autopilot(self.speed.position(here_km, fix.boot_s, self._now_s), out)

    def _speed_events(self) -> None:
        assert self.speed is not None
        for event in self.speed.take_events():
            if not event.accepted:
                _log.warning(
                    "autopilot %d: airspeed %.1f m/s refused (%s): check AIRSPEED_MIN/MAX",
                    self.sysid,
                    event.speed_m_s,
                    event.outcome,
                )

    def _command(self, msg: MavlinkMessage, out: Outbox) -> None:
        """A command to our component: DO_REPOSITION is the ground station's assignment."""
        m = codec.mavlink_module()
        request = CommandRequest.from_message(msg)
        if request.command == m.MAV_CMD_DO_REPOSITION:
            result = self._assignment(request)
        else:
            result = m.MAV_RESULT_UNSUPPORTED
        ack = codec.message(
            "command_ack",
            command=request.command,
            result=result,
            progress=0,
            result_param2=0,
            target_system=request.source[0],
            target_component=request.source[1],
        )
        out.gcs.append(self._pack(ack))

    def _assignment(self, request: CommandRequest) -> int:
        m = codec.mavlink_module()
        planner = self.planner
        assert planner is not None
        if request.lat_e7 is None or request.lon_e7 is None:
            return int(m.MAV_RESULT_DENIED)
        if request.frame not in AMSL_FRAMES | RELATIVE_FRAMES:
            return int(m.MAV_RESULT_DENIED)
        found = self.geo.e7_to_cell(request.lat_e7, request.lon_e7)
        if not found.in_bounds:
            return int(m.MAV_RESULT_DENIED)  # the planner never leaves the area (C_b)
        if not planner.active or planner.run is None:
            return int(m.MAV_RESULT_FAILED)
        cell, step = (found.ix, found.iy), planner.run.last_step
        if self._assigned == (cell, step):
            # a resend (its acknowledgement was lost or late): acknowledged, counted once
            self.stats.resent_assignments += 1
            return int(m.MAV_RESULT_ACCEPTED)
        self._assigned = (cell, step)
        planner.assign(planner.run.only.sysid, cell)
        self.stats.assignments += 1
        _log.info("assignment from the ground station: cell (%d, %d)", *cell)
        return int(m.MAV_RESULT_ACCEPTED)

    # --- output -----------------------------------------------------------------------

    def _steering_events(self, out: Outbox) -> None:
        steering = self.steering
        if steering is None:
            return
        for event in steering.take_events():
            match event:
                case Refused(cell, outcome, refusals, retrying):
                    if refusals > 1:
                        continue  # said at the first refusal of this target
                    beat = self.view.beat
                    state = ""
                    if beat is not None:
                        state = f" ({beat.mode_name}, {'armed' if beat.armed else 'disarmed'})"
                    then = "retrying" if retrying else "not retried"
                    # short: one STATUSTEXT (50 characters) where the names allow
                    text = f"Target {cell[0]},{cell[1]}: {outcome.name}{state}, {then}"
                    _log.warning("autopilot %d: guided %s", self.sysid, text)
                    self._text(out, MAV_SEVERITY["warning"], text)
                case Accepted(cell, refusals) if refusals:
                    text = f"Target {cell[0]},{cell[1]} accepted after {refusals} refusal(s)"
                    _log.info("autopilot %d: guided %s", self.sysid, text)
                    self._text(out, MAV_SEVERITY["info"], text)

    def _to_autopilot(self, sends: list[Send], out: Outbox) -> None:
        out.autopilot.extend(self._pack(send.message) for send in sends)

    def _pack(self, msg: MavlinkMessage) -> bytes:
        return codec.pack(self._mav, msg)

    def _heartbeat(self) -> bytes:
        m = codec.mavlink_module()
        status = m.MAV_STATE_ACTIVE if self.phase is Phase.READY else m.MAV_STATE_STANDBY
        if self.phase is Phase.FAILED:
            status = m.MAV_STATE_CRITICAL
        beat = codec.message(
            "heartbeat", m.MAV_TYPE_ONBOARD_CONTROLLER, m.MAV_AUTOPILOT_INVALID, 0, 0, status, 3
        )
        return self._pack(beat)

    def _text(self, out: Outbox, severity: int, text: str) -> None:
        """STATUSTEXT to the ground station, in 50-character chunks with an id when longer."""
        data = text.encode("utf-8", "replace")
        if len(data) <= STATUSTEXT_CHUNK:
            out.gcs.append(self._pack(codec.message("statustext", severity, data, 0, 0)))
            return
        self._text_id = self._text_id % 0xFFFF + 1
        chunks = [data[i : i + STATUSTEXT_CHUNK] for i in range(0, len(data), STATUSTEXT_CHUNK)]
        if len(chunks[-1]) == STATUSTEXT_CHUNK:
            chunks.append(b"")
        for seq, chunk in enumerate(chunks):
            msg = codec.message("statustext", severity, chunk, self._text_id, seq)
            out.gcs.append(self._pack(msg))

    def _decode(self, msg: MavlinkMessage) -> PrivateMessage | None:
        try:
            return encoding.from_mavlink(msg)
        except ValueError:
            self.stats.bad_private += 1
            return None
