"""One place makes random generators from a run's seed.

Every random stream of a run derives from one `SeedSequence(seed)` by a fixed
spawn key `(subsystem, index)`, not by spawn order, so adding a UAV, a target
or a subsystem never changes another stream: the motion of target 7 depends
only on the seed and the id 7.
"""

from __future__ import annotations

from enum import IntEnum
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    import numpy as np

MAX_SEED = 2**64 - 1
"""Largest run seed: HLAPF_MISSION_START carries it as a uint64, so every seed
`gcs simulate` takes can be flown by `gcs serve` too."""


class Stream(IntEnum):
    """Subsystems that draw random numbers."""

    TARGET = 1
    """One stream per target id: its random speed and heading (Table 1)."""
    FAILURE = 2
    """Which UAVs fail (Sect. 3.5)."""
    ACO = 3
    """One stream per UAV index: the HAPF-ACO transition rule."""


def check_seed(seed: int) -> None:
    """ValueError unless `seed` is a run seed (0..MAX_SEED)."""
    if not 0 <= seed <= MAX_SEED:
        raise ValueError(f"seed must be in 0..{MAX_SEED}, got {seed}")


def rng(seed: int, stream: Stream, index: int = 0) -> np.random.Generator:
    """The generator of `stream` number `index` of the run with `seed`."""
    check_seed(seed)
    import numpy as np  # here: `vehicles spawn` reads scenarios without numpy (0.07 s)

    seq = np.random.SeedSequence(entropy=seed, spawn_key=(int(stream), index))
    return np.random.Generator(np.random.PCG64(seq))
