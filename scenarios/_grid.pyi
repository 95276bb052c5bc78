"""Type stubs of the compiled grid kernels (`_grid.pyx` documents each function)."""

import numpy as np
import numpy.typing as npt

def stamp(
    grid: npt.NDArray[np.uint8] | npt.NDArray[np.float64],
    cells: npt.NDArray[np.int64],
    offsets: npt.NDArray[np.int64],
    value: float | np.uint8,
) -> int: ...
def block_sums(
    grid: npt.NDArray[np.float64],
    x_edges: npt.NDArray[np.int64],
    y_edges: npt.NDArray[np.int64],
    out: npt.NDArray[np.float64],
) -> None: ...

class SearchMapUpdate:
    def __init__(
        self,
        s: npt.NDArray[np.float64],
        offsets: npt.NDArray[np.int64],
        tau: float,
        infimum: float,
        gamma: float,
    ) -> None: ...
    def set_threats(
        self, threat_mask: npt.NDArray[np.uint8], threat_cells: npt.NDArray[np.int64]
    ) -> None: ...
    def update(
        self, uav_cells: npt.NDArray[np.int64], assigned_cells: npt.NDArray[np.int64]
    ) -> None: ...

class MetricsStep:
    def __init__(
        self,
        searched: npt.NDArray[np.uint8],
        with_threats: npt.NDArray[np.uint8],
        inside_any: npt.NDArray[np.uint8],
        inside_known: npt.NDArray[np.uint8],
        offsets: npt.NDArray[np.int64],
        scratch: npt.NDArray[np.int64],
    ) -> None: ...
    def record(self, live_cells: npt.NDArray[np.int64]) -> tuple[int, int, int, int, int]: ...
