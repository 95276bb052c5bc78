"""The simulated airframe outside lockstep: guided targets, loiter, AUTO missions, telemetry."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from protocol import ardupilot, codec
from protocol.mission import DownloadDone, MissionDownloader, MissionUploader, UploadDone
from protocol.mission_items import home_item, waypoint, with_home
from protocol.sansio import Send
from scenarios import Scenario, load_scenario
from scenarios.grid import cell_centres_km
from scenarios.model import ThreatSpec
from vehicles.mavlink.autopilot import Autopilot
from vehicles.mavlink.bench import VehicleBench, over_the_wire
from vehicles.mavlink.guided import grid_step
from vehicles.mavlink.vehicle import scenario_geo

SCENARIO = load_scenario("paper")
GEO = scenario_geo(SCENARIO)


def flying_autopilot(cell: tuple[int, int], heading: int) -> Autopilot:
    ap = Autopilot(scenario=SCENARIO, geo=GEO, start_cell=cell, start_heading=heading)
    ap.set_mode(ardupilot.PlaneMode.TAKEOFF, 0.0)
    ap.arm(force=False)  # armed in TAKEOFF: it takes off (ArduPlane's way)
    ap.set_mode(ardupilot.PlaneMode.GUIDED, 0.0)
    for t in SCENARIO.threats:  # every threat known: the constraints must hold them off
        ap.threats.add(t)
    return ap


def gap_cells(a: tuple[int, int], b: tuple[int, int]) -> int:
    return max(abs(a[0] - b[0]), abs(a[1] - b[1]))


cells = st.tuples(st.integers(0, 99), st.integers(0, 99))

LOITER_CELLS = 8
"""How far (Chebyshev, in cells) an aircraft that reached its goal strays while it circles."""


def _gap_km(cell: tuple[int, int], threat: ThreatSpec) -> float:
    """Distance from the centre of 1 km `cell` to the edge of `threat`'s disc."""
    x, y = cell[0] + 0.5, cell[1] + 0.5
    return math.hypot(x - threat.centre_km[0], y - threat.centre_km[1]) - threat.radius_km


@settings(max_examples=40, deadline=None)
@given(start=cells, heading=st.integers(0, 7), goal=cells)
def test_guided_flight_keeps_the_constraints_and_circles_the_goal(
    start: tuple[int, int], heading: int, goal: tuple[int, int]
) -> None:
    ap = flying_autopilot(start, heading)
    blocked, kernel = ap.threats.obstacles()
    assume(kernel[heading, start[0], start[1]])  # a state from which the aircraft can fly on
    assume(not blocked[goal[0], goal[1]])
    # Around a goal at a threat's edge the aircraft must circle the threat too: the loiter
    # bound below is for a goal in free air (at least LOITER_CELLS from every threat disc).
    assume(all(_gap_km(goal, t) > LOITER_CELLS for t in SCENARIO.threats))
    ap.set_guided(goal, None, 0.0)
    closest = gap_cells(start, goal)
    budget = closest + 40
    for step in range(budget + 30):
        before = ap.heading
        ap.step(10.0 * (step + 1))
        turn = (ap.heading - before + 4) % 8 - 4
        assert abs(turn) <= SCENARIO.max_turn_steps  # turn limit C_m
        assert 0 <= ap.cell[0] < 100 and 0 <= ap.cell[1] < 100  # boundary C_b
        assert not blocked[ap.cell]  # known threats C_r
        if step < budget:
            closest = min(closest, gap_cells(ap.cell, goal))
        else:
            assert gap_cells(ap.cell, goal) <= LOITER_CELLS  # arrived: it stays around the goal
    assert closest <= 1


def test_without_a_goal_it_flies_straight_and_turns_at_the_border() -> None:
    ap = flying_autopilot((50, 90), 2)  # heading north, 10 cells from the border
    ap.set_mode(ardupilot.PlaneMode.MANUAL, 0.0)
    ap.step(10.0)
    assert (ap.cell, ap.heading) == ((50, 91), 2)
    for step in range(300):
        ap.step(10.0 * (step + 2))
        assert 0 <= ap.cell[0] < 100 and 0 <= ap.cell[1] < 100


def test_rtl_goes_home_and_circles_it() -> None:
    ap = flying_autopilot((50, 50), 0)
    ap.home_cell = (20, 10)
    ap.set_mode(ardupilot.PlaneMode.RTL, 0.0)
    for step in range(120):
        ap.step(10.0 * (step + 1))
    assert gap_cells(ap.cell, (20, 10)) <= 3


def test_the_step_matches_grid_step() -> None:
    ap = flying_autopilot((30, 30), 1)
    ap.set_guided((60, 30), None, 0.0)
    expected = grid_step(SCENARIO, (30, 30), 1, (60.5, 30.5), ap.threats)
    ap.step(10.0)
    assert ap.cell == tuple(expected.cells[0]) and ap.heading == int(expected.headings[0])


def drive(bench: VehicleBench, machine: Any, limit_s: float = 30.0) -> list[Any]:
    """Run a ground-station state machine against the bench until it is done."""
    results: list[Any] = []
    pending = list(machine.start(bench.now_s))
    while not machine.done and bench.now_s < limit_s:
        while pending:
            action = pending.pop(0)
            if isinstance(action, Send):
                for reply in bench.send(action.message):
                    pending.extend(machine.receive(reply, bench.now_s))
            else:
                results.append(action)
        if not machine.done:
            bench.advance(0.5)
            pending.extend(machine.poll(bench.now_s))
    results.extend(a for a in pending if not isinstance(a, Send))
    return results


def point(seq: int, cell: tuple[int, int]) -> Any:
    lat_e7, lon_e7 = GEO.cell_to_e7(*cell)
    return waypoint(seq=seq, lat_e7=lat_e7, lon_e7=lon_e7, alt_m=100.0)


def test_auto_mission_upload_fly_download(paper: Scenario) -> None:
    bench = VehicleBench(paper, sysid=1, speedup=100.0)
    plan = with_home(
        home_item(lat_e7=0, lon_e7=0, alt_m=0.0),  # ArduPilot replaces home with its own
        [point(1, (10, 10)), point(2, (20, 5))],
    )
    (done,) = drive(bench, MissionUploader(target_system=1, items=plan))
    assert isinstance(done, UploadDone) and done.result == 0
    assert bench.vehicle.autopilot.mission == plan
    (got,) = drive(bench, MissionDownloader(target_system=1))
    assert isinstance(got, DownloadDone) and got.result is None
    home = GEO.cell_to_e7(*bench.vehicle.autopilot.home_cell)
    assert (got.items[0].x, got.items[0].y) == home  # item 0 is the vehicle's own home
    assert got.items[1:] == plan[1:]
    for request in (
        ardupilot.set_mode(1, ardupilot.PlaneMode.TAKEOFF),
        ardupilot.arm(1),
        ardupilot.set_mode(1, ardupilot.PlaneMode.AUTO),
    ):
        ack, _ = bench.command(request)
        assert ack.result == 0
    sent = bench.advance(60.0)  # 6000 simulated seconds
    reached = [r.seq for r in sent if r.get_type() == "MISSION_ITEM_REACHED"]
    assert reached == [1, 2]
    texts = [r.text for r in sent if r.get_type() == "STATUSTEXT"]
    assert "Mission complete, returning home" in texts
    assert bench.vehicle.autopilot.mode is ardupilot.PlaneMode.RTL
    current = [r for r in sent if r.get_type() == "MISSION_CURRENT"][-1]
    assert current.total == 2


def test_guided_mission_item_as_mavproxy_sends_it(paper: Scenario) -> None:
    bench = VehicleBench(paper, sysid=1)
    m = codec.mavlink_module()
    lat, lon = GEO.cell_to_e7(33, 44)
    item = m.MAVLink_mission_item_int_message(1, 1, 0, 3, 16, 2, 0, 0, 0, 0, 0, lat, lon, 100.0)
    (ack,) = bench.send(item)
    assert ack.get_type() == "MISSION_ACK" and ack.type == 1  # not in GUIDED: refused
    bench.command(ardupilot.set_mode(1, ardupilot.PlaneMode.GUIDED))
    (ack,) = bench.send(item)
    assert ack.type == 0 and bench.vehicle.autopilot.guided_cell == (33, 44)
    assert bench.vehicle.autopilot.mission == ()  # a guided request is not an upload


def test_telemetry_position_altitude_and_interpolation(paper: Scenario) -> None:
    bench = VehicleBench(paper, sysid=3, speedup=1.0)
    start = bench.vehicle.autopilot.cell
    position = [r for r in bench.advance(1.0) if r.get_type() == "GLOBAL_POSITION_INT"][-1]
    assert (position.lat, position.lon) == GEO.cell_to_e7(*start)
    assert position.relative_alt == 0 and position.alt == round(paper.origin.alt_m * 1000)
    assert position.hdg == 0  # heading north off the south edge
    bench.vehicle.params.set("TKOFF_ALT", 100.0)
    bench.command(ardupilot.set_mode(3, ardupilot.PlaneMode.TAKEOFF))
    bench.command(ardupilot.arm(3))
    sent = bench.advance(4.0)
    climbs = [r.relative_alt for r in sent if r.get_type() == "GLOBAL_POSITION_INT"]
    assert climbs == sorted(climbs) and 15_000 <= climbs[-1] <= 25_000  # 5 m/s
    hud = [r for r in sent if r.get_type() == "VFR_HUD"][-1]
    assert hud.airspeed == paper.uavs.speed_m_s and hud.climb == 5.0
    bench.advance(11.0 - bench.now_s)  # just after the first grid step (dt 10 s)
    ap = bench.vehicle.autopilot
    assert ap.cell != start
    middle = [r for r in bench.advance(5.0) if r.get_type() == "GLOBAL_POSITION_INT"][-1]
    x_km, y_km = GEO.latlon_to_km(middle.lat / 1e7, middle.lon / 1e7)
    a, b = cell_centres_km(paper.area, start), cell_centres_km(paper.area, ap.cell)
    t = float(np.dot(np.array([x_km, y_km]) - a, b - a) / np.dot(b - a, b - a))
    assert 0.4 < t < 0.8  # on its way between the two cells


def test_long_statustext_is_chunked(paper: Scenario) -> None:
    vehicle = VehicleBench(paper).vehicle
    text = "x" * 120
    chunks = [over_the_wire(c, (1, 1)) for c in vehicle.statustext(4, text)]
    assert [c.chunk_seq for c in chunks] == [0, 1, 2]
    assert len({c.id for c in chunks}) == 1 and chunks[0].id != 0
    assert "".join(c.text for c in chunks) == text
    (short,) = vehicle.statustext(6, "short")
    assert short.id == 0


@pytest.mark.parametrize("mode", [ardupilot.PlaneMode.LOITER, ardupilot.PlaneMode.CIRCLE])
def test_loiter_modes_circle_where_entered(mode: ardupilot.PlaneMode) -> None:
    ap = flying_autopilot((40, 60), 0)
    ap.set_mode(mode, 0.0)
    for step in range(60):
        ap.step(10.0 * (step + 1))
        assert gap_cells(ap.cell, (40, 60)) <= 3


@settings(max_examples=30, deadline=None)
@given(start=cells, heading=st.integers(0, 7), frac=st.floats(-0.5, 1.5))
def test_a_position_between_cells_is_within_centimetres_of_the_solved_one(
    start: tuple[int, int], heading: int, frac: float
) -> None:
    ap = flying_autopilot(start, heading)
    assume(ap.threats.obstacles()[1][heading, start[0], start[1]])
    ap.step(10.0)
    assume(ap.previous_cell != ap.cell)
    sim_s = ap.moved_sim_s + frac * SCENARIO.dt_s
    lat, lon = ap.position_latlon(sim_s, interpolate=True)
    want = GEO.km_to_latlon(*ap.position_km(sim_s, interpolate=True))
    assert abs(lat - want.lat_deg) < 4e-7 and abs(lon - want.lon_deg) < 4e-7  # ~4 cm
    if frac >= 1.0:
        assert (lat, lon) == GEO.km_to_latlon(*ap.position_km(sim_s, interpolate=False))
