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

from scenarios.model import Scenario, TargetSpec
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


def _draw_start(
    scenario: Scenario, target: TargetSpec, gen: np.random.Generator
) -> tuple[float, float]:
    """A target's speed and start heading: its stream's first two draws."""
    m = scenario.target_motion
    # Always draw both, in this order, so that making one of them known in
    # the scenario does not change the other.
    drawn_speed = gen.uniform(m.random_speed_min_m_s, m.random_speed_max_m_s)
    drawn_heading = gen.uniform(0.0, 2.0 * np.pi)
    speed = target.speed_m_s if target.speed_m_s is not None else drawn_speed
    heading = target.heading_rad if target.heading_rad is not None else drawn_heading
    return float(speed), float(heading)


def _walks(scenario: Scenario, target: TargetSpec) -> bool:
    """Whether `target` wanders (a random walk of headings) rather than flying straight."""
    return scenario.target_motion.heading_model == "random_walk" and target.heading_rad is None


def draw_motion(scenario: Scenario, seed: int) -> TargetMotion:
    """Draw each target's speed and heading (and, in a random walk, its later headings)."""
    speeds = []
    headings = []
    walks: list[FloatArray | None] = []
    m = scenario.target_motion
    for t in scenario.targets:
        gen = rng(seed, Stream.TARGET, t.id)
        speed, heading = _draw_start(scenario, t, gen)
        speeds.append(speed)
        headings.append(heading)
        walk = None
        if _walks(scenario, t):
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
    steps = np.arange(scenario.steps + 1)
    if motion.step_heading_rad is None:
        return positions_at(scenario, motion.start_km, motion.speed_m_s, motion.heading_rad, steps)
    walking = np.array([t.heading_rad is None for t in scenario.targets], dtype=bool)
    tracks = np.empty((steps.shape[0], walking.shape[0], 2), dtype=np.float64)
    straight = ~walking  # they keep their straight lines (`positions_at` is per target)
    if straight.any():
        tracks[:, straight, :] = positions_at(
            scenario,
            motion.start_km[straight],
            motion.speed_m_s[straight],
            motion.heading_rad[straight],
            steps,
        )
    h = motion.step_heading_rad[walking]
    step_km = (motion.speed_m_s[walking] * scenario.dt_s / 1000.0)[:, None]
    moves = np.stack([np.cos(h) * step_km, np.sin(h) * step_km], axis=-1)  # (W, steps, 2)
    unfolded = motion.start_km[walking][:, None, :] + np.concatenate(
        [np.zeros((h.shape[0], 1, 2)), np.cumsum(moves, axis=1)], axis=1
    )
    size = np.array([scenario.area.size_km_x, scenario.area.size_km_y])
    tracks[:, walking, :] = reflect(unfolded, size).transpose(1, 0, 2)
    return tracks


TRUTH_CHUNK_STEPS = 2048
"""Iterations of the truth `TrackChunks` draws and sums at a time."""


class TrackChunks:
    """`target_tracks(scenario, draw_motion(scenario, seed))`, drawn and summed a chunk of
    `chunk` iterations at a time, as iterations are asked for: bit for bit the same
    positions (tests/scenarios/test_truth.py).

    A vehicle senses one iteration at a time, and the whole truth of a mission of
    100,000 steps is 32 MB and over a second of CPU at its start (ten vehicle
    processes on two cores then stayed silent past the ground station's link
    timeout). Here a chunk costs what its iterations cost. The random walk's two
    series of draws (whether each move redraws, then the fresh headings) come from
    the target's own stream, the second from the same stream made again and
    advanced past the first (`PCG64.advance`: each double is one 64-bit draw), so
    every draw is the one the whole truth makes; the walk's cumulative sum
    continues from the last value of the chunk before (`numpy.cumsum` adds in
    order), and everything else is elementwise. Going back before the current
    chunk draws again from the start.
    """

    def __init__(self, scenario: Scenario, seed: int, *, chunk: int = TRUTH_CHUNK_STEPS) -> None:
        if chunk < 1:
            raise ValueError(f"chunk: must be >= 1, got {chunk}")
        self.scenario = scenario
        self.seed = seed
        self.chunk = chunk
        self.shape = (scenario.steps + 1, len(scenario.targets), 2)
        """The shape of the whole truth, (steps + 1, T, 2)."""
        targets = scenario.targets
        self._walking = np.array([_walks(scenario, t) for t in targets], dtype=bool)
        self._first = -1
        """The first iteration of `_rows` (-1: none yet)."""
        self._rows = np.zeros((0, len(targets), 2))
        self._restart()

    def _restart(self) -> None:
        """Back to iteration 0: every stream drawn afresh."""
        sc = self.scenario
        starts = []
        self._redraw: list[np.random.Generator] = []
        self._fresh: list[np.random.Generator] = []
        for t in sc.targets:
            gen = rng(self.seed, Stream.TARGET, t.id)
            starts.append(_draw_start(sc, t, gen))
            if _walks(sc, t):
                ahead = rng(self.seed, Stream.TARGET, t.id)  # the same stream, again
                _draw_start(sc, t, ahead)
                bits = ahead.bit_generator
                assert isinstance(bits, np.random.PCG64)
                bits.advance(sc.steps)  # past the `steps` redraw decisions
                self._redraw.append(gen)
                self._fresh.append(ahead)
        self._start_km = np.array([t.start_km for t in sc.targets], dtype=np.float64)
        self._start_km = self._start_km.reshape(-1, 2)
        self._speed = np.array([s for s, _ in starts], dtype=np.float64)
        self._heading = np.array([h for _, h in starts], dtype=np.float64)
        walking = self._walking
        self._walk_heading = self._heading[walking].copy()
        """Each walking target's heading of its next move (the last redraw's)."""
        self._sum_km = np.zeros((int(walking.sum()), 2))
        """Each walking target's sum of its moves so far (the cumulative sum's last value)."""
        self._moves = 0
        """Moves summed so far (the next move's index)."""
        self._first, self._rows = -1, np.zeros((0, len(sc.targets), 2))

    def __getitem__(self, index: int | tuple[int, int]) -> FloatArray:
        """Positions (T, 2) km of iteration `k`, or (2,) of target index `t` at `[k, t]`."""
        k, t = (index, None) if isinstance(index, int | np.integer) else index
        k = int(k)
        if not 0 <= k < self.shape[0]:
            raise IndexError(f"iteration {k} outside 0..{self.shape[0] - 1}")
        if k < self._first:
            self._restart()
        while not self._first <= k < self._first + len(self._rows):
            self._next_chunk()
        row: FloatArray = self._rows[k - self._first]
        if t is None:
            return row
        one: FloatArray = row[int(t)]
        return one

    def _next_chunk(self) -> None:
        sc = self.scenario
        a = 0 if self._first < 0 else self._first + len(self._rows)
        b = min(a + self.chunk, self.shape[0])
        rows = positions_at(sc, self._start_km, self._speed, self._heading, np.arange(a, b))
        walking = self._walking
        if walking.any():
            rows[:, walking, :] = self._walk_rows(a, b)
        self._first, self._rows = a, rows

    def _walk_rows(self, a: int, b: int) -> FloatArray:
        """Iterations a..b-1 of the walking targets, (b - a, W, 2): iteration i is the start
        plus the sum of moves 0..i-1."""
        sc = self.scenario
        m = sc.target_motion
        first_move, end_move = self._moves, b - 1  # moves summed for rows a..b-1
        assert first_move == max(a - 1, 0)
        n = end_move - first_move
        headings = np.empty((len(self._redraw), n))
        for w, (redraw_gen, fresh_gen) in enumerate(zip(self._redraw, self._fresh, strict=True)):
            redraw = redraw_gen.random(n) < m.heading_redraw_probability
            fresh = fresh_gen.uniform(0.0, 2.0 * np.pi, n)
            if first_move == 0 and n:
                redraw[0] = False  # move 1 flies the start heading
            idx = np.arange(n)
            last = np.maximum.accumulate(np.where(redraw, idx, -1)) if n else idx
            carried = self._walk_heading[w]
            headings[w] = np.where(last < 0, carried, fresh[np.maximum(last, 0)])
            if n:
                self._walk_heading[w] = headings[w, -1]
        step_km = (self._speed[self._walking] * sc.dt_s / 1000.0)[:, None]
        moves = np.stack([np.cos(headings) * step_km, np.sin(headings) * step_km], axis=-1)
        # the sum so far, then each move added in order: from a = 0 its first value is the
        # whole truth's leading zero (iteration 0 is the start), later it is dropped
        sums = np.cumsum(np.concatenate([self._sum_km[:, None, :], moves], axis=1), axis=1)
        if a > 0:
            sums = sums[:, 1:, :]
        if n:
            self._sum_km = sums[:, -1, :].copy()
        self._moves = end_move
        unfolded = self._start_km[self._walking][:, None, :] + sums
        size = np.array([sc.area.size_km_x, sc.area.size_km_y])
        return reflect(unfolded, size).transpose(1, 0, 2)
