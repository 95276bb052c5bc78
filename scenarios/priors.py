"""Target priors: what the swarm knows of a target before the mission (Sect. 3.1).

The ground station sends these to the vehicles; planners only ever see these,
never the truth.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np
import numpy.typing as npt

from scenarios.grid import quantize_km
from scenarios.model import Scenario
from scenarios.motion import positions_at


@dataclass(frozen=True, kw_only=True)
class TargetPrior:
    """Prior information on one target."""

    target_id: int
    """Target label."""
    position_km: tuple[float, float]
    """Last known position (x east, y north), km."""
    speed_m_s: float | None
    """Known speed, m/s, or None."""
    heading_rad: float | None
    """Known heading, radians counter-clockwise from east, or None."""
    value: float
    """Target value v_i."""


def scenario_priors(scenario: Scenario) -> tuple[TargetPrior, ...]:
    """The priors of every target with prior information, in scenario order."""
    return tuple(
        TargetPrior(
            target_id=t.id,
            position_km=(quantize_km(t.start_km[0]), quantize_km(t.start_km[1])),
            speed_m_s=t.speed_m_s if "speed" in t.known else None,
            heading_rad=t.heading_rad if "heading" in t.known else None,
            value=t.value,
        )
        for t in scenario.targets
        if t.has_prior
    )


PRIOR_CHUNK_STEPS = 2048
"""Iterations of the priors' predictions `PriorTrack` computes at a time."""


class PriorTrack:
    """Where the priors put their targets over time, vectorised over priors.

    Shared by the onboard planner (attraction, eq. 5) and the cloud server
    (CS_ACT): both must agree on when a prior has been used up.
    """

    def __init__(self, scenario: Scenario, priors: tuple[TargetPrior, ...]) -> None:
        self.scenario = scenario
        self.priors = priors
        self.ids = np.array([p.target_id for p in priors], dtype=np.int64)
        self._pos = np.array([p.position_km for p in priors], dtype=np.float64).reshape(-1, 2)
        self._reckoned = np.array(
            [p.speed_m_s is not None and p.heading_rad is not None for p in priors], dtype=bool
        )
        self._any_reckoned = bool(self._reckoned.any())
        self._speed = np.array([p.speed_m_s or 0.0 for p in priors], dtype=np.float64)
        self._heading = np.array([p.heading_rad or 0.0 for p in priors], dtype=np.float64)
        spread = np.zeros(len(priors))
        if scenario.iapf.l_uc_mode == "uncertainty":
            fastest = scenario.target_motion.random_speed_max_m_s
            spread = np.array(
                [
                    0.0 if r else (p.speed_m_s if p.speed_m_s is not None else fastest)
                    for p, r in zip(priors, self._reckoned, strict=True)
                ]
            )
        self._spread_km_per_step = spread * scenario.dt_s / 1000.0
        self._first = -1
        """The first iteration of the chunk held (-1: none yet)."""
        self._track = np.zeros((0, len(priors), 2))
        self._luc = np.zeros((0, len(priors)))

    def _chunk_of(self, step: int) -> int:
        """The chunk holding `step` (computed now if it is not the one held): its row of
        `step`. Every iteration's prediction is elementwise in the iteration, so a chunk's
        rows are the whole mission's, computed `PRIOR_CHUNK_STEPS` at a time: a mission of
        100,000 steps held every vehicle (and the ground station) for over half a second
        at its start when they were computed at once."""
        if not self._first <= step < self._first + len(self._luc):
            first = step - step % PRIOR_CHUNK_STEPS
            self._track, self._luc = _prior_chunk(self.scenario, self.priors, first)
            self._first = first
        return step - self._first

    def predicted_km(self, step: int) -> npt.NDArray[np.float64]:
        """(P, 2) predicted positions at `step`.

        MODEL-NOTES: a prior with known speed and heading (targets 9-12) is
        dead-reckoned along its course, reflecting at the borders; the others
        (targets 1-8) stay at their last known position.
        """
        if not self._any_reckoned:
            return self._pos
        if 0 <= step <= self.scenario.steps:
            row = self._chunk_of(step)  # first: it may replace the chunk
            at_step: npt.NDArray[np.float64] = self._track[row]
            return at_step
        moved = positions_at(self.scenario, self._pos, self._speed, self._heading, [step])[0]
        return np.where(self._reckoned[:, None], moved, self._pos)

    def l_uc_km(self, step: int) -> npt.NDArray[np.float64]:
        """(P,) L_uc of eq. (5) at `step` (grows only with `iapf.l_uc_mode: uncertainty`)."""
        if 0 <= step <= self.scenario.steps:
            row = self._chunk_of(step)
            l_uc: npt.NDArray[np.float64] = self._luc[row]
            return l_uc
        return self.scenario.l_uc_km + self._spread_km_per_step * step

    def searched(self, step: int, uavs_km: npt.NDArray[np.float64]) -> npt.NDArray[np.bool_]:
        """(P,) True where some UAV's detection disc holds the predicted position.

        With `iapf.prior_expiry: searched` such a prior is used up: the target
        was not where the prior said, so the prior stops attracting and counts
        as spent for CS_ACT (Sect. 2.3.5, "make full use of the prior information").
        """
        if uavs_km.shape[0] == 0 or self.ids.size == 0:
            return np.zeros(self.ids.size, dtype=bool)
        p = self.predicted_km(step)
        d2 = ((p[:, None, :] - uavs_km[None, :, :]) ** 2).sum(axis=-1)
        r = self.scenario.sensor_radius_km
        seen: npt.NDArray[np.bool_] = (d2 <= r * r + 1e-9).any(axis=1)
        return seen


@lru_cache(maxsize=16)
def _prior_chunk(
    scenario: Scenario, priors: tuple[TargetPrior, ...], first: int
) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
    """`PriorTrack`'s predictions and L_uc of iterations `first` .. `first` +
    `PRIOR_CHUNK_STEPS` - 1 (read-only). They depend on the scenario and its priors only,
    not on the run's seed, so the runs of an experiment share them."""
    track = PriorTrack(scenario, priors)
    steps = np.arange(first, min(first + PRIOR_CHUNK_STEPS, scenario.steps + 1))
    positions = track._pos[None, :, :]
    if track._any_reckoned:
        moved = positions_at(scenario, track._pos, track._speed, track._heading, steps)
        positions = np.where(track._reckoned[None, :, None], moved, track._pos[None, :, :])
    luc = scenario.l_uc_km + track._spread_km_per_step[None, :] * steps.astype(np.float64)[:, None]
    positions.setflags(write=False)
    luc.setflags(write=False)
    return positions, luc
