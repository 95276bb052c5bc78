"""Fly one mission over MAVLink: open the port, set up the fleet, run the steps.

`serve` is the whole of `gcs serve` that is not command line: it opens the
UDP link (with its .tlog), lets the caller start vehicles once the port is
known (`on_listening`, used by `--spawn`), then runs discovery, the
announcement, take-off and the steps in the station's TaskGroup, and returns
the `RunResult` built by the same `MissionLog` as `gcs simulate`, with the
ground station's own record of the run beside it.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Awaitable, Callable, Coroutine, Mapping, Sequence
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any, TypeVar

import numpy as np
import numpy.typing as npt

from gcs.result import RunResult
from gcs.server import sequence, takeoff
from gcs.server.checkpoint import Checkpoint, Header, Journal, Restored, restore_flight
from gcs.server.config import GCS_SYSTEM_ID, ServeConfig
from gcs.server.errors import LinkOpenError
from gcs.server.flight import Flight, MissionPlan
from gcs.server.loop import EveryReport, StepLoop, StepObserver, UntilDeadline
from gcs.server.ports import bind_networks, connection_of
from gcs.server.roster import Dropout
from gcs.server.station import Station, StationStats
from protocol import affinity, ardupilot
from protocol.link import Address, BoundSocket, LinkStats, MavlinkLink, open_link
from protocol.signing import SigningStats
from protocol.states import Planner
from protocol.tlog import network_tlog
from scenarios.model import Scenario
from scenarios.truth import draw_motion, target_tracks

_log = logging.getLogger("gcs.server")

OnListening = Callable[[Address], Awaitable[None]]
"""Called once the port is bound, with its real address (port 0 asks the OS for one)."""
OnStation = Callable[[Station, Flight], None]
"""Called once the station and the flight exist, before discovery (the live map reads the
fleet and the roster from them)."""
OnRecords = Callable[["ServeOutcome"], object]
"""Called with the mission so far (`ServeOutcome.complete` False) every `RECORDS_PERIOD_S`
of a checkpointed flight: the partial records."""

RECORDS_PERIOD_S = 2.0
"""A checkpointed lockstep flight writes its partial records this often (wall time) at most."""

SPAWNED_TLOG_FLUSH_S = 0.5
"""A spawned mission's .tlog reaches the operating system this often at most, and whole at
the end (`protocol.tlog.TlogWriter.flush_every_s`): it cannot be resumed, so a crash that
loses its last half second loses nothing a resume would read; every other mission's .tlog
is flushed every datagram (`gcs serve --resume` and `gcs check` read it after a crash)."""


@dataclass(kw_only=True)
class ServeOutcome:
    """A flown mission: the run's record and the ground station's record of the flight."""

    result: RunResult
    """The same record `gcs simulate` returns; `summary()` is the JSON."""
    mission_id: int
    """The mission id announced."""
    dropouts: list[Dropout]
    """Who left the mission, at which step, why."""
    vehicles: dict[int, Address]
    """Address of every system id registered."""
    link_stats: LinkStats
    """Traffic and malformed-input counters of the UDP link."""
    station_stats: StationStats
    """Refused duplicates and refused private messages."""
    setup_s: float
    """Wall time from the open port to the first tick (discovery, announcement, take-off)."""
    mission_s: float
    """Wall time of the steps."""
    late_reports: dict[int, int] = field(default_factory=dict)
    """Real-time mode: UAV -> steps recorded without its report."""
    realtime: bool = False
    """Flown on the wall clock (`--realtime`), not in lockstep."""
    signing_stats: SigningStats | None = None
    """With signing: packets accepted, refused (unsigned, wrong key, replayed) and signed."""
    refused_reports: dict[str, int] = field(default_factory=dict)
    """Report messages refused by `gcs.server.validate`, by reason."""
    resends: int = 0
    """Lockstep: a step's relays and tick sent again to a late vehicle, this many times."""
    recorded_steps: int = 0
    """Steps recorded (steps + 1 when complete)."""
    complete: bool = True
    """Every step is recorded (False: the records of a mission in flight)."""
    resumed_at: list[int] = field(default_factory=list)
    """The steps at which a ground station resumed this mission from its checkpoint."""
    prior_refused: dict[str, int] = field(default_factory=dict)
    """What the ground stations before the resume refused from the network (summed in)."""
    steps_cpus: list[int] | None = None
    """Lockstep with `ServeConfig.lockstep_cpu`: the CPUs the kernel let the ground station run
    the steps on (None: not pinned)."""


async def serve(
    scenario: Scenario,
    planner: Planner,
    seed: int,
    config: ServeConfig,
    *,
    tlog_path: str | Path | None = None,
    observers: Sequence[StepObserver] = (),
    on_listening: OnListening | None = None,
    watchers: Sequence[Callable[[], Coroutine[Any, Any, None]]] = (),
    on_station: OnStation | None = None,
    checkpoint_path: Path | None = None,
    resume: Checkpoint | None = None,
    on_records: OnRecords | None = None,
    spawned: bool = False,
    bound: Sequence[BoundSocket] | None = None,
) -> ServeOutcome:
    """Fly `scenario` with `planner` and `seed` over MAVLink; raises MissionError on abort.

    LinkOpenError when the port cannot be opened: then nothing was written.

    `observers` see every recorded step; `watchers` run beside the mission and
    abort it by raising (they are read after `on_listening`, which may add to
    them). In lockstep with `checkpoint_path`, every step's checkpoint is
    written there before its tick (`gcs.server.checkpoint`), and `on_records`
    gets the mission so far every `RECORDS_PERIOD_S`. With `resume` (that
    journal, read back) the mission continues from its last checkpoint: no
    set-up but discovery and the announcement, the steps from its tick on, the
    .tlog appended to; `scenario`, `planner` and `seed` must be its own.
    `bound`: the sockets of the links, bound already (`gcs.server.ports`, one
    per network), else they are bound here; the caller closes its own when
    this returns or raises (the links closed them already, or never took them).
    """
    plan = MissionPlan.make(
        scenario,
        planner,
        seed,
        first_sysid=config.first_sysid,
        network_size=config.network_size,
        mission_id=config.mission_id if resume is None else resume.header.mission_id,
    )
    expect = scenario.uavs.count if config.expect is None else config.expect
    if expect > scenario.uavs.count:
        raise ValueError(f"expect: {expect} vehicles, but the scenario has {scenario.uavs.count}")
    if resume is not None and config.realtime:
        raise ValueError("resume: lockstep only")
    layout = plan.layout
    flight = Flight(plan, rejoin=config.rejoin)
    # a checkpoint that does not replay is refused before anything is opened
    restored = None if resume is None else restore_flight(resume, flight)
    if restored is not None:
        expect = len(flight.active_sysids())
    links = await _open_links(
        config,
        layout.networks,
        tlog_path,
        append=resume is not None,
        bound=bound,
        tlog_flush_s=SPAWNED_TLOG_FLUSH_S if spawned else 0.0,
    )
    link = links[0]
    journal: Journal | None = None
    try:
        _log_listening(config, link.local_address, plan, expect)
        station = Station(links, config)
        station.listener = flight
        if on_station is not None:
            on_station(station, flight)
        if on_listening is not None:
            await on_listening(link.local_address)
        opened = time.perf_counter()
        times: dict[str, float] = {}
        before_s = 0.0 if restored is None else restored.line.mission_s
        prior = {} if restored is None else dict(restored.line.refused)
        resumed_at = [] if resume is None else [*resume.resumes, resume.last.tick]
        if checkpoint_path is not None and not config.realtime:
            journal = _open_journal(
                checkpoint_path, plan, config, link.local_address, resume, spawned=spawned
            )
        driver = StepLoop(
            station,
            flight,
            UntilDeadline() if config.realtime else EveryReport(),
            observers,
            journal=journal,
            resume=restored,
        )

        def mission_s() -> float:
            done = times.get("done")
            ticking = times.get("ticking", time.perf_counter())
            return before_s + (time.perf_counter() if done is None else done) - ticking

        def signing_stats() -> SigningStats | None:
            if link.signing is None:
                return None
            return _summed(SigningStats, [x.signing.stats for x in links if x.signing is not None])

        # drawn now while the vehicles we forked start up, which takes them longer; else at
        # the end
        truth = _TruthTracks(scenario, seed, now=spawned)

        def so_far(*, final: bool = False) -> ServeOutcome:
            truth_km = truth.of_record(final=final)
            ticking = times.get("ticking", time.perf_counter())
            return ServeOutcome(
                result=flight.log.result(truth_km, mission_s()),
                mission_id=plan.mission_id,
                dropouts=flight.roster.dropouts,
                vehicles={s: station.fleet[s].address for s in station.fleet.sysids},
                link_stats=_summed(LinkStats, [x.stats for x in links]),
                station_stats=station.stats,
                setup_s=ticking - opened,
                mission_s=mission_s(),
                late_reports=dict(driver.late),
                resends=driver.pacer.bundles,
                realtime=config.realtime,
                signing_stats=signing_stats(),
                refused_reports=dict(sorted(flight.check.counts.items())),
                recorded_steps=flight.next_step,
                complete=flight.next_step > scenario.steps,
                resumed_at=resumed_at,
                prior_refused=prior,
                steps_cpus=list(steps_cpus) or None,
            )

        if journal is not None:
            flushed = [-RECORDS_PERIOD_S]  # the first recorded step is written at once

            def facts() -> tuple[dict[str, int], float]:
                refused = refusals(
                    _summed(LinkStats, [x.stats for x in links]),
                    station.stats,
                    signing_stats(),
                    flight.check.counts,
                    prior,
                )
                return refused, mission_s()

            def checkpointed(step: int) -> None:
                now = time.perf_counter()
                if on_records is not None and step > 0 and now - flushed[0] >= RECORDS_PERIOD_S:
                    flushed[0] = now
                    on_records(so_far())

            driver.facts = facts
            driver.on_checkpoint = checkpointed

        steps_cpus: list[int] = []

        def ticking() -> None:
            steps_cpus[:] = _pin_steps(config)
            times["ticking"] = time.perf_counter()

        async def fly() -> None:
            await _fly(station, flight, driver, config, restored, expect, on_ticking=ticking)
            times["done"] = time.perf_counter()

        await station.run(fly, watchers)
        return so_far(final=True)
    finally:
        if journal is not None:
            journal.close()
        for x in links:
            x.close()


def _log_listening(
    config: ServeConfig, local: tuple[str, int], plan: MissionPlan, expect: int
) -> None:
    """The ground station's first line: where it listens, whom it waits for."""
    layout, key = plan.layout, config.signing_key
    _log.info(
        "%s %s:%d%s; waiting up to %g s for %d vehicle(s), system ids %d..%d%s; mission id %d%s",
        "listening on" if config.connect is None else f"dialling {config.connect} from",
        *local,
        "" if layout.networks == 1 else f" (and the {layout.networks - 1} ports after it)",
        config.discovery_timeout_s,
        expect,
        plan.first_sysid,
        layout.sysid_of(min(layout.size, layout.uav_count) - 1),
        "" if layout.networks == 1 else f" in {layout.networks} networks",
        plan.mission_id,
        "" if key is None else f"; signing, key {key.fingerprint}",
    )


def _open_journal(
    path: Path,
    plan: MissionPlan,
    config: ServeConfig,
    local: tuple[str, int],
    resume: Checkpoint | None,
    *,
    spawned: bool,
) -> Journal:
    """The mission's checkpoint journal: a new one with its header, or a resumed one."""
    if resume is not None:
        journal = Journal(path, None, keep_bytes=resume.good_bytes)
        journal.resumed(resume.last.tick)
        return journal
    host, port = local
    key = config.signing_key
    header = Header(
        mission_id=plan.mission_id,
        seed=plan.seed,
        planner=plan.planner,
        scenario=plan.scenario,
        first_sysid=plan.first_sysid,
        network_size=plan.network_size,
        listen=f"udpin:{host}:{port}",
        connect=config.connect,
        spawned=spawned,
        signing=None if key is None else key.fingerprint,
        rejoin=config.rejoin,
    )
    return Journal(path, header, resumable=not spawned)  # a spawned mission's vehicles die with us


class _TruthTracks:
    """The targets' true tracks of a mission, for its plots: drawn once, when first asked for
    (`draw_motion`, the simulator's draw from the seed)."""

    def __init__(self, scenario: Scenario, seed: int, *, now: bool = False) -> None:
        self.scenario = scenario
        self.seed = seed
        self._km: npt.NDArray[np.float64] | None = None
        if now:
            self.drawn()

    def drawn(self) -> npt.NDArray[np.float64]:
        """(steps + 1, T, 2) kilometres."""
        if self._km is None:
            self._km = target_tracks(self.scenario, draw_motion(self.scenario, self.seed))
        return self._km

    def of_record(self, *, final: bool) -> npt.NDArray[np.float64]:
        """The tracks for the final record; none for the partial ones, which have no plot (a
        long mission's tracks take seconds to draw, and would hold the event loop)."""
        return self.drawn() if final else np.zeros((0, len(self.scenario.targets), 2))


def _pin_steps(config: ServeConfig) -> list[int]:
    """Lockstep with `ServeConfig.lockstep_cpu`: this process on that CPU from now on; the
    CPUs the kernel then reports (none: not pinned)."""
    if config.lockstep_cpu is None or config.realtime:
        return []
    try:
        cpus = affinity.pin(frozenset({config.lockstep_cpu}))
    except ValueError as exc:  # the machine's CPUs changed under us (a cpuset, a hot unplug)
        _log.warning("the steps run where the scheduler puts them: %s", exc)
        return []
    _log.info("the steps run on CPU %s", affinity.cpus_text(cpus))
    return sorted(cpus)


async def _fly(
    station: Station,
    flight: Flight,
    driver: StepLoop,
    config: ServeConfig,
    restored: Restored | None,
    expect: int,
    *,
    on_ticking: Callable[[], None],
) -> None:
    """Discovery (or rediscovery), announcement, take-off, `on_ticking`, then the steps."""
    steps = flight.plan.scenario.steps
    if restored is not None:
        await sequence.rediscover(
            station, flight, step=restored.step, timeout_s=config.discovery_timeout_s
        )
    else:
        await sequence.discover(
            station, flight, expect=expect, timeout_s=config.discovery_timeout_s
        )
    await sequence.announce(
        station,
        flight,
        period_s=config.announce_period_s,
        timeout_s=config.setup_timeout_s,
        step=0 if restored is None else restored.step,
    )
    if restored is None:
        await takeoff.take_off(station, flight, timeout_s=config.setup_timeout_s)
    if config.stream_rate_hz is not None:  # after the take-off, which reads the climb
        _request_streams(station, flight.active_sysids(), config.stream_rate_hz)
    on_ticking()
    if restored is not None:
        _log.info(
            "resuming at step %d of %d in lockstep with %d vehicle(s)",
            restored.step,
            steps,
            len(flight.active_sysids()),
        )
    else:
        _log.info(
            "flying %d step(s) %s with %d vehicle(s)",
            steps,
            "on the wall clock" if config.realtime else "in lockstep",
            len(flight.active_sysids()),
        )
    await driver.run()


def refused_counts(outcome: ServeOutcome) -> dict[str, int]:
    """What the ground station refused from the network, by kind; zero counts included (and
    what the ground stations before a resume refused, added).

    Packets of system ids not registered yet (`station.unregistered_packets`) and
    late packets of earlier steps are part of every run and are not in here.
    """
    return refusals(
        outcome.link_stats,
        outcome.station_stats,
        outcome.signing_stats,
        outcome.refused_reports,
        outcome.prior_refused,
    )


def refusals(
    link: LinkStats,
    station: StationStats,
    signing: SigningStats | None,
    reports: Mapping[str, int],
    prior: Mapping[str, int],
) -> dict[str, int]:
    """`refused_counts` from the counters themselves."""
    counts = {
        "malformed_datagrams": link.malformed_datagrams,
        "duplicate_sysid_packets": station.refused_packets,
        "bad_private_messages": station.bad_private,
        "foreign_squadron_entries": station.foreign_entries,
        "unsigned_packets": 0 if signing is None else signing.unsigned_in,
        "bad_signature_packets": 0 if signing is None else signing.bad_signature_in,
        "replayed_packets": 0 if signing is None else signing.replayed_in,
        "stale_stream_packets": 0 if signing is None else signing.stale_stream_in,
    }
    for kind, n in prior.items():
        if not kind.startswith("report_"):  # the report counts are the flight's, restored
            counts[kind] = counts.get(kind, 0) + n
    for reason, n in sorted(reports.items()):
        counts[f"report_{reason}"] = n
    return counts


def _request_streams(station: Station, sysids: list[int], rate_hz: int) -> None:
    """Every vehicle's telemetry at `rate_hz` (REQUEST_DATA_STREAM; no answer comes)."""
    for sysid in sysids:
        station.send_to(sysid, ardupilot.request_data_stream(sysid, rate_hz))
    _log.info(
        "asked %d vehicle(s) for %s",
        len(sysids),
        "heartbeats only" if rate_hz == 0 else f"telemetry at {rate_hz} Hz",
    )


async def _open_links(
    config: ServeConfig,
    networks: int,
    tlog_path: str | Path | None,
    *,
    append: bool = False,
    bound: Sequence[BoundSocket] | None = None,
    tlog_flush_s: float = 0.0,
) -> list[MavlinkLink]:
    """One link per network (`gcs.server.ports`), each with its .tlog (`network_tlog`,
    flushed at most every `tlog_flush_s`): of the sockets `bound` already (the links own
    them from here), else bound now."""
    sockets = list(bound) if bound is not None else await bind_networks(config, networks)
    links: list[MavlinkLink] = []
    try:
        for network, socket in enumerate(sockets):
            connection = connection_of(config, network, sockets[0].local_address[1])
            try:
                links.append(
                    await open_link(
                        socket.spec,
                        source_system=GCS_SYSTEM_ID,
                        source_component=ardupilot.GCS_COMPONENT,
                        tlog_path=network_tlog(tlog_path, network),
                        signing_key=config.signing_key,
                        tlog_append=append,
                        tlog_flush_s=tlog_flush_s,
                        bound=socket,
                    )
                )
            except OSError as exc:  # the .tlog cannot be written
                raise LinkOpenError(connection, exc) from exc
    except BaseException:
        for x in links:
            x.close()
        for socket in sockets[len(links) + 1 :]:  # open_link closed the one it failed on
            socket.close()
        raise
    return links


StatsT = TypeVar("StatsT")


def _summed(kind: type[StatsT], parts: Sequence[StatsT]) -> StatsT:
    """Counters of several links added up, field by field."""
    if len(parts) == 1:
        return parts[0]
    total = kind()
    for f in fields(total):  # type: ignore[arg-type]
        setattr(total, f.name, sum(getattr(p, f.name) for p in parts))
    return total
