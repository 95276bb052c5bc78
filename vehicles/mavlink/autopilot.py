"""The autopilot of one simulated aircraft: arming, modes, targets, missions, flight.

Charter: `Autopilot` is what ArduPlane would be for a ground station, on the
planner's grid. It holds the arming state, the flight mode, the climb to a
target altitude, the guided target, the uploaded mission and the aircraft's
cell and heading, and it answers the actions a ground station asks for with
ArduPilot's MAV_RESULT. It has no clock and no socket: time comes in as
``sim_s``, simulated seconds (wall time times the speed-up), and the airframe
moves only when told to (`step`), one cell per decision step dt_s, as in the
simulator. A lockstep mission moves it with `place` instead.

Results follow ArduPilot 4.5 where a ground station can tell: arming when armed
and disarming when disarmed are ACCEPTED; disarming in flight without the force
code is FAILED; an unknown mode is FAILED; DO_REPOSITION outside GUIDED without
the change-mode flag is FAILED; take-off while disarmed is FAILED.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from protocol.ardupilot import FORCE_ARM_MAGIC, PlaneMode
from protocol.geo import GridGeo
from protocol.mission_items import MissionItem
from scenarios.grid import cell_centres_km
from scenarios.model import Scenario
from vehicles.mavlink.guided import KnownThreats, grid_step
from vehicles.mavlink.modes import BEHAVIOUR, Behaviour, parse_mode
from vehicles.sensor import MockSensor

MAV_RESULT_ACCEPTED = 0
MAV_RESULT_DENIED = 2
MAV_RESULT_UNSUPPORTED = 3
MAV_RESULT_FAILED = 4

MAV_CMD_NAV_WAYPOINT = 16
MAV_CMD_NAV_LOITER_UNLIM = 17
MAV_CMD_NAV_RETURN_TO_LAUNCH = 20
MAV_CMD_NAV_TAKEOFF = 22

CLIMB_RATE_M_S = 5.0
"""Climb and descent rate towards the target altitude (ArduPlane's TECS default scale)."""

MAV_SEVERITY_WARNING = 4
_ONE = np.zeros(1, dtype=np.int64)
"""The one aircraft a mock-sensor call asks about."""
_NO_TARGETS = np.zeros(0, dtype=bool)
MAV_SEVERITY_INFO = 6

Cell = tuple[int, int]


@dataclass(frozen=True, slots=True)
class Text:
    """Event: tell the ground station something (a STATUSTEXT)."""

    severity: int
    text: str


@dataclass(frozen=True, slots=True)
class Reached:
    """Event: mission item ``seq`` was reached (a MISSION_ITEM_REACHED)."""

    seq: int


Event = Text | Reached


class Climb:
    """Altitude above home moving towards a target at `CLIMB_RATE_M_S` of simulated time."""

    def __init__(self) -> None:
        self.alt_m = 0.0
        self.target_m = 0.0
        self.climb_m_s = 0.0
        self._sim_s = 0.0

    def update(self, sim_s: float) -> None:
        """Advance to ``sim_s``."""
        dt_s = max(0.0, sim_s - self._sim_s)
        self._sim_s = sim_s
        gap_m = self.target_m - self.alt_m
        reach_m = CLIMB_RATE_M_S * dt_s
        if abs(gap_m) <= reach_m:
            self.alt_m = self.target_m
            self.climb_m_s = 0.0
        else:
            self.alt_m += math.copysign(reach_m, gap_m)
            self.climb_m_s = math.copysign(CLIMB_RATE_M_S, gap_m)

    def set_target(self, target_m: float, sim_s: float) -> None:
        """Climb (or descend) to ``target_m`` from now on."""
        self.update(sim_s)
        self.target_m = target_m

    def drop(self, sim_s: float) -> None:
        """On the ground at once (flight termination, forced disarm in the air)."""
        self.update(sim_s)
        self.alt_m = self.target_m = self.climb_m_s = 0.0


class Autopilot:
    """ArduPlane-like state and actions of one aircraft on the scenario's grid."""

    def __init__(
        self,
        *,
        scenario: Scenario,
        geo: GridGeo,
        start_cell: Cell,
        start_heading: int,
    ) -> None:
        self.scenario = scenario
        self.geo = geo
        self.mode = PlaneMode.MANUAL
        """Flight mode (ArduPlane boots in MANUAL)."""
        self.armed = False
        self.airborne = False
        """Taken off and not yet back on the ground."""
        self.terminated = False
        """DO_FLIGHTTERMINATION received: down for good (until a new lockstep mission)."""
        self.cell: Cell = start_cell
        self.heading = int(start_heading)
        self.home_cell: Cell = start_cell
        self.climb = Climb()
        self.guided_cell: Cell | None = None
        """GUIDED's goal: the target's cell, or where GUIDED was entered."""
        self.loiter_cell: Cell | None = None
        """LOITER/CIRCLE/TAKEOFF's circle centre (set on entry or when the climb ends)."""
        self.mission: tuple[MissionItem, ...] = ()
        """The MISSION plan as uploaded (item 0 is home)."""
        self.mission_seq = 1
        """Current mission item (MISSION_CURRENT)."""
        self.threats = KnownThreats(scenario)
        self._threat_sensor = MockSensor(scenario, None)
        self.takeoff_command = False
        """MAV_CMD_NAV_TAKEOFF is a command (a QuadPlane's); else FAILED, as ArduPlane's."""
        self.takeoff_alt_m = scenario.uavs.altitude_m
        """TKOFF_ALT: take-off altitude when MAV_CMD_NAV_TAKEOFF gives none."""
        self.rtl_alt_m = scenario.uavs.altitude_m
        """RTL_ALTITUDE: altitude of the return home (< 0: keep the current one)."""
        self.airspeed_min_m_s = 0.5 * scenario.uavs.speed_m_s
        """AIRSPEED_MIN: the slowest DO_CHANGE_SPEED accepted."""
        self.airspeed_max_m_s = 1.5 * scenario.uavs.speed_m_s
        """AIRSPEED_MAX: the fastest DO_CHANGE_SPEED accepted."""
        self.airspeed_m_s: float | None = None
        """The airspeed DO_CHANGE_SPEED set (None: cruise); the grid airframe flies one cell
        per step whatever it is (docs/vehicles.md)."""
        self.wp_radius_m = 90.0
        """WP_RADIUS: a waypoint is reached within this distance of it (or in its cell)."""
        self.last_turn = 0
        """Heading change of the last move, sectors (+ counter-clockwise), for the roll."""
        self.previous_cell: Cell = start_cell
        self.moved_sim_s = 0.0
        """Simulated time of the last move, for the interpolated position."""
        self.events: list[Event] = []
        """Events since the caller last took them (`take_events`)."""

    # --- views ------------------------------------------------------------------

    @property
    def behaviour(self) -> Behaviour:
        """What the current mode makes the airframe do."""
        return BEHAVIOUR[self.mode]

    @property
    def flying(self) -> bool:
        """Armed, in the air and not terminated: the airframe moves."""
        return self.armed and self.airborne and not self.terminated

    def take_events(self) -> list[Event]:
        """The events since the last call."""
        events, self.events = self.events, []
        return events

    def position_km(self, sim_s: float, *, interpolate: bool) -> tuple[float, float]:
        """Where the aircraft is: its cell's centre, or on its way there from the last cell."""
        here = cell_centres_km(self.scenario.area, self.cell)
        if interpolate and self.previous_cell != self.cell:
            frac = min(1.0, max(0.0, (sim_s - self.moved_sim_s) / self.scenario.dt_s))
            before = cell_centres_km(self.scenario.area, self.previous_cell)
            here = before + (here - before) * frac
        return float(here[0]), float(here[1])

    def position_latlon(self, sim_s: float, *, interpolate: bool) -> tuple[float, float]:
        """`position_km` in WGS84 degrees. On the way between two cells the lat/lon is
        interpolated between their centres' (each solved once and remembered by
        `GridGeo.en_to_latlon`): over one cell of 1 km that differs from solving the point
        itself by at most about 3 cm (3e-7 degrees, the sagitta of the chord), far inside a
        GPS fix's own error, for a fraction of the cost."""
        lat, lon = self.geo.km_to_latlon(*self.position_km(sim_s, interpolate=False))
        if not interpolate or self.previous_cell == self.cell:
            return lat, lon
        frac = (sim_s - self.moved_sim_s) / self.scenario.dt_s
        if frac >= 1.0:
            return lat, lon
        x0, y0 = cell_centres_km(self.scenario.area, self.previous_cell)
        lat0, lon0 = self.geo.km_to_latlon(float(x0), float(y0))
        if frac <= 0.0:
            return lat0, lon0
        return lat0 + (lat - lat0) * frac, lon0 + (lon - lon0) * frac

    def cell_of_e7(self, lat_e7: int, lon_e7: int) -> tuple[Cell, bool]:
        """The grid cell of a MAVLink point, and whether it lies in the area."""
        found = self.geo.e7_to_cell(lat_e7, lon_e7)
        return (found.ix, found.iy), found.in_bounds

    # --- actions a ground station asks for -----------------------------------------

    def set_mode(self, number: int, sim_s: float) -> int:
        """DO_SET_MODE / SET_MODE with an ArduPlane custom mode number."""
        mode = parse_mode(number)
        if mode is None:
            return MAV_RESULT_FAILED
        if mode is self.mode:
            return MAV_RESULT_ACCEPTED
        self.mode = mode
        self.airspeed_m_s = None  # ArduPlane forgets DO_CHANGE_SPEED on a mode change
        behaviour = BEHAVIOUR[mode]
        if behaviour is Behaviour.GUIDED:
            self.guided_cell = self.cell  # ArduPlane loiters where GUIDED is entered
        elif behaviour is Behaviour.LOITER:
            self.loiter_cell = self.cell
        elif behaviour is Behaviour.TAKEOFF:
            self.loiter_cell = None
            if self.armed and not self.terminated:
                self.airborne = True
                self.climb.set_target(self.takeoff_alt_m, sim_s)
        elif behaviour is Behaviour.RTL and self.rtl_alt_m >= 0 and self.airborne:
            self.climb.set_target(self.rtl_alt_m, sim_s)
        return MAV_RESULT_ACCEPTED

    def arm(self, *, force: bool, sim_s: float = 0.0) -> int:
        """Arm; already armed is fine. A terminated aircraft cannot arm again.

        Armed in TAKEOFF, the aircraft takes off (ArduPlane's `ModeTakeoff`).
        """
        del force  # no pre-arm checks to skip: the simulated aircraft is always ready
        if self.terminated:
            return MAV_RESULT_FAILED
        self.armed = True
        if self.behaviour is Behaviour.TAKEOFF and not self.airborne:
            self.loiter_cell = None
            self.airborne = True
            self.climb.set_target(self.takeoff_alt_m, sim_s)
        return MAV_RESULT_ACCEPTED

    def disarm(self, *, force: bool, sim_s: float) -> int:
        """Disarm; refused in the air unless forced (then the aircraft falls)."""
        if not self.armed:
            return MAV_RESULT_ACCEPTED
        if self.airborne and not force:
            return MAV_RESULT_FAILED
        self.armed = False
        if self.airborne:
            self.airborne = False
            self.climb.drop(sim_s)
        return MAV_RESULT_ACCEPTED

    def arm_disarm(self, param1: float, param2: float, sim_s: float) -> int:
        """MAV_CMD_COMPONENT_ARM_DISARM: param1 1 arms, 0 disarms, param2 21196 forces."""
        force = param2 == FORCE_ARM_MAGIC
        if param1 == 1.0:
            return self.arm(force=force, sim_s=sim_s)
        if param1 == 0.0:
            return self.disarm(force=force, sim_s=sim_s)
        return MAV_RESULT_UNSUPPORTED

    def takeoff(self, alt_m: float, sim_s: float) -> int:
        """MAV_CMD_NAV_TAKEOFF: climb to ``alt_m`` above home (TKOFF_ALT if 0 or NaN).

        Only with `takeoff_command` (a QuadPlane's user take-off); ArduPlane
        answers FAILED otherwise. Refused while disarmed, as ArduPilot's user
        take-off is. Repeated in the air it only changes the target altitude,
        so a retried command whose ACK was lost is still ACCEPTED.
        """
        if self.terminated or not self.armed or not self.takeoff_command:
            return MAV_RESULT_FAILED
        target_m = alt_m if math.isfinite(alt_m) and alt_m > 0 else self.takeoff_alt_m
        self.airborne = True
        self.climb.set_target(target_m, sim_s)
        return MAV_RESULT_ACCEPTED

    def reposition(
        self, cell: Cell, alt_m: float | None, *, change_mode: bool, sim_s: float
    ) -> int:
        """MAV_CMD_DO_REPOSITION to ``cell``: GUIDED towards it (ArduPlane's rules)."""
        if self.terminated:
            return MAV_RESULT_FAILED
        if self.mode is not PlaneMode.GUIDED and not change_mode:
            return MAV_RESULT_FAILED
        self.set_mode(PlaneMode.GUIDED, sim_s)
        self.set_guided(cell, alt_m, sim_s)
        return MAV_RESULT_ACCEPTED

    def change_speed(self, speed_type: int, speed_m_s: float) -> int:
        """MAV_CMD_DO_CHANGE_SPEED as ArduPlane takes it: in GUIDED or AUTO only.

        Airspeed (type 0) within AIRSPEED_MIN..AIRSPEED_MAX, or -2 for cruise;
        a ground speed (type 1) is ArduPlane's minimum ground speed, accepted.
        """
        if self.behaviour not in (Behaviour.GUIDED, Behaviour.AUTO):
            return MAV_RESULT_FAILED
        if speed_type == 1:
            return MAV_RESULT_ACCEPTED
        if speed_type != 0:
            return MAV_RESULT_FAILED
        if speed_m_s == -2.0:
            self.airspeed_m_s = None
            return MAV_RESULT_ACCEPTED
        if not self.airspeed_min_m_s <= speed_m_s <= self.airspeed_max_m_s:
            return MAV_RESULT_FAILED
        self.airspeed_m_s = speed_m_s
        return MAV_RESULT_ACCEPTED

    def set_guided(self, cell: Cell, alt_m: float | None, sim_s: float) -> bool:
        """A new guided target (position target, guided mission item): only in GUIDED."""
        if self.mode is not PlaneMode.GUIDED or self.terminated:
            return False
        self.guided_cell = cell
        if alt_m is not None and math.isfinite(alt_m) and alt_m > 0 and self.airborne:
            self.climb.set_target(alt_m, sim_s)
        return True

    def change_altitude(self, alt_m: float, sim_s: float) -> bool:
        """A new target altitude in the current mode (a guided 'change altitude' request)."""
        if not self.airborne or not math.isfinite(alt_m) or alt_m <= 0:
            return False
        self.climb.set_target(alt_m, sim_s)
        return True

    def terminate(self, sim_s: float) -> None:
        """MAV_CMD_DO_FLIGHTTERMINATION: motors off, the aircraft is down."""
        self.terminated = True
        self.armed = False
        self.airborne = False
        self.climb.drop(sim_s)

    def load_mission(self, items: tuple[MissionItem, ...]) -> None:
        """A newly uploaded MISSION plan; AUTO starts again from item 1."""
        self.mission = items
        self.mission_seq = 1

    def set_mission_current(self, seq: int) -> bool:
        """MISSION_SET_CURRENT / DO_SET_MISSION_CURRENT; 0 means the first item."""
        seq = max(seq, 1)
        if seq >= len(self.mission):
            return False
        self.mission_seq = seq
        return True

    # --- motion ----------------------------------------------------------------------

    def place(self, cell: Cell, heading: int, sim_s: float) -> None:
        """Put the aircraft in ``cell`` with ``heading`` (a lockstep step, a new mission)."""
        turn = (int(heading) - self.heading + 4) % 8 - 4
        self.previous_cell = self.cell
        self.cell = (int(cell[0]), int(cell[1]))
        self.heading = int(heading)
        self.last_turn = turn
        self.moved_sim_s = sim_s

    def reset(self, cell: Cell, heading: int, sim_s: float) -> None:
        """Back to a start cell, alive, keeping the arming and mode (a new lockstep mission)."""
        self.terminated = False
        self.place(cell, heading, sim_s)
        self.previous_cell = self.cell
        self.last_turn = 0
        if self.mode is PlaneMode.GUIDED:
            self.guided_cell = self.cell

    def step(self, sim_s: float) -> bool:
        """One decision step of flight in the current mode; False when not flying."""
        self.climb.update(sim_s)
        if not self.flying:
            return False
        goal = self._goal_cell(sim_s)
        goal_km = None
        if goal is not None:
            centre = cell_centres_km(self.scenario.area, goal)
            goal_km = (float(centre[0]), float(centre[1]))
        move = grid_step(self.scenario, self.cell, self.heading, goal_km, self.threats)
        new_cell = (int(move.cells[0, 0]), int(move.cells[0, 1]))
        self.place(new_cell, int(move.headings[0]), sim_s)
        self._sense_threats()
        if self.behaviour is Behaviour.AUTO:
            self._check_waypoint()
        return True

    def _goal_cell(self, sim_s: float) -> Cell | None:
        behaviour = self.behaviour
        if behaviour is Behaviour.GUIDED:
            return self.guided_cell
        if behaviour is Behaviour.LOITER:
            return self.loiter_cell
        if behaviour is Behaviour.RTL:
            return self.home_cell
        if behaviour is Behaviour.TAKEOFF:
            if self.loiter_cell is None and self.climb.alt_m >= self.climb.target_m:
                self.loiter_cell = self.cell  # climb done: circle here
            return self.loiter_cell
        if behaviour is Behaviour.AUTO:
            return self._auto_goal(sim_s)
        return None

    def _auto_goal(self, sim_s: float) -> Cell | None:
        """The current mission item's cell, running through the items that are not places."""
        while True:
            if self.mission_seq >= len(self.mission):
                self.events.append(Text(MAV_SEVERITY_INFO, "Mission complete, returning home"))
                self.set_mode(PlaneMode.RTL, sim_s)
                return self.home_cell
            item = self.mission[self.mission_seq]
            if item.command in (MAV_CMD_NAV_WAYPOINT, MAV_CMD_NAV_LOITER_UNLIM):
                return self.cell_of_e7(item.x, item.y)[0]
            if item.command == MAV_CMD_NAV_RETURN_TO_LAUNCH:
                self.events.append(Reached(self.mission_seq))
                self.set_mode(PlaneMode.RTL, sim_s)
                return self.home_cell
            if item.command == MAV_CMD_NAV_TAKEOFF:
                if item.z > 0:
                    self.climb.set_target(item.z, sim_s)
            else:
                text = f"Skipping unsupported mission command {item.command}"
                self.events.append(Text(MAV_SEVERITY_WARNING, text))
            self.mission_seq += 1

    def _check_waypoint(self) -> None:
        if self.mission_seq >= len(self.mission):
            return
        item = self.mission[self.mission_seq]
        if item.command != MAV_CMD_NAV_WAYPOINT:
            return  # a loiter item holds the aircraft for good
        goal, _ = self.cell_of_e7(item.x, item.y)
        area = self.scenario.area
        gap_km = np.linalg.norm(cell_centres_km(area, self.cell) - cell_centres_km(area, goal))
        if self.cell == goal or gap_km * 1000.0 <= self.wp_radius_m:
            self.events.append(Reached(self.mission_seq))
            self.mission_seq += 1

    def _sense_threats(self) -> None:
        """The mock sensor outside a lockstep mission: learn the threats the disc touches."""
        threats = self.scenario.threats
        if not threats:
            return
        known = np.array([t.id in self.threats for t in threats], dtype=bool)
        sensed = self._threat_sensor.sense(
            0, _ONE, np.array([self.cell], dtype=np.int64), _NO_TARGETS, known
        )
        for _, m in sensed.threats:
            t = threats[m]
            if self.threats.add(t):
                self.events.append(Text(MAV_SEVERITY_WARNING, f"Threat {t.id} sensed"))
