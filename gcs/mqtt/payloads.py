"""JSON payloads: one builder per topic, a schema version, units in the field names.

Every payload is a JSON object with `"schema": SCHEMA_VERSION` and the
`mission_id`, so a consumer can check what it parses and a message copied out
of context still says where it came from. Field names carry their units
(`lat_deg`, `x_km`, `coverage_fraction`, `step`); a value the driver did not
record is null rather than absent, so the keys of a topic never change. Step
payloads hold no wall-clock time: the same run publishes the same bytes.

docs/mqtt.md shows an example of each; change both together and bump
SCHEMA_VERSION when a field changes meaning or goes away (adding one does not).
"""

from __future__ import annotations

import json
import math
import time
from collections.abc import Mapping
from enum import StrEnum

from gcs.cs import Assignment
from gcs.mqtt.info import MissionInfo
from gcs.mqtt.records import StepMetrics, VehicleSample
from gcs.result import Detection
from protocol.heading import sector_to_yaw_deg

SCHEMA_VERSION = 1
"""Version of every payload of docs/mqtt.md."""

Json = dict[str, object]


class MissionStatus(StrEnum):
    """`status` of the retained mission status topic."""

    STARTING = "starting"
    """Connected, the mission has not started its first step."""
    RUNNING = "running"
    PAUSED = "paused"
    """Paused by an operator at a step boundary."""
    FINISHED = "finished"
    """Flew every step."""
    ABORTED = "aborted"
    """Stopped early by an operator."""
    OFFLINE = "offline"
    """The ground station is gone: its last will, or it stopped without finishing."""


TERMINAL_STATUSES = frozenset(
    {MissionStatus.FINISHED, MissionStatus.ABORTED, MissionStatus.OFFLINE}
)
"""Statuses after which no more steps are published."""


class LinkStatus(StrEnum):
    """`status` of a vehicle's retained link topic."""

    UP = "up"
    """Heard within the link timeout."""
    LOST = "lost"
    """Silent for longer than the link timeout; out of the mission."""
    FAILED = "failed"
    """A scenario failure (`failures:` / `--fail`): stopped by the ground station."""
    DISABLED = "disabled"
    """Disabled by an operator command."""
    REFUSED = "refused"
    """Refused (or never acknowledged) a command of the ground station; out of the mission."""


def encode(payload: Mapping[str, object]) -> bytes:
    """Compact UTF-8 JSON; NaN and infinities are not JSON, so they must already be null."""
    return json.dumps(payload, separators=(",", ":"), allow_nan=False).encode("utf-8")


def _finite(value: float | None) -> float | None:
    return value if value is not None and math.isfinite(value) else None


def _head(info: MissionInfo) -> Json:
    return {"schema": SCHEMA_VERSION, "mission_id": info.mission_id}


def _position(info: MissionInfo, x_km: float, y_km: float) -> Json:
    ll = info.geo.km_to_latlon(x_km, y_km)
    return {"x_km": x_km, "y_km": y_km, "lat_deg": ll.lat_deg, "lon_deg": ll.lon_deg}


def vehicle_state(info: MissionInfo, step: int, v: VehicleSample) -> Json:
    """`vehicles/<sysid>/state`."""
    x_km, y_km = info.geo.cell_to_km(*v.cell)
    ll = info.cell_latlon(v.cell)
    return {
        **_head(info),
        "step": step,
        "sysid": info.sysid(v.uav),
        "uav": v.uav,
        "alive": v.alive,
        "cell_x": v.cell[0],
        "cell_y": v.cell[1],
        "x_km": x_km,
        "y_km": y_km,
        "lat_deg": ll.lat_deg,
        "lon_deg": ll.lon_deg,
        "altitude_m": info.scenario.uavs.altitude_m,
        "heading_sector": v.heading,
        "yaw_deg": None if v.heading is None else sector_to_yaw_deg(v.heading),
        "field_magnitude": _finite(v.field_magnitude),
        "assignment_state": (
            None if v.assignment_state is None else v.assignment_state.name.lower()
        ),
        "move_tier": v.move_tier,
    }


def metrics(info: MissionInfo, m: StepMetrics) -> Json:
    """`metrics`."""
    s = info.scenario
    return {
        **_head(info),
        "step": m.step,
        "steps_total": s.steps,
        "sim_time_s": m.step * s.dt_s,
        "targets_found_count": m.targets_found,
        "targets_total_count": len(s.targets),
        "targets_value": m.targets_value,
        "coverage_fraction": round(m.coverage_fraction, 6),
        "threat_violations_count": m.threat_violations,
        "threats_known_count": m.threats_known,
        "alive_count": m.alive,
        "cs_activated_step": m.cs_activated_step,
    }


def detection(info: MissionInfo, d: Detection) -> Json:
    """`detections`: a target seen for the first time."""
    return {
        **_head(info),
        "step": d.step,
        "target_id": d.target_id,
        "sysid": info.sysid(d.uav),
        "uav": d.uav,
        **_position(info, d.position_km[0], d.position_km[1]),
    }


def assignment(info: MissionInfo, a: Assignment) -> Json:
    """`assignments`: the cloud server sends a UAV to a sub-area's centre (eq. 14)."""
    return {
        **_head(info),
        "step": a.step,
        "sysid": info.sysid(a.uav_id),
        "uav": a.uav_id,
        "subarea": a.subarea,
        "centre_cell_x": a.centre_cell[0],
        "centre_cell_y": a.centre_cell[1],
        **_position(info, a.centre_km[0], a.centre_km[1]),
        "priority": _finite(a.priority),
    }


def link(
    info: MissionInfo, sysid: int, status: LinkStatus, *, step: int | None, reason: str
) -> Json:
    """`vehicles/<sysid>/link` (retained)."""
    return {
        **_head(info),
        "sysid": sysid,
        "uav": info.uav(sysid),
        "status": str(status),
        "step": step,
        "reason": reason or None,
        "time_unix_s": round(time.time(), 3),
    }


def mission_status(
    info: MissionInfo,
    status: MissionStatus,
    *,
    step: int | None,
    reason: str,
    dropped_count: int,
) -> Json:
    """`status` (retained): what the mission is doing, and the bridge's drops so far."""
    s = info.scenario
    return {
        **_head(info),
        "status": str(status),
        "step": step,
        "steps_total": s.steps,
        "scenario": s.name,
        "scenario_hash": info.scenario_hash,
        "planner": info.planner.label,
        "seed": info.seed,
        "uav_count": s.uavs.count,
        "first_sysid": info.first_sysid,
        "reason": reason or None,
        "mqtt_dropped_count": dropped_count,
        "time_unix_s": round(time.time(), 3),
    }


def last_will(info: MissionInfo) -> Json:
    """The status the broker publishes if the ground station's connection dies.

    Fixed when connecting, so it has no step and no time: consumers take the
    broker's delivery time.
    """
    will = mission_status(
        info,
        MissionStatus.OFFLINE,
        step=None,
        reason="connection to the ground station lost (last will)",
        dropped_count=0,
    )
    will["mqtt_dropped_count"] = None
    will["time_unix_s"] = None
    return will


def summary(info: MissionInfo, run_summary: Mapping[str, object]) -> Json:
    """`summary` (retained): `RunResult.summary()`, the object `gcs simulate --json` prints."""
    return {**_head(info), "summary": dict(run_summary)}


def command_reply(
    info: MissionInfo,
    *,
    command: str,
    request_id: str | int | None,
    error: str | None,
    step: int | None,
) -> Json:
    """`cmd/<name>/reply`: `ok` with the step boundary it was applied at, or `error` and why."""
    return {
        **_head(info),
        "command": command,
        "id": request_id,
        "result": "ok" if error is None else "error",
        "reason": error,
        "applied_at_step": step if error is None else None,
    }
