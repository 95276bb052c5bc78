"""Checkpoints of a lockstep mission: what `gcs serve --resume RUN_DIR` continues from.

What the ground station knows of a mission is a function of what it recorded:
`MissionLog` (the cloud server's search map, schedule, sub-areas and
cool-downs, the metrics, detections and assignments) is what `record_step`
made of each step's reports, and the scenario failures and outages are drawn
from the seed. There is no random state on the ground side beyond that. So a
checkpoint does not serialise those objects: it keeps each recorded step's
reports (and the assignments they gave, to check the replay), and a resumed
ground station records them again into a fresh `MissionLog`, the code that
recorded them live (and that `gcs check` runs). What is not a function of the
reports is kept as it was: the roster (who left, at which step, why, who came
back), the relays as they went out (a returning vehicle needs them, and the
resumed tick is sent with them), the refusal counts, the wall time flown.

The journal, RUN_DIR/checkpoint.jsonl, one JSON object a line:

- line 1, the header: format and version, the mission's identity (id, seed,
  planner, the resolved scenario and its hash, first system id, network
  size) and its link (the address bound, a dialled bridge, spawned vehicles,
  the signing key's fingerprint, rejoins on or off);
- one line per step k, appended and fsynced before tick k leaves the ground
  station (`Journal.ticking`): the reports of step k-1, its assignments, its
  relays as sent (MAVLink packets, hex), and the roster and counters as they
  stand then (after step k's scenario failures and outages, and the
  re-admissions at k);
- a line per resume (`{"resumed": k}`), and `{"done": true}` once the final
  records are written.

Because a line is on disk before its tick is sent, no vehicle has run a step
beyond the last line's: each holds at step k-1 or has run k. The resumed tick
k (with the relays of k-1) is what either needs; the one that ran k answers
with its stored report (docs/lockstep.md, Checkpoints and resume). A line is
O(N) and the journal is appended to, never rewritten: a checkpoint every step
costs what the step's relays cost. A last line without its newline is a write
the crash cut short (its tick never left) and is ignored; any other line that
does not parse makes the journal corrupt.
"""

from __future__ import annotations

import json
import os
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from gcs.cs import Assignment
from gcs.mission import Sighting, StepReport, StepReports, ThreatSighting
from gcs.server.errors import CheckpointError
from gcs.server.flight import Flight
from gcs.server.rejoin import rejoins_first
from gcs.server.relay import Relays
from gcs.server.roster import Dropout, DropReason
from protocol import ardupilot, codec, encoding
from protocol.messages import PrivateMessage, SwarmState, TargetDetection, ThreatDetection
from protocol.states import AssignmentState, Planner
from scenarios.errors import ScenarioError
from scenarios.load import scenario_hash, scenario_to_dict
from scenarios.model import Scenario, ThreatSpec
from scenarios.schema import to_scenario

CHECKPOINT_NAME = "checkpoint.jsonl"
"""The journal's name in the run folder."""
FORMAT = "hlapf-gcs-checkpoint"
"""The header's `format`: what makes the file ours."""
VERSION = 1
"""The header's `version`: a journal of another version is not resumed."""


@dataclass(frozen=True, kw_only=True)
class Header:
    """What identifies the mission of a journal, and how its link was opened."""

    mission_id: int
    """The mission id announced (the vehicles fly this one)."""
    seed: int
    """The run's seed."""
    planner: Planner
    """The planner flown."""
    scenario: Scenario
    """The resolved scenario flown."""
    first_sysid: int
    """System id of UAV 0."""
    network_size: int | None
    """UAVs per MAVLink network as configured (None: as many as fit)."""
    listen: str
    """udpin:HOST:PORT as bound (the port the OS gave, if 0 was asked for): the vehicles
    send there."""
    connect: str | None = None
    """udpout:HOST:PORT of the bridge dialled instead, if any."""
    spawned: bool = False
    """The vehicles were started by this ground station (`--spawn`): they stop with it."""
    signing: str | None = None
    """The signing key's fingerprint (None: unsigned). The key itself is never written."""
    rejoin: bool = True
    """A lost vehicle that comes back is re-admitted (`--no-rejoin`: False)."""

    def to_json(self) -> dict[str, Any]:
        """The header line."""
        return {
            "format": FORMAT,
            "version": VERSION,
            "mission_id": self.mission_id,
            "seed": self.seed,
            "planner": self.planner.label,
            "scenario_hash": scenario_hash(self.scenario),
            "scenario": scenario_to_dict(self.scenario),
            "first_sysid": self.first_sysid,
            "network_size": self.network_size,
            "listen": self.listen,
            "connect": self.connect,
            "spawned": self.spawned,
            "signing": self.signing,
            "rejoin": self.rejoin,
        }

    @classmethod
    def from_json(cls, data: Any, where: str) -> Header:
        """The header of a journal line (raises CheckpointError)."""
        if not isinstance(data, dict) or data.get("format") != FORMAT:
            raise CheckpointError(f"{where}: not a gcs serve checkpoint (no {FORMAT!r} header)")
        if data.get("version") != VERSION:
            raise CheckpointError(
                f"{where}: checkpoint version {data.get('version')!r}; this gcs resumes "
                f"version {VERSION} only"
            )
        try:
            scenario = to_scenario(data["scenario"])
            header = cls(
                mission_id=int(data["mission_id"]),
                seed=int(data["seed"]),
                planner=Planner.parse(str(data["planner"])),
                scenario=scenario,
                first_sysid=int(data["first_sysid"]),
                network_size=None if data["network_size"] is None else int(data["network_size"]),
                listen=str(data["listen"]),
                connect=None if data["connect"] is None else str(data["connect"]),
                spawned=bool(data["spawned"]),
                signing=None if data["signing"] is None else str(data["signing"]),
                rejoin=bool(data["rejoin"]),
            )
        except ScenarioError as exc:
            raise CheckpointError(f"{where}: its scenario: {exc}") from None
        except (KeyError, TypeError, ValueError) as exc:
            raise CheckpointError(f"{where}: a bad header ({type(exc).__name__}: {exc})") from None
        if scenario_hash(scenario) != data.get("scenario_hash"):
            raise CheckpointError(f"{where}: the scenario does not match its hash (edited?)")
        return header


@dataclass(frozen=True, kw_only=True)
class StepLine:
    """One line of the journal: the state of the mission as tick `tick` goes out."""

    tick: int
    """The step about to be ticked; steps 0..tick-1 are recorded."""
    reports: tuple[StepReport, ...] = ()
    """Every UAV's report of step tick-1 as recorded (none for tick 0)."""
    assignments: tuple[Assignment, ...] = ()
    """The cloud server's assignments of step tick-1 (to check the replay)."""
    relays: tuple[PrivateMessage, ...] = ()
    """The relays of step tick-1 as they went out."""
    out: tuple[Dropout, ...] = ()
    """The exits that stand (`Roster.exits`)."""
    past: tuple[Dropout, ...] = ()
    """The exits that ended: the UAV came back."""
    sealed: tuple[int, ...] = ()
    """UAVs out for good."""
    rejoining: tuple[int, ...] = ()
    """Keys of the vehicles re-admitted at `tick` (their HLAPF_REJOIN bundle is due)."""
    refused_reports: Mapping[str, int] = field(default_factory=dict)
    """Report messages refused so far, by reason (`ReportCheck.counts`)."""
    refused: Mapping[str, int] = field(default_factory=dict)
    """What the ground station refused from the network so far (summary.json's "refused")."""
    resends: int = 0
    """Resends so far."""
    recent_s: tuple[float, ...] = ()
    """The last steps' durations (`ResendPacer.recent_s`)."""
    mission_s: float = 0.0
    """Wall time of the steps flown so far."""

    def relays_of_step(self) -> Relays | None:
        """The relays as a `Relays` (None for tick 0)."""
        if self.tick == 0:
            return None
        return Relays(
            step=self.tick - 1,
            states=tuple(m for m in self.relays if isinstance(m, SwarmState)),
            targets=tuple(m for m in self.relays if isinstance(m, TargetDetection)),
            threats=tuple(m for m in self.relays if isinstance(m, ThreatDetection)),
        )


@dataclass(frozen=True, kw_only=True)
class Checkpoint:
    """A journal read back: the header, every step line, and where a resume appends."""

    path: Path
    """The journal."""
    header: Header
    lines: tuple[StepLine, ...]
    """Every step line, in order (ticks 0, 1, ...)."""
    resumes: tuple[int, ...] = ()
    """The ticks resumed at so far."""
    done: bool = False
    """The mission was complete and its records written."""
    good_bytes: int = 0
    """Length of the journal up to its last whole line (a resume truncates to it)."""
    torn: bool = False
    """Its last line was cut short by the crash (and is ignored)."""

    @property
    def last(self) -> StepLine:
        """The line a resume continues from."""
        return self.lines[-1]


# --- the journal on disk ---------------------------------------------------------------


class Journal:
    """Appends the lines of one mission's checkpoint, each on disk before its tick is sent."""

    def __init__(
        self,
        path: Path,
        header: Header | None,
        *,
        keep_bytes: int | None = None,
        resumable: bool = True,
    ) -> None:
        """A new journal with `header`, or (`header` None) the one at `path` continued
        after its first `keep_bytes` bytes (a torn last line is cut off).

        `resumable`: each step's line is written and fsynced before its tick goes (what
        a resume after a power cut needs). False for a mission whose header says it
        cannot be resumed (`Header.spawned`: its vehicles die with the ground station):
        the journal is its header alone (and ``done`` at the end), which is what
        ``--resume`` reads to refuse it, and no step builds, writes or waits on a line.
        """
        self.path = path
        self.resumable = resumable
        if header is None:
            if keep_bytes is None:
                raise ValueError("a continued journal needs keep_bytes")
            self._fd = os.open(path, os.O_WRONLY)
            os.ftruncate(self._fd, keep_bytes)
            os.lseek(self._fd, keep_bytes, os.SEEK_SET)
        else:
            self._fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)
            self._append(header.to_json())
        self._mav = codec.make_mavlink(255, ardupilot.GCS_COMPONENT)

    def _append(self, record: Mapping[str, Any]) -> None:
        data = (json.dumps(record, sort_keys=True, separators=(",", ":")) + "\n").encode()
        view = memoryview(data)
        while view:
            written = os.write(self._fd, view)
            view = view[written:]
        if self.resumable:
            os.fsync(self._fd)

    def ticking(self, line: StepLine) -> None:
        """Tick `line.tick` is about to go out: its line first (`resumable` journals only)."""
        if self.resumable:
            self._append(_line_json(line, self._mav))

    def resumed(self, tick: int) -> None:
        """A resumed ground station continues at `tick`."""
        self._append({"resumed": tick})

    def close(self) -> None:
        """Close the file (idempotent)."""
        if self._fd >= 0:
            os.close(self._fd)
            self._fd = -1


def mark_done(path: Path) -> None:
    """The mission of journal `path` is complete and its records are written: nothing is
    left to resume (no journal: nothing to do)."""
    if not path.exists():
        return
    with path.open("ab") as f:
        f.write(b'{"done":true}\n')
        f.flush()
        os.fsync(f.fileno())


def _dropout_json(d: Dropout) -> list[Any]:
    return [d.uav, d.sysid, d.step, d.reason.value, d.detail, d.back]


def _dropout(row: Sequence[Any]) -> Dropout:
    uav, sysid, step, reason, detail, back = row
    return Dropout(
        uav=int(uav),
        sysid=int(sysid),
        step=int(step),
        reason=DropReason(reason),
        detail=str(detail),
        back=None if back is None else int(back),
    )


def _line_json(line: StepLine, mav: Any) -> dict[str, Any]:
    return {
        "tick": line.tick,
        "reports": [
            [
                int(r.cell[0]),
                int(r.cell[1]),
                int(r.heading),
                int(r.alive),
                float(r.field_magnitude),
                int(r.assignment_state),
                int(r.move_tier),
            ]
            for r in line.reports
        ],
        "targets": [
            [int(t.uav), int(t.target_id), *map(float, t.position_km)]
            for r in line.reports
            for t in r.targets
        ],
        "threats": [
            [
                int(h.uav),
                int(h.threat.id),
                *map(float, h.threat.centre_km),
                float(h.threat.radius_km),
            ]
            for r in line.reports
            for h in r.threats
        ],
        "assignments": [
            [
                int(a.uav_id),
                int(a.step),
                int(a.subarea),
                *map(int, a.centre_cell),
                *map(float, a.centre_km),
                float(a.priority),
            ]
            for a in line.assignments
        ],
        "relays": [encoding.encode(m, mav).hex() for m in line.relays],
        "out": [_dropout_json(d) for d in line.out],
        "past": [_dropout_json(d) for d in line.past],
        "sealed": list(line.sealed),
        "rejoining": list(line.rejoining),
        "refused_reports": dict(line.refused_reports),
        "refused": dict(line.refused),
        "resends": line.resends,
        "recent_s": list(line.recent_s),
        "mission_s": line.mission_s,
    }


def _step_line(data: Mapping[str, Any], mav: Any) -> StepLine:
    """A step line from its JSON (raises KeyError, TypeError, ValueError)."""
    targets: dict[int, list[Sighting]] = {}
    for uav, tid, x, y in data["targets"]:
        targets.setdefault(int(uav), []).append(
            Sighting(uav=int(uav), target_id=int(tid), position_km=(float(x), float(y)))
        )
    threats: dict[int, list[ThreatSighting]] = {}
    for uav, hid, cx, cy, r in data["threats"]:
        threats.setdefault(int(uav), []).append(
            ThreatSighting(
                uav=int(uav),
                threat=ThreatSpec(
                    id=int(hid), centre_km=(float(cx), float(cy)), radius_km=float(r)
                ),
            )
        )
    reports = tuple(
        StepReport(
            uav=u,
            cell=(int(cx), int(cy)),
            heading=int(heading),
            alive=bool(alive),
            field_magnitude=float(fm),
            assignment_state=AssignmentState(int(state)),
            move_tier=int(tier),
            targets=tuple(targets.get(u, ())),
            threats=tuple(threats.get(u, ())),
        )
        for u, (cx, cy, heading, alive, fm, state, tier) in enumerate(data["reports"])
    )
    relays: list[PrivateMessage] = []
    for text in data["relays"]:
        decoded = encoding.decode(bytes.fromhex(text), mav)
        if len(decoded) != 1:
            raise ValueError(f"a relay that is not one message of ours: {text[:24]}...")
        relays.extend(decoded)
    return StepLine(
        tick=int(data["tick"]),
        reports=reports,
        assignments=tuple(
            Assignment(
                uav_id=int(u),
                step=int(step),
                subarea=int(sub),
                centre_cell=(int(cx), int(cy)),
                centre_km=(float(kx), float(ky)),
                priority=float(priority),
            )
            for u, step, sub, cx, cy, kx, ky, priority in data["assignments"]
        ),
        relays=tuple(relays),
        out=tuple(_dropout(d) for d in data["out"]),
        past=tuple(_dropout(d) for d in data["past"]),
        sealed=tuple(int(u) for u in data["sealed"]),
        rejoining=tuple(int(k) for k in data["rejoining"]),
        refused_reports={str(k): int(n) for k, n in data["refused_reports"].items()},
        refused={str(k): int(n) for k, n in data["refused"].items()},
        resends=int(data["resends"]),
        recent_s=tuple(float(s) for s in data["recent_s"]),
        mission_s=float(data["mission_s"]),
    )


def load(folder: Path) -> Checkpoint:
    """The checkpoint of run folder `folder` (raises CheckpointError, naming what is wrong)."""
    path = folder / CHECKPOINT_NAME
    if not folder.is_dir():
        raise CheckpointError(f"{folder}: no such run folder")
    try:
        data = path.read_bytes()
    except FileNotFoundError:
        raise CheckpointError(
            f"{path}: no checkpoint (not a gcs serve run folder, or one flown in real time "
            "or by a gcs without checkpoints)"
        ) from None
    except OSError as exc:
        raise CheckpointError(f"{path}: cannot read it ({exc.strerror or exc})") from None
    chunks = data.split(b"\n")
    torn = chunks[-1] != b""  # a last line without its newline: the crash cut the write
    whole = chunks[:-1]
    good_bytes = len(data) - len(chunks[-1])
    if not whole:
        raise CheckpointError(f"{path}: empty (the ground station stopped as it started)")
    parsed: list[Any] = []
    for n, chunk in enumerate(whole, start=1):
        try:
            parsed.append(json.loads(chunk))
        except (UnicodeDecodeError, json.JSONDecodeError) as exc:
            if n == 1:
                raise CheckpointError(f"{path}: not a gcs serve checkpoint ({exc})") from None
            raise CheckpointError(f"{path}:{n}: corrupt ({exc})") from None
    header = Header.from_json(parsed[0], str(path))
    mav = codec.make_mavlink(0, 0)
    lines: list[StepLine] = []
    resumes: list[int] = []
    done = False
    for n, record in enumerate(parsed[1:], start=2):
        where = f"{path}:{n}"
        if not isinstance(record, dict):
            raise CheckpointError(f"{where}: corrupt (not an object)")
        if "resumed" in record:
            resumes.append(int(record["resumed"]))
            continue
        if record.get("done") is True:
            done = True
            continue
        try:
            line = _step_line(record, mav)
        except (KeyError, TypeError, ValueError) as exc:
            raise CheckpointError(f"{where}: corrupt ({type(exc).__name__}: {exc})") from None
        if line.tick != len(lines):
            raise CheckpointError(f"{where}: corrupt (tick {line.tick} after {len(lines)} lines)")
        if line.tick and len(line.reports) != header.scenario.uavs.count:
            raise CheckpointError(
                f"{where}: corrupt ({len(line.reports)} reports, the scenario has "
                f"{header.scenario.uavs.count} UAVs)"
            )
        lines.append(line)
    if not lines:
        raise CheckpointError(
            f"{path}: no step was checkpointed (the ground station stopped during the set-up, "
            "before tick 0): fly the mission again"
        )
    return Checkpoint(
        path=path,
        header=header,
        lines=tuple(lines),
        resumes=tuple(resumes),
        done=done,
        good_bytes=good_bytes,
        torn=torn,
    )


# --- the state again -------------------------------------------------------------------


@dataclass(frozen=True, kw_only=True)
class Restored:
    """Where a resumed lockstep starts: the tick and the bundle that goes with it."""

    step: int
    """The step ticked first."""
    relays: Relays | None
    """The relays of step `step - 1` as they went out (None at step 0)."""
    line: StepLine
    """The journal line resumed from."""


def replay(
    checkpoint: Checkpoint, record_step: Callable[[int, StepReports], list[Assignment]]
) -> None:
    """Record every checkpointed step again with `record_step` (a fresh `MissionLog`'s);
    raises CheckpointError when an assignment differs from the one the journal holds (a
    journal of another code, or edited)."""
    for line in checkpoint.lines[1:]:
        step = line.tick - 1
        try:
            got = record_step(step, StepReports.of(list(line.reports)))
        except (IndexError, ValueError) as exc:  # a cell outside the area, say
            raise CheckpointError(
                f"{checkpoint.path}: corrupt (step {step} does not record: {exc})"
            ) from None
        if tuple(got) != line.assignments:
            raise CheckpointError(
                f"{checkpoint.path}: step {step} recorded again gives other assignments than "
                "the checkpoint's (written by another version of gcs, or edited)"
            )


def restore_flight(checkpoint: Checkpoint, flight: Flight) -> Restored:
    """`flight` (fresh, of the checkpoint's plan) as it stood when the last line was written:
    every step recorded again (`replay`), the roster, the latest reports, the relays a
    returning vehicle needs, the HLAPF_REJOIN bundles due, the refusal counts."""
    f, last = flight, checkpoint.last
    replay(checkpoint, f.log.record_step)
    if last.tick:
        for r in last.reports:
            f.last[r.uav] = r
    f.roster.restore(list(last.out), list(last.past), list(last.sealed))
    f.check.counts.update(last.refused_reports)
    f.next_step = last.tick
    f.started = True
    # what a UAV that may still come back needs, and one re-admitted at this tick
    needed = [d.step - 1 for d in f.roster.returnable()]
    needed += [d.step - 1 for d in last.past if d.back == last.tick]
    first = min(needed, default=last.tick - 1)
    for line in checkpoint.lines[1:]:
        relays = line.relays_of_step()
        if relays is not None and relays.step >= first:
            f.history.add(relays)
    for key in last.rejoining:
        uav = f.roster.uav(key)
        came = [d for d in last.past if d.uav == uav and d.back == last.tick]
        if uav is None or not came:
            raise CheckpointError(f"{checkpoint.path}: corrupt (a rejoin of key {key} unrecorded)")
        bundle = f.history.bundle(
            mission_id=f.plan.mission_id,
            step=last.tick,
            out_step=came[-1].step,
            last=f.last[uav],
            key=key,
        )
        if bundle is None:
            raise CheckpointError(f"{checkpoint.path}: corrupt (relays of a rejoin missing)")
        f.rejoin_bundles[key] = bundle
    f.rejoin_bundles.update(rejoins_first(f.rejoin_bundles))
    return Restored(step=last.tick, relays=last.relays_of_step(), line=last)
