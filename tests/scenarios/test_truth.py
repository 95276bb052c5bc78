"""Ground truth: target motion per Table 1, reflection, seed streams."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from scenarios import Scenario, load_scenario
from scenarios.motion import reflect
from scenarios.truth import TRUTH_CHUNK_STEPS, TrackChunks, draw_motion, target_tracks


def test_fixed_targets_follow_table_1(paper: Scenario) -> None:
    m = draw_motion(paper, 3)
    tracks = target_tracks(paper, m)
    assert tracks.shape == (251, 20, 2)
    # targets 13-16 are static
    assert np.allclose(tracks[:, 12:16], tracks[0, 12:16])
    # target 9: 10 m/s, heading 1 rad, 10 s steps -> 0.1 km per iteration
    step = tracks[1, 8] - tracks[0, 8]
    assert np.allclose(step, 0.1 * np.array([np.cos(1.0), np.sin(1.0)]))
    # known speeds stay, random speeds are within the documented range
    assert m.speed_m_s[4] == 30 and m.speed_m_s[7] == 50
    random_speeds = m.speed_m_s[[0, 1, 2, 3, 16, 17, 18, 19]]
    assert ((random_speeds >= 10) & (random_speeds <= 50)).all()


def test_targets_stay_in_the_area(paper: Scenario) -> None:
    for seed in range(5):
        tr = target_tracks(paper, draw_motion(paper, seed))
        assert (tr >= 0).all() and (tr <= 100).all()


@given(st.floats(-1000, 1000), st.floats(0.5, 200))
def test_reflect_folds_into_the_interval(x: float, size: float) -> None:
    y = float(reflect(np.array([x]), np.array([size]))[0])
    assert -1e-9 <= y <= size + 1e-9
    if 0 <= x <= size:
        assert abs(y - x) < 1e-9


def test_reflection_reverses_the_velocity() -> None:
    y = reflect(np.array([98.0, 100.0, 102.0]), np.array([100.0]))
    assert np.allclose(y, [98.0, 100.0, 98.0])


def test_adding_uavs_never_changes_the_targets(paper: Scenario) -> None:
    more = load_scenario("paper", uavs=20)
    a = draw_motion(paper, 11)
    b = draw_motion(more, 11)
    assert np.array_equal(a.speed_m_s, b.speed_m_s)
    assert np.array_equal(a.heading_rad, b.heading_rad)


def test_each_target_has_its_own_stream(paper: Scenario) -> None:
    # Making target 1's speed known must not change target 2's draws.
    changed = load_scenario("paper", overrides=["targets[0].speed_m_s=12"])
    a, b = draw_motion(paper, 5), draw_motion(changed, 5)
    assert a.speed_m_s[0] != b.speed_m_s[0]
    assert np.array_equal(a.speed_m_s[1:], b.speed_m_s[1:])
    assert np.array_equal(a.heading_rad, b.heading_rad)
    assert not np.array_equal(draw_motion(paper, 6).heading_rad, a.heading_rad)


@pytest.mark.parametrize(
    ("overrides", "steps", "chunk"),
    [
        ((), None, 7),  # the paper's random walk, 250 steps in chunks of 7
        ((), None, 1),
        ((), None, TRUTH_CHUNK_STEPS),  # one chunk
        (("target_motion.heading_model=fixed",), None, 33),  # straight lines
        ((), 5000, TRUTH_CHUNK_STEPS),  # several chunks of the default size
    ],
)
def test_the_truth_in_chunks_is_the_whole_truth_bit_for_bit(
    overrides: tuple[str, ...], steps: int | None, chunk: int
) -> None:
    """`TrackChunks` draws and sums a chunk at a time: every iteration, every target, the
    same float as `target_tracks` (each chunk's sum continuing from the last one's)."""
    scenario = load_scenario("paper", overrides=overrides, steps=steps)
    whole = target_tracks(scenario, draw_motion(scenario, 17))
    chunks = TrackChunks(scenario, 17, chunk=chunk)
    assert chunks.shape == whole.shape
    read = np.array([chunks[k] for k in range(whole.shape[0])])
    assert read.tobytes() == whole.tobytes()
    # going back draws again from the start; [k, t] reads one target
    k = whole.shape[0] // 3
    assert chunks[k].tobytes() == whole[k].tobytes()
    assert chunks[k, 2].tobytes() == whole[k, 2].tobytes()
    with pytest.raises(IndexError, match="outside"):
        chunks[whole.shape[0]]


def test_a_chunk_of_a_long_mission_is_drawn_without_the_whole_truth() -> None:
    """100,000 steps: the first iteration is there at once, and only a chunk is held."""
    scenario = load_scenario("paper", steps=100_000)
    chunks = TrackChunks(scenario, 3)
    first = chunks[0]
    assert first.shape == (len(scenario.targets), 2)
    assert chunks._rows.shape[0] == TRUTH_CHUNK_STEPS
    last = chunks[100_000]
    assert last.shape == first.shape and chunks._rows.shape[0] < TRUTH_CHUNK_STEPS
