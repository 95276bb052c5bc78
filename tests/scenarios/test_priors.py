"""The priors' predictions (`scenarios.priors.PriorTrack`)."""

from __future__ import annotations

import numpy as np
import pytest

from scenarios import load_scenario
from scenarios.motion import positions_at
from scenarios.priors import PRIOR_CHUNK_STEPS, PriorTrack, scenario_priors


@pytest.mark.parametrize("overrides", [(), ("iapf.l_uc_mode=uncertainty",)])
def test_the_predictions_in_chunks_are_the_whole_missions_bit_for_bit(
    overrides: tuple[str, ...],
) -> None:
    """`PriorTrack` computes its predictions a chunk of steps at a time, in any order of
    asking: each the float of the whole mission's arrays at once."""
    scenario = load_scenario("paper", overrides=overrides, steps=5000)
    priors = scenario_priors(scenario)
    track = PriorTrack(scenario, priors)
    pos = np.array([p.position_km for p in priors], dtype=np.float64)
    reckoned = np.array([p.speed_m_s is not None and p.heading_rad is not None for p in priors])
    speed = np.array([p.speed_m_s or 0.0 for p in priors])
    heading = np.array([p.heading_rad or 0.0 for p in priors])
    everything = np.arange(scenario.steps + 1)
    moved = positions_at(scenario, pos, speed, heading, everything)
    whole = np.where(reckoned[None, :, None], moved, pos[None, :, :])
    luc_whole = scenario.l_uc_km + track._spread_km_per_step[None, :] * everything[:, None]
    order = [*range(0, 5001, 7), 4999, 3, 2048, 2047, 5000, 0]
    for step in order:
        assert track.predicted_km(step).tobytes() == whole[step].tobytes(), step
        assert track.l_uc_km(step).tobytes() == luc_whole[step].astype(np.float64).tobytes()
    assert len(track._luc) <= PRIOR_CHUNK_STEPS  # never the whole mission at once
