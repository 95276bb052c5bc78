"""A rogue on the network against a real served mission: `gcs serve --spawn`, real vehicles.

The rogue is what issue 15 tried: another process on the same host that
learns the vehicles' and the ground station's ports (here from the ground
station's log, as a sniffer would from the wire) and sends valid MAVLink
spoofing the ground station's ids (255, 190) to every vehicle, or a vehicle's
id to the ground station, for the whole mission. Each kind of packet is tried
with MAVLink 2 signing on (the rogue has no key: its packets are unsigned) and
off (its packets come from another address). Either way the mission's `--json`
equals `gcs simulate --json` for the same options, and the refusals are counted
where docs/ground-station.md says.
"""

from __future__ import annotations

import contextlib
import json
import re
import socket
import subprocess
import threading
import time
from collections.abc import Iterator
from functools import cache
from pathlib import Path

import pytest
from served import ServedProcess, gcs_command

from protocol import ardupilot, codec, encoding
from protocol.geo import scenario_geo
from protocol.messages import MissionStart, PlannerStatus, TargetDetection
from protocol.signing import generate_key, write_key
from protocol.states import AssignmentState, Planner
from scenarios import load_scenario, scenario_hash

pytestmark = [pytest.mark.fuzz, pytest.mark.integration]

OPTIONS = ["--uavs", "3", "--steps", "400", "--set", "cs.use_activation=false", "--seed", "6"]
SCENARIO = load_scenario("paper", uavs=3, steps=400, overrides=["cs.use_activation=false"])
GEO = scenario_geo(SCENARIO)
KINDS = ("terminate", "disarm", "reposition", "mission_start", "detection", "claim")


@cache
def simulated() -> str:
    out = subprocess.run(
        [*gcs_command(), "simulate", *OPTIONS, "--json"],
        capture_output=True,
        text=True,
        check=True,
        timeout=120,
    )
    return out.stdout


def serve(tmp: Path, extra: list[str]) -> ServedProcess:
    """`gcs serve --spawn 3` (one vehicle process) with our options."""
    spawn = ["--spawn", "3", "--per-process", "3", "--link-timeout", "3"]
    return ServedProcess([*spawn, *OPTIONS, *extra, "--json"], tmp / "run")


def _packets(kind: str, mission_id: int) -> list[tuple[bytes, str]]:
    """What the rogue sends, and to whom ('vehicles' or 'gcs')."""
    m = codec.mavlink_module()
    as_gcs = codec.make_mavlink(255, 190)
    out: list[tuple[bytes, str]] = []
    for sysid in (1, 2, 3):
        if kind == "terminate":
            msg = m.MAVLink_command_long_message(sysid, 1, 185, 0, 1, 0, 0, 0, 0, 0, 0)
        elif kind == "disarm":
            msg = m.MAVLink_command_long_message(sysid, 1, 400, 0, 0, 21196, 0, 0, 0, 0, 0)
        elif kind == "reposition":
            lat, lon = GEO.cell_to_e7(99, 99)
            msg = ardupilot.do_reposition(sysid, lat_e7=lat, lon_e7=lon, alt_m=120.0).to_message()
        elif kind == "mission_start":
            for digest in (bytes.fromhex(scenario_hash(SCENARIO)), bytes(32)):
                start = MissionStart(
                    mission_id=(mission_id + 1) % 2**32,
                    seed=99,
                    steps=SCENARIO.steps,
                    planner=Planner.IAPF,
                    scenario_hash=digest,
                    uav_count=3,
                    first_sysid=1,
                )
                out.append((codec.pack(as_gcs, encoding.to_mavlink(start)), "vehicles"))
            continue
        elif kind == "detection":
            as_vehicle = codec.make_mavlink(sysid, 1)
            for step in range(0, SCENARIO.steps + 1, 3):
                for target_id in (SCENARIO.targets[0].id, 9999):
                    lat_d, lon_d = GEO.km_to_latlon(*SCENARIO.targets[0].start_km)
                    forged = TargetDetection(
                        mission_id=mission_id,
                        step=step,
                        vehicle_id=sysid,
                        target_id=target_id,
                        lat_deg=lat_d,
                        lon_deg=lon_d,
                    )
                    out.append((codec.pack(as_vehicle, encoding.to_mavlink(forged)), "gcs"))
                status = PlannerStatus(
                    mission_id=mission_id,
                    step=step,
                    vehicle_id=sysid,
                    cell_x=500,
                    cell_y=0,
                    heading_sector=0,
                    field_magnitude=0.0,
                    assignment_state=AssignmentState.NONE,
                    assignment_subarea=None,
                    detection_count=200,
                    threat_count=0,
                    alive=False,
                    move_tier=None,
                )
                out.append((codec.pack(as_vehicle, encoding.to_mavlink(status)), "gcs"))
            continue
        else:
            continue
        out.append((codec.pack(as_gcs, msg), "vehicles"))
    return out


def _claim(port: int, stop: threading.Event) -> None:
    """Heartbeat as vehicle 2 from the moment the port is known, for half a second."""
    beat = ardupilot.vehicle_heartbeat(ardupilot.PlaneMode.GUIDED, armed=True)
    data = codec.pack(codec.make_mavlink(2, 1), beat)
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        end = time.monotonic() + 0.5
        while time.monotonic() < end and not stop.is_set():
            sock.sendto(data, ("127.0.0.1", port))
            time.sleep(0.05)


def _rogue(served: ServedProcess, kind: str, stop: threading.Event, sent: list[int]) -> None:
    port = int(served.wait_for(r"listening on 127\.0\.0\.1:(\d+)")[0].group(1))
    if kind == "claim":
        _claim(port, stop)
        return
    mission_id = int(served.wait_for(r"mission id (\d+)")[0].group(1))
    heard = served.wait_for(r"system id (\d+) heard at 127\.0\.0\.1:(\d+)", count=3)
    vehicles = [("127.0.0.1", int(m.group(2))) for m in heard]
    packets = _packets(kind, mission_id)
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        while not stop.is_set() and served.running:
            for data, to in packets:
                for address in vehicles if to == "vehicles" else [("127.0.0.1", port)]:
                    with contextlib.suppress(OSError):
                        sock.sendto(data, address)
                        sent[0] += 1
                    if sent[0] % 20 == 0:  # about 2000 packets a second: an attack, not a flood
                        time.sleep(0.01)


@pytest.fixture(scope="module")
def key_file(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Path]:
    path = write_key(tmp_path_factory.mktemp("key") / "swarm.key", generate_key())
    yield path


def _refused_by_vehicles(log: str) -> tuple[int, int]:
    found = re.findall(r"(\d+) refused \(not its ground station\), (\d+) refused \(signing\)", log)
    return sum(int(a) for a, _ in found), sum(int(b) for _, b in found)


@pytest.mark.timeout(120)
@pytest.mark.parametrize("signed", [True, False], ids=["signed", "unsigned"])
@pytest.mark.parametrize("kind", KINDS)
def test_a_rogue_changes_nothing(kind: str, signed: bool, key_file: Path, tmp_path: Path) -> None:
    served = serve(tmp_path, ["--signing-key", str(key_file)] if signed else [])
    stop = threading.Event()
    sent = [0]
    rogue = threading.Thread(target=_rogue, args=(served, kind, stop, sent), daemon=True)
    rogue.start()
    try:
        code, out = served.finish()
    finally:
        stop.set()
        rogue.join(timeout=10)
    assert code == 0, served.stderr
    assert out == simulated(), served.stderr
    assert "Traceback" not in served.stderr
    record = json.loads((served.out / "serve.json").read_text())
    assert record["dropouts"] == []
    vehicles_log = (served.out / "vehicles.log").read_text()
    assert "Traceback" not in vehicles_log
    if signed:  # the key is never logged, only its fingerprint
        secret = key_file.read_text().strip()
        assert secret not in served.stderr and secret not in vehicles_log
        assert "; signing, key " in served.stderr and "signing key " in vehicles_log
    by_gate, by_signing = _refused_by_vehicles(vehicles_log)
    refused = record["refused"]
    if kind == "claim":
        if signed:
            assert refused["unsigned_packets"] > 0
        return
    assert sent[0] > 0
    if kind == "detection":
        if signed:
            assert refused["unsigned_packets"] > 0
        else:
            assert refused["duplicate_sysid_packets"] > 0
        assert sum(v for k, v in refused.items() if k.startswith("report_")) == 0
    elif signed:
        assert by_signing > 0
    else:
        assert by_gate > 0
