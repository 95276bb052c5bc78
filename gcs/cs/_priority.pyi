"""Type stubs of the compiled cloud-server choice (`_priority.pyx` documents it)."""

import numpy as np
import numpy.typing as npt

def best_assignment(
    s_map: npt.NDArray[np.float64],
    x_edges: npt.NDArray[np.int64],
    y_edges: npt.NDArray[np.int64],
    mean: bool,
    centres_km: npt.NDArray[np.float64],
    ready_cells: npt.NDArray[np.int64],
    cell_km: float,
    field: npt.NDArray[np.float64],
    taken: npt.NDArray[np.uint8],
    w_p0: float,
    w_p1: float,
    w_p2: float,
    part_value: npt.NDArray[np.float64],
) -> tuple[int, int, float]: ...
