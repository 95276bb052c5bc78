"""The potential fields of the improved APF (Sect. 2.2), as the compiled kernel computes them.

The fields are computed in `vehicles._kernels` (one source at a time, in the
kernel that ranks the moves): eq. (5) target attraction `_attraction`, eq. (8)
search repulsion `_search_repulsion` (with e^(-beta t) from each centre's age),
eq. (9) threat repulsion `_threat_repulsion` (d to the threat's edge), eq. (10)
UAV repulsion `_uav_repulsion`, and eq. (15)'s circular standard deviation
`_circular_std`. This module is their Python face, for tests and tools:
`field_at` evaluates the four fields at one point with the same code.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from scenarios.model import Scenario
from vehicles import _kernels
from vehicles.iapf import kernel_params

FloatArray = npt.NDArray[np.float64]
Vector = tuple[float, float]


@dataclass(frozen=True, kw_only=True)
class Sources:
    """Field sources, as the knowledge holds them."""

    priors_km: FloatArray = field(default_factory=lambda: np.zeros((0, 2)))
    """(P, 2) predicted target positions (eq. 5)."""
    prior_gains: FloatArray = field(default_factory=lambda: np.zeros(0))
    """(P,) k_att v_i."""
    prior_luc_km: FloatArray = field(default_factory=lambda: np.zeros(0))
    """(P,) L_uc of each prior."""
    srp_km: FloatArray = field(default_factory=lambda: np.zeros((0, 2)))
    """(S, 2) searched-path centres (eq. 7)."""
    srp_decay: FloatArray = field(default_factory=lambda: np.zeros(0))
    """(S,) e^(-beta t) of each centre."""
    threats_km: FloatArray = field(default_factory=lambda: np.zeros((0, 2)))
    """(M, 2) known threats' centres."""
    threat_radii_km: FloatArray = field(default_factory=lambda: np.zeros(0))
    """(M,) their radii."""
    uavs_km: FloatArray = field(default_factory=lambda: np.zeros((0, 2)))
    """(N, 2) the other live UAVs."""


@dataclass(frozen=True, kw_only=True)
class Fields:
    """The four IAPF fields at one point."""

    attraction: Vector
    """eq. (5), summed over the priors."""
    search_repulsion: Vector
    """eq. (8), summed over the centres."""
    threat_repulsion: Vector
    """eq. (9), summed over the threats."""
    uav_repulsion: Vector
    """eq. (10), summed over the other UAVs."""

    @property
    def total(self) -> Vector:
        """Their sum, in the order the kernel adds them."""
        a, s, t, u = (
            self.attraction,
            self.search_repulsion,
            self.threat_repulsion,
            self.uav_repulsion,
        )
        return (((a[0] + s[0]) + t[0]) + u[0], ((a[1] + s[1]) + t[1]) + u[1])


def field_at(scenario: Scenario, point_km: Vector, motion: Vector, sources: Sources) -> Fields:
    """The IAPF fields at `point_km` for a UAV moving along the unit vector `motion`."""

    def c(a: FloatArray, dims: int) -> FloatArray:
        return np.ascontiguousarray(a, dtype=np.float64).reshape((-1, 2) if dims == 2 else (-1,))

    att, srp, trp, urp = _kernels.field_at(
        point_km[0],
        point_km[1],
        motion[0],
        motion[1],
        c(sources.priors_km, 2),
        c(sources.prior_gains, 1),
        c(sources.prior_luc_km, 1),
        c(sources.srp_km, 2),
        c(sources.srp_decay, 1),
        c(sources.threats_km, 2),
        c(sources.threat_radii_km, 1),
        c(sources.uavs_km, 2),
        kernel_params(scenario),
    )
    return Fields(attraction=att, search_repulsion=srp, threat_repulsion=trp, uav_repulsion=urp)


def circular_std(forces: FloatArray) -> float:
    """std(F_i) of eq. (15) over forces (P, 2): sqrt(-2 ln R), infinity when all are zero."""
    return float(_kernels.circular_std(np.ascontiguousarray(forces, dtype=np.float64)))


def uav_repulsion_magnitude(
    d_km: float, b: float, c_km: float, d_min_km: float, margin_km: float
) -> float:
    """eq. (10): b e^(d/c) / (c (e^(d/c) - e^(d_min/c))^2), with d clamped to d_min + margin."""
    return float(_kernels.uav_repulsion_magnitude(d_km, b, c_km, d_min_km, margin_km))
