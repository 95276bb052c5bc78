"""A served mission's records: the summary bytes, the curves, the ground station's facts."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import pytest

from gcs.server import records
from gcs.server.roster import Dropout, DropReason
from gcs.server.serve import ServeOutcome
from gcs.server.station import StationStats
from gcs.sim import simulate
from protocol.link import LinkStats
from protocol.states import Planner
from scenarios import load_scenario
from scenarios.schema import to_scenario


def outcome() -> ServeOutcome:
    run = simulate(load_scenario("paper", steps=20), Planner.HL_APF, 1)
    return ServeOutcome(
        result=run,
        mission_id=42,
        dropouts=[Dropout(uav=3, sysid=4, step=12, reason=DropReason.LOST)],
        vehicles={1: ("127.0.0.1", 5001)},
        link_stats=LinkStats(malformed_datagrams=2),
        station_stats=StationStats(refused_packets=1),
        setup_s=0.5,
        mission_s=1.25,
    )


def test_records_are_written_next_to_each_other(tmp_path: Path) -> None:
    o = outcome()
    paths = records.write_records(tmp_path / "run", o)
    assert [p.name for p in paths] == ["summary.json", "curves.csv", "serve.json", "scenario.json"]
    summary = json.loads((tmp_path / "run" / "summary.json").read_text())
    # anything refused from the network is recorded beside the simulator's summary
    refused = {"malformed_datagrams": 2, "duplicate_sysid_packets": 1}
    assert summary == {**o.result.summary(), "refused": refused}
    rows = list(csv.DictReader((tmp_path / "run" / "curves.csv").open()))
    assert len(rows) == 21 and rows[0]["step"] == "0"
    assert [int(r["targets_found"]) for r in rows] == o.result.curves.targets_found
    assert [float(r["coverage_with_threats"]) for r in rows] == pytest.approx(
        o.result.curves.coverage_with_threats, abs=1e-6
    )
    assert [int(r["shared_cells"]) for r in rows] == o.result.curves.shared_cells
    serve = json.loads((tmp_path / "run" / "serve.json").read_text())
    assert serve["dropouts"] == [
        {
            "uav": 3,
            "sysid": 4,
            "network": 0,
            "step": 12,
            "reason": "lost",
            "detail": "",
            "back": None,
        }
    ]
    assert serve["link"]["malformed_datagrams"] == 2
    assert serve["station"]["refused_packets"] == 1
    assert serve["vehicles"] == {"1": "127.0.0.1:5001"}
    assert serve["realtime"] is False
    flown = to_scenario(json.loads((tmp_path / "run" / "scenario.json").read_text()))
    assert flown == o.result.scenario  # the resolved scenario, for `gcs check`
    assert serve["refused"]["malformed_datagrams"] == 2
    assert serve["refused"]["unsigned_packets"] == 0
    assert serve["signing"] is None


def test_a_clean_run_has_the_simulators_summary_bytes(tmp_path: Path) -> None:
    o = outcome()
    o.link_stats.malformed_datagrams = 0
    o.station_stats.refused_packets = 0
    records.write_records(tmp_path / "run", o)
    summary = (tmp_path / "run" / "summary.json").read_text()
    assert summary == records.summary_json(o.result) + "\n"


def test_default_folders_are_unique(tmp_path: Path) -> None:
    a = records.default_folder(7, root=tmp_path, now_s=0.0)
    assert a.name == "serve-7-19700101-000000"
    a.mkdir()
    b = records.default_folder(7, root=tmp_path, now_s=0.0)
    assert b.name == "serve-7-19700101-000000-2"
