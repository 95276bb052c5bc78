"""Re-admitting a vehicle that was out of the mission: the swarm's knowledge, sent again.

A vehicle out of the mission from step `out` (its link was lost, or the
scenario's outage took it out) missed the relays of the steps since. To fly
step `k` with the others it needs exactly the knowledge they hold, so the
ground station keeps the relays of past steps while such a vehicle may come
back (`RelayHistory`), and sends it, alone, the HLAPF_REJOIN bundle: the
REJOIN (the step it runs again, the cell and heading it was recorded at), then
the relays of steps `out - 1` .. `k - 1`, each followed by the tick that counts
them. The vehicle absorbs them without running those steps and runs step `k`
(docs/lockstep.md, "Rejoin").

Who comes back at step `k` is decided once step `k - 1` is recorded, before
its relays go out (`admit`): those relays show the returning vehicle alive, at
the cell it was recorded at (`alive_again`), so that every vehicle, itself
included, decides step `k` knowing it is there (C_c), as the simulator's
snapshot of `k - 1` does for a UAV whose outage ends at `k`. The result is
`gcs simulate` with that UAV's outage from `out` to `k` in the scenario
(`scenarios.model.Outage`).

The relays are kept as the messages that went out, so that what the vehicle
absorbs is what the others absorbed.
"""

from __future__ import annotations

import logging
from collections.abc import Sequence
from dataclasses import replace
from typing import TYPE_CHECKING

from gcs.mission import StepReport
from gcs.server.relay import Relays
from gcs.server.roster import DropReason, key_name, key_sysid
from protocol.messages import PrivateMessage, Rejoin, SwarmState
from scenarios.failures import OutageSchedule

if TYPE_CHECKING:  # the flight holds a RelayHistory: no import cycle at run time
    from gcs.server.flight import Flight
    from gcs.server.station import Station

_log = logging.getLogger("gcs.server")


class RelayHistory:
    """The relays of the steps a returning vehicle may need."""

    def __init__(self) -> None:
        self._steps: dict[int, Relays] = {}

    def __contains__(self, step: object) -> bool:
        return step in self._steps

    def __getitem__(self, step: int) -> Relays:
        return self._steps[step]

    @property
    def steps(self) -> list[int]:
        """The steps held, in order."""
        return sorted(self._steps)

    def add(self, relays: Relays) -> None:
        """The relays of one step."""
        self._steps[relays.step] = relays

    def forget_before(self, step: int) -> None:
        """Steps before `step` are no longer needed."""
        for s in [s for s in self._steps if s < step]:
            del self._steps[s]

    def bundle(
        self, *, mission_id: int, step: int, out_step: int, last: StepReport, key: int
    ) -> list[PrivateMessage] | None:
        """What vehicle `key`, out since `out_step`, needs to fly `step`; None if a step's
        relays are no longer held.

        `last` is its report as recorded while it was out (its cell and heading).
        """
        wanted = range(out_step - 1, step)
        if any(s not in self._steps for s in wanted):
            return None
        out: list[PrivateMessage] = [
            Rejoin(
                mission_id=mission_id,
                step=step,
                vehicle_id=key_sysid(key),
                out_step=out_step,
                cell_x=last.cell[0],
                cell_y=last.cell[1],
                heading_sector=last.heading,
            )
        ]
        for s in wanted:
            relays = self._steps[s]
            out.extend(relays.messages)
            out.append(relays.next_tick(mission_id))
        return out


def start_outages(flight: Flight, step: int, outages: OutageSchedule) -> None:
    """Before step `step` is ticked: the UAVs the scenario's outages take out at it."""
    for uav in outages.out.get(step, []):
        flight.drop(uav, step, DropReason.LOST, "the scenario's outage (outages:)")


def admit(station: Station, flight: Flight, step: int, outages: OutageSchedule) -> list[int]:
    """Who is in the mission again from `step`; called once step `step - 1` is recorded.

    The UAVs whose outage ends at `step` and those whose link came back
    meanwhile (`Flight.returning`), if they may come back (`Roster.may_return`:
    not failed while out), their link is up, and the relays they missed are
    still held. Each is re-admitted (`Roster.readmit`); `relay_step` then
    sends it what it needs, once the relays of `step - 1` are in the history.
    """
    f = flight
    wanted = sorted(set(outages.back.get(step, [])) | f.returning)
    f.returning.clear()
    admitted = []
    for uav in wanted:
        out = f.roster.dropout(uav)
        key = f.roster.sysid(uav)
        link = station.fleet.get(key)
        if out is None or not f.roster.may_return(uav) or link is None or not link.connected:
            continue
        missing = [s for s in range(out.step - 1, step - 1) if s not in f.history]
        if missing:
            _log.warning(
                "%s is back, but the relays of step %d are no longer held: it stays out",
                key_name(key),
                missing[0],
            )
            continue
        f.roster.readmit(uav, step)
        admitted.append(uav)
        _log.warning(
            "UAV %d (%s) is in the mission again from step %d (out since step %d)",
            uav,
            key_name(key),
            step,
            out.step,
        )
    return admitted


def relay_step(station: Station, flight: Flight, relays: Relays, admitted: Sequence[int]) -> Relays:
    """The relays of a recorded step as they go out, and the bundles of those re-admitted.

    The states of the UAVs `admit` took back for the next step are alive;
    the relays join the history, each re-admitted UAV is sent its HLAPF_REJOIN
    bundle (resent by `resend` until its report is in), and the history keeps
    what a UAV that may still come back needs.
    """
    f = flight
    if admitted:
        relays = replace(relays, states=tuple(_alive_again(s, admitted) for s in relays.states))
    f.history.add(relays)
    step = relays.step + 1
    bundles = {}
    for uav in admitted:
        key = f.roster.sysid(uav)
        came = next(d for d in reversed(f.roster.dropouts) if d.uav == uav and d.back == step)
        bundle = f.history.bundle(
            mission_id=f.plan.mission_id,
            step=step,
            out_step=came.step,
            last=f.last[uav],
            key=key,
        )
        assert bundle is not None, "admit checked that the relays were held"
        bundles[key] = bundle
    for key, bundle in rejoins_first(bundles).items():
        f.rejoin_bundles[key] = bundle
        station.send_bundle([key], bundle)
    needed = [d.step - 1 for d in f.roster.returnable()]
    f.history.forget_before(min(needed, default=relays.step))
    return relays


def rejoins_first(bundles: dict[int, list[PrivateMessage]]) -> dict[int, list[PrivateMessage]]:
    """The HLAPF_REJOIN bundles of one step, each led by the REJOIN of every vehicle
    re-admitted at that step.

    The vehicles of one process (a squadron) take one socket's datagrams in
    order: the last tick of the first bundle would run the step before the
    second bundle's REJOIN came, its UAV still where the process had left it
    and with its old assignment. With every REJOIN first, whichever bundle is
    taken first re-admits them all (a process ignores the REJOIN of a vehicle
    it does not fly, and takes a repeated one as a no-op).
    """
    heads = [bundle[0] for _, bundle in sorted(bundles.items())]
    return {key: [*heads, *bundle[1:]] for key, bundle in bundles.items()}


def _alive_again(state: SwarmState, uavs: Sequence[int]) -> SwarmState:
    """`state` with `uavs` alive (those of them it describes)."""
    mine = [u for u in uavs if u in state.uavs]
    if not mine:
        return state
    alive = list(state.alive)
    for u in mine:
        alive[u - state.first_uav] = True
    return replace(state, alive=tuple(alive))


def resend(
    station: Station, flight: Flight, pending: Sequence[int], messages: Sequence[PrivateMessage]
) -> None:
    """Resend a step's relays and tick to the late `pending`; a returning one gets its
    whole HLAPF_REJOIN bundle again instead (a part of it may have been lost)."""
    bundles = flight.rejoin_bundles
    station.send_bundle([k for k in pending if k not in bundles], messages)
    for key in pending:
        if key in bundles:
            station.send_bundle([key], bundles[key])
