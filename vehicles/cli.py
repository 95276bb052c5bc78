"""`vehicles`: simulated ArduPlane-like MAVLink vehicles that fly the IAPF onboard.

    vehicles spawn -n 10 --scenario paper --gcs udpout:127.0.0.1:14550
    vehicles run --sysid 3 --scenario paper --gcs udpout:127.0.0.1:14550
    vehicles attach --autopilot udpin:0.0.0.0:14551 --gcs udpout:GCS_HOST:14550

Every mistake on the command line (a bad connection string, system ids that
clash with the ground station's 255, a scenario error) is one line on stderr
and exit code 2, without a traceback.
"""

from __future__ import annotations

import argparse
import asyncio
import logging
import socket
import sys
from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path

from protocol import affinity, networks
from protocol.connection import (
    ConnectionSpec,
    ConnectionStringError,
    LinkMode,
    offset_connection,
    parse_connection,
)
from protocol.networks import SwarmLayout
from protocol.signing import SigningKey, SigningKeyError, key_file_is_private, read_key
from scenarios import Scenario, ScenarioError
from scenarios.options import UsageError, add_scenario_options, scenario_args, scenario_from_args
from vehicles.mavlink.failsafe import FailsafeParams

FAILSAFE_DEFAULTS = FailsafeParams()
"""The ground-station failsafe's defaults (FS_* parameters of the simulated vehicles)."""

PROG = "vehicles"
GCS_SYSID = 255
MAX_VEHICLE_SYSID = networks.MAX_VEHICLE_SYSID


SCENARIO_OPTIONS = "scenario (exactly as given to the ground station: part of its hash)"
"""The title of the scenario options' group (`scenarios.options`, the ground station's)."""


def _add_common(p: argparse.ArgumentParser) -> None:
    add_scenario_options(p, title=SCENARIO_OPTIONS, seed=False)
    _add_vehicle_options(p)


def _add_vehicle_options(p: argparse.ArgumentParser) -> None:
    v = p.add_argument_group("vehicles")
    v.add_argument(
        "--gcs",
        required=True,
        metavar="CONNECTION",
        help="ground-station link: udpout:HOST:PORT (send to it; with several networks the "
        "j-th on PORT + j) or udpin:HOST:PORT (listen; with spawn the i-th process on PORT + i)",
    )
    v.add_argument(
        "--bind",
        metavar="HOST",
        help="udpout: send from this local address (the one of this host the ground station "
        "should see; default: loopback to a loopback ground station, else any)",
    )
    v.add_argument(
        "--first-sysid",
        type=int,
        default=1,
        metavar="ID",
        help="system id of the network's first vehicle (default 1); UAV index = id - this "
        "(+ --first-uav)",
    )
    v.add_argument(
        "--speedup",
        type=float,
        default=1.0,
        metavar="X",
        help="simulated seconds per wall second outside a lockstep mission (default 1)",
    )
    v.add_argument(
        "--tlog-dir",
        type=Path,
        metavar="DIR",
        help="write each process's traffic here (vehicle-<sysid>.tlog, or "
        "vehicles-<first>-<last>.tlog for several in one process; -net<j> in network j > 0)",
    )
    _add_signing_option(v)
    v.add_argument(
        "--autopilot-only",
        action="store_true",
        help="no onboard planner: fly guided targets only and answer no HLAPF message, "
        "as an autopilot for a companion (vehicles attach)",
    )
    v.add_argument(
        "--takeoff-command",
        action="store_true",
        help="accept MAV_CMD_NAV_TAKEOFF as a QuadPlane does (ArduPlane without one answers "
        "FAILED and takes off in mode TAKEOFF; gcs serve --spawn uses this)",
    )
    v.add_argument(
        "--log-level",
        default="info",
        choices=["debug", "info", "warning", "error"],
        help="log level on stderr (default info)",
    )


def build_parser() -> argparse.ArgumentParser:
    """The `vehicles` argument parser."""
    parser = argparse.ArgumentParser(prog=PROG, description=__doc__.split("\n\n")[0])
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    spawn = sub.add_parser("spawn", help="start N vehicles in their own processes")
    spawn.add_argument("-n", type=int, required=True, metavar="N", help="number of vehicles")
    spawn.add_argument(
        "--per-process",
        default=networks.PER_PROCESS_AUTO,
        metavar="K",
        help="vehicles per OS process (each keeps its own system id; they share a socket, "
        f"one knowledge and one step). Default 'auto': up to "
        f"{networks.ONE_PROCESS_MAX_VEHICLES} vehicles all in one, else as few processes as "
        "cores; 1: one each",
    )
    spawn.add_argument(
        "--cpus",
        metavar="LIST",
        help="run the spawner and its vehicle processes on these CPUs only, e.g. 1, 0,2 or "
        "0-3 (gcs serve --spawn pins a one-process swarm and itself to one CPU for lockstep; "
        "default: any)",
    )
    spawn.add_argument(
        "--network-size",
        type=int,
        metavar="S",
        help="UAVs per MAVLink network (default: as many as system ids allow, 254); network j "
        "has system ids --first-sysid.. again and talks to the ground station's PORT + j",
    )
    _add_common(spawn)
    run = sub.add_parser("run", help="run vehicles in this process, in the foreground")
    run.add_argument("--sysid", type=int, required=True, metavar="ID", help="system id")
    run.add_argument(
        "--count",
        type=int,
        default=1,
        metavar="K",
        help="run ids ID..ID+K-1 on one socket (default 1)",
    )
    run.add_argument(
        "--first-uav",
        type=int,
        default=0,
        metavar="U",
        help="swarm index of system id --first-sysid (default 0; in network j of a swarm of "
        "several, j x its size)",
    )
    _add_common(run)
    _add_attach(sub)
    return parser


def _add_attach(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    attach = sub.add_parser(
        "attach",
        help="run the onboard planner as a companion beside a real autopilot (docs/hardware.md)",
    )
    c = attach.add_argument_group("companion")
    c.add_argument(
        "--autopilot",
        required=True,
        metavar="CONNECTION",
        help="the autopilot's link: udpin:HOST:PORT (it sends to us) or udpout:HOST:PORT "
        "(e.g. a mavlink-router endpoint)",
    )
    c.add_argument(
        "--gcs",
        metavar="CONNECTION",
        help="the ground station's link (udpout:HOST:PORT); the companion then forwards "
        "between the two. Omit it when a router delivers both on --autopilot",
    )
    c.add_argument(
        "--sysid", type=int, metavar="ID", help="the autopilot's system id (default: learn it)"
    )
    c.add_argument(
        "--component",
        type=int,
        default=191,
        metavar="ID",
        help="our component id (default 191, MAV_COMP_ID_ONBOARD_COMPUTER)",
    )
    c.add_argument(
        "--detections",
        choices=["sim", "payload"],
        default="sim",
        help="sim: the scenario's truth at the aircraft's cell; payload: HLAPF detections "
        "from another component of the aircraft (default sim)",
    )
    c.add_argument(
        "--gcs-sysid",
        type=int,
        default=GCS_SYSID,
        metavar="ID",
        help="only this system may start a mission (default 255)",
    )
    c.add_argument(
        "--tolerance",
        type=int,
        default=1,
        metavar="CELLS",
        help="the aircraft is on the plan within this many cells of it (default 1)",
    )
    c.add_argument(
        "--lookahead",
        type=int,
        default=1,
        metavar="CELLS",
        help="guided targets this many cells beyond the planned cell (default 1)",
    )
    c.add_argument(
        "--position-rate",
        type=float,
        default=10.0,
        metavar="HZ",
        help="GLOBAL_POSITION_INT rate asked of the autopilot (default 10)",
    )
    c.add_argument(
        "--ready-timeout",
        type=float,
        default=120.0,
        metavar="S",
        help="how long the start checks wait for a 3-D GPS fix, a healthy EKF and a position "
        "after the fix (default 120)",
    )
    c.add_argument(
        "--min-speed",
        type=float,
        metavar="M_S",
        help="slowest airspeed asked for each step (default half the scenario's speed; "
        "not below AIRSPEED_MIN)",
    )
    c.add_argument(
        "--max-speed",
        type=float,
        metavar="M_S",
        help="fastest airspeed asked for (default 1.5 times the scenario's speed; not above "
        "AIRSPEED_MAX)",
    )
    c.add_argument(
        "--no-speed-control",
        action="store_true",
        help="leave the airspeed alone (no DO_CHANGE_SPEED each step)",
    )
    c.add_argument(
        "--fs-short-timeout",
        type=float,
        default=FAILSAFE_DEFAULTS.short_timeout_s,
        metavar="S",
        help="ground station silent this long: the autopilot is put in CIRCLE (default "
        f"{FAILSAFE_DEFAULTS.short_timeout_s:g})",
    )
    c.add_argument(
        "--fs-long-timeout",
        type=float,
        default=FAILSAFE_DEFAULTS.long_timeout_s,
        metavar="S",
        help="silent this long: RTL, and the mission is given up (default "
        f"{FAILSAFE_DEFAULTS.long_timeout_s:g})",
    )
    c.add_argument(
        "--no-gcs-failsafe",
        action="store_true",
        help="leave the autopilot alone when the ground station falls silent",
    )
    c.add_argument("--tlog", type=Path, metavar="PATH", help="write the traffic here")
    _add_signing_option(c)
    c.add_argument(
        "--log-level",
        default="info",
        choices=["debug", "info", "warning", "error"],
        help="log level on stderr (default info)",
    )
    add_scenario_options(attach, title=SCENARIO_OPTIONS, seed=False)


def _add_signing_option(g: argparse._ArgumentGroup) -> None:
    g.add_argument(
        "--signing-key",
        type=Path,
        metavar="FILE",
        help="MAVLink 2 signing: sign every packet and drop every packet not signed with "
        "the key in FILE (the ground station's, from gcs keygen)",
    )


def signing_key_of(path: Path | None) -> SigningKey | None:
    """The key of --signing-key FILE, None without it (UsageError on a bad file)."""
    if path is None:
        return None
    try:
        key = read_key(path)
    except SigningKeyError as exc:
        raise UsageError(f"--signing-key: {exc}") from None
    if not key_file_is_private(path):
        print(
            f"{PROG}: warning: --signing-key {path}: other users may read the key "
            f"(chmod 600 {path})",
            file=sys.stderr,
        )
    return key


def load_args_scenario(args: argparse.Namespace) -> Scenario:
    """The scenario the options describe (UsageError on a bad one)."""
    try:
        return scenario_from_args(args)
    except (ScenarioError, OSError) as exc:
        raise UsageError(str(exc)) from None


def connection_of(text: str, flag: str = "--gcs") -> ConnectionSpec:
    """The --gcs connection (UsageError on a bad string)."""
    try:
        return parse_connection(text)
    except ConnectionStringError as exc:
        raise UsageError(f"{flag}: {exc}") from None


def bind_of(host: str | None, spec: ConnectionSpec) -> str | None:
    """The --bind address, checked: a udpout link's, naming an address of this host."""
    if host is None:
        return None
    if spec.mode is not LinkMode.UDPOUT:
        raise UsageError(f"--bind {host}: only for --gcs udpout:... (a udpin link binds its own)")
    try:
        family = socket.AF_INET6 if ":" in host else socket.AF_INET
        with socket.socket(family, socket.SOCK_DGRAM) as probe:
            probe.bind((host, 0))
    except OSError as exc:
        raise UsageError(f"--bind {host}: not an address of this host ({exc.strerror})") from None
    return host


def check_sysids(
    first: int, count: int, *, first_sysid: int, scenario: Scenario, first_uav: int = 0
) -> range:
    """System ids first..first+count-1, checked against 255 (the GCS) and the scenario."""
    if count < 1:
        raise UsageError(f"the number of vehicles must be >= 1, got {count}")
    if not 1 <= first_sysid <= MAX_VEHICLE_SYSID:
        raise UsageError(f"--first-sysid must be in 1..{MAX_VEHICLE_SYSID}, got {first_sysid}")
    last = first + count - 1
    if first < 1 or last > MAX_VEHICLE_SYSID:
        clash = " (255 is the ground station's)" if last >= GCS_SYSID else ""
        raise UsageError(
            f"system ids {first}..{last} do not fit 1..{MAX_VEHICLE_SYSID}{clash}: "
            f"use fewer vehicles, a lower --first-sysid or --network-size"
        )
    n_uavs = scenario.uavs.count
    if first_uav < 0 or first < first_sysid or first_uav + last - first_sysid >= n_uavs:
        raise UsageError(
            f"system ids {first}..{last} (UAVs {first_uav + first - first_sysid}.."
            f"{first_uav + last - first_sysid}) are not all UAVs of the scenario, which has "
            f"{n_uavs}; pass --uavs, --first-sysid or --first-uav"
        )
    return range(first, last + 1)


def tlog_name(sysids: range, first_uav: int = 0) -> str:
    """The .tlog of one vehicle process: vehicle-3.tlog, vehicles-1-10.tlog; in a network
    whose first UAV is not UAV 0, -from-uav<first_uav> before the suffix."""
    net = f"-from-uav{first_uav}" if first_uav else ""
    if len(sysids) == 1:
        return f"vehicle-{sysids[0]}{net}.tlog"
    return f"vehicles-{sysids[0]}-{sysids[-1]}{net}.tlog"


def check_ports(spec: ConnectionSpec, process_count: int, network_count: int) -> None:
    """Every listening process's and every network's port (PORT + i) exists."""
    try:
        offset_connection(spec, process_count - 1)
        offset_connection(spec, network_count - 1, mode=LinkMode.UDPOUT, what="network")
    except ValueError as exc:
        raise UsageError(f"--gcs {spec}: {exc}") from None


def _check_speedup(value: float) -> None:
    if not value > 0 or value != value or value == float("inf"):
        raise UsageError(f"--speedup must be a positive number, got {value}")


def _run(args: argparse.Namespace) -> int:
    from vehicles.mavlink.runner import VehicleLaunch, run_vehicles
    from vehicles.mavlink.vehicle import VehicleConfig

    _check_speedup(args.speedup)
    spec = connection_of(args.gcs)
    scenario = load_args_scenario(args)
    sysids = check_sysids(
        args.sysid,
        args.count,
        first_sysid=args.first_sysid,
        scenario=scenario,
        first_uav=args.first_uav,
    )
    key = signing_key_of(args.signing_key)
    if args.tlog_dir is not None:
        args.tlog_dir.mkdir(parents=True, exist_ok=True)
    configs = tuple(
        VehicleConfig(
            sysid=sysid,
            scenario=scenario,
            first_sysid=args.first_sysid,
            first_uav=args.first_uav,
            speedup=args.speedup,
            autopilot_only=args.autopilot_only,
            takeoff_command=args.takeoff_command,
        )
        for sysid in sysids
    )
    launch = VehicleLaunch(
        configs=configs,
        connection=spec,
        tlog_path=None
        if args.tlog_dir is None
        else args.tlog_dir / tlog_name(sysids, args.first_uav),
        signing_key=key,
        bind_host=bind_of(args.bind, spec),
    )
    return asyncio.run(run_vehicles([launch]))


def _spawn(args: argparse.Namespace) -> int:
    from vehicles.spawn import SpawnPlan, process_groups, spawn

    _check_speedup(args.speedup)
    spec = connection_of(args.gcs)
    scenario = load_args_scenario(args)
    if args.n < 1 or args.n > scenario.uavs.count:
        raise UsageError(
            f"-n must be in 1..{scenario.uavs.count} (the scenario's UAVs), got {args.n}"
        )
    try:
        layout = SwarmLayout(
            uav_count=args.n, first_sysid=args.first_sysid, network_size=args.network_size
        )
    except ValueError as exc:
        flag = "--network-size" if "network size" in str(exc) else "--first-sysid"
        raise UsageError(f"{flag}: {exc}") from None
    try:
        per_process = networks.resolve_per_process(args.per_process, layout)
    except ValueError as exc:
        raise UsageError(str(exc)) from None
    plan_groups = process_groups(layout, per_process)
    cpus = None if args.cpus is None else _cpus_of(args.cpus)
    check_ports(spec, len(plan_groups), layout.networks)
    signing_key_of(args.signing_key)  # a bad key file is refused here, not by every child
    plan = SpawnPlan(
        layout=layout,
        per_process=per_process,
        connection=spec,
        scenario_args=tuple(scenario_args(args)),
        speedup=args.speedup,
        tlog_dir=args.tlog_dir,
        log_level=args.log_level,
        autopilot_only=args.autopilot_only,
        takeoff_command=args.takeoff_command,
        signing_key_path=None if args.signing_key is None else args.signing_key.resolve(),
        bind_host=bind_of(args.bind, spec),
        cpus=cpus,
    )
    return asyncio.run(spawn(plan))


def _cpus_of(text: str) -> frozenset[int]:
    """`--cpus`' CPUs, each one this process may run on (UsageError saying which is not)."""
    try:
        cpus = affinity.parse_cpus(text)
        affinity.check_allowed(cpus)
    except ValueError as exc:
        raise UsageError(f"--cpus: {exc}") from None
    return cpus


def _attach(args: argparse.Namespace) -> int:
    from vehicles.companion.config import CompanionConfig, DetectionSource
    from vehicles.companion.runner import CompanionLaunch, run_companion

    autopilot = connection_of(args.autopilot, "--autopilot")
    gcs = None if args.gcs is None else connection_of(args.gcs)
    scenario = load_args_scenario(args)
    if args.sysid is not None and not 1 <= args.sysid <= MAX_VEHICLE_SYSID:
        raise UsageError(f"--sysid must be in 1..{MAX_VEHICLE_SYSID}, got {args.sysid}")
    for flag, value in (("--component", args.component), ("--gcs-sysid", args.gcs_sysid)):
        if not 1 <= value <= 255:
            raise UsageError(f"{flag} must be in 1..255, got {value}")
    for flag, value in (("--tolerance", args.tolerance), ("--lookahead", args.lookahead)):
        if value < 0:
            raise UsageError(f"{flag} must be >= 0, got {value}")
    if not 0 < args.position_rate <= 50:
        raise UsageError(f"--position-rate must be in (0, 50] Hz, got {args.position_rate}")
    if not args.ready_timeout > 0:
        raise UsageError(f"--ready-timeout must be > 0, got {args.ready_timeout}")
    for flag, value, top in (
        ("--fs-short-timeout", args.fs_short_timeout, 100.0),
        ("--fs-long-timeout", args.fs_long_timeout, 300.0),
    ):
        if not 1.0 <= value <= top:  # FS_SHORT_TIMEOUT's and FS_LONG_TIMEOUT's ranges
            raise UsageError(f"{flag} must be in 1..{top:g} s, got {value}")
    for flag, speed in (("--min-speed", args.min_speed), ("--max-speed", args.max_speed)):
        if speed is not None and not 0 < speed < 1000:
            raise UsageError(f"{flag} must be in (0, 1000) m/s, got {speed}")
    try:
        config = CompanionConfig(
            scenario=scenario,
            sysid=args.sysid,
            component=args.component,
            detections=DetectionSource(args.detections),
            gcs_sysid=args.gcs_sysid,
            tolerance_cells=args.tolerance,
            lookahead_cells=args.lookahead,
            position_rate_hz=args.position_rate,
            ready_timeout_s=args.ready_timeout,
            speed_control=not args.no_speed_control,
            min_speed_m_s=args.min_speed,
            max_speed_m_s=args.max_speed,
            failsafe=replace(
                FAILSAFE_DEFAULTS,
                enabled=0 if args.no_gcs_failsafe else 1,
                short_timeout_s=args.fs_short_timeout,
                long_timeout_s=args.fs_long_timeout,
            ),
        )
    except ValueError as exc:  # e.g. --min-speed above --max-speed
        raise UsageError(str(exc)) from None
    if args.tlog is not None:
        args.tlog.parent.mkdir(parents=True, exist_ok=True)
    launch = CompanionLaunch(
        config=config,
        autopilot=autopilot,
        gcs=gcs,
        tlog_path=args.tlog,
        signing_key=signing_key_of(args.signing_key),
    )
    return asyncio.run(run_companion(launch))


def main(argv: Sequence[str] | None = None) -> int:
    """The `vehicles` command (its console script enters through `vehicles.entry`)."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help(sys.stderr)
        return 2
    logging.basicConfig(
        level=getattr(logging, args.log_level.upper()),
        format="%(asctime)s %(name)s[%(process)d] %(levelname)s %(message)s",
        stream=sys.stderr,
    )
    try:
        commands = {"spawn": _spawn, "run": _run, "attach": _attach}
        return commands[args.command](args)
    except UsageError as exc:
        print(f"{PROG}: error: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:  # e.g. a port already in use
        print(f"{PROG}: error: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        return 130
