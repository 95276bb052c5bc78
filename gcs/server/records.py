"""What a served mission leaves on disk, in one folder per run.

    runs/serve-<seed>-<UTC time>/
        mission.tlog   every MAVLink packet in and out (protocol.tlog; mavlogdump.py reads it)
        summary.json   RunResult.summary(), the bytes `gcs serve --json` prints
        curves.csv     one row per step: targets found and their value, coverage
                       (sensed, and with the known threats), threat violations,
                       shared cells, UAVs alive
        serve.json     the ground station's record: mission id, lockstep or real time,
                       who left the mission at which step and why, addresses, link
                       counters, what was refused, wall times
        scenario.json  the resolved scenario flown (`scenarios.scenario_to_dict`), so
                       that `gcs check` can recompute the run from mission.tlog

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
import json
import time
from pathlib import Path

from gcs.result import RunResult
from gcs.server.serve import ServeOutcome
from protocol.networks import key_network, key_sysid
from scenarios.load import scenario_to_dict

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


def refused_counts(outcome: ServeOutcome) -> dict[str, int]:
    """What the ground station refused from the network, by kind; zero counts included.

    Packets of system ids not registered yet (`station.unregistered_packets`) and
    late packets of earlier steps are part of every run and are not in here.
    """
    signing = outcome.signing_stats
    counts = {
        "malformed_datagrams": outcome.link_stats.malformed_datagrams,
        "duplicate_sysid_packets": outcome.station_stats.refused_packets,
        "bad_private_messages": outcome.station_stats.bad_private,
        "unsigned_packets": 0 if signing is None else signing.unsigned_in,
        "bad_signature_packets": 0 if signing is None else signing.bad_signature_in,
        "replayed_packets": 0 if signing is None else signing.replayed_in,
        "stale_stream_packets": 0 if signing is None else signing.stale_stream_in,
    }
    for reason, n in sorted(outcome.refused_reports.items()):
        counts[f"report_{reason}"] = n
    return counts


def summary_record(outcome: ServeOutcome) -> dict[str, object]:
    """summary.json: `RunResult.summary()`, plus "refused" when anything was refused."""
    record = outcome.result.summary()
    refused = {k: n for k, n in refused_counts(outcome).items() if n}
    if refused:
        record["refused"] = refused
    return record


def write_records(folder: str | Path, outcome: ServeOutcome) -> list[Path]:
    """Write summary.json, curves.csv, serve.json and scenario.json into `folder`."""
    out = Path(folder)
    out.mkdir(parents=True, exist_ok=True)
    scenario = out / SCENARIO_NAME
    scenario.write_text(
        json.dumps(scenario_to_dict(outcome.result.scenario), indent=1, sort_keys=True) + "\n",
        encoding="utf-8",
    )
    summary = out / SUMMARY_NAME
    summary.write_text(json.dumps(summary_record(outcome), sort_keys=True) + "\n", encoding="utf-8")
    curves = out / CURVES_NAME
    c = outcome.result.curves
    with curves.open("w", newline="", encoding="utf-8") as f:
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
    serve = out / SERVE_NAME
    serve.write_text(json.dumps(serve_record(outcome), indent=2, sort_keys=True) + "\n")
    return [summary, curves, serve, scenario]


def serve_record(outcome: ServeOutcome) -> dict[str, object]:
    """The ground station's facts about a flown mission, JSON-ready."""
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
        "setup_s": round(outcome.setup_s, 3),
        "mission_s": round(outcome.mission_s, 3),
    }
