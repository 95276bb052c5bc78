"""What the live map shows, as JSON-ready values built from the ground station's records.

Pure: no I/O, no asyncio. Every driver records a step through `MissionLog`
(`gcs serve` live, `gcs simulate` in process, `gcs replay` from a .tlog), and
right after `record_step` this module turns the log and the step's reports
into a `StepView`:

- `record`: the light part, a few hundred bytes per UAV, sent for every step:
  each UAV's position, heading, state and assignment; the metrics of eq. (1)
  and (2); the targets found, threats learnt, assignments and releases of
  this step; the cloud server's activation.
- `layer` and `subareas`: the heavy part, sent for the step shown: the search
  map s_map of Algorithm 1 (quantised to a byte per cell; without the cloud
  server, the cells searched so far, the grid of eq. 2) and per sub-area
  part_value (eq. 12), priority_value (eq. 13: the minimum over the UAVs the
  scheduler would consider now), who holds it, and who is cooling down after
  releasing it (Sect. 2.4).

The views read the scheduler's state without changing it: `priorities` and
`ready` are the scheduler's own pure functions, called on a snapshot of what
it was given.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from gcs.cs import CloudScheduler, CsSnapshot
from gcs.cs.partition import make_partition
from gcs.mission import MissionLog, StepReports
from gcs.mqtt.records import events_at_step
from protocol.geo import scenario_geo
from protocol.heading import sector_to_yaw_deg
from protocol.networks import SwarmLayout, key_name
from protocol.states import AssignmentState, Planner
from scenarios.grid import cell_centres_km
from scenarios.model import Scenario
from scenarios.priors import scenario_priors

SCHEMA_VERSION = 1
"""Version of the page's data (docs/ground-station.md, "The live map")."""

UAV_STATES = (
    "iapf",
    "assigned",
    "released",
    "failsafe",
    "failed",
    "lost",
    "refused",
    "disabled",
)
"""A UAV's state on the map: flying by the IAPF, flying to its assigned sub-area, released this
step, in an autopilot failsafe, or out of the mission (and why)."""

LATTICE_CELLS = 10
"""The page converts km to lat/lon by bilinear interpolation in a lattice this many cells apart."""

Json = dict[str, object]
BytesArray = npt.NDArray[np.uint8]


@dataclass(frozen=True, kw_only=True)
class StepView:
    """One recorded step as the page shows it."""

    step: int
    """The iteration."""
    record: Json
    """The light part, sent for every step."""
    layer: bytes
    """The heat layer: one byte per cell, row y (south to north) after row, x east within."""
    subareas: SubareaView | None
    """The sub-areas at this step (None without the cloud server)."""


@dataclass(frozen=True, kw_only=True)
class SubareaView:
    """Every sub-area k at one step; arrays indexed by k = row * N + column.

    Kept as arrays and turned into JSON only when a page asks for the step,
    so that recording a step costs the mission a few array copies.
    """

    part_value: npt.NDArray[np.float64]
    """eq. (12): mean (or sum) of s_map over the sub-area."""
    priority: npt.NDArray[np.float64]
    """eq. (13): the minimum over the UAVs ready now; +inf when held or none is ready."""
    held_by: npt.NDArray[np.int64]
    """The UAV assigned to it, -1 for none."""
    cooling_by: npt.NDArray[np.int64]
    """The UAV in its cool-down after releasing it (Sect. 2.4), -1 for none."""

    def to_json(self) -> Json:
        """JSON-ready lists (null for +inf)."""
        return {
            "part_value": [_round(v) for v in self.part_value.tolist()],
            "priority": [_round(v) for v in self.priority.tolist()],
            "held_by": self.held_by.tolist(),
            "cooling_by": self.cooling_by.tolist(),
        }


def _round(value: float, digits: int = 4) -> float | None:
    return round(float(value), digits) if math.isfinite(value) else None


def geo_lattice(scenario: Scenario) -> Json:
    """Lat/lon at the km points `LATTICE_CELLS` cells apart (and the far edges), for hover."""
    a = scenario.area
    geo = scenario_geo(scenario)
    xs = sorted({*np.arange(0, a.cells_x, LATTICE_CELLS).tolist(), a.cells_x})
    ys = sorted({*np.arange(0, a.cells_y, LATTICE_CELLS).tolist(), a.cells_y})
    xs_km = [x * a.cell_km_x for x in xs]
    ys_km = [y * a.cell_km_y for y in ys]
    points = [[list(geo.km_to_latlon(x, y)) for x in xs_km] for y in ys_km]
    return {"x_km": xs_km, "y_km": ys_km, "lat_lon_deg": points}


def mission_record(
    scenario: Scenario,
    planner: Planner,
    seed: int,
    *,
    kind: str,
    keys: Sequence[int] | None = None,
    mission_id: int | None = None,
    control: bool = False,
) -> Json:
    """What does not change during a mission: the area, the partition, threats, priors.

    `kind`: "live" (`gcs serve`), "replay" (`gcs replay`) or "simulate".
    `keys`: each UAV's vehicle key (`protocol.networks`; default: system ids
    1.. of one network), the number the page names it by.
    The threats are the scenario's (the truth, drawn faint until the swarm
    knows one); the priors are what the vehicles were told (Sect. 3.1).
    """
    a = scenario.area
    n = scenario.uavs.count
    if keys is None:
        layout = SwarmLayout(uav_count=n)
        keys = [layout.key_of(u) for u in range(n)]
    if len(keys) != n:
        raise ValueError(f"mission_record: {len(keys)} vehicle keys for {n} UAVs")
    out: Json = {
        "schema": SCHEMA_VERSION,
        "kind": kind,
        "scenario": scenario.name,
        "planner": planner.label,
        "seed": seed,
        "mission_id": mission_id,
        "steps": scenario.steps,
        "dt_s": scenario.dt_s,
        "uav_count": n,
        "keys": list(keys),
        "vehicle_names": [key_name(k) for k in keys],
        "targets_total": len(scenario.targets),
        "sensor_radius_km": scenario.sensor_radius_km,
        "area": {
            "size_km_x": a.size_km_x,
            "size_km_y": a.size_km_y,
            "cells_x": a.cells_x,
            "cells_y": a.cells_y,
        },
        "geo": geo_lattice(scenario),
        "threats": [
            {"id": t.id, "x_km": t.centre_km[0], "y_km": t.centre_km[1], "radius_km": t.radius_km}
            for t in scenario.threats
        ],
        "priors": [
            {
                "target_id": p.target_id,
                "x_km": p.position_km[0],
                "y_km": p.position_km[1],
                "heading_rad": p.heading_rad,
                "speed_m_s": p.speed_m_s,
            }
            for p in scenario_priors(scenario)
        ],
        "cloud_server": planner is Planner.HL_APF,
        "n_cool": scenario.cs.n_cool if scenario.cs.use_cooldown else None,
        "control": control,
    }
    return out


def partition_record(scenario: Scenario, planner: Planner) -> Json | None:
    """The sub-area edges in km and their centres (the goals of eq. 14); None without the CS."""
    if planner is not Planner.HL_APF:
        return None
    a = scenario.area
    p = make_partition(a, scenario.cs.partitions)
    return {
        "n": p.n,
        "x_edges_km": [round(float(x) * a.cell_km_x, 6) for x in p.x_edges],
        "y_edges_km": [round(float(y) * a.cell_km_y, 6) for y in p.y_edges],
        "centres_km": cell_centres_km(a, p.centre_cells).round(6).tolist(),
    }


def step_view(
    step: int,
    log: MissionLog,
    reports: StepReports,
    *,
    out: Mapping[int, str] | None = None,
    failsafe: frozenset[int] = frozenset(),
) -> StepView:
    """Step `step` right after `log.record_step(step, reports)`.

    `out`: UAV -> why it is out of the mission ("failed", "lost", "refused",
    "disabled"); a UAV not alive without a reason is "failed". `failsafe`:
    UAVs whose autopilot reports a failsafe (the live ground station reads it
    from their HEARTBEAT).
    """
    s = log.scenario
    # sub-areas, cool-downs and the search map are HL-APF's cloud server's (eq. 12-13); the
    # horizon planner's matching has none of them, so its map shows the cells searched
    sched = log.scheduler if isinstance(log.scheduler, CloudScheduler) else None
    out = out or {}
    cells = reports.cells
    km = cell_centres_km(s.area, cells)
    goals = log.goal_cells()
    goal_km = cell_centres_km(s.area, goals)
    subarea = sched.subarea if sched is not None else np.full(cells.shape[0], -1)
    uavs = []
    for u in range(cells.shape[0]):
        state = _state(u, reports, out, failsafe)
        held = int(subarea[u])
        cooldown = _cooldown_until(sched, u, step)
        uavs.append(
            {
                "uav": u,
                "cell": [int(cells[u, 0]), int(cells[u, 1])],
                "x_km": _round(km[u, 0]),
                "y_km": _round(km[u, 1]),
                "yaw_deg": sector_to_yaw_deg(int(reports.headings[u])),
                "alive": bool(reports.alive[u]),
                "state": state,
                "subarea": held,
                "goal_km": None if held < 0 else [_round(goal_km[u, 0]), _round(goal_km[u, 1])],
                "cooldown_until": cooldown,
                "field_magnitude": _round(reports.field_magnitude[u]),
            }
        )
    c = log.metrics.curves
    record: Json = {
        "step": step,
        "uavs": uavs,
        "targets_found": c.targets_found[step],
        "targets_value": c.targets_value[step],
        "coverage": round(c.coverage[step], 6),
        "coverage_with_threats": round(c.coverage_with_threats[step], 6),
        "alive": c.alive[step],
        "threat_violations": c.threat_violations[step],
        "detections": [
            {
                "step": d.step,
                "target_id": d.target_id,
                "uav": d.uav,
                "x_km": _round(d.position_km[0]),
                "y_km": _round(d.position_km[1]),
            }
            for d in events_at_step(log.detections, step)
        ],
        "threats": [
            {
                "id": t.id,
                "x_km": t.centre_km[0],
                "y_km": t.centre_km[1],
                "radius_km": t.radius_km,
            }
            for tid, t in sorted(log.threats.items())
            if log.threat_step[tid] == step
        ],
        "assignments": [
            {
                "uav": a.uav_id,
                "subarea": a.subarea,
                "x_km": _round(a.centre_km[0]),
                "y_km": _round(a.centre_km[1]),
                "priority": _round(a.priority),
            }
            for a in events_at_step(log.assignments, step)
        ],
        "releases": []
        if sched is None
        else [
            {"uav": r.uav_id, "subarea": r.subarea, "reason": r.state.name.lower()}
            for r in events_at_step(sched.releases, step)
        ],
        "assignments_total": len(log.assignments),
        "cs_active": bool(sched is not None and sched.active),
        "cs_activated_step": None if sched is None else sched.activated_step,
    }
    if sched is None:
        layer = _bytes(log.metrics.searched.astype(np.float64))
        return StepView(step=step, record=record, layer=layer, subareas=None)
    return StepView(
        step=step,
        record=record,
        layer=_bytes(sched.search_map.values),
        subareas=_subareas(sched, log, reports, step),
    )


def _bytes(values: npt.NDArray[np.float64]) -> bytes:
    """(cells_x, cells_y) values in [0, 1] -> one byte each, row y after row y."""
    q: BytesArray = np.rint(np.clip(values, 0.0, 1.0) * 255.0).astype(np.uint8)
    return np.ascontiguousarray(q.T).tobytes()


def _state(u: int, reports: StepReports, out: Mapping[int, str], failsafe: frozenset[int]) -> str:
    if not reports.alive[u]:
        return out.get(u, "failed")
    if u in failsafe:
        return "failsafe"
    state = int(reports.assignment_state[u])
    if state == AssignmentState.ACTIVE:
        return "assigned"
    if state in (AssignmentState.RELEASED_ARRIVED, AssignmentState.RELEASED_THREAT):
        return "released"
    return "iapf"


def _cooldown_until(sched: CloudScheduler | None, u: int, step: int) -> int | None:
    """The last step of UAV `u`'s cool-down after a release (Sect. 2.4), if it is in one."""
    if sched is None or not sched.scenario.cs.use_cooldown:
        return None
    released = int(sched.released_step[u])
    last = released + sched.scenario.cs.n_cool
    if released < 0 or step > last or sched.subarea[u] >= 0:
        return None
    return last


def _subareas(
    sched: CloudScheduler, log: MissionLog, reports: StepReports, step: int
) -> SubareaView:
    """eq. (12)-(13) per sub-area now, with its holder and the UAV cooling down after it."""
    cs = log.scenario.cs
    k_count = sched.partition.count
    part_value = sched.partition.values(sched.search_map.values, cs.part_value)  # eq. (12)
    priority = np.full(k_count, np.inf)
    ready = np.flatnonzero(sched.ready(reports.alive, step))
    if sched.active and ready.size:
        snap = CsSnapshot(
            step=step,
            cells=reports.cells,
            field_magnitude=reports.field_magnitude,
            assignment_state=reports.assignment_state,
            alive=reports.alive,
            detected_target_ids=frozenset(log.found),
            threats=tuple(log.threats[k] for k in sorted(log.threats)),
        )
        priority = sched.priorities(snap, ready).min(axis=1)  # eq. (13): priority_value_k
    held_by = np.full(k_count, -1, dtype=np.int64)
    for u in np.flatnonzero(sched.subarea >= 0):
        held_by[sched.subarea[u]] = u
    cooling_by = np.full(k_count, -1, dtype=np.int64)
    for r in sched.releases:  # in step order: the latest release of a sub-area wins
        if _cooldown_until(sched, r.uav_id, step) is not None and r.step == int(
            sched.released_step[r.uav_id]
        ):
            cooling_by[r.subarea] = r.uav_id
    return SubareaView(
        part_value=part_value, priority=priority, held_by=held_by, cooling_by=cooling_by
    )
