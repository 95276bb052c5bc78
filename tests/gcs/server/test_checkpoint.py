"""The checkpoint journal: written, read back, replayed into a fresh flight; and its damage."""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
import pytest

from gcs.cs import Assignment
from gcs.mission import MissionLog, StepReport, StepReports
from gcs.server.checkpoint import (
    CHECKPOINT_NAME,
    CheckpointError,
    Header,
    Journal,
    StepLine,
    load,
    mark_done,
    restore_flight,
)
from gcs.server.flight import Flight, MissionPlan
from gcs.server.roster import Dropout, DropReason
from gcs.sim import simulate
from protocol.messages import SwarmState, TargetDetection, ThreatDetection, swarm_states
from protocol.states import Planner
from scenarios import load_scenario
from scenarios.model import Scenario

SEED = 3


@pytest.fixture(scope="module")
def scenario() -> Scenario:
    # without CS_ACT the cloud server assigns from step 0: the replay has assignments to check
    return load_scenario("paper", uavs=4, steps=40, overrides=["cs.use_activation=false"])


def header(scenario: Scenario, **changes: object) -> Header:
    fields: dict[str, object] = {
        "mission_id": 1234,
        "seed": SEED,
        "planner": Planner.HL_APF,
        "scenario": scenario,
        "first_sysid": 1,
        "network_size": None,
        "listen": "udpin:127.0.0.1:14550",
    }
    fields.update(changes)
    return Header(**fields)  # type: ignore[arg-type]


def relays_of(step: int, reports: list[StepReport]) -> tuple[SwarmState, ...]:
    return swarm_states(
        mission_id=1234,
        step=step,
        cells=[r.cell for r in reports],
        headings=[r.heading for r in reports],
        alive=[r.alive for r in reports],
        goals=[None] * len(reports),
    )


def simulated_lines(scenario: Scenario, upto: int) -> tuple[list[StepLine], str]:
    """The journal lines of ticks 0..upto of `gcs simulate`'s run (its reports and
    assignments; upto = steps + 1 holds the last step's), and that run's summary."""
    lines = [StepLine(tick=0)]
    seen = [0]

    def hook(k: int, log: MissionLog, reports: StepReports) -> None:
        made = tuple(log.assignments[seen[0] :])
        seen[0] = len(log.assignments)
        if k + 1 > upto:
            return
        rows = [reports.row(u) for u in range(scenario.uavs.count)]
        lines.append(
            StepLine(
                tick=k + 1,
                reports=tuple(rows),
                assignments=made,
                relays=relays_of(k, rows),
                mission_s=0.01 * k,
            )
        )

    result = simulate(scenario, Planner.HL_APF, SEED, on_step=hook)
    return lines, json.dumps(result.summary(), sort_keys=True)


def written(tmp_path: Path, head: Header, lines: list[StepLine]) -> Path:
    path = tmp_path / CHECKPOINT_NAME
    journal = Journal(path, head)
    for line in lines:
        journal.ticking(line)
    journal.close()
    return path


def test_a_journal_fsyncs_every_line_unless_it_cannot_be_resumed(
    tmp_path: Path, scenario: Scenario, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Resumable: one fsync per line, before its tick. A spawned mission's journal (never
    resumed: its vehicles die with the ground station) is its header alone, so that
    `--resume` can say why not, and no step waits on it."""
    synced: list[int] = []
    real_fsync = os.fsync
    monkeypatch.setattr(os, "fsync", lambda fd: synced.append(fd) or real_fsync(fd))
    lines, _ = simulated_lines(scenario, 5)
    resumable = written(tmp_path, header(scenario), lines)
    assert len(synced) == 1 + len(lines)  # the header and each line
    synced.clear()
    (tmp_path / "spawned").mkdir()
    path = tmp_path / "spawned" / CHECKPOINT_NAME
    journal = Journal(path, header(scenario, spawned=True), resumable=False)
    for line in lines:
        journal.ticking(line)
    journal.close()
    assert synced == []
    only = path.read_bytes().splitlines()
    assert len(only) == 1 and json.loads(only[0])["spawned"] is True
    assert (
        only[0].replace(b'"spawned":true', b'"spawned":false')
        == (resumable.read_bytes().splitlines()[0])
    )


def test_a_line_reads_back_as_it_was_written(tmp_path: Path, scenario: Scenario) -> None:
    found = TargetDetection(
        mission_id=1234, step=6, vehicle_id=2, target_id=7, lat_deg=40.1, lon_deg=-3.2
    )
    threat = ThreatDetection(
        mission_id=1234,
        step=6,
        vehicle_id=3,
        threat_id=2,
        lat_deg=40.123456789,
        lon_deg=-3.5,
        radius_m=812.5,
    )
    lines, _ = simulated_lines(scenario, 7)
    out = Dropout(uav=1, sysid=2, step=5, reason=DropReason.LOST, detail="silent 5 s")
    came = Dropout(uav=3, sysid=4, step=2, reason=DropReason.LOST, back=4)
    line = StepLine(
        tick=7,
        reports=lines[7].reports,
        assignments=(
            Assignment(
                uav_id=0,
                step=6,
                subarea=5,
                centre_cell=(12, 40),
                centre_km=(1.25, 4.05),
                priority=0.1 + 0.2,
            ),
        ),
        relays=(*lines[7].relays, found, threat),
        out=(out,),
        past=(came,),
        sealed=(1,),
        refused_reports={"unknown_target": 2},
        refused={"malformed_datagrams": 3},
        resends=4,
        recent_s=(0.012, 0.5),
        mission_s=1.5,
    )
    path = written(tmp_path, header(scenario, signing="ab12cd34", rejoin=False), [*lines[:7], line])
    cp = load(tmp_path)
    assert cp.path == path and not cp.torn and not cp.done
    assert cp.header == header(scenario, signing="ab12cd34", rejoin=False)
    assert cp.last == line
    assert cp.lines[:7] == tuple(lines[:7])
    relays = cp.last.relays_of_step()
    assert relays is not None and relays.step == 6
    assert relays.targets == (found,) and relays.threats == (threat,)


def test_a_replayed_checkpoint_continues_the_same_mission(
    tmp_path: Path, scenario: Scenario
) -> None:
    """Steps 0..19 recorded again from the journal, then 20..40 from the simulator's reports:
    the simulator's summary, byte for byte (the cloud server's state came back whole)."""
    lines, want = simulated_lines(scenario, scenario.steps + 1)
    written(tmp_path, header(scenario), lines[:21])
    cp = load(tmp_path)
    plan = MissionPlan.make(scenario, Planner.HL_APF, SEED, mission_id=1234)
    flight = Flight(plan)
    restored = restore_flight(cp, flight)
    assert restored.step == 20 and flight.next_step == 20
    assert restored.relays is not None and restored.relays.step == 19
    assert flight.last[2] == lines[20].reports[2]
    for line in lines[21:]:
        made = flight.log.record_step(line.tick - 1, StepReports.of(list(line.reports)))
        assert tuple(made) == line.assignments
    truth = np.zeros((scenario.steps + 1, len(scenario.targets), 2))
    assert json.dumps(flight.log.result(truth, 0.0).summary(), sort_keys=True) == want


def test_the_roster_and_the_held_relays_come_back(tmp_path: Path, scenario: Scenario) -> None:
    lines, _ = simulated_lines(scenario, 12)
    out = Dropout(uav=1, sysid=2, step=9, reason=DropReason.LOST)
    failed = Dropout(uav=2, sysid=3, step=4, reason=DropReason.FAILURE)
    last = StepLine(
        tick=12,
        reports=lines[12].reports,
        assignments=lines[12].assignments,
        relays=lines[12].relays,
        out=(out, failed),
    )
    written(tmp_path, header(scenario), [*lines[:12], last])
    flight = Flight(MissionPlan.make(scenario, Planner.HL_APF, SEED, mission_id=1234))
    restore_flight(load(tmp_path), flight)
    assert flight.roster.dropouts == [failed, out]
    assert flight.active_sysids() == [1, 4]
    assert flight.roster.may_return(1) and not flight.roster.may_return(2)
    # UAV 1, out from step 9, needs the relays of steps 8.. to come back
    assert flight.history.steps == [8, 9, 10, 11]


def test_a_vehicle_readmitted_at_the_resumed_tick_gets_its_rejoin_bundle(
    tmp_path: Path, scenario: Scenario
) -> None:
    """UAV 1, out from step 5, re-admitted at tick 9 as the ground station died: the resumed
    one sends it the same HLAPF_REJOIN bundle, relays of steps 4..8 and all."""
    lines, _ = simulated_lines(scenario, 9)
    came = Dropout(uav=1, sysid=2, step=5, reason=DropReason.LOST, back=9)
    last = StepLine(
        tick=9,
        reports=lines[9].reports,
        assignments=lines[9].assignments,
        relays=lines[9].relays,
        past=(came,),
        rejoining=(2,),
    )
    written(tmp_path, header(scenario), [*lines[:9], last])
    flight = Flight(MissionPlan.make(scenario, Planner.HL_APF, SEED, mission_id=1234))
    restore_flight(load(tmp_path), flight)
    bundle = flight.rejoin_bundles[2]
    want = flight.history.bundle(mission_id=1234, step=9, out_step=5, last=flight.last[1], key=2)
    assert want is not None and bundle == want and len(bundle) > 5
    assert [m.step for m in bundle if isinstance(m, SwarmState)] == [4, 5, 6, 7, 8]


def test_a_replay_that_assigns_otherwise_is_refused(tmp_path: Path, scenario: Scenario) -> None:
    lines, _ = simulated_lines(scenario, 10)
    k = next(i for i, line in enumerate(lines) if line.assignments)
    a = lines[k].assignments[0]
    moved = Assignment(
        uav_id=a.uav_id,
        step=a.step,
        subarea=a.subarea,
        centre_cell=a.centre_cell,
        centre_km=a.centre_km,
        priority=a.priority + 1.0,
    )
    edited = StepLine(
        tick=k,
        reports=lines[k].reports,
        assignments=(moved, *lines[k].assignments[1:]),
        relays=lines[k].relays,
    )
    written(tmp_path, header(scenario), [*lines[:k], edited, *lines[k + 1 :]])
    flight = Flight(MissionPlan.make(scenario, Planner.HL_APF, SEED, mission_id=1234))
    with pytest.raises(CheckpointError, match=f"step {k - 1} recorded again gives other"):
        restore_flight(load(tmp_path), flight)


def test_a_torn_last_line_is_cut_off_and_the_journal_continued(
    tmp_path: Path, scenario: Scenario
) -> None:
    lines, _ = simulated_lines(scenario, 5)
    path = written(tmp_path, header(scenario), lines[:5])
    whole = path.read_bytes()
    with path.open("ab") as f:
        f.write(b'{"tick":5,"reports":[[1,2')  # the crash cut the write of tick 5
    cp = load(tmp_path)
    assert cp.torn and cp.last.tick == 4 and cp.good_bytes == len(whole)
    journal = Journal(path, None, keep_bytes=cp.good_bytes)
    journal.resumed(4)
    journal.ticking(lines[5])
    journal.close()
    again = load(tmp_path)
    assert not again.torn and again.resumes == (4,) and again.last == lines[5]
    mark_done(path)
    assert load(tmp_path).done


def checkpoint_error(folder: Path) -> str:
    with pytest.raises(CheckpointError) as caught:
        load(folder)
    text = str(caught.value)
    assert "\n" not in text
    return text


def test_damaged_and_foreign_checkpoints_say_what_is_wrong(
    tmp_path: Path, scenario: Scenario
) -> None:
    assert "no checkpoint" in checkpoint_error(tmp_path)
    assert "no such run folder" in checkpoint_error(tmp_path / "nowhere")
    path = tmp_path / CHECKPOINT_NAME
    path.write_text('{"some": "json"}\n')
    assert "not a gcs serve checkpoint" in checkpoint_error(tmp_path)
    path.write_bytes(b"\x00\xffbinary\n")
    assert "not a gcs serve checkpoint" in checkpoint_error(tmp_path)
    path.write_text("")
    assert "empty" in checkpoint_error(tmp_path)

    lines, _ = simulated_lines(scenario, 4)
    written(tmp_path, header(scenario), [])
    assert "no step was checkpointed" in checkpoint_error(tmp_path)

    written(tmp_path, header(scenario), lines)
    rows = path.read_text().splitlines(keepends=True)
    rows[2] = rows[2][:40] + "\n"  # a whole line that is not JSON: damage, not a torn write
    path.write_text("".join(rows))
    assert f"{path}:3: corrupt" in checkpoint_error(tmp_path)

    written(tmp_path, header(scenario), [lines[0], lines[2]])
    assert "corrupt (tick 2 after 1 lines)" in checkpoint_error(tmp_path)

    written(tmp_path, header(scenario), lines)
    head = json.loads(path.read_text().splitlines()[0])
    for change, words in (
        ({"version": 99}, "checkpoint version 99"),
        ({"scenario_hash": "0" * 64}, "does not match its hash"),
        ({"seed": "seven"}, "a bad header"),
    ):
        rows = path.read_text().splitlines(keepends=True)
        rows[0] = json.dumps({**head, **change}) + "\n"
        path.write_text("".join(rows))
        assert words in checkpoint_error(tmp_path)
