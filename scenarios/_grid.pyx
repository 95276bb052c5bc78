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


def search_map_update(
    double[:, ::1] s, const long[:, ::1] uav_cells, const long[:, ::1] assigned_cells,
    const long[:, ::1] offsets, double tau, double infimum, double gamma,
    const unsigned char[:, ::1] threat_mask, bint threats,
):
    """One UPDATE of Algorithm 1 (gcs/cs/search_map.py cites each line).

    In two passes: the decay, the infimum and the known threats' gamma (which
    overrides everything in a threat's range, lines 17-21, so it may come
    first), then the stamps outside the threats.
    """
    cdef long x, y, i, j, nx = s.shape[0], ny = s.shape[1]
    cdef double v
    with nogil:
        for x in range(nx):
            for y in range(ny):
                if threats and threat_mask[x, y]:
                    s[x, y] = gamma  # lines 17-21
                    continue
                v = s[x, y] * tau  # line 5
                if 0.0 < v < infimum:  # lines 6-8
                    v = infimum
                s[x, y] = v
        for i in range(uav_cells.shape[0]):  # lines 10-12
            for j in range(offsets.shape[0]):
                x = uav_cells[i, 0] + offsets[j, 0]
                y = uav_cells[i, 1] + offsets[j, 1]
                if 0 <= x < nx and 0 <= y < ny and not (threats and threat_mask[x, y]):
                    s[x, y] = 1.0
        for i in range(assigned_cells.shape[0]):  # lines 13-15
            for j in range(offsets.shape[0]):
                x = assigned_cells[i, 0] + offsets[j, 0]
                y = assigned_cells[i, 1] + offsets[j, 1]
                if 0 <= x < nx and 0 <= y < ny and not (threats and threat_mask[x, y]):
                    s[x, y] = 1.0


def metrics_step(
    unsigned char[:, ::1] searched, unsigned char[:, ::1] with_threats,
    const unsigned char[:, ::1] inside_any, const unsigned char[:, ::1] inside_known,
    const long[:, ::1] live_cells, const long[:, ::1] offsets, long[:, ::1] scratch,
):
    """One snapshot of the metrics (gcs/metrics.py): returns the cells newly sensed, those newly
    counted with the known threats, the live UAVs inside any true threat and inside a known
    one, and the cells holding two or more live UAVs. `scratch` is all zero and left so."""
    cdef long i, j, x, y, nx = searched.shape[0], ny = searched.shape[1]
    cdef long new_s = 0, new_w = 0, viol = 0, viol_known = 0, shared = 0
    with nogil:
        for i in range(live_cells.shape[0]):
            for j in range(offsets.shape[0]):
                x = live_cells[i, 0] + offsets[j, 0]
                y = live_cells[i, 1] + offsets[j, 1]
                if 0 <= x < nx and 0 <= y < ny:
                    if not searched[x, y]:
                        searched[x, y] = 1
                        new_s += 1
                    if not with_threats[x, y]:
                        with_threats[x, y] = 1
                        new_w += 1
            x = live_cells[i, 0]
            y = live_cells[i, 1]
            if inside_any[x, y]:
                viol += 1
            if inside_known[x, y]:
                viol_known += 1
            scratch[x, y] += 1
            if scratch[x, y] == 2:
                shared += 1
        for i in range(live_cells.shape[0]):
            scratch[live_cells[i, 0], live_cells[i, 1]] = 0
    return new_s, new_w, viol, viol_known, shared
