"""The two maps of the HAPF-ACO baseline: target probability (TPM) and pheromone.

HAPF-ACO as described in the HL-APF paper (Sect. 1, 2.2.2, 3.2, ref. [24]),
reconstructed in standard forms (docs/hapf-aco.md, which labels the rules
(R1)-(R8); (R1)-(R4) are computed here). Both maps are float
arrays of shape (cells_x, cells_y) indexed by cell `(ix, iy)`, like every grid
of the project. Every function here is pure: it returns a new array and reads
nothing but its arguments, so the planner (`vehicles.aco`) and the tests share
one implementation. The loops are compiled (`vehicles._aco`, one pass over the
grid each instead of a dozen whole-grid numpy operations); the arithmetic and
its order are the ones written here.

A TPM cell holds the probability that some target occupies it. The map is not
normalised (the prior disc of one target holds about 29 x 0.5 = 14.5); it is a
belief surface. Its total mass behaves as follows:

- the predict step (`tpm_predict`) conserves it exactly;
- a look without detection (`tpm_update`) never raises a cell and lowers every
  cell strictly inside (0, 1), so it lowers the total;
- a look with a detection never lowers a cell, so it raises the total;
- cells outside every sensor disc are unchanged; every cell stays in [0, 1].
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np
import numpy.typing as npt

from scenarios.grid import disc_offsets, stamp_discs
from scenarios.model import Area
from vehicles import _aco

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]
BoolArray = npt.NDArray[np.bool_]


def initial_tpm(
    area: Area,
    prior_cells: IntArray,
    radius_km: float,
    prior_mass: float,
    background: float,
) -> FloatArray:
    """(R1) The TPM at iteration 0: `prior_mass` within R of each prior, `background` elsewhere.

    `prior_cells` (P, 2) are the cells of the priors' last known positions:
    the planner passes `knowledge.priors`, never the truth.
    """
    tpm = np.full((area.cells_x, area.cells_y), background, dtype=np.float64)
    stamp_discs(tpm, area, prior_cells, radius_km, prior_mass)
    return tpm


def tpm_predict(tpm: FloatArray, diffusion: float, *, times: int = 1) -> FloatArray:
    """(R2) TPM predict step (`times` of them): a Markov (diffusion) kernel for the targets'
    motion.

    Each cell keeps 1 - diffusion of its probability and sends diffusion / 8
    to each of its 8 neighbours; a share that would leave the area stays in
    the cell (the targets reflect at the borders), so the kernel is doubly
    stochastic: the total is conserved and every new value is a convex
    combination of old ones, hence stays in [0, 1]. Per cell, with B the sum
    over its 3 x 3 block (the cell, the one before, the one after, along x
    then y) and o the block's cells outside the grid:
    ((1 - diffusion) + (diffusion / 8) o) p + (diffusion / 8) (B - p).
    """
    out = np.array(tpm, dtype=np.float64, order="C", copy=True)
    _aco.tpm_predict(out, times, diffusion)  # (R2)
    return out


def disc_looks(area: Area, cells: IntArray, radius_km: float) -> IntArray:
    """(cells_x, cells_y) how many of the discs of radius R around `cells` (D, 2) cover each cell.

    A disc is the set of cells whose centre lies within R of the disc's cell
    centre (`scenarios.grid.disc_offsets`), the same discs the metrics and
    the sensor use; parts outside the area are dropped.
    """
    looks = np.zeros((area.cells_x, area.cells_y), dtype=np.int64)
    c = np.ascontiguousarray(cells, dtype=np.int64).reshape(-1, 2)
    _aco.count_looks(c, disc_offsets(area, radius_km), looks)
    return looks


def tpm_update(
    tpm: FloatArray,
    detection_looks: IntArray,
    empty_looks: IntArray,
    p_detect: float,
    p_false: float,
) -> FloatArray:
    """(R3) Bayesian TPM update for independent sensor looks (P_D, P_F).

    `detection_looks` and `empty_looks` (cells_x, cells_y) count, per cell,
    the sensor discs covering it that reported a target and that reported
    none. One look gives the textbook forms

        detection:    p' = P_D p / ((P_D - P_F) p + P_F)
        no detection: p' = (1 - P_D) p / (1 - P_F + (P_F - P_D) p)

    and n_d detections and n_e empty looks (independent given occupancy)
    multiply the likelihoods: L1 = P_D^n_d (1 - P_D)^n_e for an occupied
    cell, L0 = P_F^n_d (1 - P_F)^n_e for an empty one, p' = L1 p / (L1 p +
    L0 (1 - p)). The looks commute, so their order does not matter; with no
    look (n_d = n_e = 0) the cell is unchanged. A 0/0 (a certain cell
    contradicted by a perfect sensor) keeps the old value. The result is
    clipped to [0, 1] against rounding.
    """
    out = np.array(tpm, dtype=np.float64, order="C", copy=True)
    det = np.ascontiguousarray(detection_looks, dtype=np.int64)
    empty = np.ascontiguousarray(empty_looks, dtype=np.int64)
    top = int(max(det.max(initial=0), empty.max(initial=0))) + 1
    # (R3): L1 = P_D^n_d (1 - P_D)^n_e, L0 = P_F^n_d (1 - P_F)^n_e
    _aco.tpm_update(out, det, empty, *look_powers(p_detect, p_false, top))
    return out


@lru_cache(maxsize=64)
def look_powers(
    p_detect: float, p_false: float, top: int
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """The powers 0 .. top - 1 of P_D, 1 - P_D, P_F and 1 - P_F (read-only; cached).

    (R3) raises them to the look counts of a cell: small integer powers by
    table lookup are much cheaper than a float power per cell.
    """
    powers = np.arange(top)
    bases = (p_detect, 1.0 - p_detect, p_false, 1.0 - p_false)
    detect, miss, false, reject = (np.asarray(b**powers, dtype=np.float64) for b in bases)
    for table in (detect, miss, false, reject):
        table.flags.writeable = False
    return detect, miss, false, reject


def pheromone_update(
    tau: FloatArray,
    searched: BoolArray,
    tau0: float,
    rho: float,
    xi: float,
    tau_min: float,
    *,
    skipped: int | None = None,
) -> FloatArray:
    """(R4) One iteration of the pheromone map over the whole area.

    Every cell relaxes towards the rest level, tau <- (1 - rho) tau + rho tau_0
    (so a searched cell is attractive again after ~1/rho iterations, for
    moving targets); then each cell inside a live UAV's sensor disc
    (`searched`) is reduced once, tau <- max((1 - xi) tau, tau_min), so that
    UAVs prefer unsearched cells (the HL-APF paper, Sect. 2.2.2, of ref. [24]).
    With `skipped`, the iterations before it without a snapshot relax first:
    tau <- tau_0 + (1 - rho)^skipped (tau - tau_0).
    """
    out = np.array(tau, dtype=np.float64, order="C", copy=True)
    mask = np.ascontiguousarray(searched, dtype=np.bool_).view(np.uint8)
    factor = 1.0 if skipped is None else (1.0 - rho) ** skipped
    _aco.pheromone_update(out, mask, factor, skipped is not None, tau0, rho, xi, tau_min)  # (R4)
    return out
