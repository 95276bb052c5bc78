"""Type stubs of the horizon planner's compiled search (`_horizon.pyx` documents each function)."""

import numpy as np
import numpy.typing as npt

_I = npt.NDArray[np.int64]
_F = npt.NDArray[np.float64]
_U8 = npt.NDArray[np.uint8]

def horizon_scores(
    chain: _I,
    cells: _I,
    headings: _I,
    alive: _U8,
    value: _F,
    blocked: _U8,
    viable: _U8,
    disc: _I,
    depth: int,
    gamma: float,
    max_turn_steps: int,
    goals_km: _F,
    goal_gain: float,
    cell_km: float,
    claim_steps: int,
    claim_factor: float,
    claim_reach_km: float,
    mark: _I,
    claimed: _U8,
    out_score: _F,
) -> None: ...
def diffuse(src: _F, dst: _F, share: float) -> None: ...
