"""The IAPF fields, eqs. (5)-(10), against hand-computed values and properties."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from scenarios import load_scenario
from vehicles.fields import Sources, circular_std, field_at, uav_repulsion_magnitude

_PAPER = load_scenario("paper")
SCENARIO = dataclasses.replace(_PAPER, iapf=dataclasses.replace(_PAPER.iapf, l_max_km=26.8))
"""The paper's constants (k_srp 3, k_trp 20, d_max 3, b = c = 1, ...), with L_max = 26.8 km."""
EAST = (1.0, 0.0)
NORTH = (0.0, 1.0)


def attraction(x: float, y: float, target: tuple[float, float] = (0.0, 0.0)) -> np.ndarray:
    src = Sources(
        priors_km=np.array([target]), prior_gains=np.array([10.0]), prior_luc_km=np.array([3.0])
    )
    return np.array(field_at(SCENARIO, (x, y), EAST, src).attraction)


def test_attraction_inside_l_uc_follows_own_motion() -> None:
    # eq. (5), d <= L_uc: k_att along the UAV's own direction, whatever the bearing
    assert np.allclose(attraction(0.0, 2.0), [10.0, 0.0])
    assert np.allclose(attraction(3.0, 0.0), [10.0, 0.0])  # boundary d = L_uc belongs here


def test_attraction_between_l_uc_and_l_max() -> None:
    # eq. (5): k_att L_uc^2 / d^2 towards the target; d = 6 -> 10 * 9 / 36 = 2.5
    assert np.allclose(attraction(6.0, 0.0), [-2.5, 0.0])
    assert np.allclose(attraction(0.0, 26.8), [0.0, -10.0 * 9.0 / 26.8**2])  # d = L_max


def test_attraction_zero_beyond_l_max() -> None:
    assert np.allclose(attraction(26.81, 0.0), [0.0, 0.0])


@given(st.floats(26.81, 500.0), st.floats(0, 2 * math.pi))
def test_attraction_is_zero_beyond_l_max_anywhere(d: float, angle: float) -> None:
    assert np.allclose(attraction(d * math.cos(angle), d * math.sin(angle)), 0.0)


def srp(x: float, decay: float = 1.0) -> np.ndarray:
    src = Sources(srp_km=np.array([[0.0, 0.0]]), srp_decay=np.array([decay]))
    return np.array(field_at(SCENARIO, (x, 0.0), NORTH, src).search_repulsion)


def test_search_repulsion_piecewise() -> None:
    # eq. (8): within L_srp1 along own motion (north here), k_srp e^(-beta t)
    assert np.allclose(srp(2.0), [0.0, 3.0])
    assert np.allclose(srp(2.0, decay=math.exp(-0.9)), [0.0, 3.0 * math.exp(-0.9)])
    # L_srp1 < d <= L_srp2: k_srp L1^2 / d^2 away from the centre; d = 4 -> 3 * 9 / 16
    assert np.allclose(srp(4.0), [3.0 * 9.0 / 16.0, 0.0])
    assert np.allclose(srp(6.0), [3.0 * 9.0 / 36.0, 0.0])
    assert np.allclose(srp(6.01), [0.0, 0.0])


@given(st.floats(3.01, 5.99), st.floats(0.01, 2.0))
def test_search_repulsion_shrinks_with_distance(d: float, delta: float) -> None:
    far = min(d + delta, 6.0)
    assert srp(far)[0] <= srp(d)[0] * (1 + 1e-12)
    assert srp(d)[0] > 0  # pushes away from the centre


def threat(d_centre: float, radius: float = 3.0) -> np.ndarray:
    src = Sources(threats_km=np.array([[0.0, 0.0]]), threat_radii_km=np.array([radius]))
    return np.array(field_at(SCENARIO, (d_centre, 0.0), EAST, src).threat_repulsion)


def test_threat_repulsion_from_the_edge() -> None:
    # eq. (9) with d the distance to the edge: radius 3, centre distance 4 -> d = 1
    assert np.allclose(threat(4.0), [20.0 * (1.0 - 1.0 / 9.0), 0.0])
    assert np.allclose(threat(6.0), [0.0, 0.0])  # d = d_max: 1/9 - 1/9
    assert np.allclose(threat(6.5), [0.0, 0.0])  # beyond d_max
    # radius 6 (threat 3): 1.5 km from the edge
    assert np.allclose(threat(7.5, radius=6.0), [20.0 * (1 / 1.5**2 - 1 / 9.0), 0.0])
    # at the edge the floor keeps it finite
    assert np.isfinite(threat(3.0)).all()
    assert math.isclose(threat(3.0)[0], 20.0 * (100.0 - 1 / 9.0))


@given(st.floats(3.0, 5.99), st.floats(0.001, 3.0))
def test_threat_repulsion_shrinks_with_distance(d: float, delta: float) -> None:
    assert threat(d + delta)[0] <= threat(d)[0] * (1 + 1e-12)
    assert threat(d)[0] >= 0


def test_uav_repulsion_values() -> None:
    # eq. (10) with b = c = 1, d_min = 1: e^2 / (e^2 - e)^2 ~ 0.339 at 2 km
    e = math.e
    assert math.isclose(uav_repulsion_magnitude(2.0, 1, 1, 1, 0.1), e**2 / (e**2 - e) ** 2)
    assert math.isclose(uav_repulsion_magnitude(3.0, 1, 1, 1, 0.1), e**3 / (e**3 - e) ** 2)
    # clamped below d_min + margin
    assert uav_repulsion_magnitude(0.5, 1, 1, 1, 0.1) == uav_repulsion_magnitude(1.1, 1, 1, 1, 0.1)
    f = field_at(SCENARIO, (2.0, 0.0), EAST, Sources(uavs_km=np.array([[0.0, 0.0]])))
    assert np.allclose(f.uav_repulsion, [e**2 / (e**2 - e) ** 2, 0.0])  # away from the UAV
    far = field_at(SCENARIO, (7.0, 0.0), EAST, Sources(uavs_km=np.array([[0.0, 0.0]])))
    assert np.allclose(far.uav_repulsion, 0.0)  # beyond the 6 km range


@given(st.floats(1.1, 10.0), st.floats(0.001, 5.0))
def test_uav_repulsion_shrinks_with_distance(d: float, delta: float) -> None:
    near = uav_repulsion_magnitude(d, 1, 1, 1, 0.1)
    far = uav_repulsion_magnitude(d + delta, 1, 1, 1, 0.1)
    assert far <= near


def test_circular_std() -> None:
    same = np.tile(np.array([1.0, 1.0]), (9, 1))
    assert math.isclose(circular_std(same), 0.0, abs_tol=1e-6)
    opposite = np.array([[1.0, 0.0], [-1.0, 0.0]])
    assert math.isinf(circular_std(opposite))
    spread = np.array([[math.cos(a), math.sin(a)] for a in (-0.2, 0.0, 0.2)])
    r = (1 + 2 * math.cos(0.2)) / 3
    assert math.isclose(circular_std(spread), math.sqrt(-2 * math.log(r)))
    # a zero force has no direction and counts as a zero vector; all zero: infinity
    assert math.isinf(circular_std(np.zeros((9, 2))))


def test_the_total_adds_the_four_fields_in_the_kernels_order() -> None:
    src = Sources(
        priors_km=np.array([[10.0, 0.0]]),
        prior_gains=np.array([10.0]),
        prior_luc_km=np.array([3.0]),
        srp_km=np.array([[-4.0, 0.0]]),
        srp_decay=np.array([0.5]),
        threats_km=np.array([[0.0, 5.0]]),
        threat_radii_km=np.array([3.0]),
        uavs_km=np.array([[0.0, -2.0]]),
    )
    f = field_at(SCENARIO, (0.0, 0.0), EAST, src)
    parts = [f.attraction, f.search_repulsion, f.threat_repulsion, f.uav_repulsion]
    assert all(np.linalg.norm(p) > 0 for p in parts)  # every field acts here
    assert np.allclose(f.total, np.sum(parts, axis=0))
