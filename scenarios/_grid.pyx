# cython: language_level=3, boundscheck=False, wraparound=False, cdivision=True
# cython: initializedcheck=False, nonecheck=False
"""Compiled grid loops shared by the metrics, the search map and HAPF-ACO's maps.

`scenarios.grid` is the Python face of these and documents them. Grids are
(cells_x, cells_y) C-contiguous arrays indexed by cell (ix, iy); boolean grids
are passed as their uint8 view.
"""

ctypedef fused grid_t:
    unsigned char
    double


def stamp(grid_t[:, ::1] grid, const long[:, ::1] cells, const long[:, ::1] offsets, grid_t value):
    """grid[cell + offset] = value for every cell and offset inside the grid; returns how many
    of those entries were not `value` before (for a 0/1 grid: the cells newly set)."""
    cdef long n = cells.shape[0], k = offsets.shape[0], i, j, x, y, changed = 0
    cdef long nx = grid.shape[0], ny = grid.shape[1]
    with nogil:
        for i in range(n):
            for j in range(k):
                x = cells[i, 0] + offsets[j, 0]
                y = cells[i, 1] + offsets[j, 1]
                if 0 <= x < nx and 0 <= y < ny:
                    if grid[x, y] != value:
                        changed += 1
                        grid[x, y] = value
    return changed


def decay_floor(double[:, ::1] grid, double tau, double infimum):
    """Algorithm 1 lines 5-8: s <- s tau, then every 0 < s < inf(s_map) is raised to inf(s_map)."""
    cdef long x, y
    cdef double v
    with nogil:
        for x in range(grid.shape[0]):
            for y in range(grid.shape[1]):
                v = grid[x, y] * tau
                if 0.0 < v < infimum:
                    v = infimum
                grid[x, y] = v


def fill_where(double[:, ::1] grid, const unsigned char[:, ::1] mask, double value):
    """grid[mask] = value."""
    cdef long x, y
    with nogil:
        for x in range(grid.shape[0]):
            for y in range(grid.shape[1]):
                if mask[x, y]:
                    grid[x, y] = value


def block_sums(
    const double[:, ::1] grid, const long[::1] x_edges, const long[::1] y_edges,
    double[::1] out,
):
    """out[r * N + c]: the sum of grid over block (c, r), x_edges[c]..x_edges[c+1]-1 by y likewise.

    Summed column by column along x, then those along y, in ascending order:
    the order of `np.add.reduceat` along x and then y for blocks under 8 cells wide.
    """
    cdef long n = x_edges.shape[0] - 1, c, r, x, y
    cdef double col, total
    with nogil:
        for r in range(n):
            for c in range(n):
                total = 0.0
                for y in range(y_edges[r], y_edges[r + 1]):
                    col = 0.0
                    for x in range(x_edges[c], x_edges[c + 1]):
                        col = col + grid[x, y]
                    total = total + col
                out[r * n + c] = total
