"""Type stubs of the HAPF-ACO baseline's compiled map updates (`_aco.pyx` documents each)."""

from collections.abc import Callable
from typing import Any, TypeVar

import numpy as np
import numpy.typing as npt

from vehicles._kernels import IapfParams

_I = npt.NDArray[np.int64]
_F = npt.NDArray[np.float64]
_D = TypeVar("_D")

def tpm_predict(tpm: _F, times: int, diffusion: float) -> None: ...
def count_looks(cells: _I, disc: _I, looks: _I) -> None: ...
def tpm_update(
    tpm: _F,
    detection_looks: _I,
    empty_looks: _I,
    detect_pow: _F,
    miss_pow: _F,
    false_pow: _F,
    reject_pow: _F,
) -> None: ...
def pheromone_update(
    tau: _F,
    searched: npt.NDArray[np.uint8],
    skipped_factor: float,
    relax_skipped: bool,
    tau0: float,
    rho: float,
    xi: float,
    tau_min: float,
) -> None: ...
def pairwise_sum(a: _F) -> float: ...
def tpm_attraction(
    tpm: _F,
    blocked: npt.NDArray[np.uint8],
    cells: _I,
    k_att: float,
    threshold: float,
    range_km: float,
    cell_km_x: float,
    cell_km_y: float,
    distances_km: _F,
    out: _F,
) -> None: ...
def cell_distances(cell_km_x: float, cell_km_y: float, out: _F) -> None: ...
def disc_mass(tpm: _F, cells: _I, disc: _I, out: _F) -> None: ...
def heuristic(mass: _F, move_unit: _F, force: _F, epsilon: float, out: _F) -> None: ...
def candidate_weights(
    tpm: _F,
    pheromone: _F,
    cand_cells: _I,
    cand_headings: _I,
    unit: _F,
    disc: _I,
    force: _F,
    epsilon: float,
    alpha_code: int,
    beta_code: int,
    tau_out: _F,
    eta_out: _F,
    weight_out: _F,
    magnitude_out: _F,
) -> bool: ...
def pair_tiers(pair: _I, infeasible: int, out: _I) -> None: ...
def best_tier(tier: _I, infeasible: int, out: npt.NDArray[np.uint8]) -> None: ...
def transition_probabilities(weight: _F, feasible: npt.NDArray[np.uint8], out: _F) -> None: ...
def select(p: _F, draws: _F, q0: float, out: _I) -> None: ...
def acs_choose(
    weight: _F,
    tier: _I,
    draws: _F,
    q0: float,
    infeasible: int,
    p_out: _F,
    preference_out: _F,
) -> None: ...
def aco_step(
    chain: _I,
    cells: _I,
    headings: _I,
    alive: npt.NDArray[np.uint8],
    goals_km: _F,
    thr_km: _F,
    thr_r: _F,
    arrival_km: float,
    blocked: npt.NDArray[np.uint8],
    viable: npt.NDArray[np.uint8],
    max_turn_steps: int,
    rule: int,
    d_min_km: float,
    cell_km: float,
    reach_km: float,
    occupied: _I,
    tpm: _F,
    pheromone: _F,
    distances_km: _F,
    k_att: float,
    threshold: float,
    range_km: float,
    cell_km_y: float,
    f_trp: _F,
    f_urp: _F,
    unit: _F,
    disc: _I,
    epsilon: float,
    alpha_code: int,
    beta_code: int,
    draws: _F,
    q0: float,
    infeasible: int,
    work_at: _I,
    work_force: _F,
    work_cells: _I,
    work_headings: _I,
    work_pair: _I,
    work_tier: _I,
    work_close: npt.NDArray[np.uint8],
    work_tau: _F,
    work_eta: _F,
    work_weight: _F,
    work_p: _F,
    work_pref: _F,
    out_cells: _I,
    out_headings: _I,
    out_tier: _I,
    out_mag: _F,
    out_state: _I,
) -> None: ...
def count_sensed_looks(
    cells: _I,
    detected: npt.NDArray[np.uint8],
    disc: _I,
    detection_looks: _I,
    empty_looks: _I,
) -> int: ...
def snapshot_maps(
    tpm: _F,
    times: int,
    diffusion: float,
    cells: _I,
    disc: _I,
    detection_looks: _I,
    empty_looks: _I,
    detect_pow: _F,
    miss_pow: _F,
    false_pow: _F,
    reject_pow: _F,
    tau: _F,
    skipped_factor: float,
    relax_skipped: bool,
    tau0: float,
    rho: float,
    xi: float,
    tau_min: float,
) -> None: ...

class AcoWork:
    """Scratch and output arrays of `AcoStep.decide` for n UAVs."""

    trp: _F
    urp: _F
    cells: _I
    headings: _I
    tier: _I
    magnitude: _F
    state: _I
    def __init__(self, n: int) -> None: ...

class AcoStep:
    """The HAPF-ACO kernels of one run with its constants bound once."""

    def __init__(
        self,
        *,
        unit: _F,
        disc: _I,
        distances_km: _F,
        cells_x: int,
        cells_y: int,
        arrival_km: float,
        max_turn_steps: int,
        rule: int,
        d_min_km: float,
        cell_km: float,
        cell_km_y: float,
        reach_km: float,
        k_att: float,
        threshold: float,
        range_km: float,
        epsilon: float,
        alpha_code: int,
        beta_code: int,
        q0: float,
        infeasible: int,
        diffusion: float,
        tau0: float,
        rho: float,
        xi: float,
        tau_min: float,
        look_powers: Callable[[int], tuple[_F, _F, _F, _F]],
        params: IapfParams,
    ) -> None: ...
    def decide(
        self,
        work: AcoWork,
        chain: _I,
        cells: _I,
        headings: _I,
        alive: npt.NDArray[np.bool_],
        goals_km: _F,
        thr_km: _F,
        thr_r: _F,
        blocked: npt.NDArray[np.uint8],
        viable: npt.NDArray[np.uint8],
        occupied: _I,
        tpm: _F,
        pheromone: _F,
        draws: _F,
        step: int,
    ) -> None: ...
    def decide_knowledge(
        self,
        knowledge: Any,
        chain: _I,
        goals_km: _F,
        tpm: _F,
        pheromone: _F,
        draws: _F,
        decided: type[_D],
        mode: int,
    ) -> _D: ...
    def snapshot(
        self,
        tpm: _F,
        times: int,
        cells: _I,
        detected: npt.NDArray[np.uint8],
        pheromone: _F,
        skipped_factor: float,
    ) -> None: ...
    def snapshot_sensed(
        self,
        tpm: _F,
        times: int,
        cells: _I,
        sensed: _I,
        n_new: int,
        pheromone: _F,
        skipped_factor: float,
    ) -> None: ...
