"""`gcs check RUN_DIR`: recompute a served mission from its .tlog and compare with its summary.

A served mission's folder (`gcs.server.records`) holds every MAVLink packet in
and out (mission.tlog), the scenario flown (scenario.json), the ground
station's record (serve.json) and the summary it printed (summary.json). This
module reads the vehicles' reports back out of the log (HLAPF_PLANNER_STATUS,
or a vehicle's entry of an HLAPF_SQUADRON_STATUS, with the
HLAPF_TARGET_DETECTION and HLAPF_THREAT_DETECTION messages it counts, each
from the system id it names, or for a squadron's from one of the system ids it
names, of the mission's id), assembles each step as
the ground station did (`gcs.server.collect`: complete reports only, resends
counted once; a UAV that left the mission reported not alive at its last
cell), feeds a fresh `MissionLog` (the cloud server's records and metrics,
the same code as live) and compares every figure of the result with the
summary. It also counts, from the logged positions alone, how often two live
UAVs shared a cell. A user can so audit a run without trusting the process
that wrote its summary.

In real time a report that came after its step's deadline was not waited for;
the log cannot tell which, so the check of a real-time run reports its figures
but cannot be expected to agree wherever a report was late (serve.json counts
them).
"""

from __future__ import annotations

import json
from collections import Counter
from collections.abc import Iterator
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from gcs.mission import MissionLog, StepHook, StepReport, StepReports, late_report
from gcs.server.collect import StepCollector, to_step_report
from gcs.server.records import SCENARIO_NAME, SERVE_NAME, SUMMARY_NAME, TLOG_NAME
from protocol import codec, encoding
from protocol.geo import scenario_geo
from protocol.messages import (
    MissionStart,
    PlannerStatus,
    SquadronStatus,
    TargetDetection,
    ThreatDetection,
)
from protocol.networks import key_network, key_sysid, vehicle_key
from protocol.states import AssignmentState, Planner
from protocol.tlog import network_tlog, read_tlog
from scenarios.errors import ScenarioError
from scenarios.model import Scenario
from scenarios.schema import START_HEADING, start_cells, to_scenario


class CheckError(Exception):
    """A run folder that cannot be checked (missing or unreadable record), with why."""


@dataclass(frozen=True, kw_only=True)
class Figure:
    """One figure of the summary, as recorded and as recomputed."""

    name: str
    """Key in summary.json (`curves.coverage` for a curve)."""
    recorded: Any
    """The summary's value."""
    recomputed: Any
    """The value from the log."""

    @property
    def equal(self) -> bool:
        """Both the same."""
        return bool(self.recorded == self.recomputed)


@dataclass(kw_only=True)
class CheckReport:
    """What `check_run` found."""

    run_dir: Path
    """The folder checked."""
    realtime: bool
    """A real-time run (late reports cannot be told apart in the log)."""
    packets: int
    """MAVLink packets read from the log."""
    reports: int
    """Vehicle reports of the mission taken from it: detections and statuses (each entry of
    a squadron status one)."""
    figures: list[Figure] = field(default_factory=list)
    """Every figure compared."""
    shared_cells_from_positions: int = 0
    """Cells holding two or more live UAVs, summed over steps, counted from the positions."""

    @property
    def equal(self) -> bool:
        """Every figure recomputed equals the summary's."""
        return all(f.equal for f in self.figures)

    def lines(self) -> list[str]:
        """A table for a person: one line per figure, the differing ones marked."""
        width = max((len(f.name) for f in self.figures), default=10)
        out = [
            f"{self.run_dir}: {self.packets} packets, {self.reports} vehicle reports"
            + ("  (real time: late reports cannot be told apart)" if self.realtime else ""),
        ]
        for f in self.figures:
            mark = "equal" if f.equal else "DIFFERS"
            shown = (
                _short(f.recorded) if f.equal else f"{_short(f.recorded)} != {_short(f.recomputed)}"
            )
            out.append(f"  {f.name:<{width}}  {mark:7}  {shown}")
        out.append(
            f"  shared cells counted from the logged positions: {self.shared_cells_from_positions}"
        )
        n_bad = sum(not f.equal for f in self.figures)
        out.append(
            f"every one of {len(self.figures)} figures recomputed from the log equals the summary"
            if n_bad == 0
            else f"{n_bad} of {len(self.figures)} figures differ from the summary"
        )
        return out


STATION_FACTS = frozenset({"refused"})
"""Keys of summary.json that the ground station adds (`gcs.server.records.summary_record`):
facts of the network, not figures of the mission, so not recomputed."""


def _short(value: Any) -> str:
    text = json.dumps(value, sort_keys=True)
    return text if len(text) <= 60 else text[:57] + "..."


def _read_json(path: Path) -> Any:
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise CheckError(f"{path}: missing (is this a `gcs serve` run folder?)") from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise CheckError(f"{path}: not readable JSON ({exc})") from None


def load_run_scenario(run_dir: Path) -> Scenario:
    """The scenario the run flew, from its scenario.json."""
    data = _read_json(run_dir / SCENARIO_NAME)
    try:
        return to_scenario(data)
    except ScenarioError as exc:
        raise CheckError(f"{run_dir / SCENARIO_NAME}: {exc}") from None


def _messages(tlog: Path) -> Iterator[tuple[int, Any]]:
    """(source vehicle key, decoded message) of every packet of the logs that parses: `tlog`,
    and the logs of networks 1, 2, ... beside it (`gcs.server.serve.network_tlog`)."""
    network = 0
    while True:
        path = network_tlog(tlog, network)
        assert path is not None
        if network and not path.exists():
            return
        mav = codec.make_mavlink(0, 0)
        try:
            records = list(read_tlog(path))
        except FileNotFoundError:
            raise CheckError(f"{path}: missing (the run was served with --no-tlog?)") from None
        except (OSError, ValueError) as exc:
            raise CheckError(f"{path}: not a readable .tlog ({exc})") from None
        for record in records:
            try:
                parsed = mav.parse_buffer(record.packet) or []
            except Exception:
                continue
            for msg in parsed:
                yield vehicle_key(network, msg.get_srcSystem()), msg
        network += 1


@dataclass(frozen=True, kw_only=True)
class RunRecords:
    """A run folder's records besides the log: what was flown, and the ground station's facts."""

    folder: Path
    """The run folder."""
    scenario: Scenario
    """The scenario flown (scenario.json)."""
    summary: dict[str, Any]
    """summary.json as printed."""
    serve: dict[str, Any]
    """serve.json: the ground station's record."""
    mission_id: int
    """The mission's id."""
    planner: Planner
    """Planner flown."""
    seed: int
    """The run's seed."""
    dropouts: dict[int, list[tuple[int, int | None]]]
    """UAV -> each exit from the mission: (first step out, first step back or None)."""

    def out_from(self, uav: int, step: int) -> int | None:
        """The first step of the exit of `uav` that `step` is in (None: it was in)."""
        for out, back in self.dropouts.get(uav, []):
            if out <= step and (back is None or step < back):
                return out
        return None


@dataclass(kw_only=True)
class Rebuilt:
    """A mission recomputed from its log: the fresh `MissionLog` and what was read."""

    records: RunRecords
    """The folder's other records."""
    log: MissionLog
    """Every step recorded again, as the ground station did."""
    keys: list[int]
    """Each UAV's vehicle key (`protocol.networks`), from the announcement's layout."""
    packets: int
    """MAVLink packets read from the log."""
    reports: int
    """Vehicle reports of the mission taken from it: detections and statuses (each entry of
    a squadron status one)."""
    shared_cells_from_positions: int
    """Cells holding two or more live UAVs, summed over steps, counted from the positions."""


def read_records(run_dir: str | Path) -> RunRecords:
    """The run folder's scenario, summary and serve records (raises CheckError)."""
    folder = Path(run_dir)
    if not folder.is_dir():
        raise CheckError(f"{folder}: no such run folder")
    scenario = load_run_scenario(folder)
    summary = _read_json(folder / SUMMARY_NAME)
    serve = _read_json(folder / SERVE_NAME)
    partial = summary.get("incomplete") if isinstance(summary, dict) else None
    if partial is not None:
        raise CheckError(
            f"{folder}: the mission is incomplete (its ground station stopped with "
            f"{partial.get('recorded_steps')} of {partial.get('steps')} steps recorded): "
            "resume it (gcs serve --resume RUN_DIR), then check it"
        )
    try:
        return RunRecords(
            folder=folder,
            scenario=scenario,
            summary=summary,
            serve=serve,
            mission_id=int(serve["mission_id"]),
            planner=Planner.parse(str(summary["planner"])),
            seed=int(summary["seed"]),
            dropouts=_exits(serve["dropouts"]),
        )
    except (KeyError, TypeError, ValueError) as exc:
        raise CheckError(f"{folder}: serve.json or summary.json lacks a field ({exc})") from None


def _exits(rows: list[dict[str, Any]]) -> dict[int, list[tuple[int, int | None]]]:
    """serve.json's dropouts by UAV, a rejoined one's exit ending at its `back`."""
    out: dict[int, list[tuple[int, int | None]]] = {}
    for d in rows:
        back = d.get("back")
        out.setdefault(int(d["uav"]), []).append(
            (int(d["step"]), None if back is None else int(back))
        )
    return out


_REPORTS = (PlannerStatus, SquadronStatus, TargetDetection, ThreatDetection)
"""The vehicles' messages a step's reports are made of."""


def rebuild_run(run: str | Path | RunRecords, on_step: StepHook | None = None) -> Rebuilt:
    """Every step of a run (its folder, or its records read) recorded again from its log.

    Raises CheckError. `on_step` sees each step right after it is recorded, as
    a live observer would.
    """
    rec = run if isinstance(run, RunRecords) else read_records(run)
    folder, scenario, mission_id = rec.folder, rec.scenario, rec.mission_id
    n = scenario.uavs.count
    geo = scenario_geo(scenario)
    messages = list(_messages(folder / TLOG_NAME))
    starts = [
        m
        for _, msg in messages
        if isinstance(m := encoding.from_mavlink(msg), MissionStart) and m.mission_id == mission_id
    ]
    if not starts:
        raise CheckError(f"{folder / TLOG_NAME}: no HLAPF_MISSION_START of mission {mission_id}")
    layout = starts[0].layout
    keys = [layout.key_of(u) for u in range(n)]
    collectors = [
        StepCollector(mission_id=mission_id, step=k, sysids=keys) for k in range(scenario.steps + 1)
    ]
    reports = 0
    for sender, msg in messages:
        typed = encoding.from_mavlink(msg)
        if not isinstance(typed, _REPORTS):
            continue
        if typed.mission_id != mission_id or not 0 <= typed.step <= scenario.steps:
            continue
        if isinstance(typed, SquadronStatus):  # its vehicles' own, from one of them
            if key_sysid(sender) not in typed.vehicle_ids:
                continue
            network = key_network(sender)
            for status in typed.statuses():
                reports += 1
                collectors[typed.step].add(vehicle_key(network, status.vehicle_id), status)
        elif key_sysid(sender) == typed.vehicle_id:  # a vehicle's own (relays come from us)
            reports += 1
            collectors[typed.step].add(sender, typed)
    log = MissionLog(scenario, rec.planner, rec.seed)
    start_heading = START_HEADING[scenario.uavs.start_edge]
    last = {
        u: StepReport(
            uav=u,
            cell=cell,
            heading=start_heading,
            alive=True,
            field_magnitude=0.0,
            assignment_state=AssignmentState.NONE,
            move_tier=-1,
        )
        for u, cell in enumerate(start_cells(scenario))
    }
    shared = 0
    for k, collector in enumerate(collectors):
        rows = []
        for u in range(n):
            sysid = keys[u]
            out = rec.out_from(u, k)
            own = collector.reports[sysid].status if collector.complete(sysid) else None
            if out is not None and (out < k or (out == k and (own is None or own.alive))):
                row = _out_of_mission(last[u])  # left before this step's report counted
            elif own is not None:  # a vehicle reporting its own failure counts as reported
                row = to_step_report(geo, u, collector.reports[sysid])
            else:  # real time: late, recorded where it last reported (`UntilDeadline.late`)
                row = late_report(last[u])
            rows.append(row)
            last[u] = row
        table = StepReports.of(rows)
        counts = Counter((int(x), int(y)) for x, y in table.cells[table.alive])
        shared += sum(1 for c in counts.values() if c >= 2)
        log.record_step(k, table)
        if on_step is not None:
            on_step(k, log, table)
    return Rebuilt(
        records=rec,
        log=log,
        keys=keys,
        packets=len(messages),
        reports=reports,
        shared_cells_from_positions=shared,
    )


def check_run(run_dir: str | Path) -> CheckReport:
    """Recompute the run in `run_dir` from its log and compare it with its summary."""
    rebuilt = rebuild_run(run_dir)
    rec, scenario, summary = rebuilt.records, rebuilt.records.scenario, rebuilt.records.summary
    no_truth = np.zeros((scenario.steps + 1, len(scenario.targets), 2))
    recomputed = rebuilt.log.result(no_truth, 0.0).summary()
    report = CheckReport(
        run_dir=rec.folder,
        realtime=bool(rec.serve.get("realtime", False)),
        packets=rebuilt.packets,
        reports=rebuilt.reports,
        shared_cells_from_positions=rebuilt.shared_cells_from_positions,
    )
    curves_now = recomputed["curves"]
    assert isinstance(curves_now, dict)
    for key in sorted(summary):
        if key in STATION_FACTS:
            continue
        if key == "curves":
            for curve in sorted(summary["curves"]):
                report.figures.append(
                    Figure(
                        name=f"curves.{curve}",
                        recorded=summary["curves"][curve],
                        recomputed=curves_now.get(curve),
                    )
                )
            continue
        report.figures.append(
            Figure(name=key, recorded=summary[key], recomputed=recomputed.get(key))
        )
    return report


def _out_of_mission(last: StepReport) -> StepReport:
    """What the ground station records for a UAV out of the mission (`Flight.out_report`)."""
    return replace(last, alive=False, assignment_state=AssignmentState.NONE, targets=(), threats=())
