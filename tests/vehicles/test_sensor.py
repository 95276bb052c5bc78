"""The mock sensor (Sect. 2.1) against its rule written out in numpy, with the known flags
changed between calls the way the simulator changes them (in place)."""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from scenarios import load_scenario
from scenarios.truth import draw_motion, target_tracks
from vehicles.sensor import MockSensor

SCENARIO = load_scenario("paper")


def _expected(
    uavs: npt.NDArray[np.int64],
    cells: npt.NDArray[np.int64],
    targets_km: npt.NDArray[np.float64],
    target_known: npt.NDArray[np.bool_],
    threat_known: npt.NDArray[np.bool_],
) -> tuple[list[tuple[int, int]], list[tuple[int, int]]]:
    """Targets within R of the UAV's cell centre; threats whose disc its disc touches."""
    s = SCENARIO
    r = s.sensor_radius_km
    centres = np.array([t.centre_km for t in s.threats]).reshape(-1, 2)
    radii = np.array([t.radius_km for t in s.threats])
    found, touched = [], []
    for row, u in enumerate(uavs):
        at = (cells[u] + 0.5) * s.area.cell_km_x
        for i in np.flatnonzero(np.hypot(*(targets_km - at).T) <= r):
            if not target_known[i]:
                found.append((row, int(i)))
        for i in np.flatnonzero(np.hypot(*(centres - at).T) - radii <= r):
            if not threat_known[i]:
                touched.append((row, int(i)))
    return found, touched


def test_sense_matches_the_disc_rule_as_the_flags_change_in_place() -> None:
    tracks = target_tracks(SCENARIO, draw_motion(SCENARIO, 4))
    sensor = MockSensor(SCENARIO, tracks)
    gen = np.random.default_rng(1)
    n_targets, n_threats = tracks.shape[1], len(SCENARIO.threats)
    target_known = np.zeros(n_targets, dtype=bool)
    threat_known = np.zeros(n_threats, dtype=bool)
    seen = 0
    for step in range(0, SCENARIO.steps + 1, 5):
        cells = gen.integers(0, SCENARIO.area.cells_x, size=(40, 2))
        # UAVs beside a target and beside a threat, so that each call senses some
        cells[0] = (tracks[step, step % n_targets] / SCENARIO.area.cell_km_x).astype(np.int64)
        threat = SCENARIO.threats[step % n_threats]
        cells[1] = (np.array(threat.centre_km) / SCENARIO.area.cell_km_x).astype(np.int64)
        uavs = np.sort(gen.choice(40, size=30, replace=False))
        uavs[:2] = (0, 1)
        uavs.sort()
        got = sensor.sense(step, uavs, cells, target_known, threat_known)
        want = _expected(uavs, cells, tracks[step], target_known, threat_known)
        assert [tuple(p) for p in got.targets.tolist()] == want[0]
        assert [tuple(p) for p in got.threats.tolist()] == want[1]
        seen += len(want[0]) + len(want[1])
        # what was sensed becomes known, in the same arrays (World does this)
        target_known[got.targets[:, 1]] = True
        threat_known[got.threats[:, 1]] = True
        if step % 50 == 0:
            target_known[:] = False  # and forgotten, to see the flags read afresh
            threat_known[:] = False
    assert seen > 20


def test_sense_reads_flags_of_any_layout() -> None:
    tracks = target_tracks(SCENARIO, draw_motion(SCENARIO, 2))
    sensor = MockSensor(SCENARIO, tracks)
    n = tracks.shape[1]
    cells = (tracks[0] / SCENARIO.area.cell_km_x).astype(np.int64)  # each UAV on a target
    uavs = np.arange(n, dtype=np.int64)
    threat_known = np.ones(len(SCENARIO.threats), dtype=bool)
    wide = np.zeros((n, 2), dtype=bool)
    strided = wide[:, 0]  # not contiguous: copied each call, never kept
    every = sensor.sense(0, uavs, cells, strided, threat_known)
    assert sorted({int(t) for t in every.targets[:, 1]}) == list(range(n))
    wide[::2, 0] = True
    half = sensor.sense(0, uavs, cells, strided, threat_known)
    assert sorted({int(t) for t in half.targets[:, 1]}) == list(range(1, n, 2))
    contiguous = np.ascontiguousarray(wide[:, 0])  # another array: read afresh
    again = sensor.sense(0, uavs, cells, contiguous, threat_known)
    assert again.targets.tolist() == half.targets.tolist() and again.threats.shape == (0, 2)
