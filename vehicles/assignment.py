"""The onboard side of a cloud-server assignment (CS_flag, Sect. 2.4).

While a UAV holds an assignment it flies eq. (14) towards the sub-area centre.
It lets go when it has arrived (within the arrival radius of the centre) or
when the centre lies inside a known threat; the ground station then starts its
cool-down. The state is reported to the ground station every step. The check
is the compiled `vehicles._kernels.release`.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from scenarios.grid import km_to_cell
from scenarios.model import Scenario
from vehicles import _kernels
from vehicles.knowledge import SwarmKnowledge

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]


def release_goals(knowledge: SwarmKnowledge, chain: IntArray, goals_km: FloatArray) -> IntArray:
    """`AssignmentState` (C,) of UAVs `chain` before they decide; released goals become NaN."""
    state = np.empty(chain.shape[0], dtype=np.int64)
    t_c, t_r = knowledge.threat_arrays()
    _kernels.release(
        chain,
        knowledge.cells,
        knowledge.scenario.area.cell_km_x,
        goals_km,
        t_c,
        t_r,
        knowledge.scenario.arrival_radius_km,
        state,
    )
    return state


def release_check(
    scenario: Scenario,
    positions_km: FloatArray,
    centres_km: FloatArray,
    threat_centres_km: FloatArray,
    threat_radii_km: FloatArray,
) -> IntArray:
    """State (U,) of UAVs at the cell centres `positions_km` holding `centres_km` (NaN: none)."""
    n = positions_km.shape[0]
    state = np.empty(n, dtype=np.int64)
    _kernels.release(
        np.arange(n, dtype=np.int64),
        km_to_cell(scenario.area, positions_km),
        scenario.area.cell_km_x,
        np.array(centres_km, dtype=np.float64).reshape(n, 2),
        np.ascontiguousarray(threat_centres_km, dtype=np.float64).reshape(-1, 2),
        np.ascontiguousarray(threat_radii_km, dtype=np.float64).reshape(-1),
        scenario.arrival_radius_km,
        state,
    )
    return state
