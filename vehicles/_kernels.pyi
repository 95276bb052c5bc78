"""Type stubs of the compiled onboard kernels (`_kernels.pyx` documents each function)."""

from typing import Any

import numpy as np
import numpy.typing as npt

_I = npt.NDArray[np.int64]
_F = npt.NDArray[np.float64]
_U8 = npt.NDArray[np.uint8]

INFEASIBLE: int
RESOLVE_BUDGET: int

class IapfParams:
    def __init__(self, **values: float | int) -> None: ...
    def as_dict(self) -> dict[str, float | int]: ...

def uav_repulsion_magnitude(
    d_km: float, b: float, c_km: float, d_min_km: float, margin_km: float
) -> float: ...
def field_at(
    x_km: float,
    y_km: float,
    vx: float,
    vy: float,
    prior_km: _F,
    prior_gain: _F,
    prior_luc: _F,
    srp_km: _F,
    srp_decay: _F,
    thr_km: _F,
    thr_r: _F,
    uav_km: _F,
    p: IapfParams,
) -> tuple[tuple[float, float], tuple[float, float], tuple[float, float], tuple[float, float]]: ...
def circular_std(forces: _F) -> float: ...
def repulsion_at(
    chain: _I,
    cells: _I,
    alive: _U8,
    thr_km: _F,
    thr_r: _F,
    p: IapfParams,
    out_trp: _F,
    out_urp: _F,
) -> None: ...
def bucket_index(
    pts_km: _F, bucket_km: float, nbx: int, nby: int, starts: _I, order: _I
) -> None: ...
def candidate_pairs(
    chain: _I,
    cells: _I,
    headings: _I,
    blocked: _U8,
    viable: _U8,
    max_turn_steps: int,
    out_cells: _I,
    out_headings: _I,
    out_pair: _I,
) -> None: ...
def iapf_rank(
    chain: _I,
    cells: _I,
    headings: _I,
    alive: _U8,
    goals_km: _F,
    prior_km: _F,
    prior_gain: _F,
    prior_luc: _F,
    srp_km: _F,
    srp_birth: _F,
    srp_start: _I,
    srp_order: _I,
    thr_km: _F,
    thr_r: _F,
    blocked: _U8,
    viable: _U8,
    step: int,
    p: IapfParams,
    out_cells: _I,
    out_headings: _I,
    out_pair: _I,
    out_pref: _F,
    out_mag: _F,
    out_mode: _I,
) -> None: ...
def release(
    chain: _I,
    cells: _I,
    cell_km: float,
    goals_km: _F,
    thr_km: _F,
    thr_r: _F,
    arrival_km: float,
    out_state: _I,
) -> None: ...

class IapfStep:
    def __init__(
        self,
        cells: _I,
        headings: _I,
        alive: _U8,
        occupied: _I,
        p: IapfParams,
        arrival_km: float,
        rule: int,
        reach_km: float,
    ) -> None: ...
    def step(
        self,
        chain: _I,
        goals_km: _F,
        prior_km: _F,
        prior_gain: _F,
        prior_luc: _F,
        srp: tuple[_F, _F, _I, _I],
        threats: tuple[_F, _F],
        obstacles: tuple[_U8, _U8],
        step: int,
        out_cells: _I,
        out_rows: _I,
        out_mag: _F,
    ) -> None: ...

def viability(blocked: _U8, max_turn_steps: int, out: _U8) -> None:
    """The viability kernel (8, X, Y) into `out` as 0/1: the greatest fixed point."""

def resolve(
    chain: _I,
    cand_cells: _I,
    cand_headings: _I,
    pair: _I,
    pref: _F,
    cells: _I,
    headings: _I,
    alive: _U8,
    rule: int,
    d_min_km: float,
    cell_km: float,
    reach_km: float,
    occupied: _I,
    out_cells: _I,
    out_headings: _I,
    out_tier: _I,
) -> None: ...
def snapshot_close(
    chain: _I,
    cand_cells: _I,
    cells: _I,
    alive: _U8,
    d_min_km: float,
    cell_km: float,
    occupied: _I,
    out_close: _U8,
) -> None: ...
def conflict_components(
    seeds: _I,
    cells: _I,
    alive: _U8,
    reach_km: float,
    cell_km: float,
    bucket_km: float,
    nbx: int,
    nby: int,
    out_label: _I,
) -> None: ...

class Sense:
    out_targets: _I
    out_threats: _I
    def __init__(
        self, thr_km: _F, thr_r: _F, cell_km: float, radius_km: float, n_targets: int
    ) -> None: ...
    def sense(
        self,
        uavs: _I,
        cells: _I,
        targets_km: _F,
        target_known: _U8 | npt.NDArray[np.bool_],
        thr_known: _U8 | npt.NDArray[np.bool_],
    ) -> tuple[int, int]: ...

class Observer:
    def __init__(
        self,
        cells: _I,
        headings: _I,
        alive: _U8,
        goal_cells: _I,
        goals_km: _F,
        block: _F,
        block_count: _I,
        block_alive: _U8,
        cell_km_x: float,
        cell_km_y: float,
        no_goal: int,
    ) -> None: ...
    def observe(self, cells_in: _I, headings_in: _I, alive_in: _U8, goals_in: _I) -> bool: ...

def _params_from(values: dict[str, Any]) -> IapfParams: ...
