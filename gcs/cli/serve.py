"""`gcs serve`: fly a mission over MAVLink with the cloud server in this process."""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import logging
import math
import secrets
import sys
import time
from collections.abc import Callable, Coroutine
from dataclasses import replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

from gcs.cli.commands import COMMANDS
from gcs.cli.common import (
    add_scenario_options,
    fail_usage,
    planner_option,
    scenario_from_args,
)
from gcs.cli.keygen import signing_key_option
from gcs.cli.replay import bind_web_option
from gcs.mqtt.options import add_mqtt_options, mqtt_settings_from_args
from gcs.server import records
from gcs.server.config import ServeConfig, Takeoff
from gcs.server.errors import CheckpointError, LinkOpenError, MissionError
from gcs.server.ports import bind_networks
from gcs.server.progress import LoggedProgress, StatusLine
from gcs.server.spawn import (
    VehicleProcesses,
    spawn_command,
    vehicles_executable,
    vehicles_program,
)
from gcs.web.options import add_web_options, web_settings_from_args
from protocol import affinity, ardupilot, collector
from protocol.connection import ConnectionStringError, LinkMode, parse_connection
from protocol.forking import Preforked, prefork
from protocol.networks import (
    MAX_VEHICLE_SYSID,
    ONE_PROCESS_MAX_VEHICLES,
    PER_PROCESS_AUTO,
    SwarmLayout,
    key_name,
    parse_per_process,
    process_count,
    resolve_per_process,
)
from protocol.peerlog import escape
from protocol.processes import signal_name, stop_on_signals
from protocol.states import Planner
from scenarios.load import scenario_hash

if TYPE_CHECKING:
    # The station, MQTT and the page are imported when used: with --spawn, after the
    # vehicles have been started (`_fly`), so that they start while this process does.
    from gcs.mqtt import MissionInfo
    from gcs.mqtt.observer import MqttObserver
    from gcs.mqtt.settings import MqttSettings
    from gcs.server.checkpoint import Checkpoint
    from gcs.server.loop import StepObserver
    from gcs.server.serve import ServeOutcome
    from gcs.web.live import LivePage, LiveWeb
    from protocol.link import Address, BoundSocket
    from scenarios.model import Scenario

_log = logging.getLogger("gcs.server")

DEFAULT_LISTEN = "udpin:0.0.0.0:14550"
DEFAULT_PLANNER = Planner.HL_APF
STOP_DEADLINE_S = 2.0
"""A stop signal ends `gcs serve` this soon at the latest; its vehicles are stopped by then
(or die with it: the parent-death signal)."""
SPAWN_LISTEN = "udpin:127.0.0.1:0"


def add_parser(sub: Any) -> None:
    """Register `serve`."""
    p = sub.add_parser(
        "serve",
        help=COMMANDS["serve"].help,
        description=(
            "Wait for the vehicles, announce the mission, take off and fly it in lockstep "
            "(or in real time) over MAVLink/UDP; print the same summary as gcs simulate."
        ),
    )
    add_scenario_options(p)
    p.add_argument(
        "--planner",
        type=planner_option,
        choices=list(Planner),
        default="hl-apf",
        help="hl-apf (IAPF onboard + cloud server), iapf (onboard only), hapf-aco "
        "(the baseline, onboard only) or horizon (ours: receding-horizon search onboard + "
        f"matching cloud server) (default: {DEFAULT_PLANNER})",
    )
    g = p.add_argument_group("link")
    g.add_argument(
        "--listen",
        metavar="CONN",
        help=f"udpin:HOST:PORT to listen on (default: {DEFAULT_LISTEN}; "
        f"with --spawn: {SPAWN_LISTEN}, a free loopback port)",
    )
    g.add_argument(
        "--connect",
        metavar="CONN",
        help="udpout:HOST:PORT: dial out to a MAVLink bridge (MAVProxy --out=udpin:..., a "
        "mavlink-router UDP server) instead of listening (docs/hardware.md)",
    )
    g.add_argument(
        "--takeoff",
        choices=[t.value for t in Takeoff],
        help="how the set-up takes off: mode (ArduPlane: mode TAKEOFF to TKOFF_ALT, then "
        "GUIDED), command (GUIDED, arm, NAV_TAKEOFF: a QuadPlane), none (airborne already). "
        "Default: mode; command with --spawn",
    )
    g.add_argument(
        "--no-takeoff",
        action="store_true",
        help="the same as --takeoff none: the aircraft are airborne already, set-up is GUIDED "
        "and arm only",
    )
    g.add_argument(
        "--expect",
        type=int,
        metavar="N",
        help="vehicles to wait for before starting (default: the scenario's uavs.count)",
    )
    g.add_argument(
        "--spawn",
        type=int,
        metavar="N",
        help="start N vehicles (vehicles spawn) and stop them at the end",
    )
    g.add_argument(
        "--per-process",
        default=PER_PROCESS_AUTO,
        metavar="K",
        help="with --spawn: vehicles per OS process (default 'auto': up to "
        f"{ONE_PROCESS_MAX_VEHICLES} vehicles all in one, else as few processes as cores; "
        "1: one each)",
    )
    g.add_argument(
        "--lockstep-cpu",
        default=affinity.AUTO,
        metavar="CPU",
        help="lockstep: run the steps on CPU, with the spawned vehicles (default 'auto': the "
        "highest CPU when --spawn starts one vehicle process, which hands each step to and "
        "from the ground station; 'off': anywhere)",
    )
    g.add_argument(
        "--first-sysid",
        type=int,
        default=1,
        metavar="ID",
        help="system id of UAV 0; UAV u is ID + u (default: 1; in each network from its first UAV)",
    )
    g.add_argument(
        "--network-size",
        type=int,
        metavar="S",
        help="UAVs per MAVLink network (default: as many as system ids allow, 254 from 1); a "
        "larger swarm flies in several networks, network j on the port + j",
    )
    g.add_argument(
        "--link-timeout",
        type=float,
        default=5.0,
        metavar="S",
        help="a vehicle silent this long is lost (default: 5)",
    )
    g.add_argument(
        "--no-rejoin",
        action="store_true",
        help="a lost vehicle that comes back stays out (default: re-admitted at the next "
        "step, the swarm's knowledge sent again)",
    )
    g.add_argument(
        "--discovery-timeout",
        type=float,
        default=60.0,
        metavar="S",
        help="how long to wait for the expected vehicles (default: 60)",
    )
    g.add_argument(
        "--report-timeout",
        type=float,
        default=10.0,
        metavar="S",
        help="lockstep: a vehicle that has not reported a step (or acknowledged an "
        "assignment) this long after the tick is lost, even if it heartbeats (default: 10)",
    )
    g.add_argument(
        "--stream-rate",
        type=int,
        metavar="HZ",
        help="after the take-off, ask every vehicle for its telemetry at HZ (REQUEST_DATA_STREAM, "
        "as MAVProxy's set streamrate; 0: heartbeats only, lockstep only): the mission needs "
        "none, a swarm of hundreds spends its CPU on it (default: the vehicles' own rates)",
    )
    g.add_argument(
        "--signing-key",
        type=Path,
        metavar="FILE",
        help="MAVLink 2 signing: sign every packet and drop every packet not signed with "
        "the key in FILE (gcs keygen FILE); with --spawn the vehicles get it too",
    )
    t = p.add_argument_group("clock")
    t.add_argument(
        "--realtime",
        action="store_true",
        help="tick on the wall clock instead of lockstep (not equivalent to gcs simulate)",
    )
    t.add_argument(
        "--step-s",
        type=float,
        metavar="S",
        help="real time: mission seconds per step (default: the scenario's dt_s, in which "
        "the aircraft fly one cell)",
    )
    t.add_argument(
        "--speedup",
        type=float,
        default=1.0,
        metavar="X",
        help="real time: wall-clock speed-up, a step lasts step-s / X (default: 1)",
    )
    o = p.add_argument_group("output")
    o.add_argument(
        "--json",
        action="store_true",
        help="print one JSON object on stdout, the bytes gcs simulate --json prints",
    )
    o.add_argument(
        "--out",
        metavar="DIR",
        help="folder for the run's records (default: runs/serve-<seed>-<time>/)",
    )
    o.add_argument(
        "--tlog",
        metavar="PATH",
        help="telemetry log of every packet in and out (default: DIR/mission.tlog)",
    )
    o.add_argument(
        "--resume",
        metavar="RUN_DIR",
        help="continue the lockstep mission of RUN_DIR from its checkpoint after its ground "
        "station died (the vehicles hold it for FS_LONG_TIMEOUT, 60 s): the same port, "
        "mission, scenario, planner and seed (options given must agree); records to RUN_DIR",
    )
    add_mqtt_options(p)
    add_web_options(p, live=True)
    # None: not given (a resume takes the checkpoint's); `_defaults` fills them otherwise
    p.set_defaults(func=run, scenario=None, seed=None, planner=None, first_sysid=None)


def config_from_args(args: argparse.Namespace, scenario: Scenario) -> ServeConfig:
    """The ServeConfig the options describe (raises UsageError)."""
    _defaults(args)
    listen = args.listen or (SPAWN_LISTEN if args.spawn else DEFAULT_LISTEN)
    try:
        spec = parse_connection(listen)
    except ConnectionStringError as exc:
        fail_usage(f"--listen: {exc}")
    if spec.mode is not LinkMode.UDPIN:
        fail_usage(f"--listen {listen!r}: the ground station listens, use udpin:HOST:PORT")
    if args.connect is not None:
        if args.listen is not None or args.spawn is not None:
            fail_usage("--connect: not with --listen or --spawn (it dials out instead)")
        try:
            out = parse_connection(args.connect)
        except ConnectionStringError as exc:
            fail_usage(f"--connect: {exc}")
        if out.mode is not LinkMode.UDPOUT:
            fail_usage(f"--connect {args.connect!r}: it dials out, use udpout:HOST:PORT")
    step_s = scenario.dt_s if args.step_s is None else args.step_s
    n = scenario.uavs.count
    if args.expect is not None and not 1 <= args.expect <= n:
        fail_usage(f"--expect must be in 1..{n} (the scenario's UAVs), got {args.expect}")
    if args.spawn is not None and not 1 <= args.spawn <= n:
        fail_usage(f"--spawn must be in 1..{n} (the scenario's UAVs), got {args.spawn}")
    try:
        parse_per_process(args.per_process)
    except ValueError as exc:
        fail_usage(str(exc))
    if not 1 <= args.first_sysid <= MAX_VEHICLE_SYSID:
        fail_usage(
            f"--first-sysid must be in 1..{MAX_VEHICLE_SYSID} (255 is the ground station's), "
            f"got {args.first_sysid}"
        )
    room = MAX_VEHICLE_SYSID - args.first_sysid + 1
    if args.network_size is not None and not 1 <= args.network_size <= room:
        fail_usage(
            f"--network-size must be in 1..{room} (system ids {args.first_sysid}.."
            f"{MAX_VEHICLE_SYSID}), got {args.network_size}"
        )
    for flag, value in (
        ("--link-timeout", args.link_timeout),
        ("--discovery-timeout", args.discovery_timeout),
        ("--report-timeout", args.report_timeout),
        ("--step-s", step_s),
        ("--speedup", args.speedup),
    ):
        if not (value > 0 and math.isfinite(value)):
            fail_usage(f"{flag} must be > 0 and finite, got {value}")
    rate = args.stream_rate
    if rate is not None and not 0 <= rate <= ardupilot.MAX_STREAM_RATE_HZ:
        fail_usage(f"--stream-rate must be in 0..{ardupilot.MAX_STREAM_RATE_HZ} Hz, got {rate}")
    if rate == 0 and args.realtime:
        fail_usage(
            "--stream-rate 0: not with --realtime (real time paces the steps by the autopilots' "
            "clocks, which their telemetry carries)"
        )
    expect = args.expect if args.expect is not None else args.spawn
    return ServeConfig(
        lockstep_cpu=lockstep_cpu_of(args),
        listen=listen,
        expect=expect,
        first_sysid=args.first_sysid,
        network_size=args.network_size,
        link_timeout_s=args.link_timeout,
        discovery_timeout_s=args.discovery_timeout,
        connect=args.connect,
        realtime=args.realtime,
        takeoff=takeoff_of(args),
        step_s=step_s,
        speedup=args.speedup,
        report_timeout_s=args.report_timeout,
        stream_rate_hz=rate,
        rejoin=not args.no_rejoin,
        signing_key=signing_key_option(args.signing_key),
    )


def _spawned_layout(args: argparse.Namespace) -> SwarmLayout:
    """The swarm `vehicles spawn` starts for --spawn (its -n, --first-sysid, --network-size)."""
    return SwarmLayout(
        uav_count=args.spawn, first_sysid=args.first_sysid, network_size=args.network_size
    )


def lockstep_cpu_of(args: argparse.Namespace) -> int | None:
    """--lockstep-cpu, resolved (`protocol.affinity.lockstep_cpu`; raises UsageError)."""
    processes = None
    if args.spawn is not None:
        layout = _spawned_layout(args)
        processes = process_count(layout, resolve_per_process(args.per_process, layout))
    try:
        return affinity.lockstep_cpu(
            args.lockstep_cpu, vehicle_processes=processes, lockstep=not args.realtime
        )
    except ValueError as exc:
        fail_usage(f"--lockstep-cpu: {exc}")


def takeoff_of(args: argparse.Namespace) -> Takeoff:
    """--takeoff, --no-takeoff, or the default (command for our own spawned vehicles)."""
    if args.no_takeoff:
        if args.takeoff not in (None, Takeoff.NONE.value):
            fail_usage(f"--no-takeoff: not with --takeoff {args.takeoff}")
        return Takeoff.NONE
    if args.takeoff is not None:
        return Takeoff(args.takeoff)
    return Takeoff.COMMAND if args.spawn else Takeoff.MODE


def _make_folder(folder: Path) -> Path | None:
    """Create the records folder (--out); return the topmost folder created (None: it existed)."""
    missing = [p for p in (folder, *folder.parents) if not p.exists()]
    if folder.exists() and not folder.is_dir():
        fail_usage(f"--out {folder}: is a file, not a folder")
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        fail_usage(f"--out {folder}: {exc.strerror or exc}")
    return missing[-1] if missing else None


def _drop_if_empty(top: Path) -> None:
    """Remove the folders this run created if nothing was written in them (a failed start)."""
    if not top.is_dir() or any(p.is_file() for p in top.rglob("*")):
        return
    for p in sorted(top.rglob("*"), key=lambda q: len(q.parts), reverse=True):
        p.rmdir()
    top.rmdir()


def _defaults(args: argparse.Namespace) -> None:
    """The defaults of the options a resume takes from its checkpoint when not given."""
    for name, value in (
        ("scenario", "paper"),
        ("seed", 0),
        ("planner", DEFAULT_PLANNER),
        ("first_sysid", 1),
    ):
        if getattr(args, name) is None:
            setattr(args, name, value)


_SCENARIO_OPTIONS = ("scenario", "uavs", "steps", "overrides", "fail", "outage")


def resume_from_args(args: argparse.Namespace) -> Checkpoint:
    """The checkpoint `--resume` names, the options made its own (raises UsageError: one line,
    nothing in the folder touched)."""
    folder = Path(args.resume)
    conflicts = {
        "--out": args.out is not None,
        "--tlog": args.tlog is not None,
        "--spawn": args.spawn is not None,
        "--expect": args.expect is not None,
        "--takeoff": args.takeoff is not None,
        "--no-takeoff": args.no_takeoff,
        "--mqtt": args.mqtt is not None,
        "--web": args.web is not None,
    }
    for flag, given in conflicts.items():
        if given:
            fail_usage(f"--resume: not with {flag} ({_RESUME_WHY.get(flag, 'set by the mission')})")
    if args.realtime:
        fail_usage(
            "--resume: not with --realtime (checkpoints and resumes are lockstep only: a real-time "
            "mission is not reproducible step by step)"
        )
    try:
        from gcs.server import checkpoint

        cp = checkpoint.load(folder)
    except CheckpointError as exc:
        fail_usage(f"--resume: {exc}")
    h = cp.header
    if cp.done:
        fail_usage(
            f"--resume {folder}: the mission is complete ({records.SUMMARY_NAME}): nothing "
            "to resume"
        )
    if h.spawned:
        fail_usage(
            f"--resume {folder}: its vehicles were started by its ground station (--spawn) and "
            "stopped with it; a mission can be resumed when its vehicles run on their own "
            "(vehicles spawn, vehicles run, aircraft)"
        )
    if any(getattr(args, name) for name in _SCENARIO_OPTIONS):
        given = scenario_from_args(_with_defaults(args))
        if scenario_hash(given) != scenario_hash(h.scenario):
            fail_usage(
                f"--resume {folder}: the scenario of the options ({given.name}, hash "
                f"{scenario_hash(given)[:12]}) is not the checkpoint's ({h.scenario.name}, hash "
                f"{scenario_hash(h.scenario)[:12]}); give none to fly the checkpoint's"
            )
    for flag, mine, theirs in (
        ("--seed", args.seed, h.seed),
        ("--planner", args.planner, h.planner),
        ("--first-sysid", args.first_sysid, h.first_sysid),
        ("--network-size", args.network_size, h.network_size),
    ):
        if mine is not None and mine != theirs:
            fail_usage(f"--resume {folder}: {flag} {mine}, but the mission was flown with {theirs}")
    if args.no_rejoin and h.rejoin:
        fail_usage(f"--resume {folder}: --no-rejoin, but the mission was flown with rejoins on")
    key = signing_key_option(args.signing_key)
    mine_key = None if key is None else key.fingerprint
    if mine_key != h.signing:
        fail_usage(
            f"--resume {folder}: "
            + (
                f"the mission was signed (key {h.signing}): give its --signing-key"
                if mine_key is None
                else f"--signing-key {args.signing_key} (key {mine_key}) is not the mission's "
                f"({h.signing or 'unsigned'})"
            )
        )
    args.scenario, args.seed, args.planner = h.scenario.name, h.seed, h.planner
    args.first_sysid, args.network_size, args.no_rejoin = (
        h.first_sysid,
        h.network_size,
        not h.rejoin,
    )
    if args.listen is None and args.connect is None:
        if h.connect is not None:
            args.connect = h.connect
        else:
            args.listen = h.listen
    return cp


_RESUME_WHY = {
    "--out": "the records go to RUN_DIR",
    "--tlog": "RUN_DIR's mission.tlog is continued",
    "--spawn": "vehicles spawned now would not hold the mission; the mission's vehicles are "
    "found on the link",
    "--expect": "the mission's vehicles are those the checkpoint has in it",
    "--takeoff": "the aircraft are flying",
    "--no-takeoff": "the aircraft are flying",
    "--mqtt": "a resumed mission is not bridged yet",
    "--web": "a resumed mission has no live map yet",
}


def _with_defaults(args: argparse.Namespace) -> argparse.Namespace:
    copy = argparse.Namespace(**vars(args))
    _defaults(copy)
    return copy


def run(args: argparse.Namespace) -> int:
    """Execute `gcs serve`.

    With --spawn, the `vehicles spawn` process is forked first of all, where it may be
    (`protocol.forking.prefork`): it imports what the vehicles run on while we load the
    scenario and import the station, on the other core, and starts the vehicles the moment
    `_start_vehicles` gives it its command line. Unlaunched (an error before), it is ended."""
    preforked = (
        prefork("vehicles", name="vehicles spawn", session=True)
        if args.spawn is not None and vehicles_program(vehicles_executable()) is not None
        else None
    )
    try:
        return _run(args, preforked)
    finally:
        if preforked is not None:
            preforked.abandon()


def _run(args: argparse.Namespace, preforked: Preforked | None) -> int:
    """`gcs serve`, its vehicles' process forked already (`run`) or not (None)."""
    resumed = resume_from_args(args) if args.resume is not None else None
    _defaults(args)
    scenario = scenario_from_args(args) if resumed is None else resumed.header.scenario
    config = config_from_args(args, scenario)
    mqtt = mqtt_settings_from_args(args)
    web = web_settings_from_args(args)
    if mqtt is not None or web is not None:
        # the bridge's topics and last will, and the page, name the mission before it is announced
        config = replace(config, mission_id=secrets.randbits(32))
    if resumed is not None:
        config = replace(config, mission_id=resumed.header.mission_id)
    web_sock = bind_web_option(args)  # a taken port is told before anything is created
    if resumed is not None:
        folder = Path(args.resume)
    else:
        folder = Path(args.out) if args.out else records.default_folder(args.seed)
    tlog = Path(args.tlog) if args.tlog else folder / records.TLOG_NAME
    if args.tlog and not tlog.parent.is_dir():
        fail_usage(f"--tlog {args.tlog}: no such directory {str(tlog.parent)!r}")
    created = _make_folder(folder) if resumed is None else None
    line = StatusLine(sys.stderr) if sys.stderr.isatty() else None
    _configure_logging(line)
    observers: list[StepObserver] = [LoggedProgress() if line is None else line]
    t0 = time.perf_counter()
    flown = False
    reported: list[ServeOutcome] = []

    def report(outcome: ServeOutcome) -> None:
        """Records, summary and the station's facts (before a --web-linger)."""
        from gcs.result import human_summary
        from gcs.server import checkpoint

        if line is not None:
            line.clear()
        records.write_records(folder, outcome)
        if not outcome.realtime:
            checkpoint.mark_done(folder / checkpoint.CHECKPOINT_NAME)
        print(
            records.summary_json(outcome.result) if args.json else human_summary(outcome.result),
            flush=True,
        )
        _report(outcome, folder, time.perf_counter() - t0)
        reported.append(outcome)

    live = None
    if web is not None and web_sock is not None:
        from gcs.web.live import LiveWeb

        live = LiveWeb(web, web_sock, report)
    if resumed is not None and resumed.torn:
        _log.warning(
            "%s: its last line was cut short by the crash (its tick never left): resuming "
            "from the line before",
            resumed.path,
        )
    try:
        outcome = asyncio.run(
            _serve(args, scenario, config, tlog, folder, observers, mqtt, live, resumed, preforked)
        )
        flown = True
    except LinkOpenError as exc:
        flag = "--connect" if config.connect is not None else "--listen"
        fail_usage(f"{flag} {exc.connection}: {exc.reason}")
    except CheckpointError as exc:  # it does not replay (before any port was opened)
        fail_usage(f"--resume: {exc}")
    except MissionError as exc:
        if line is not None:
            line.clear()
        print(f"gcs: error: mission aborted: {exc}", file=sys.stderr)
        print(f"records in {folder}", file=sys.stderr)
        return 1
    except StopSignalError as stop:  # the vehicles are stopped, the records are kept
        if line is not None:
            line.clear()
        print(f"gcs: stopped by {signal_name(stop.signum)}", file=sys.stderr)
        print(f"records in {folder}", file=sys.stderr)
        return 128 + stop.signum
    finally:
        if line is not None:
            line.clear()
        if created is not None and not flown:
            _drop_if_empty(created)
    if not reported:
        report(outcome)
    return 0


async def _serve(
    args: argparse.Namespace,
    scenario: Scenario,
    config: ServeConfig,
    tlog: Path,
    folder: Path,
    observers: list[StepObserver],
    mqtt: MqttSettings | None,
    live: LiveWeb | None = None,
    resumed: Checkpoint | None = None,
    preforked: Preforked | None = None,
) -> ServeOutcome:
    """The mission, with the page (if any) around it, from before discovery to after the
    vehicles are stopped (then its summary, and a --web-linger)."""
    if live is None:
        return await _fly(
            args,
            scenario,
            config,
            tlog,
            folder,
            observers,
            mqtt,
            resumed=resumed,
            preforked=preforked,
        )
    async with live.page(_mission_info(args, scenario, config)) as page:
        try:
            outcome = await _fly(
                args, scenario, config, tlog, folder, observers, mqtt, page, preforked=preforked
            )
        except MissionError as exc:
            page.aborted(str(exc))
            raise
        await page.finished(outcome)
        return outcome  # leaving the context lets every page have the end (a few seconds)


def _mission_info(args: argparse.Namespace, scenario: Scenario, config: ServeConfig) -> MissionInfo:
    """What the MQTT bridge and the page say about the mission (`config` names its id)."""
    from gcs.mqtt import MissionInfo

    assert config.mission_id is not None
    return MissionInfo(
        mission_id=config.mission_id,
        scenario=scenario,
        planner=args.planner,
        seed=args.seed,
        first_sysid=config.first_sysid,
        network_size=config.network_size,
    )


async def _fly(
    args: argparse.Namespace,
    scenario: Scenario,
    config: ServeConfig,
    tlog: Path,
    folder: Path,
    observers: list[StepObserver],
    mqtt: MqttSettings | None,
    page: LivePage | None = None,
    *,
    resumed: Checkpoint | None = None,
    preforked: Preforked | None = None,
) -> ServeOutcome:
    """The mission, with the spawned vehicles (launched in `preforked`, if any) and the MQTT
    bridge (if any) around it.

    SIGINT, SIGTERM and SIGHUP (a closed terminal) cancel it, and the vehicles
    are stopped either way (StopSignalError names the signal).
    """
    task = asyncio.current_task()
    stopped_by: list[int] = []

    def on_signal(signum: int) -> None:
        if task is not None:
            stopped_by.append(signum)
            task.cancel()

    restore = stop_on_signals(asyncio.get_running_loop(), on_signal, deadline_s=STOP_DEADLINE_S)
    # no collections in the station's start (its imports, the codec): back on once it listens
    resume_collector = collector.pause()

    async def listening(_: Address) -> None:
        resume_collector()

    children: VehicleProcesses | None = None
    watchers: list[Callable[[], Coroutine[Any, Any, None]]] = []
    bound: list[BoundSocket] = []
    try:
        if args.spawn is not None:
            layout = SwarmLayout(
                uav_count=scenario.uavs.count,
                first_sysid=args.first_sysid,
                network_size=args.network_size,
            )
            # The port first, then the vehicles, and only then the station's set-up (and its
            # imports): the vehicle processes start meanwhile.
            bound = await bind_networks(config, layout.networks)
            children = await _start_vehicles(
                args,
                scenario,
                folder,
                bound[0],
                layout,
                cpu=config.lockstep_cpu,
                preforked=preforked,
            )
            if config.lockstep_cpu is not None:  # their start beside ours, not on our core
                affinity.step_aside(config.lockstep_cpu)
            watchers.append(children.watch)
        from gcs.server.checkpoint import CHECKPOINT_NAME
        from gcs.server.serve import serve

        async with contextlib.AsyncExitStack() as stack:
            bridge_observer: MqttObserver | None = None
            if mqtt is not None:
                from gcs.mqtt import MqttBridge
                from gcs.mqtt.observer import MqttObserver

                info = _mission_info(args, scenario, config)
                bridge = await stack.enter_async_context(MqttBridge(mqtt, info))
                bridge_observer = MqttObserver(bridge)
                observers = [*observers, bridge_observer]
            if page is not None:
                observers = [*observers, page.observer]
            outcome = await serve(
                scenario,
                args.planner,
                args.seed,
                config,
                tlog_path=tlog,
                observers=observers,
                watchers=watchers,
                on_station=None if page is None else page.observer.attach,
                checkpoint_path=folder / CHECKPOINT_NAME,
                resume=resumed,
                on_records=lambda so_far: records.write_records(folder, so_far),
                spawned=args.spawn is not None,
                bound=bound or None,
                on_listening=listening,
            )
            if bridge_observer is not None:
                bridge_observer.finish(outcome.result)
            return outcome  # leaving the stack flushes the bridge (at most a few seconds)
    except asyncio.CancelledError:
        if not stopped_by:
            raise
        raise StopSignalError(stopped_by[0]) from None
    finally:
        resume_collector()
        if children is not None:
            await children.stop()
        for socket in bound:  # closed with the links already, unless serve() never took them
            socket.close()
        restore()


async def _start_vehicles(
    args: argparse.Namespace,
    scenario: Scenario,
    folder: Path,
    port: BoundSocket,
    layout: SwarmLayout,
    *,
    cpu: int | None,
    preforked: Preforked | None = None,
) -> VehicleProcesses:
    """`vehicles spawn` for --spawn, pointed at `port` (network 0's), started (on `cpu` only,
    unless None; in `preforked`, if given)."""
    # the vehicles load the resolved scenario flown, not the options again
    scenario_file = records.write_scenario(folder, scenario)
    children = VehicleProcesses(
        spawn_command(
            args.spawn,
            scenario_file,
            port.local_address,
            per_process=args.per_process,
            first_sysid=args.first_sysid,
            network_size=layout.size,
            signing_key_path=args.signing_key,
            # real time: the spawned autopilots' clocks run at the speed-up asked for
            speedup=args.speedup if args.realtime else None,
            cpus=None if cpu is None else frozenset({cpu}),
        ),
        log_path=folder / "vehicles.log",
        preforked=preforked,
    )
    await children.start()
    return children


class StopSignalError(Exception):
    """A stop signal ended the mission (its vehicles are stopped)."""

    def __init__(self, signum: int) -> None:
        super().__init__(signal_name(signum))
        self.signum = signum


def _configure_logging(line: StatusLine | None) -> None:
    formatter = logging.Formatter("gcs serve: %(message)s")
    handler = line.handler(formatter) if line is not None else logging.StreamHandler(sys.stderr)
    handler.setFormatter(formatter)
    logger = logging.getLogger("gcs.server")
    logger.handlers[:] = [handler]
    logger.setLevel(logging.INFO)
    logger.propagate = False


def _report(outcome: ServeOutcome, folder: Path, total_s: float) -> None:
    """The ground station's own facts on stderr, after the summary."""
    for d in outcome.dropouts:
        back = "" if d.back is None else f" to step {d.back - 1}, back from step {d.back}"
        print(
            f"UAV {d.uav} ({key_name(d.sysid)}) out of the mission from step {d.step}{back}: "
            f"{d.reason.value}{f' ({escape(d.detail)})' if d.detail else ''}",
            file=sys.stderr,
        )
    from gcs.server.serve import refused_counts

    refused = {k: n for k, n in refused_counts(outcome).items() if n}
    if refused:
        listed = ", ".join(f"{n} {k.replace('_', ' ')}" for k, n in refused.items())
        print(f"refused from the network: {listed} (serve.json)", file=sys.stderr)
    if outcome.signing_stats is not None:
        print(
            f"signing: {outcome.signing_stats.signed_in} signed packets in, "
            f"{outcome.signing_stats.signed_out} out",
            file=sys.stderr,
        )
    print(
        f"wall time {total_s:.2f} s (set-up {outcome.setup_s:.2f} s, "
        f"steps {outcome.mission_s:.2f} s)",
        file=sys.stderr,
    )
    print(f"records in {folder}", file=sys.stderr)
