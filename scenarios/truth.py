"""The simulated ground truth: where the targets really are, and the threats.

Only the mock sensor and the metrics read this module's output; a planner that
does is a bug. A target moves at constant speed and reflects at the borders.
Its random speed is drawn once per run; a random heading (Table 1 "Random") is,
with `target_motion.heading_model: random_walk` (the paper scenario's reading,
docs/model.md), drawn afresh each iteration, so the target wanders near where it
was last seen; with `fixed` it is drawn once and the target flies a straight
line. Every draw comes from the target's own stream (`scenarios.seeding`), so a
seed fixes the run and adding a target changes no other target's motion.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from scenarios.model import Scenario
from scenarios.motion import positions_at, reflect
from scenarios.seeding import Stream, rng

FloatArray = npt.NDArray[np.float64]


@dataclass(frozen=True, kw_only=True)
class TargetMotion:
    """The drawn motion of every target of one run."""

    ids: npt.NDArray[np.int64]
    """Target ids, in scenario order."""
    start_km: FloatArray
    """(T, 2) start positions, km."""
    speed_m_s: FloatArray
    """(T,) speeds, m/s (drawn where the scenario says random)."""
    heading_rad: FloatArray
    """(T,) headings at the start, radians counter-clockwise from east (drawn where random)."""
    step_heading_rad: FloatArray | None
    """(T, steps) heading of each iteration's move (move k in column k - 1) under a random
    walk; None when every target flies its start heading in a straight line."""
    values: FloatArray
    """(T,) target values v_i of eq. (1)."""


def draw_motion(scenario: Scenario, seed: int) -> TargetMotion:
    """Draw each target's speed and heading (and, in a random walk, its later headings)."""
    speeds = []
    headings = []
    walks: list[FloatArray | None] = []
    m = scenario.target_motion
    walking = m.heading_model == "random_walk"
    for t in scenario.targets:
        gen = rng(seed, Stream.TARGET, t.id)
        # Always draw both, in this order, so that making one of them known in
        # the scenario does not change the other.
        drawn_speed = gen.uniform(m.random_speed_min_m_s, m.random_speed_max_m_s)
        drawn_heading = gen.uniform(0.0, 2.0 * np.pi)
        speeds.append(t.speed_m_s if t.speed_m_s is not None else drawn_speed)
        heading = t.heading_rad if t.heading_rad is not None else drawn_heading
        headings.append(heading)
        walk = None
        if walking and t.heading_rad is None:
            # Then, in this order: whether each move redraws, and the fresh headings.
            redraw = gen.random(scenario.steps) < m.heading_redraw_probability
            fresh = gen.uniform(0.0, 2.0 * np.pi, scenario.steps)
            redraw[0] = False  # move 1 flies the start heading
            fresh[0] = heading
            last = np.maximum.accumulate(np.where(redraw, np.arange(scenario.steps), 0))
            walk = fresh[last]
        walks.append(walk)
    step_headings = None
    if any(w is not None for w in walks):
        step_headings = np.array(
            [
                np.full(scenario.steps, h) if w is None else w
                for w, h in zip(walks, headings, strict=True)
            ],
            dtype=np.float64,
        ).reshape(len(walks), scenario.steps)
    return TargetMotion(
        ids=np.array([t.id for t in scenario.targets], dtype=np.int64),
        start_km=np.array([t.start_km for t in scenario.targets], dtype=np.float64),
        speed_m_s=np.array(speeds, dtype=np.float64),
        heading_rad=np.array(headings, dtype=np.float64),
        step_heading_rad=step_headings,
        values=np.array([t.value for t in scenario.targets], dtype=np.float64),
    )


def target_tracks(scenario: Scenario, motion: TargetMotion) -> FloatArray:
    """True target positions (steps + 1, T, 2) km for iterations 0..steps.

    A target with one heading flies a straight line (`positions_at`); a random
    walk sums its moves, and the sum is folded into the area like a straight
    line is: reflecting a walk at the borders mirrors its later moves, and a
    mirrored uniform heading is again uniform.
    """
    tracks = positions_at(
        scenario,
        motion.start_km,
        motion.speed_m_s,
        motion.heading_rad,
        np.arange(scenario.steps + 1),
    )
    if motion.step_heading_rad is None:
        return tracks
    walking = np.array(
        [t.heading_rad is None for t in scenario.targets], dtype=bool
    )  # the others keep their straight lines
    h = motion.step_heading_rad[walking]
    step_km = (motion.speed_m_s[walking] * scenario.dt_s / 1000.0)[:, None]
    moves = np.stack([np.cos(h) * step_km, np.sin(h) * step_km], axis=-1)  # (W, steps, 2)
    unfolded = motion.start_km[walking][:, None, :] + np.concatenate(
        [np.zeros((h.shape[0], 1, 2)), np.cumsum(moves, axis=1)], axis=1
    )
    size = np.array([scenario.area.size_km_x, scenario.area.size_km_y])
    tracks[:, walking, :] = reflect(unfolded, size).transpose(1, 0, 2)
    return tracks
