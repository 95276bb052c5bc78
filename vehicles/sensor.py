"""The mock sensor: what a UAV detects of the ground truth (Sect. 2.1, Fig. 1).

The detection range is a disc of radius R around the UAV. A target is detected
when its true position is within R. A threat is detected when the UAV's disc
touches the threat's disc (distance to its edge <= R; MODEL-NOTES: a
centre-within-R rule would let a UAV fly into threat 3 before seeing it). This
is the only onboard code that reads the truth.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from scenarios.model import Scenario
from scenarios.truth import TrackChunks
from vehicles import _kernels

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]
BoolArray = npt.NDArray[np.bool_]

_NONE_SENSED = np.empty((0, 2), dtype=np.int64)
_NONE_SENSED.setflags(write=False)


@dataclass(slots=True, kw_only=True)
class Sensed:
    """What UAVs `uavs` sensed at one iteration, as (row, index) pairs."""

    targets: IntArray
    """(K, 2) rows: position in `uavs`, index of the target in the scenario's order."""
    threats: IntArray
    """(H, 2) rows: position in `uavs`, index of the threat in the scenario's order."""


class MockSensor:
    """The truth of one run (targets' tracks, threats) and the disc sensor over it."""

    def __init__(self, scenario: Scenario, tracks_km: FloatArray | TrackChunks | None) -> None:
        self.scenario = scenario
        self.tracks_km: FloatArray | TrackChunks = (
            np.zeros((1, 0, 2)) if tracks_km is None else tracks_km
        )
        """(steps + 1, T, 2) true target positions, whole or drawn in chunks as they are read
        (`scenarios.truth.TrackChunks`: a vehicle's); None given: no targets, threats only."""
        ids = [] if tracks_km is None else [t.id for t in scenario.targets]
        self.target_ids = np.array(ids, dtype=np.int64)
        self.threat_ids = np.array([t.id for t in scenario.threats], dtype=np.int64)
        self._threat_km = np.array([t.centre_km for t in scenario.threats], dtype=np.float64)
        self._threat_km = self._threat_km.reshape(-1, 2)
        self._threat_r = np.array([t.radius_km for t in scenario.threats], dtype=np.float64)
        self._sense = _kernels.Sense(
            self._threat_km,
            self._threat_r,
            scenario.area.cell_km_x,
            scenario.sensor_radius_km,
            self.target_ids.shape[0],
        )
        """The disc test, compiled, bound to the threats (its outputs are reused: copied out)."""

    def sense(
        self,
        step: int,
        uavs: IntArray,
        cells: IntArray,
        target_known: BoolArray,
        threat_known: BoolArray,
    ) -> Sensed:
        """Targets within R and threats touching R of each UAV of `uavs` at its cell.

        `target_known` (T,) and `threat_known` (M,) mask what the UAV's knowledge
        already holds (found targets, known threats): those are not reported again.
        """
        sense = self._sense
        nt, nh = sense.sense(
            np.ascontiguousarray(uavs, dtype=np.int64),
            np.ascontiguousarray(cells, dtype=np.int64),
            self.tracks_km[step if self.target_ids.size else 0],
            target_known,
            threat_known,
        )
        out_t, out_h = sense.out_targets, sense.out_threats
        return Sensed(
            targets=out_t[:nt].copy() if nt else _NONE_SENSED,
            threats=out_h[:nh].copy() if nh else _NONE_SENSED,
        )
