# cython: language_level=3, boundscheck=False, wraparound=False, cdivision=True
# cython: initializedcheck=False, nonecheck=False
"""The cloud server's choice, compiled: eq. (12) part values and the minimum of eq. (13).

`gcs.cs.scheduler.CloudScheduler.best` is the Python face and documents it.
"""

from libc.math cimport INFINITY, sqrt

from scenarios._grid cimport block_sums_into


def best_assignment(
    const double[:, ::1] s_map, const long[::1] x_edges, const long[::1] y_edges, bint mean,
    const double[:, ::1] centres_km, const long[:, ::1] ready_cells, double cell_km,
    const double[::1] field, const unsigned char[::1] taken, double w_p0, double w_p1,
    double w_p2, double[::1] part_value,
):
    """(k, i, priority) of the smallest priority_value_k over sub-areas k and ready UAVs i.

    eq. (12): part_value_k, the sum (or mean) of s_map over sub-area k, summed
    along x then y as `np.add.reduceat` does; eq. (13): w_p0 part_value_k +
    w_p1 d_ik + w_p2 F_i, sub-areas in `taken` excluded. Ties go to the lower
    sub-area, then the lower UAV (row-major order). (-1, -1, inf) when nothing
    can be assigned. `part_value` (K,) receives eq. (12)'s values.
    """
    cdef long n = x_edges.shape[0] - 1, k, c, r, i, nr = ready_cells.shape[0]
    cdef long best_k = -1, best_i = -1
    cdef double v, dx, dy, best = INFINITY, px, py
    if not block_sums_into(s_map, x_edges, y_edges, part_value):  # eq. (12)
        raise MemoryError("best_assignment: no memory for the column sums")
    with nogil:
        if mean:
            for r in range(n):
                for c in range(n):
                    part_value[r * n + c] = part_value[r * n + c] / (
                        (x_edges[c + 1] - x_edges[c]) * (y_edges[r + 1] - y_edges[r])
                    )
        for k in range(n * n):
            if taken[k]:
                continue
            for i in range(nr):
                px = (ready_cells[i, 0] + 0.5) * cell_km
                py = (ready_cells[i, 1] + 0.5) * cell_km
                dx = centres_km[k, 0] - px
                dy = centres_km[k, 1] - py
                v = w_p0 * part_value[k] + w_p1 * sqrt(dx * dx + dy * dy) + w_p2 * field[i]
                if v < best:  # eq. (13)
                    best = v
                    best_k = k
                    best_i = i
    return best_k, best_i, best
