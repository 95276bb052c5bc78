#!/usr/bin/env python3
"""Fly a mission with N ArduPlane SITL aircraft, their companions and the ground station.

    ARDUPILOT_HOME=~/ardupilot scripts/sitl_swarm.py --uavs 3 --steps 40 [--speedup 5]

docs/hardware.md, "Against ArduPilot SITL". Needs an ArduPilot source tree
with ArduPlane built for SITL (``./waf configure --board sitl && ./waf
plane``): ``ARDUPILOT_HOME`` is the tree (its build/sitl/bin/arduplane and
Tools/autotest/models/plane.parm are used), or ``ARDUPILOT_SITL`` names the
arduplane binary itself (the parameter file is then looked for in the tree
around it, or given with ``--defaults``). No console step: for each UAV i it
starts

    arduplane -w --model plane --speedup S -I i --sysid i+1 --defaults plane.parm
              --serial0 tcp:0 --serial1 udpclient:127.0.0.1:A_i --home START_i
    vehicles attach --autopilot udpin:127.0.0.1:A_i --gcs udpout:127.0.0.1:G ...

in a folder of its own (its eeprom.bin, logs and output), where START_i is
UAV i's start cell, facing the scenario's start heading; then

    gcs serve ... --realtime --speedup S --listen udpin:127.0.0.1:G

which takes off the ArduPlane way (mode TAKEOFF to TKOFF_ALT, then GUIDED),
flies the mission paced by the autopilots' own clocks and writes its records
to OUT/run. ``--serial0 tcp:0`` keeps SERIAL0 from waiting for a console;
SERIAL1 sends to the companion. Every process is stopped by its pid at the
end (or on Ctrl-C); the exit code is the ground station's. With ``--no-serve``
it starts the aircraft and companions only and prints the ground station's
command line.

The scenario options (``--scenario``, ``--set``, ``--steps``) go to every
program. By default they are the paper's area with SITL's plane: one 1 km
cell per 50 s step at AIRSPEED_CRUISE-like 20 m/s (the companions set the
airspeed of each step, 20 to 28.3 m/s, within plane.parm's 10..30).
"""

from __future__ import annotations

import argparse
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

SITL_SCENARIO = ["--set", "dt_s=50", "--set", "uavs.speed_m_s=20"]
"""The paper's 1 km cells at SITL plane's speed: 50 s a cell at 20 m/s."""
EXIT_USAGE = 2


def find_sitl(defaults: str | None) -> tuple[Path, Path]:
    """The arduplane binary and plane.parm, from ARDUPILOT_SITL / ARDUPILOT_HOME."""
    home = os.environ.get("ARDUPILOT_HOME")
    binary = os.environ.get("ARDUPILOT_SITL")
    if binary is None and home is None:
        raise SystemExit(
            "sitl_swarm.py: error: set ARDUPILOT_HOME to an ArduPilot tree with ArduPlane "
            "built for SITL (./waf configure --board sitl && ./waf plane), or "
            "ARDUPILOT_SITL to its build/sitl/bin/arduplane"
        )
    exe = Path(binary) if binary else Path(str(home)) / "build" / "sitl" / "bin" / "arduplane"
    if not (exe.is_file() and os.access(exe, os.X_OK)):
        raise SystemExit(
            f"sitl_swarm.py: error: no arduplane binary at {exe} (build it: ./waf plane)"
        )
    if defaults is not None:
        parm = Path(defaults)
    else:
        roots = [Path(str(home))] if home else []
        roots += list(exe.resolve().parents)
        found = [r / "Tools/autotest/models/plane.parm" for r in roots]
        parm = next((p for p in found if p.is_file()), found[0])
    if not parm.is_file():
        raise SystemExit(f"sitl_swarm.py: error: no plane.parm at {parm} (give --defaults)")
    return exe, parm


def start_points(scenario_argv: list[str], uavs: int) -> list[tuple[float, float, float, float]]:
    """(lat, lon, ground alt, yaw) of each UAV's start cell, as the scenario places them."""
    from protocol.geo import scenario_geo
    from protocol.heading import sector_to_yaw_deg
    from scenarios import load_scenario
    from scenarios.schema import START_HEADING, start_cells

    args, _ = _scenario_parser().parse_known_args(scenario_argv)
    s = load_scenario(args.scenario, overrides=args.set, uavs=uavs, steps=args.steps)
    geo = scenario_geo(s)
    yaw = sector_to_yaw_deg(START_HEADING[s.uavs.start_edge])
    out = []
    for x, y in start_cells(s):
        lat, lon = geo.cell_to_latlon(int(x), int(y))
        out.append((lat, lon, s.origin.alt_m, yaw))
    return out


def _scenario_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(add_help=False)
    p.add_argument("--scenario", default="paper")
    p.add_argument("--set", action="append", default=[])
    p.add_argument("--steps", type=int)
    return p


class Children:
    """Processes started here, stopped here by pid (SIGINT, then SIGKILL)."""

    def __init__(self) -> None:
        self.running: dict[str, subprocess.Popen[bytes]] = {}

    def start(self, name: str, argv: list[str], cwd: Path, log: Path) -> subprocess.Popen[bytes]:
        out = log.open("wb")
        child = subprocess.Popen(
            argv, cwd=cwd, stdin=subprocess.DEVNULL, stdout=out, stderr=subprocess.STDOUT
        )
        self.running[name] = child
        return child

    def dead(self) -> list[str]:
        """Names of children that exited."""
        return [n for n, c in self.running.items() if c.poll() is not None]

    def stop(self) -> None:
        for child in self.running.values():
            if child.poll() is None:
                child.send_signal(signal.SIGINT)
        deadline = time.monotonic() + 10
        for child in self.running.values():
            try:
                child.wait(timeout=max(0.1, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                child.kill()
                child.wait()


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--uavs", type=int, default=3, help="aircraft (default 3)")
    p.add_argument("--scenario", default="paper", help="scenario name or file (default paper)")
    p.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="scenario override (default: dt_s=50, uavs.speed_m_s=20 for SITL's plane)",
    )
    p.add_argument("--steps", type=int, help="mission steps (default: the scenario's)")
    p.add_argument("--seed", type=int, default=0, help="the run's seed (default 0)")
    p.add_argument("--planner", default="hl-apf", help="iapf, hl-apf or hapf-aco (default hl-apf)")
    p.add_argument("--speedup", type=float, default=5.0, help="SITL speed-up (default 5)")
    p.add_argument("--port", type=int, default=14550, help="the ground station's UDP port")
    p.add_argument("--out", type=Path, help="folder for everything (default runs/sitl-<time>)")
    p.add_argument("--defaults", help="ArduPlane parameter file (default: the tree's plane.parm)")
    p.add_argument("--no-serve", action="store_true", help="start the aircraft only")
    p.add_argument("--gcs-arg", action="append", default=[], help="one more gcs serve option")
    p.add_argument(
        "--attach-arg", action="append", default=[], help="one more vehicles attach option"
    )
    return p


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    if not 1 <= args.uavs <= 50:
        print(f"sitl_swarm.py: error: --uavs must be in 1..50, got {args.uavs}", file=sys.stderr)
        return EXIT_USAGE
    if not args.speedup > 0:
        print(f"sitl_swarm.py: error: --speedup must be > 0, got {args.speedup}", file=sys.stderr)
        return EXIT_USAGE
    try:
        exe, parm = find_sitl(args.defaults)
    except SystemExit as exc:
        print(exc, file=sys.stderr)
        return EXIT_USAGE
    overrides = args.set or SITL_SCENARIO[1::2]
    scenario = ["--scenario", args.scenario, "--uavs", str(args.uavs)]
    for text in overrides:
        scenario += ["--set", text]
    if args.steps is not None:
        scenario += ["--steps", str(args.steps)]
    out = args.out or Path("runs") / time.strftime("sitl-%Y%m%d-%H%M%S")
    out = out.resolve()
    out.mkdir(parents=True, exist_ok=True)
    points = start_points(scenario, args.uavs)
    children = Children()
    python = sys.executable
    vehicles = shutil.which("vehicles") or None
    attach = [vehicles] if vehicles else [python, "-m", "vehicles"]
    gcs_cmd = [shutil.which("gcs") or python] + ([] if shutil.which("gcs") else ["-m", "gcs"])
    serve = [
        *gcs_cmd,
        "serve",
        *scenario,
        "--seed",
        str(args.seed),
        "--planner",
        args.planner,
        "--realtime",
        "--speedup",
        repr(args.speedup),
        "--listen",
        f"udpin:127.0.0.1:{args.port}",
        "--out",
        str(out / "run"),
        "--json",
        *args.gcs_arg,
    ]
    try:
        for i, (lat, lon, alt, yaw) in enumerate(points):
            folder = out / f"sitl-{i}"
            folder.mkdir(exist_ok=True)
            autopilot_port = args.port + 11 + i
            children.start(
                f"sitl-{i}",
                [
                    str(exe),
                    "-w",
                    "--model",
                    "plane",
                    "--speedup",
                    repr(args.speedup),
                    "-I",
                    str(i),
                    "--sysid",
                    str(i + 1),
                    "--defaults",
                    str(parm),
                    "--serial0",
                    "tcp:0",
                    "--serial1",
                    f"udpclient:127.0.0.1:{autopilot_port}",
                    "--home",
                    f"{lat:.7f},{lon:.7f},{alt:g},{yaw:g}",
                ],
                folder,
                folder / "sitl.log",
            )
            children.start(
                f"companion-{i + 1}",
                [
                    *attach,
                    "attach",
                    "--autopilot",
                    f"udpin:127.0.0.1:{autopilot_port}",
                    "--gcs",
                    f"udpout:127.0.0.1:{args.port}",
                    "--tlog",
                    str(out / f"companion-{i + 1}.tlog"),
                    *scenario,
                    *args.attach_arg,
                ],
                out,
                out / f"companion-{i + 1}.log",
            )
        print(f"sitl_swarm.py: {args.uavs} SITL aircraft and companions in {out}", flush=True)
        if args.no_serve:
            print(" ".join(serve), flush=True)
            while not children.dead():
                time.sleep(1.0)
            print(f"sitl_swarm.py: {', '.join(children.dead())} exited", file=sys.stderr)
            return 1
        with (out / "gcs.json").open("wb") as stdout, (out / "gcs.log").open("wb") as stderr:
            gcs = subprocess.run(serve, cwd=out, stdout=stdout, stderr=stderr, check=False)
        dead = [n for n in children.dead() if n.startswith("companion")]
        if dead:
            print(f"sitl_swarm.py: {', '.join(dead)} exited early (see its .log)", file=sys.stderr)
        return gcs.returncode
    except KeyboardInterrupt:
        return 130
    finally:
        children.stop()


if __name__ == "__main__":
    sys.exit(main())
