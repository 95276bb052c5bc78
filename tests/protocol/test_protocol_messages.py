"""Typed messages refuse values the wire cannot carry, naming the field."""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np
import pytest

from protocol.heading import HeadingSector
from protocol.messages import (
    AssignmentState,
    MissionStart,
    Planner,
    PlannerStatus,
    SwarmState,
    TargetDetection,
    TargetPrior,
    ThreatDetection,
    Tick,
)

STATUS: dict[str, Any] = {
    "mission_id": 1,
    "step": 1,
    "vehicle_id": 2,
    "cell_x": 3,
    "cell_y": 4,
    "heading_sector": 5,
    "field_magnitude": 0.5,
    "assignment_state": AssignmentState.ACTIVE,
    "assignment_subarea": 7,
    "detection_count": 0,
    "threat_count": 0,
    "alive": True,
    "move_tier": 0,
}


@pytest.mark.parametrize(
    ("field", "value", "expected"),
    [
        ("step", -1, r"PlannerStatus\.step: must fit uint32"),
        ("step", 2**32, r"PlannerStatus\.step: must fit uint32"),
        ("vehicle_id", 0, r"PlannerStatus\.vehicle_id: must be in 1\.\.255"),
        ("vehicle_id", 256, r"PlannerStatus\.vehicle_id"),
        ("cell_x", 70000, r"PlannerStatus\.cell_x: must fit uint16 \(0\.\.65535\), got 70000"),
        ("cell_y", 1.5, r"PlannerStatus\.cell_y: must be an integer"),
        ("heading_sector", 8, r"PlannerStatus\.heading_sector: must be in 0\.\.7"),
        ("field_magnitude", math.inf, r"PlannerStatus\.field_magnitude: must be finite"),
        ("field_magnitude", math.nan, r"PlannerStatus\.field_magnitude: must be finite"),
        ("field_magnitude", -1.0, r"PlannerStatus\.field_magnitude: must be >= 0"),
        ("assignment_state", 4, r"PlannerStatus\.assignment_state"),
        ("assignment_subarea", -1, r"PlannerStatus\.assignment_subarea"),
        ("assignment_subarea", 40000, r"PlannerStatus\.assignment_subarea"),
        ("detection_count", 256, r"PlannerStatus\.detection_count: must fit uint8"),
        ("threat_count", True, r"PlannerStatus\.threat_count: must be an integer, got bool"),
        ("mission_id", 2**32, r"PlannerStatus\.mission_id: must fit uint32"),
        ("move_tier", 255, r"PlannerStatus\.move_tier: must be in 0\.\.254"),
        ("move_tier", -1, r"PlannerStatus\.move_tier"),
    ],
)
def test_planner_status_range_errors(field: str, value: object, expected: str) -> None:
    with pytest.raises(ValueError, match=expected):
        PlannerStatus(**{**STATUS, field: value})


def test_numpy_scalars_are_normalised() -> None:
    status = PlannerStatus(
        **{
            **STATUS,
            "cell_x": np.int64(10),
            "field_magnitude": np.float32(1.25),
            "move_tier": np.int64(3),
            "heading_sector": np.uint8(2),
        }
    )
    assert type(status.cell_x) is int and status.cell_x == 10
    assert type(status.field_magnitude) is float and status.field_magnitude == 1.25
    assert status.heading_sector is HeadingSector.N
    assert type(status.move_tier) is int and status.move_tier == 3


def test_messages_are_frozen_and_keyword_only() -> None:
    tick = Tick(step=1, mission_id=2, state_count=0, detection_count=0, threat_count=0)
    with pytest.raises(dataclasses.FrozenInstanceError):
        tick.step = 3  # type: ignore[misc]
    with pytest.raises(TypeError):
        Tick(1, 2, 0, 0, 0)  # type: ignore[misc]


def test_tick_counts_fit_uint16() -> None:
    with pytest.raises(ValueError, match=r"Tick\.state_count: must fit uint16"):
        Tick(step=1, mission_id=2, state_count=70000, detection_count=0, threat_count=0)
    with pytest.raises(ValueError, match=r"Tick\.threat_count: must fit uint16"):
        Tick(step=1, mission_id=2, state_count=0, detection_count=0, threat_count=-1)


@pytest.mark.parametrize(
    ("kwargs", "expected"),
    [
        ({"lat_deg": 91.0}, r"TargetDetection\.lat_deg: latitude must be in -90\.\.90"),
        ({"lon_deg": -181.0}, r"TargetDetection\.lon_deg: longitude"),
        ({"lat_deg": math.nan}, r"TargetDetection\.lat_deg: must be finite"),
        ({"target_id": 65536}, r"TargetDetection\.target_id: must fit uint16"),
    ],
)
def test_target_detection_errors(kwargs: dict[str, Any], expected: str) -> None:
    base: dict[str, Any] = {
        "mission_id": 0,
        "step": 0,
        "vehicle_id": 1,
        "target_id": 0,
        "lat_deg": 0.0,
        "lon_deg": 0.0,
    }
    with pytest.raises(ValueError, match=expected):
        TargetDetection(**{**base, **kwargs})


def test_threat_radius_must_be_non_negative() -> None:
    with pytest.raises(ValueError, match=r"ThreatDetection\.radius_m: must be >= 0"):
        ThreatDetection(
            mission_id=0,
            step=0,
            vehicle_id=1,
            threat_id=0,
            lat_deg=0.0,
            lon_deg=0.0,
            radius_m=-3.0,
        )
    with pytest.raises(ValueError, match=r"ThreatDetection\.radius_m: must be finite"):
        ThreatDetection(
            mission_id=0,
            step=0,
            vehicle_id=1,
            threat_id=0,
            lat_deg=0.0,
            lon_deg=0.0,
            radius_m=math.inf,
        )


def test_mission_start_checks() -> None:
    base: dict[str, Any] = {
        "mission_id": 1,
        "seed": 2**64 - 1,
        "steps": 250,
        "planner": Planner.HL_APF,
        "scenario_hash": bytes(32),
        "uav_count": 10,
        "first_sysid": 1,
    }
    start = MissionStart(**base)
    assert list(start.sysids) == list(range(1, 11))
    with pytest.raises(ValueError, match=r"MissionStart\.seed: must fit uint64"):
        MissionStart(**{**base, "seed": 2**64})
    with pytest.raises(ValueError, match=r"MissionStart\.scenario_hash: must be 32 bytes"):
        MissionStart(**{**base, "scenario_hash": b"short"})
    with pytest.raises(ValueError, match=r"MissionStart\.first_sysid: .*exceeds system id 255"):
        MissionStart(**{**base, "first_sysid": 250})
    with pytest.raises(ValueError, match=r"MissionStart\.planner"):
        MissionStart(**{**base, "planner": 3})


def test_target_prior_checks() -> None:
    base: dict[str, Any] = {
        "mission_id": 1,
        "target_id": 1,
        "index": 0,
        "count": 12,
        "lat_deg": 1.0,
        "lon_deg": 2.0,
        "speed_m_s": None,
        "heading_rad": None,
        "value": 1.0,
    }
    TargetPrior(**base)
    with pytest.raises(ValueError, match=r"TargetPrior\.index: must be in 0\.\.11, got 12"):
        TargetPrior(**{**base, "index": 12})
    # NaN (the wire's "unknown") is accepted and becomes None
    assert TargetPrior(**{**base, "speed_m_s": math.nan}).speed_m_s is None
    with pytest.raises(ValueError, match=r"TargetPrior\.heading_rad: must be finite"):
        TargetPrior(**{**base, "heading_rad": math.inf})
    with pytest.raises(ValueError, match=r"TargetPrior\.speed_m_s: must be >= 0"):
        TargetPrior(**{**base, "speed_m_s": -1.0})
    with pytest.raises(ValueError, match=r"TargetPrior\.value: must be finite"):
        TargetPrior(**{**base, "value": math.nan})
    # doubles: no float32 range limit
    assert TargetPrior(**{**base, "value": 1e300}).value == 1e300
    with pytest.raises(ValueError, match=r"TargetPrior\.count: must be in 1\.\.255"):
        TargetPrior(**{**base, "count": 0, "index": 0})


def test_swarm_state_checks_each_entry_and_names_it() -> None:
    base = {
        "mission_id": 0,
        "step": 0,
        "first_uav": 30,
        "cells": ((0, 0), (1, 2)),
        "headings": (7, 0),
        "alive": (False, True),
        "goals": (None, (3, 4)),
    }
    state = SwarmState(**base)  # type: ignore[arg-type]
    assert state.uavs == range(30, 32) and state.headings == (7, 0)
    with pytest.raises(ValueError, match=r"SwarmState\.headings\[1\]: must be in 0\.\.7"):
        SwarmState(**{**base, "headings": (0, 8)})  # type: ignore[arg-type]
    with pytest.raises(ValueError, match=r"SwarmState\.alive: 1 entries for 2 cells"):
        SwarmState(**{**base, "alive": (True,)})  # type: ignore[arg-type]
    with pytest.raises(ValueError, match=r"SwarmState\.cells: 1\.\.24 UAVs per message, got 25"):
        SwarmState(**{**base, "cells": ((0, 0),) * 25})  # type: ignore[arg-type]
    with pytest.raises(ValueError, match=r"SwarmState\.goals\[1\]\[0\]: must be in 0\.\.65534"):
        SwarmState(**{**base, "goals": (None, (65535, 0))})  # type: ignore[arg-type]


def test_a_mission_start_says_how_the_swarm_is_split_into_networks() -> None:
    base = {"mission_id": 1, "seed": 2, "steps": 3, "planner": 1, "scenario_hash": bytes(32)}
    start = MissionStart(**base, uav_count=500, first_sysid=1, network_size=200)
    layout = start.layout
    assert start.sysids == range(1, 201) and layout.networks == 3
    assert (layout.network_of(450), layout.sysid_of(450)) == (2, 51)
    one = MissionStart(**base, uav_count=10, first_sysid=3)
    assert one.network_size == 10 and one.sysids == range(3, 13)
    with pytest.raises(ValueError, match=r"MissionStart\.network_size: must be in 1\.\.255"):
        MissionStart(**base, uav_count=500, first_sysid=1)
    with pytest.raises(ValueError, match=r"first_sysid: 100 \+ network_size 200 - 1 exceeds"):
        MissionStart(**base, uav_count=500, first_sysid=100, network_size=200)
