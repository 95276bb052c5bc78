"""Real ArduPlane SITL: three aircraft fly a 40-step mission by the docs' recipe.

Runs when ``ARDUPILOT_SITL`` names an arduplane SITL binary (docs/hardware.md
says how to build one); skipped otherwise. The recipe is docs/hardware.md's
``scripts/sitl_swarm.py``: three SITL instances, a companion each, and the
ground station, with no console step (the ground station takes off the
ArduPlane way). Done when (issue 20): every companion ran once to the end
with no position fix, each aircraft was within `MAX_OFF_PLAN_M` of its
planned cell's centre at every tick, and the ground station's result is the
lockstep run's (`gcs simulate` prints the same bytes), assignments included.
The figures are printed (run with ``-s``) and written to OUT/figures.json.
"""

from __future__ import annotations

import bisect
import json
import math
import os
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

from protocol import codec
from protocol.geo import scenario_geo
from protocol.tlog import read_tlog
from scenarios import load_scenario

SITL = os.environ.get("ARDUPILOT_SITL")
ROOT = Path(__file__).resolve().parents[2]
UAVS, STEPS, SEED, SPEEDUP = 3, 40, 0, 5.0
SETS = ["dt_s=50", "uavs.speed_m_s=20", "cs.activation_remaining_targets=20"]
"""docs/hardware.md's SITL scenario; the cloud server assigns from the start."""
MAX_OFF_PLAN_M = 300.0

pytestmark = [
    pytest.mark.integration,
    pytest.mark.slow,
    pytest.mark.timeout(1800),
    pytest.mark.skipif(
        not (SITL and os.access(SITL, os.X_OK)),
        reason="ARDUPILOT_SITL does not name an arduplane SITL binary (docs/hardware.md: "
        "build ArduPlane for SITL, then ARDUPILOT_SITL=.../build/sitl/bin/arduplane)",
    ),
]


def scenario_args() -> list[str]:
    out = ["--scenario", "paper", "--uavs", str(UAVS), "--steps", str(STEPS)]
    for text in SETS:
        out += ["--set", text]
    return out


def packets(path: Path) -> Iterator[tuple[float, Any]]:
    parser = codec.make_mavlink(0, 0, robust=True)
    for record in read_tlog(path):
        for msg in parser.parse_buffer(record.packet) or []:
            if msg is not None:
                yield record.timestamp_us / 1e6, msg


def off_plan_m(out: Path, sysid: int) -> list[float]:
    """At each tick k >= 1: metres from the aircraft to the cell it reported for step k-1."""
    s = load_scenario("paper", uavs=UAVS, steps=STEPS, overrides=SETS)
    geo = scenario_geo(s)
    ticks: dict[int, float] = {}
    planned: dict[int, tuple[int, int]] = {}
    for t, msg in packets(out / f"companion-{sysid}-gcs.tlog"):
        kind = msg.get_type()
        if kind == "HLAPF_TICK":
            ticks.setdefault(msg.step, t)
        elif kind == "HLAPF_PLANNER_STATUS" and msg.get_srcComponent() == 191:
            planned.setdefault(msg.step, (msg.cell_x, msg.cell_y))
    track = [
        (t, geo.latlon_to_km(msg.lat / 1e7, msg.lon / 1e7))
        for t, msg in packets(out / f"companion-{sysid}.tlog")
        if msg.get_type() == "GLOBAL_POSITION_INT" and msg.get_srcSystem() == sysid
    ]
    times = [t for t, _ in track]
    gaps = []
    for k in range(1, STEPS + 1):
        i = bisect.bisect_right(times, ticks[k]) - 1
        here_km = track[i][1]
        gaps.append(1000.0 * math.dist(here_km, geo.cell_to_km(*planned[k - 1])))
    return gaps


def test_three_arduplane_sitl_aircraft_fly_forty_steps_as_the_lockstep_run(
    tmp_path: Path,
) -> None:
    assert SITL is not None
    out = tmp_path / "sitl"
    env = {**os.environ, "ARDUPILOT_SITL": SITL, "PYTHONUNBUFFERED": "1"}
    env["PATH"] = f"{Path(sys.executable).parent}{os.pathsep}{env.get('PATH', '')}"
    argv = [sys.executable, str(ROOT / "scripts" / "sitl_swarm.py"), "--speedup", str(SPEEDUP)]
    argv += ["--uavs", str(UAVS), "--steps", str(STEPS), "--seed", str(SEED), "--out", str(out)]
    for text in SETS:
        argv += ["--set", text]
    done = subprocess.run(argv, env=env, capture_output=True, text=True, timeout=1700)
    gcs_log = (out / "gcs.log").read_text(errors="replace") if (out / "gcs.log").exists() else ""
    assert done.returncode == 0, f"{done.stderr}\n{gcs_log[-4000:]}"

    served = (out / "gcs.json").read_text()
    simulate = subprocess.run(
        [
            *(sys.executable, "-m", "gcs", "simulate", *scenario_args()),
            *("--seed", str(SEED), "--planner", "hl-apf", "--json"),
        ],
        capture_output=True,
        text=True,
        timeout=300,
        check=True,
    )
    summary = json.loads(served)
    assert summary["curves"]["alive"] == [UAVS] * (STEPS + 1)
    assert summary["assignments"], "the cloud server must have assigned"
    assert served == simulate.stdout, "the SITL run differs from the lockstep run"

    served_json = json.loads((out / "run" / "serve.json").read_text())
    figures: dict[str, Any] = {"late_reports": served_json["late_reports"]}
    worst = 0.0
    for sysid in range(1, UAVS + 1):
        log = (out / f"companion-{sysid}.log").read_text(errors="replace")
        assert log.count("companion stopped") == 1  # ran once, to the end: no restart
        assert ", 0 position fixes," in log, log[-2000:]
        gaps = off_plan_m(out, sysid)
        figures[f"uav {sysid}"] = {
            "max_off_plan_m": round(max(gaps), 1),
            "mean_off_plan_m": round(sum(gaps) / len(gaps), 1),
        }
        worst = max(worst, max(gaps))
    figures["wall"] = [line for line in gcs_log.splitlines() if "wall time" in line]
    (out / "figures.json").write_text(json.dumps(figures, indent=1))
    print(json.dumps(figures, indent=1))
    assert worst <= MAX_OFF_PLAN_M, figures


FS_SHORT_S, FS_LONG_S = 3.0, 12.0
"""The companions' failsafe timeouts in the failsafe test (wall seconds)."""


def _free_udp_port() -> int:
    import socket

    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _ticks(path: Path) -> int:
    """The highest HLAPF_TICK step in a companion's ground-station .tlog so far (-1: none)."""
    if not path.exists():
        return -1
    try:
        return max((m.step for _, m in packets(path) if m.get_type() == "HLAPF_TICK"), default=-1)
    except ValueError:  # a record being written
        return -1


def test_a_killed_ground_station_puts_arduplane_in_circle_then_rtl(tmp_path: Path) -> None:
    """The companion's failsafe on a real ArduPlane: CIRCLE, then RTL, by DO_SET_MODE.

    One SITL aircraft and its companion (`sitl_swarm.py --no-serve`), a real-time
    `gcs serve` that is killed (SIGKILL) once the steps run; the autopilot's
    HEARTBEATs and positions are read from the companion's .tlog of its link.
    """
    import signal
    import time

    assert SITL is not None
    out = tmp_path / "sitl"
    port = _free_udp_port()
    env = {**os.environ, "ARDUPILOT_SITL": SITL, "PYTHONUNBUFFERED": "1"}
    env["PATH"] = f"{Path(sys.executable).parent}{os.pathsep}{env.get('PATH', '')}"
    steps = 400
    sets = ["dt_s=50", "uavs.speed_m_s=20"]
    swarm_argv = [sys.executable, str(ROOT / "scripts" / "sitl_swarm.py"), "--no-serve"]
    swarm_argv += ["--uavs", "1", "--steps", str(steps), "--speedup", str(SPEEDUP)]
    swarm_argv += ["--port", str(port), "--out", str(out)]
    swarm_argv += [f"--attach-arg=--fs-short-timeout={FS_SHORT_S:g}"]
    swarm_argv += [f"--attach-arg=--fs-long-timeout={FS_LONG_S:g}"]
    for text in sets:
        swarm_argv += ["--set", text]
    swarm = subprocess.Popen(swarm_argv, env=env, stdout=subprocess.PIPE, text=True)
    gcs: subprocess.Popen[bytes] | None = None
    try:
        assert swarm.stdout is not None
        swarm.stdout.readline()  # "1 SITL aircraft and companions in ..."
        serve = swarm.stdout.readline().split()
        assert "serve" in serve, serve
        serve = [a for a in serve if a != "--json"]
        with (tmp_path / "gcs.log").open("wb") as log:
            gcs = subprocess.Popen(serve, env=env, stdout=log, stderr=log, cwd=out)
        deadline = time.monotonic() + 600
        while _ticks(out / "companion-1-gcs.tlog") < 3:
            assert gcs.poll() is None, (tmp_path / "gcs.log").read_text()[-3000:]
            assert time.monotonic() < deadline, "the mission did not start ticking"
            time.sleep(1.0)
        gcs.send_signal(signal.SIGKILL)
        gcs.wait(timeout=10)
        killed_s = time.time()
        time.sleep(FS_LONG_S + 25.0)
    finally:
        if gcs is not None and gcs.poll() is None:
            gcs.kill()
        swarm.send_signal(signal.SIGINT)
        swarm.wait(timeout=60)
    s = load_scenario("paper", uavs=1, steps=steps, overrides=sets)
    geo = scenario_geo(s)
    from scenarios.schema import start_cells

    home_km = geo.cell_to_km(*(int(v) for v in start_cells(s)[0]))
    modes: list[tuple[float, int]] = []
    track: list[tuple[float, float]] = []
    for t, msg in packets(out / "companion-1.tlog"):
        if t < killed_s or msg.get_srcSystem() != 1 or msg.get_srcComponent() != 1:
            continue
        if msg.get_type() == "HEARTBEAT":
            modes.append((t - killed_s, int(msg.custom_mode)))
        elif msg.get_type() == "GLOBAL_POSITION_INT":
            here = geo.latlon_to_km(msg.lat / 1e7, msg.lon / 1e7)
            track.append((t - killed_s, math.dist(here, home_km)))
    changes = [m for i, (_, m) in enumerate(modes) if i == 0 or modes[i - 1][1] != m]
    guided, circle, rtl = 15, 1, 11
    assert changes == [guided, circle, rtl], modes
    circle_t = next(t for t, m in modes if m == circle)
    rtl_t = next(t for t, m in modes if m == rtl)
    assert FS_SHORT_S - 1.0 < circle_t < FS_SHORT_S + 3.0, modes
    assert FS_LONG_S - 1.0 < rtl_t < FS_LONG_S + 3.0, modes
    at_rtl = min((abs(t - rtl_t), d) for t, d in track)[1]
    end = track[-1][1]
    log = (out / "companion-1.log").read_text(errors="replace")
    figures = {"circle_after_s": round(circle_t, 1), "rtl_after_s": round(rtl_t, 1)}
    figures |= {"km_from_home_at_rtl": round(at_rtl, 2), "km_from_home_at_end": round(end, 2)}
    print(json.dumps(figures))
    assert "GCS Short Failsafe: switched to CIRCLE" in log and "GCS Failsafe On: RTL" in log
    assert end < at_rtl - 0.3 or end < 0.3, figures  # flying home
