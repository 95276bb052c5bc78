"""The mission in flight: what the ground station knows of it, and how it hears the traffic.

`Flight` is the station's `Listener`. It holds the mission's identity (the
announcement, the priors), the roster, the `MissionLog` and, while a step is
being collected, its `StepCollector`. The phases (`gcs.server.sequence`,
`gcs.server.loop`) drive it; it turns what arrives into their state and
wakes them through `changed`.

Link faults are decided here, because only here is it known which step a
vehicle still owes: a vehicle lost before its report of step k is complete is
out from step k (reported alive=False at its last cell, as the simulator
reports a failed UAV); one lost after it is out from step k+1. A lost vehicle
that comes back (its link up again, from any address) is re-admitted at the
next step with the swarm's knowledge sent again (`gcs.server.rejoin`), unless
rejoins are off (`ServeConfig.rejoin`) or it cannot come back (lost before
its first report, or failed while out): then it stays out, its packets are
ignored, and the log says so once.

One vehicle never aborts the mission on its own: a vehicle that refuses the
scenario leaves it (as refused, with its words), and so does one whose report
`gcs.server.validate` refuses; only when no vehicle is left during the set-up
is the mission aborted (`gcs.server.sequence`). A refusal that names another
mission than ours is not about this one and is ignored.
"""

from __future__ import annotations

import asyncio
import logging
import re
import secrets
from dataclasses import dataclass, replace

from gcs.mission import MissionLog, StepReport
from gcs.server.collect import StepCollector
from gcs.server.rejoin import RelayHistory
from gcs.server.roster import DropReason, Roster, key_name
from gcs.server.validate import ReportCheck
from protocol.geo import GridGeo, scenario_geo
from protocol.messages import MissionStart, PrivateMessage, TargetPrior
from protocol.networks import SwarmLayout
from protocol.peerlog import escape
from protocol.states import AssignmentState, Planner
from scenarios.failures import OutageSchedule
from scenarios.load import scenario_hash
from scenarios.model import Scenario
from scenarios.priors import scenario_priors
from scenarios.schema import START_HEADING, start_cells

_log = logging.getLogger("gcs.server")

MISMATCH_PREFIX = "HLAPF: scenario mismatch"
"""How a vehicle refuses a mission whose scenario differs from its own (docs/lockstep.md)."""
MISMATCH_HINT = (
    "(start the vehicles with the ground station's --scenario, --set, --uavs, --steps and --fail)"
)
"""Said after a vehicle's scenario refusal: what makes the two agree."""

LEFT_PREFIX = "HLAPF: left mission"
"""How a vehicle that gave the mission up (its ground-station failsafe ran out) answers its
announcement (docs/vehicles.md): it flies no more steps of it."""

ANSWER_PREFIX = "HLAPF:"
"""Any other STATUSTEXT starting so, after the announcement, is the vehicle's answer to it."""

_MISSION_IN_TEXT = re.compile(r"\(mission (\d+)\)")
"""How a vehicle's refusal names the mission it refuses (docs/lockstep.md)."""


@dataclass(frozen=True, kw_only=True)
class MissionPlan:
    """Everything that identifies one networked run."""

    scenario: Scenario
    """The mission (hashed into the announcement)."""
    planner: Planner
    """The planner flown."""
    seed: int
    """The run's seed; the vehicles draw their truth from it."""
    mission_id: int
    """Echoed by every message of this run."""
    first_sysid: int
    """System id of UAV 0 (and of every network's first UAV)."""
    network_size: int | None = None
    """UAVs per MAVLink network (None: as many as the system ids allow)."""

    @property
    def layout(self) -> SwarmLayout:
        """Which network and system id each UAV has."""
        return SwarmLayout(
            uav_count=self.scenario.uavs.count,
            first_sysid=self.first_sysid,
            network_size=self.network_size,
        )

    @classmethod
    def make(
        cls,
        scenario: Scenario,
        planner: Planner,
        seed: int,
        *,
        first_sysid: int = 1,
        network_size: int | None = None,
        mission_id: int | None = None,
    ) -> MissionPlan:
        """A plan with a fresh random mission id unless one is given."""
        return cls(
            scenario=scenario,
            planner=planner,
            seed=seed,
            mission_id=secrets.randbits(32) if mission_id is None else mission_id,
            first_sysid=first_sysid,
            network_size=network_size,
        )

    def announcement(self) -> MissionStart:
        """HLAPF_MISSION_START of this run."""
        return MissionStart(
            mission_id=self.mission_id,
            seed=self.seed,
            steps=self.scenario.steps,
            planner=self.planner,
            scenario_hash=bytes.fromhex(scenario_hash(self.scenario)),
            uav_count=self.scenario.uavs.count,
            first_sysid=self.first_sysid,
            network_size=self.layout.size,
        )

    def prior_messages(self, geo: GridGeo) -> tuple[TargetPrior, ...]:
        """HLAPF_TARGET_PRIOR x count, in the order of `scenarios.priors.scenario_priors`."""
        priors = scenario_priors(self.scenario)
        out = []
        for i, p in enumerate(priors):
            lat, lon = geo.km_to_latlon(*p.position_km)  # its known start, double degrees
            out.append(
                TargetPrior(
                    mission_id=self.mission_id,
                    target_id=p.target_id,
                    index=i,
                    count=len(priors),
                    lat_deg=lat,
                    lon_deg=lon,
                    speed_m_s=p.speed_m_s,
                    heading_rad=p.heading_rad,
                    value=p.value,
                )
            )
        return tuple(out)


class Flight:
    """The ground station's side of one mission, fed by the station."""

    def __init__(self, plan: MissionPlan, *, rejoin: bool = True) -> None:
        s = plan.scenario
        self.plan = plan
        self.rejoin = rejoin
        """A lost vehicle that comes back is re-admitted (`gcs.server.rejoin`)."""
        self.returning: set[int] = set()
        """UAVs whose link came back since the last step: re-admitted at the next one."""
        self.history = RelayHistory()
        """The relays of past steps a returning vehicle needs."""
        self.rejoin_bundles: dict[int, list[PrivateMessage]] = {}
        """Vehicle key -> the HLAPF_REJOIN bundle of a vehicle re-admitted at this step."""
        self.outages = OutageSchedule.of(s)
        """The scenario's outages: who is out, and back, from which step."""
        self.geo = scenario_geo(s)
        self.roster = Roster(s.uavs.count, plan.first_sysid, plan.network_size)
        self.log = MissionLog(s, plan.planner, plan.seed)
        self.start = plan.announcement()
        self.priors = plan.prior_messages(self.geo)
        self.changed = asyncio.Event()
        """Set when a report completes, a vehicle answers, or a vehicle drops out."""
        self.check = ReportCheck(s, self.geo)
        """What the station refuses in reports, and the count of it."""
        self.answered: set[int] = set()
        """System ids that answered the announcement."""
        self.collector: StepCollector | None = None
        """The step being collected, if any."""
        self.next_step = 0
        """The first step not yet recorded."""
        self.started = False
        """The mission was announced: from now on a lost vehicle leaves it for good."""
        start_heading = START_HEADING[s.uavs.start_edge]
        self.last: dict[int, StepReport] = {
            u: StepReport(
                uav=u,
                cell=cell,
                heading=start_heading,
                alive=True,
                field_magnitude=0.0,
                assignment_state=AssignmentState.NONE,
                move_tier=-1,
            )
            for u, cell in enumerate(start_cells(s))
        }
        """Each UAV's latest report (its start cell before step 0)."""
        self._told_back: set[int] = set()

    # --- Listener -----------------------------------------------------------------

    def private(self, sysid: int, message: PrivateMessage) -> None:
        """File a report, or take it as the answer to the announcement."""
        uav = self.roster.uav(sysid)
        if uav is None or not self.roster.is_active(uav):
            return
        if getattr(message, "mission_id", None) == self.plan.mission_id:
            refused = self.check.message(message)
            if refused is not None:
                self.faulty(sysid, f"report refused ({refused})")
                return
            self._answer(sysid)
        if self.collector is not None and self.collector.add(sysid, message):
            self.changed.set()

    def statustext(self, sysid: int, severity: int, text: str) -> None:
        """A refusal takes its vehicle out; any other 'HLAPF:' text answers the announcement.

        Only a vehicle still in the mission can refuse it: one that left it is
        told nothing more, so whatever it says cannot concern this mission;
        nor can a refusal that names another mission.
        """
        uav = self.roster.uav(sysid)
        if uav is None or not self.roster.is_active(uav):
            return
        if text.startswith(MISMATCH_PREFIX):
            named = _MISSION_IN_TEXT.search(text)
            if named is not None and int(named.group(1)) != self.plan.mission_id:
                return
            self.faulty(sysid, f"{text[:400]} {MISMATCH_HINT}", reason=DropReason.REFUSED)
        elif text.startswith(LEFT_PREFIX):
            self.faulty(sysid, text[:400], reason=DropReason.REFUSED)
        elif text.startswith(ANSWER_PREFIX):
            self._answer(sysid)

    def lost(self, sysid: int) -> None:
        """A vehicle of the mission went silent: out from the first step it still owes."""
        uav = self.roster.uav(sysid)
        if uav is None or not self.started:  # before the announcement, discovery waits for it
            return
        self.returning.discard(uav)
        self.drop(uav, self._first_owed(sysid), DropReason.LOST)

    def faulty(self, sysid: int, detail: str, *, reason: DropReason = DropReason.REFUSED) -> None:
        """A vehicle of the mission refused it or reported the impossible: out from the
        first step it still owes (step 0 during the set-up), with `detail` as the why."""
        uav = self.roster.uav(sysid)
        if uav is not None:
            self.drop(uav, self._first_owed(sysid), reason, detail)

    def _first_owed(self, sysid: int) -> int:
        """The first step whose report `sysid` has not completed."""
        c = self.collector
        step = self.next_step
        if c is not None and c.step == step and c.complete(sysid):
            step += 1
        return step

    def arrived(self, sysid: int) -> None:
        """A vehicle of the mission heard only after it started stays out (said once), but
        for one that left it as lost and may come back (heard first by a resumed ground
        station): it is back (`back`)."""
        uav = self.roster.uav(sysid)
        if uav is not None and self.started and self.roster.may_return(uav):
            if not self._in_outage(uav):  # a scenario outage ends at its step, not when heard
                self.back(sysid)
            return
        self._stays_out(sysid, "arrived after the mission started")

    def outage_sysids(self) -> list[int]:
        """Keys of the UAVs out by the scenario's outage now (they come back at its end)."""
        return [self.roster.sysid(u) for u in range(self.roster.uav_count) if self._in_outage(u)]

    def _in_outage(self, uav: int) -> bool:
        """UAV `uav` is out by the scenario's outage (`outages:`), not by its link."""
        out = self.roster.dropout(uav)
        return out is not None and uav in self.outages.out.get(out.step, [])

    def back(self, sysid: int) -> None:
        """A vehicle that left the mission as lost speaks again: re-admitted at the next step
        (`gcs.server.rejoin`), or, when it cannot be, it stays out (said once)."""
        uav = self.roster.uav(sysid)
        if uav is not None and self.started and self.rejoin and self.roster.may_return(uav):
            if uav not in self.returning:
                self.returning.add(uav)
                _log.warning("%s is back: re-admitted at the next step", key_name(sysid))
                self.changed.set()
            return
        self._stays_out(sysid, "is back")

    def _stays_out(self, sysid: int, what: str) -> None:
        uav = self.roster.uav(sysid)
        if uav is None or sysid in self._told_back or not self.started:
            return
        out = self.roster.dropout(uav)
        if out is None:
            return
        self._told_back.add(sysid)
        if not self.rejoin:
            why = "rejoins are off (--no-rejoin)"
        elif out.step == 0:
            why = "it left before its first report"
        else:
            why = f"it left as {out.reason.value}, for good"
        _log.warning(
            "%s %s, but left the mission at step %d (%s); it stays out: %s",
            key_name(sysid),
            what,
            out.step,
            out.reason.value,
            why,
        )

    # --- state ----------------------------------------------------------------------

    def drop(self, uav: int, step: int, reason: DropReason, detail: str = "") -> bool:
        """Take UAV `uav` out of the mission from `step`; False if it was out already."""
        out = self.roster.drop(uav, step, reason, detail)
        if out is None:
            return False
        _log.warning(
            "UAV %d (%s) leaves the mission at step %d: %s%s",
            uav,
            key_name(out.sysid),
            step,
            reason.value,
            f" ({escape(detail)})" if detail else "",
        )
        self.changed.set()
        return True

    def active_sysids(self) -> list[int]:
        """System ids of the UAVs still flying the mission."""
        return self.roster.active_keys()

    def is_active_key(self, sysid: int) -> bool:
        """Whether system id (key) `sysid` is a UAV still flying the mission."""
        uav = self.roster.uav(sysid)
        return uav is not None and self.roster.is_active(uav)

    def out_report(self, uav: int) -> StepReport:
        """What is recorded for a UAV out of the mission: not alive, at its last cell."""
        return replace(
            self.last[uav],
            alive=False,
            assignment_state=AssignmentState.NONE,
            targets=(),
            threats=(),
        )

    def _answer(self, sysid: int) -> None:
        if sysid not in self.answered:
            self.answered.add(sysid)
            self.changed.set()
