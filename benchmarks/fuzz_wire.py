"""Long fuzz of served missions: a million hostile datagrams at the ground station and vehicles.

    .venv/bin/python benchmarks/fuzz_wire.py [--datagrams 1000000] [--rate 10000]
        [--signing] [--uavs 4] [--steps 300] [--seed 0] [--fuzz-seed 1]

Flies `gcs serve --spawn U --per-process U` missions back to back, and while
each one flies (set-up included) sends datagrams from `tests/wirefuzz.py`
(random bytes, packets of our dialect with edge values in every field,
mutated packets, spoofed commands from the ground station's ids, forged
reports with the mission's own id, bundles, bad signatures) from another
socket to the ground station's port and to every vehicle's port, round robin,
at `--rate` datagrams a second, until `--datagrams` have been sent. The
vehicles' and the mission's ids are read from the ground station's log, as a
sniffer on the network would learn them. With `--signing` the fuzz starts
the moment the port is bound (discovery is fuzzed too); without it, once the
vehicles are present: an unsigned rogue that heartbeats with every vehicle's
system id before the vehicles exist is, for the ground station, the fleet
(docs/ground-station.md), which signing is there to prevent.

Every mission must end with exit code 0, print exactly `gcs simulate --json`
for the same options, lose no vehicle and leave no traceback in its stderr or
its vehicles' log. At the end one JSON object of figures is printed: datagrams
sent by kind and by target, the send rate, the missions flown and how many
were equal to the simulator, what the ground station refused (serve.json's
`refused`) and what the vehicles refused (their stop lines), summed. Exit code
0 if every mission held, 1 otherwise.
"""

from __future__ import annotations

import argparse
import collections
import json
import random
import re
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent / "tests"))  # wirefuzz and served are test code

from served import ServedProcess, gcs_command  # noqa: E402
from wirefuzz import WireFuzzer  # noqa: E402

from protocol.signing import generate_key, write_key  # noqa: E402

_STOPPED = re.compile(r"(\d+) refused \(not its ground station\), (\d+) refused \(signing\)")
_ERRORS = re.compile(r"(\d+) errors,")


def simulate_json(options: list[str]) -> str:
    done = subprocess.run(
        [*gcs_command(), "simulate", *options, "--json"],
        capture_output=True,
        text=True,
        check=True,
        timeout=300,
    )
    return done.stdout


def fly_one(
    args: argparse.Namespace,
    options: list[str],
    extra: list[str],
    folder: Path,
    rng: random.Random,
    budget: int,
    totals: dict[str, Any],
) -> dict[str, Any]:
    """One mission under fuzz; returns its figures (and adds to `totals`)."""
    spawn = ["--spawn", str(args.uavs), "--per-process", str(args.uavs)]
    mission = ServedProcess([*spawn, *options, *extra, "--json"], folder)
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sent = 0
    period = 1.0 / args.rate if args.rate > 0 else 0.0
    start = time.monotonic()
    port: int | None = None
    fuzz: WireFuzzer | None = None
    targets: list[tuple[str, tuple[str, int]]] = []
    try:
        while mission.running and sent < budget:
            if port is None:
                found = mission.find(r"listening on 127\.0\.0\.1:(\d+)")
                # unsigned, a rogue that is there before the vehicles is them (see the docstring)
                present = args.signing or mission.find(r"vehicle\(s\) present")
                if not found or not present:
                    time.sleep(0.01)
                    continue
                port = int(found[0].group(1))
                mission_id = int(mission.find(r"mission id (\d+)")[0].group(1))
                fuzz = WireFuzzer(
                    rng, mission_id=mission_id, vehicle_sysids=tuple(range(1, args.uavs + 1))
                )
                targets = [("gcs", ("127.0.0.1", port))]
            if len(targets) < args.uavs + 1:
                heard = mission.find(r"system id (\d+) heard at 127\.0\.0\.1:(\d+)")
                targets = [("gcs", ("127.0.0.1", port))] + [
                    ("vehicle", ("127.0.0.1", int(m.group(2)))) for m in heard
                ]
            assert fuzz is not None
            kind, data = fuzz.datagram()
            to, address = targets[sent % len(targets)]
            try:
                sock.sendto(data, address)
            except OSError:
                totals["send_errors"] += 1
            sent += 1
            totals["by_kind"][kind] += 1
            totals["by_target"][to] += 1
            if period:
                ahead = start + sent * period - time.monotonic()
                if ahead > 0:
                    time.sleep(ahead)
        send_s = time.monotonic() - start
        code, out = mission.finish(timeout_s=args.mission_timeout)
    finally:
        sock.close()
        if mission.running:
            mission.finish(timeout_s=0.0)
    stderr = mission.stderr
    log_path = folder / "vehicles.log"
    vehicles_log = log_path.read_text() if log_path.exists() else ""
    record: dict[str, Any] = {}
    if (folder / "serve.json").exists():
        record = json.loads((folder / "serve.json").read_text())
    for name, n in record.get("refused", {}).items():
        totals["gcs_refused"][name] += n
    for gate, signing in _STOPPED.findall(vehicles_log):
        totals["vehicles_refused"]["not_its_ground_station"] += int(gate)
        totals["vehicles_refused"]["signing"] += int(signing)
    errors = sum(int(n) for n in _ERRORS.findall(vehicles_log))
    figures = {
        "exit_code": code,
        "equal_to_simulate": out == totals["expected"],
        "dropouts": record.get("dropouts"),
        "tracebacks": stderr.count("Traceback") + vehicles_log.count("Traceback"),
        "vehicle_errors": errors,
        "sent": sent,
        "send_s": round(send_s, 2),
    }
    totals["vehicle_errors"] += errors
    if code != 0 or not figures["equal_to_simulate"] or figures["tracebacks"]:
        figures["stderr_tail"] = stderr.splitlines()[-15:]
        if args.keep is not None:
            args.keep.mkdir(parents=True, exist_ok=True)
            (args.keep / f"{folder.name}.stderr").write_text(stderr)
            (args.keep / f"{folder.name}-vehicles.log").write_text(vehicles_log)
    return figures


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--datagrams", type=int, default=1_000_000)
    p.add_argument("--rate", type=float, default=10_000.0, help="datagrams a second (0: flat out)")
    p.add_argument("--signing", action="store_true", help="fly the missions with a signing key")
    p.add_argument("--uavs", type=int, default=4)
    p.add_argument("--steps", type=int, default=300)
    p.add_argument("--seed", type=int, default=0, help="the missions' seed")
    p.add_argument("--fuzz-seed", type=int, default=1, help="seed of the datagrams")
    p.add_argument("--mission-timeout", type=float, default=300.0)
    p.add_argument(
        "--keep", type=Path, help="write a failed mission's stderr and vehicles' log here"
    )
    args = p.parse_args(argv)
    options = ["--uavs", str(args.uavs), "--steps", str(args.steps), "--seed", str(args.seed)]
    options += ["--set", "cs.use_activation=false"]  # assignments from the start: DO_REPOSITIONs
    rng = random.Random(args.fuzz_seed)
    totals: dict[str, Any] = {
        "expected": simulate_json(options),
        "by_kind": collections.Counter(),
        "by_target": collections.Counter(),
        "gcs_refused": collections.Counter(),
        "vehicles_refused": collections.Counter(),
        "send_errors": 0,
        "vehicle_errors": 0,
    }
    missions: list[dict[str, Any]] = []
    t0 = time.monotonic()
    with tempfile.TemporaryDirectory(prefix="fuzz-wire-") as tmp:
        extra: list[str] = []
        if args.signing:
            key = write_key(Path(tmp) / "swarm.key", generate_key())
            extra = ["--signing-key", str(key)]
        sent = 0
        while sent < args.datagrams:
            folder = Path(tmp) / f"mission-{len(missions)}"
            figures = fly_one(args, options, extra, folder, rng, args.datagrams - sent, totals)
            missions.append(figures)
            sent += figures["sent"]
            print(json.dumps({"mission": len(missions), **figures}), file=sys.stderr, flush=True)
    wall_s = time.monotonic() - t0
    held = [
        m
        for m in missions
        if m["exit_code"] == 0
        and m["equal_to_simulate"]
        and m["dropouts"] == []
        and m["tracebacks"] == 0
    ]
    report = {
        "datagrams_sent": sent,
        "signing": args.signing,
        "rate_asked_per_s": args.rate,
        "rate_achieved_per_s": round(sent / sum(m["send_s"] for m in missions), 1),
        "wall_s": round(wall_s, 1),
        "by_kind": dict(sorted(totals["by_kind"].items())),
        "by_target": dict(sorted(totals["by_target"].items())),
        "send_errors": totals["send_errors"],
        "missions": len(missions),
        "missions_held": len(held),
        "tracebacks": sum(m["tracebacks"] for m in missions),
        "vehicle_errors": totals["vehicle_errors"],
        "gcs_refused": dict(sorted(totals["gcs_refused"].items())),
        "vehicles_refused": dict(sorted(totals["vehicles_refused"].items())),
        "options": options,
    }
    print(json.dumps(report, indent=2))
    return 0 if len(held) == len(missions) else 1


if __name__ == "__main__":
    sys.exit(main())
