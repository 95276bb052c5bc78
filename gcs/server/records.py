"""What a served mission leaves on disk, in one folder per run.

    runs/serve-<seed>-<UTC time>/
        mission.tlog   every MAVLink packet in and out (protocol.tlog; mavlogdump.py reads it)
        summary.json   RunResult.summary(), the bytes `gcs serve --json` prints
        curves.csv     one row per step: targets found and their value, coverage
                       (sensed, and with the known threats), threat violations,
                       shared cells, UAVs alive
        serve.json     the ground station's record: mission id, lockstep or real time,
                       who left the mission at which step and why (and when it came
                       back), addresses, link
                       counters, what was refused, wall times
        scenario.json  the resolved scenario flown (`scenarios.scenario_to_dict`), so
                       that `gcs check` can recompute the run from mission.tlog; with
                       --spawn written first, and the vehicles load it (`--scenario`)
        checkpoint.jsonl  lockstep: the state before each tick, for `gcs serve --resume`
                       (`gcs.server.checkpoint`)

While a checkpointed mission flies, the records are written every few seconds
as they stand: summary.json and serve.json then say `"incomplete"` (the steps
recorded and how to resume), so that a ground station that dies leaves
something readable. Every record is written whole or not at all (a temporary
file, then `os.replace`).

The summary is what `gcs simulate --json` prints for the same scenario,
planner and seed; the ground station's own facts go to serve.json so that the
summary stays comparable. One hook: when the ground station refused anything
from the network (`refused_counts`: bad signatures, duplicate system ids,
malformed datagrams, refused reports), summary.json also carries those counts
under "refused", so that a result flown under attack says so where it is
read; the `--json` line stays the simulator's bytes.
"""

from __future__ import annotations

import csv
import dataclasses
import io
import json
import os
import time
from pathlib import Path
from typing import TYPE_CHECKING

from protocol.networks import key_network, key_sysid
from scenarios.load import scenario_to_dict

if TYPE_CHECKING:  # `write_scenario` comes before the station is imported (`gcs serve --spawn`)
    from gcs.result import RunResult
    from gcs.server.serve import ServeOutcome
    from scenarios.model import Scenario

TLOG_NAME = "mission.tlog"
SUMMARY_NAME = "summary.json"
CURVES_NAME = "curves.csv"
SERVE_NAME = "serve.json"
SCENARIO_NAME = "scenario.json"


def default_folder(seed: int, *, root: str | Path = "runs", now_s: float | None = None) -> Path:
    """`runs/serve-<seed>-<YYYYmmdd-HHMMSS>` (UTC), unique within the second by a suffix."""
    stamp = time.strftime("%Y%m%d-%H%M%S", time.gmtime(time.time() if now_s is None else now_s))
    base = Path(root) / f"serve-{seed}-{stamp}"
    path, n = base, 1
    while path.exists():
        n += 1
        path = base.with_name(f"{base.name}-{n}")
    return path


def summary_json(result: RunResult) -> str:
    """The one line `gcs simulate --json` prints (without its newline)."""
    return json.dumps(result.summary(), sort_keys=True)


def summary_record(outcome: ServeOutcome) -> dict[str, object]:
    """summary.json: `RunResult.summary()`, plus "refused" when anything was refused, and
    "incomplete" while the mission is in flight (`incomplete`)."""
    record = outcome.result.summary()
    from gcs.server.serve import refused_counts

    refused = {k: n for k, n in refused_counts(outcome).items() if n}
    if refused:
        record["refused"] = refused
    if not outcome.complete:
        record["incomplete"] = incomplete(outcome)
    return record


def incomplete(outcome: ServeOutcome) -> dict[str, object]:
    """What the records of a mission in flight say of it: how far it got, how to go on."""
    return {
        "recorded_steps": outcome.recorded_steps,
        "steps": outcome.result.scenario.steps + 1,
        "resume": "gcs serve --resume RUN_DIR (lockstep, within the vehicles' FS_LONG_TIMEOUT)",
    }


def _write_atomic(path: Path, text: str) -> None:
    """`text` into `path`, whole or not at all."""
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_text(text, encoding="utf-8")
    os.replace(tmp, path)


def write_scenario(folder: str | Path, scenario: Scenario) -> Path:
    """Write scenario.json, the resolved scenario, into `folder`; its path.

    `vehicles --scenario` loads it as it is (`gcs serve --spawn` hands it the file).
    """
    path = Path(folder) / SCENARIO_NAME
    _write_atomic(path, json.dumps(scenario_to_dict(scenario), indent=1, sort_keys=True) + "\n")
    return path


def write_records(folder: str | Path, outcome: ServeOutcome) -> list[Path]:
    """Write summary.json, curves.csv, serve.json and scenario.json into `folder`."""
    out = Path(folder)
    out.mkdir(parents=True, exist_ok=True)
    scenario = write_scenario(out, outcome.result.scenario)
    summary = out / SUMMARY_NAME
    _write_atomic(summary, json.dumps(summary_record(outcome), sort_keys=True) + "\n")
    curves = out / CURVES_NAME
    c = outcome.result.curves
    with io.StringIO(newline="") as f:
        w = csv.writer(f)
        w.writerow(
            [
                "step",
                "targets_found",
                "targets_value",
                "coverage",
                "coverage_with_threats",
                "threat_violations",
                "shared_cells",
                "alive",
            ]
        )
        for k, row in enumerate(
            zip(
                c.targets_found,
                c.targets_value,
                c.coverage,
                c.coverage_with_threats,
                c.threat_violations,
                c.shared_cells,
                c.alive,
                strict=True,
            )
        ):
            found, value, coverage, with_threats, violations, shared, alive = row
            w.writerow(
                [
                    k,
                    found,
                    value,
                    f"{coverage:.6f}",
                    f"{with_threats:.6f}",
                    violations,
                    shared,
                    alive,
                ]
            )
        _write_atomic(curves, f.getvalue())
    serve = out / SERVE_NAME
    _write_atomic(serve, json.dumps(serve_record(outcome), indent=2, sort_keys=True) + "\n")
    return [summary, curves, serve, scenario]


def serve_record(outcome: ServeOutcome) -> dict[str, object]:
    """The ground station's facts about a flown mission, JSON-ready."""
    from gcs.server.serve import refused_counts

    return {
        "mission_id": outcome.mission_id,
        "realtime": outcome.realtime,
        "dropouts": [
            {
                "uav": d.uav,
                "sysid": key_sysid(d.sysid),
                "network": key_network(d.sysid),
                "step": d.step,
                "reason": d.reason.value,
                "detail": d.detail,
                "back": d.back,
            }
            for d in outcome.dropouts
        ],
        "vehicles": {  # by vehicle key: 256 x network + system id
            str(s): f"{a[0]}:{a[1]}" for s, a in sorted(outcome.vehicles.items())
        },
        "link": dataclasses.asdict(outcome.link_stats),
        "station": dataclasses.asdict(outcome.station_stats),
        "signing": None
        if outcome.signing_stats is None
        else dataclasses.asdict(outcome.signing_stats),
        "refused": refused_counts(outcome),
        "late_reports": {str(u): n for u, n in sorted(outcome.late_reports.items())},
        "resends": outcome.resends,
        "setup_s": round(outcome.setup_s, 3),
        "mission_s": round(outcome.mission_s, 3),
        "steps_cpus": outcome.steps_cpus,
        **({"resumed_at": list(outcome.resumed_at)} if outcome.resumed_at else {}),
        **({} if outcome.complete else {"incomplete": incomplete(outcome)}),
    }
