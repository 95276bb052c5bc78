"""One simulated vehicle as a MAVLink system: the sans-I/O core the runner drives.

Charter: `Vehicle` receives parsed MAVLink messages (``receive(msg, now_s)``)
and the passing of time (``poll(now_s)``) and returns the messages to send to
the ground station; ``deadline_s`` says when ``poll`` next has work. It ties
the parts together: the autopilot flies the aircraft, the commands and
parameters answer the ground station, the telemetry streams, the mission
server holds the plans, and the lockstep planner runs the search. No socket and
no clock: the same object runs over UDP (``runner``) and in tests.

Time: ``now_s`` is monotonic wall time; simulated time advances at
SIM_SPEEDUP times it. Outside a lockstep mission the airframe moves one cell
per dt_s of simulated time while it flies; inside one, the ground station's
ticks move it.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass

from protocol import codec, encoding
from protocol.codec import MavlinkMessage
from protocol.geo import scenario_geo
from protocol.mission import MissionStored
from protocol.mission_items import MissionType
from protocol.mission_server import MissionServer
from protocol.sansio import Send, addressed_to
from protocol.states import AssignmentState
from scenarios.load import scenario_hash
from scenarios.model import Scenario
from scenarios.schema import START_HEADING, start_cell_table
from vehicles.knowledge import SwarmKnowledge
from vehicles.mavlink import commands, services
from vehicles.mavlink.autopilot import MAV_RESULT_DENIED, Autopilot, Reached, Text
from vehicles.mavlink.failsafe import Cleared, Entered, FailsafeParams, GcsFailsafe, Stage
from vehicles.mavlink.lockstep import LockstepPlanner, Outgoing, Seat, StatusText
from vehicles.mavlink.params import ParamTable, vehicle_params
from vehicles.mavlink.telemetry import (
    MISSION_CURRENT,
    STREAM_GROUPS,
    Clock,
    StreamSchedule,
    Telemetry,
)

AUTOPILOT_COMPONENT = 1
MAV_SEVERITY_WARNING = 4
STATUSTEXT_CHUNK = 50
"""Characters per STATUSTEXT; longer texts go in chunks with an id (MAVLink 2)."""
MAX_CATCH_UP_STEPS = 10
"""Grid steps made at most in one poll when the process fell behind the clock."""

_GUIDED_REQUEST = 2
"""MISSION_ITEM(_INT).current = 2: a guided 'fly to' request, not an upload."""
_ALTITUDE_REQUEST = 3
"""MISSION_ITEM(_INT).current = 3: a guided 'change altitude' request."""
_POSITION_IGNORED = 0b111
"""SET_POSITION_TARGET_*.type_mask bits: x, y, z ignored."""


@dataclass(frozen=True, kw_only=True, slots=True)
class VehicleConfig:
    """What one vehicle is."""

    sysid: int
    """Its MAVLink system id (1..254)."""
    scenario: Scenario
    """The scenario it flies and senses (the same as the ground station's)."""
    first_sysid: int = 1
    """System id of its network's first vehicle."""
    first_uav: int = 0
    """Swarm index of that first vehicle: UAV ``first_uav + sysid - first_sysid`` is this one
    (its start cell); 0 in a swarm of one network."""
    speedup: float = 1.0
    """Simulated seconds per wall second outside lockstep (SIM_SPEEDUP)."""
    autopilot_only: bool = False
    """No onboard planner: HLAPF messages are not answered at all, as a real autopilot
    without our planner; it flies guided targets only (a companion's, `vehicles attach`)."""
    takeoff_command: bool = False
    """Accept MAV_CMD_NAV_TAKEOFF as a QuadPlane does (ArduPlane without one: FAILED)."""

    def __post_init__(self) -> None:
        if not 1 <= self.sysid <= 254:
            raise ValueError(f"system id {self.sysid}: must be in 1..254 (255 is the GCS)")
        index = self.uav
        if not 0 <= index < self.scenario.uavs.count:
            raise ValueError(
                f"system id {self.sysid}: UAV index {index} is not in the scenario's "
                f"0..{self.scenario.uavs.count - 1} (uavs.count {self.scenario.uavs.count})"
            )
        if not (math.isfinite(self.speedup) and self.speedup > 0):
            raise ValueError(f"speedup: must be > 0, got {self.speedup}")

    @property
    def uav(self) -> int:
        """This vehicle's index in the swarm."""
        return self.first_uav + self.sysid - self.first_sysid


class Vehicle:
    """An ArduPlane-like MAVLink system on the scenario's grid, with the IAPF onboard."""

    def __init__(
        self,
        config: VehicleConfig,
        *,
        now_s: float,
        unix_clock: Callable[[], float] = time.time,
        lockstep: LockstepPlanner | None = None,
    ) -> None:
        scenario = config.scenario
        self.config = config
        self.sysid = config.sysid
        self.geo = scenario_geo(scenario)
        start = start_cell_table(scenario)[config.uav]
        self.autopilot = Autopilot(
            scenario=scenario,
            geo=self.geo,
            start_cell=(int(start[0]), int(start[1])),
            start_heading=START_HEADING[scenario.uavs.start_edge],
        )
        self.autopilot.takeoff_command = config.takeoff_command
        self.params = ParamTable(
            vehicle_params(sysid=config.sysid, scenario=scenario, speedup=config.speedup),
            on_change=self._param_changed,
        )
        self.telemetry = Telemetry(
            sysid=config.sysid, scenario=scenario, geo=self.geo, autopilot=self.autopilot
        )
        self.telemetry.interpolate = lambda: self.autopilot.flying and not self.in_mission
        self.schedule = StreamSchedule(
            {name: self.params[name] for name in STREAM_GROUPS}, now_s=now_s
        )
        self.missions = MissionServer(source_system=config.sysid)
        lat, lon = self.geo.cell_to_e7(*self.autopilot.home_cell)
        self.missions.set_home(lat_e7=lat, lon_e7=lon, alt_m=scenario.origin.alt_m)
        if lockstep is None:  # a vehicle of a process of its own
            lockstep = LockstepPlanner(
                scenario=scenario,
                geo=self.geo,
                sysids=[config.sysid],
                scenario_digest=bytes.fromhex(scenario_hash(scenario)),
                uav_of={config.sysid: config.uav},
            )
        self.lockstep = lockstep
        """The onboard planner's lockstep side, shared by the vehicles of one process."""
        self.failsafe = GcsFailsafe(self._failsafe_params())
        """Loss of the ground station's HEARTBEAT: loiter, then RTL (FS_GCS_ENABL)."""
        self._unix_clock = unix_clock
        self._boot_s = now_s
        self._now_s = now_s
        self._sim_s = 0.0
        self._speedup = config.speedup
        self._next_step_sim_s: float | None = None
        self._text_id = 0
        self.stats_steps = 0
        """Grid steps flown outside lockstep."""
        self.bad_private_messages = 0
        """Private messages whose values our types refuse (ignored)."""

    # --- the context the commands act on ----------------------------------------------

    @property
    def now_s(self) -> float:
        """Monotonic wall time of the message or poll being handled."""
        return self._now_s

    @property
    def sim_s(self) -> float:
        """Simulated time since boot."""
        return self._sim_s

    @property
    def in_mission(self) -> bool:
        """It flies a lockstep mission: the ground station's ticks, not the clock, move it."""
        return self.lockstep.active_for(self.sysid)

    @property
    def message_ids(self) -> frozenset[int]:
        """Messages this vehicle sends on request or at an interval."""
        return self.telemetry.message_ids

    def build_message(self, msg_id: int) -> MavlinkMessage | None:
        """Message ``msg_id`` as of now."""
        clock = Clock(
            now_s=self._now_s, boot_s=self._boot_s, sim_s=self._sim_s, unix_s=self._unix_clock()
        )
        return self.telemetry.build(msg_id, clock)

    # --- driving -----------------------------------------------------------------------

    def advance(self, now_s: float) -> None:
        """Let wall time pass to `now_s` (simulated time at SIM_SPEEDUP times it)."""
        self._sim_s += max(0.0, now_s - self._now_s) * self._speedup
        self._now_s = max(now_s, self._now_s)

    @property
    def deadline_s(self) -> float | None:
        """When `poll` next has work (wall time)."""
        deadlines = [self.schedule.deadline_s, self.missions.deadline_s, self.failsafe.deadline_s]
        if self._next_step_sim_s is not None:
            gap_s = max(0.0, self._next_step_sim_s - self._sim_s) / self._speedup
            deadlines.append(self._now_s + gap_s)
        return min((d for d in deadlines if d is not None), default=None)

    def poll(self, now_s: float) -> list[MavlinkMessage]:
        """Everything due by ``now_s``: retries, grid steps, telemetry, events."""
        self.advance(now_s)
        out = self._sends(self.missions.poll(now_s))
        entered = self.failsafe.poll(now_s, self.autopilot.mode)
        if entered is not None:
            out.extend(self._fail_safe(entered))
        self._fly()
        out.extend(self.events())
        for msg_id in self.schedule.due(now_s):
            msg = self.build_message(msg_id)
            if msg is not None:
                out.append(msg)
        return out

    def _fly(self) -> None:
        """The standalone real-time flight: one grid step per dt_s of simulated time."""
        ap = self.autopilot
        if self.in_mission or not ap.flying:
            self._next_step_sim_s = None
            ap.climb.update(self._sim_s)
            return
        dt_s = self.config.scenario.dt_s
        if self._next_step_sim_s is None:
            self._next_step_sim_s = self._sim_s + dt_s
        steps = 0
        while self._sim_s >= self._next_step_sim_s and steps < MAX_CATCH_UP_STEPS:
            ap.step(self._next_step_sim_s)
            self.stats_steps += 1
            steps += 1
            self._next_step_sim_s += dt_s
        if self._sim_s >= self._next_step_sim_s:  # far behind: drop the backlog
            self._next_step_sim_s = self._sim_s + dt_s

    def receive(self, msg: MavlinkMessage, now_s: float) -> list[MavlinkMessage]:
        """The answers to one message (and anything else due by now)."""
        self.advance(now_s)
        if (msg.get_srcSystem(), msg.get_srcComponent()) == (self.sysid, AUTOPILOT_COMPONENT):
            return []  # our own packet coming back through a router
        # another component of our system (a companion computer) is heard like a GCS
        kind = msg.get_type()
        out: list[MavlinkMessage] = []
        if kind == "HEARTBEAT" and msg.get_srcSystem() == int(self.params["SYSID_MYGCS"]):
            cleared = self.failsafe.heard(now_s, self.autopilot.mode)
            if cleared is not None:
                out = self._fail_safe(cleared)
        elif msg.get_msgId() in encoding.PRIVATE_MESSAGE_IDS:
            out = self._private(msg)
        elif not addressed_to(msg, self.sysid, AUTOPILOT_COMPONENT):
            return []
        else:
            out = self._addressed(kind, msg, now_s)
        out.extend(self.events())
        return out

    # --- handlers ----------------------------------------------------------------------

    def _addressed(self, kind: str, msg: MavlinkMessage, now_s: float) -> list[MavlinkMessage]:
        """The answers to a message addressed to this autopilot (or to every system)."""
        if kind in ("COMMAND_LONG", "COMMAND_INT"):
            return commands.handle(self, commands.CommandRequest.from_message(msg))
        if kind == "SET_MODE":
            return [self._set_mode_message(msg)]
        if kind in ("TIMESYNC", "FILE_TRANSFER_PROTOCOL"):
            return self._service(msg)
        if kind == "SET_POSITION_TARGET_GLOBAL_INT":
            self._position_target(msg)
            return []
        if kind.startswith("PARAM_"):
            return self.params.receive(msg)
        if kind == "REQUEST_DATA_STREAM":
            self._request_data_stream(msg)
            return []
        if kind.startswith("MISSION_"):
            return self._mission(kind, msg, now_s)
        return []

    def _mission(self, kind: str, msg: MavlinkMessage, now_s: float) -> list[MavlinkMessage]:
        """The mission protocol, and ArduPilot's guided and altitude requests through it."""
        if kind in ("MISSION_ITEM_INT", "MISSION_ITEM") and msg.current in (
            _GUIDED_REQUEST,
            _ALTITUDE_REQUEST,
        ):
            return [self._guided_request(msg)]
        if kind == "MISSION_SET_CURRENT":
            self.autopilot.set_mission_current(msg.seq)
            current = self.build_message(MISSION_CURRENT)
            return [current] if current is not None else []
        return self._sends(self.missions.receive(msg, now_s))

    def _private(self, msg: MavlinkMessage) -> list[MavlinkMessage]:
        if self.config.autopilot_only:
            return []  # an autopilot without our planner does not know these messages
        try:
            typed = encoding.from_mavlink(msg)
        except ValueError:
            self.bad_private_messages += 1  # a newer peer's values, say: counted, ignored
            return []
        if typed is None:
            return []
        mark = self.lockstep_mark()
        said = self.lockstep.receive(typed, msg.get_srcSystem())
        return self.after_lockstep(mark, [m for sysid, m in said if sysid == self.sysid])

    def lockstep_mark(self) -> tuple[object, int | None]:
        """Where the lockstep mission stands, to tell afterwards what a message changed."""
        run = self.lockstep.run
        return run, None if run is None else run.last_step

    def after_lockstep(
        self, mark: tuple[object, int | None], answers: Sequence[Outgoing]
    ) -> list[MavlinkMessage]:
        """Follow what a private message did to the mission (`lockstep_mark` before it):
        a new mission puts the aircraft back at its start, a step moves it; and
        this vehicle's `answers` as MAVLink messages."""
        run_before, step_before = mark
        run = self.lockstep.run
        seat = self.lockstep.seat(self.sysid)
        if run is not None and seat is not None:
            if run is not run_before:
                # a new mission: back to the start cell (the simulator's iteration 0)
                self.autopilot.reset(seat.cell, seat.heading, self._sim_s)
            elif run.last_step != step_before:
                self._after_lockstep_step(seat, run.knowledge)
        out: list[MavlinkMessage] = []
        for answer in answers:
            if isinstance(answer, StatusText):
                out.extend(self.statustext(answer.severity, answer.text))
            else:
                out.append(encoding.to_mavlink(answer))
        return out

    def _fail_safe(self, event: Entered | Cleared) -> list[MavlinkMessage]:
        """A failsafe stage began or ended: the mode it asks for, the text, the mission."""
        if event.mode is not None:
            self.autopilot.set_mode(event.mode, self._sim_s)
        if isinstance(event, Entered) and event.stage is Stage.LONG:
            self.lockstep.abandon("ground-station failsafe")  # held long enough
        return self.statustext(MAV_SEVERITY_WARNING, event.text)

    def _failsafe_params(self) -> FailsafeParams:
        p = self.params
        return FailsafeParams(
            enabled=int(p["FS_GCS_ENABL"]),
            short_action=int(p["FS_SHORT_ACTN"]),
            short_timeout_s=p["FS_SHORT_TIMEOUT"],
            long_action=int(p["FS_LONG_ACTN"]),
            long_timeout_s=p["FS_LONG_TIMEOUT"],
        )

    def _after_lockstep_step(self, seat: Seat, knowledge: SwarmKnowledge | None) -> None:
        ap = self.autopilot
        ap.place(seat.cell, seat.heading, self._sim_s)
        if not seat.alive and not ap.terminated:
            ap.terminate(self._sim_s)
        if seat.state >= AssignmentState.RELEASED_ARRIVED and ap.guided_cell is not None:
            ap.guided_cell = ap.cell  # let go of the target: circle here
        if knowledge is not None:
            for threat in knowledge.threats.values():
                ap.threats.add(threat)

    def _service(self, msg: MavlinkMessage) -> list[MavlinkMessage]:
        """TIMESYNC and MAVFTP, answered as ArduPilot does (`services`)."""
        if msg.get_type() == "TIMESYNC":
            reply = services.timesync_reply(msg, round(self._sim_s * 1e9))
        else:
            reply = services.ftp_reply(msg)
        return [] if reply is None else [reply]

    def _set_mode_message(self, msg: MavlinkMessage) -> MavlinkMessage:
        """SET_MODE (the old message MAVProxy may use): ArduPilot acks it as command 11."""
        m = codec.mavlink_module()
        if msg.base_mode & commands.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
            result = self.autopilot.set_mode(int(msg.custom_mode), self._sim_s)
        else:
            result = MAV_RESULT_DENIED
        return codec.message(
            "command_ack",
            command=m.MAVLINK_MSG_ID_SET_MODE,
            result=result,
            progress=0,
            result_param2=0,
            target_system=msg.get_srcSystem(),
            target_component=msg.get_srcComponent(),
        )

    def _position_target(self, msg: MavlinkMessage) -> None:
        """SET_POSITION_TARGET_GLOBAL_INT: a guided target, honoured in GUIDED only."""
        if msg.type_mask & _POSITION_IGNORED:
            return  # a velocity or attitude target: not flown by this airframe
        target = commands.location(
            self.autopilot, int(msg.lat_int), int(msg.lon_int), float(msg.alt), msg.coordinate_frame
        )
        if target is None:
            return
        cell, alt_m = target
        if self.autopilot.set_guided(cell, alt_m, self._sim_s):
            self.lockstep.assign(self.sysid, cell)

    def _guided_request(self, msg: MavlinkMessage) -> MavlinkMessage:
        """A guided request as a mission item (MAVProxy's ``guided``): MISSION_ACK."""
        ap = self.autopilot
        ok = False
        if msg.current == _ALTITUDE_REQUEST:
            ok = ap.change_altitude(float(msg.z), self._sim_s)
        else:
            lat_e7, lon_e7 = commands.item_latlon_e7(msg)
            target = commands.location(ap, lat_e7, lon_e7, float(msg.z), int(msg.frame))
            if target is not None and ap.set_guided(target[0], target[1], self._sim_s):
                self.lockstep.assign(self.sysid, target[0])
                ok = True
        return codec.message(
            "mission_ack",
            target_system=msg.get_srcSystem(),
            target_component=msg.get_srcComponent(),
            type=0 if ok else 1,  # MAV_MISSION_ACCEPTED / MAV_MISSION_ERROR
            mission_type=MissionType.MISSION,
        )

    def _request_data_stream(self, msg: MavlinkMessage) -> None:
        """REQUEST_DATA_STREAM: set a stream group's rate (and its SR0_* parameter)."""
        rate_hz = min(int(msg.req_message_rate), 50) if msg.start_stop else 0
        for name, (stream_id, _) in STREAM_GROUPS.items():
            if msg.req_stream_id in (0, stream_id):
                self.params.set(name, rate_hz)

    def _param_changed(self, name: str, value: float) -> None:
        ap = self.autopilot
        if name in STREAM_GROUPS:
            self.schedule.set_group_rate(name, value, self._now_s)
        elif name == "SIM_SPEEDUP":
            self._speedup = value
        elif name == "TKOFF_ALT":
            ap.takeoff_alt_m = value
        elif name == "RTL_ALTITUDE":
            ap.rtl_alt_m = value
        elif name == "WP_RADIUS":
            ap.wp_radius_m = value
        elif name == "AIRSPEED_MIN":
            ap.airspeed_min_m_s = value
        elif name == "AIRSPEED_MAX":
            ap.airspeed_max_m_s = value
        elif name == "SYSID_MYGCS":
            self.lockstep.gcs_sysid = int(value)
        elif name.startswith("FS_"):
            self.failsafe.params = self._failsafe_params()

    def _sends(self, actions: Sequence[object]) -> list[MavlinkMessage]:
        out = []
        for action in actions:
            if isinstance(action, Send):
                out.append(action.message)
            elif isinstance(action, MissionStored) and action.mission_type == MissionType.MISSION:
                self.autopilot.load_mission(action.items)
        return out

    def events(self) -> list[MavlinkMessage]:
        """The autopilot's events since last asked, as messages (MISSION_ITEM_REACHED, texts)."""
        out: list[MavlinkMessage] = []
        for event in self.autopilot.take_events():
            if isinstance(event, Reached):
                out.append(codec.message("mission_item_reached", event.seq))
            elif isinstance(event, Text):
                out.extend(self.statustext(event.severity, event.text))
        return out

    def statustext(self, severity: int, text: str) -> list[MavlinkMessage]:
        """STATUSTEXT, in 50-character chunks with a common id when longer (MAVLink 2)."""
        data = text.encode("utf-8", "replace")
        if len(data) <= STATUSTEXT_CHUNK:
            return [codec.message("statustext", severity, data, 0, 0)]
        self._text_id = self._text_id % 0xFFFF + 1
        chunks = [data[i : i + STATUSTEXT_CHUNK] for i in range(0, len(data), STATUSTEXT_CHUNK)]
        if len(chunks[-1]) == STATUSTEXT_CHUNK:
            chunks.append(b"")  # a full last chunk needs a terminator
        return [
            codec.message("statustext", severity, chunk, self._text_id, seq)
            for seq, chunk in enumerate(chunks)
        ]
