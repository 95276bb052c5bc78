"""Type stubs of the compiled cloud-server books and choice (`_priority.pyx` documents them)."""

import numpy as np
import numpy.typing as npt

def let_go(
    holding: npt.NDArray[np.int64],
    state: npt.NDArray[np.int64],
    alive: npt.NDArray[np.uint8],
    released: int,
    out: npt.NDArray[np.int64],
) -> int: ...

class Chooser:
    made_subarea: npt.NDArray[np.int64]
    made_uav: npt.NDArray[np.int64]
    made_priority: npt.NDArray[np.float64]
    part_values: npt.NDArray[np.float64]
    def __init__(
        self,
        x_edges: npt.NDArray[np.int64],
        y_edges: npt.NDArray[np.int64],
        centres_km: npt.NDArray[np.float64],
        s_map: npt.NDArray[np.float64],
        subarea: npt.NDArray[np.int64],
        released_step: npt.NDArray[np.int64],
        *,
        mean: bool,
        cell_km: float,
        w_p0: float,
        w_p1: float,
        w_p2: float,
        use_cooldown: bool,
        n_cool: int,
        max_count: int,
    ) -> None: ...
    def ready(
        self, alive: npt.NDArray[np.uint8], step: int, out: npt.NDArray[np.uint8]
    ) -> None: ...
    def best(
        self,
        cells: npt.NDArray[np.int64],
        field: npt.NDArray[np.float64],
        ready: npt.NDArray[np.uint8],
        taken: npt.NDArray[np.uint8],
    ) -> tuple[int, int, float]: ...
    def assign(
        self,
        cells: npt.NDArray[np.int64],
        field: npt.NDArray[np.float64],
        alive: npt.NDArray[np.uint8],
        step: int,
    ) -> int: ...
