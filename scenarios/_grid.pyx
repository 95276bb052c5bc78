# cython: language_level=3, boundscheck=False, wraparound=False, cdivision=True
# cython: initializedcheck=False, nonecheck=False
"""Compiled grid loops shared by the metrics, the search map and HAPF-ACO's maps.

`scenarios.grid` is the Python face of these and documents them. Grids are
(cells_x, cells_y) C-contiguous arrays indexed by cell (ix, iy); boolean grids
are passed as their uint8 view.
"""

from libc.stdlib cimport free, malloc

# Two whole-grid loops in C, compiled twice: for AVX2 and for the baseline, the loader
# picking one for the CPU (GCC's target_clones, with glibc's ifunc; elsewhere compiled
# once). Four doubles per instruction instead of two; the same products, comparisons and
# additions in the same order (no contraction into fused multiply-adds: setup.py builds
# with -ffp-contract=off), so the same bits.
cdef extern from *:
    """
    #if defined(__GNUC__) && defined(__x86_64__) && !defined(__clang__) && defined(__GLIBC__)
    #define GRID_CLONES __attribute__((target_clones("avx2", "default")))
    #else
    #define GRID_CLONES
    #endif
    /* Algorithm 1, lines 5-8: s = s tau, then the infimum for what is left above 0. */
    GRID_CLONES static void grid_decay(double* s, Py_ssize_t n, double tau, double infimum) {
        for (Py_ssize_t i = 0; i < n; i++) {
            double v = s[i] * tau;
            s[i] = (v > 0.0) & (v < infimum) ? infimum : v;
        }
    }
    /* col[y] += row[y] for y < n: one grid row into a block's column sums. */
    GRID_CLONES static void grid_add_row(double* col, const double* row, Py_ssize_t n) {
        for (Py_ssize_t y = 0; y < n; y++) col[y] = col[y] + row[y];
    }
    """
    void grid_decay(double* s, Py_ssize_t n, double tau, double infimum) noexcept nogil
    void grid_add_row(double* col, const double* row, Py_ssize_t n) noexcept nogil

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


def block_sums(
    const double[:, ::1] grid, const long[::1] x_edges, const long[::1] y_edges,
    double[::1] out,
):
    """out[r * N + c]: the sum of grid over block (c, r), x_edges[c]..x_edges[c+1]-1 by y likewise
    (`block_sums_into`)."""
    if not block_sums_into(grid, x_edges, y_edges, out):
        raise MemoryError("block_sums: no memory for the column sums")


cdef bint block_sums_into(
    const double[:, ::1] grid, const long[::1] x_edges, const long[::1] y_edges,
    double[::1] out,
) noexcept nogil:
    """`block_sums` for C callers (`gcs.cs._priority`); False when out of memory.

    Summed column by column along x, then those along y, in ascending order:
    the order of `np.add.reduceat` along x and then y for blocks under 8 cells wide.
    The column sums of all blocks are accumulated row by row of the grid (x
    ascending, each (block, y) sum in the same order as before), so the grid
    is read in memory order.
    """
    cdef long n = x_edges.shape[0] - 1, ny = grid.shape[1], c, r, x, y
    cdef double total
    cdef double* cols = <double*> malloc(n * ny * sizeof(double))
    cdef double* col
    if cols == NULL:
        return False
    for c in range(n):
        col = cols + c * ny
        for y in range(ny):
            col[y] = 0.0
        for x in range(x_edges[c], x_edges[c + 1]):
            grid_add_row(col, &grid[x, 0], ny)
    for r in range(n):
        for c in range(n):
            col = cols + c * ny
            total = 0.0
            for y in range(y_edges[r], y_edges[r + 1]):
                total = total + col[y]
            out[r * n + c] = total
    free(cols)
    return True


cdef class SearchMapUpdate:
    """One UPDATE of Algorithm 1 (gcs/cs/search_map.py cites each line), bound once to the
    map, the sensor disc's offsets and Algorithm 1's constants.

    The decay and the infimum over the whole grid, then the known threats'
    gamma on `threat_cells` (the flat indices of `threat_mask`'s cells: it
    overrides everything in a threat's range, lines 17-21, so it may come
    before the stamps), then the stamps outside the threats.
    """

    cdef double[:, ::1] s
    cdef const long[:, ::1] offsets
    cdef double tau, infimum, gamma
    cdef const unsigned char[:, ::1] threat_mask
    cdef const long[::1] threat_cells
    cdef bint threats

    def __init__(
        self, double[:, ::1] s, const long[:, ::1] offsets, double tau, double infimum,
        double gamma,
    ):
        self.s = s
        self.offsets = offsets
        self.tau = tau
        self.infimum = infimum
        self.gamma = gamma
        self.threats = False

    def set_threats(self, const unsigned char[:, ::1] threat_mask, const long[::1] threat_cells):
        """The known threats' range: its mask and the mask's flat indices (none: all zero)."""
        self.threat_mask = threat_mask
        self.threat_cells = threat_cells
        self.threats = threat_cells.shape[0] > 0

    def update(self, const long[:, ::1] uav_cells, const long[:, ::1] assigned_cells):
        """Lines 3-21 for the live UAVs at `uav_cells` and the assignments' `assigned_cells`."""
        cdef long i
        cdef double* flat = &self.s[0, 0]
        with nogil:
            grid_decay(flat, self.s.shape[0] * self.s.shape[1], self.tau, self.infimum)  # 5-8
            if self.threats:
                for i in range(self.threat_cells.shape[0]):
                    flat[self.threat_cells[i]] = self.gamma  # lines 17-21
            self._stamp(uav_cells)  # lines 10-12
            self._stamp(assigned_cells)  # lines 13-15

    cdef void _stamp(self, const long[:, ::1] cells) noexcept nogil:
        """s = 1 on the sensor disc around each of `cells`, outside the known threats."""
        cdef long i, j, x, y, nx = self.s.shape[0], ny = self.s.shape[1]
        cdef bint threats = self.threats
        for i in range(cells.shape[0]):
            for j in range(self.offsets.shape[0]):
                x = cells[i, 0] + self.offsets[j, 0]
                y = cells[i, 1] + self.offsets[j, 1]
                if 0 <= x < nx and 0 <= y < ny and not (threats and self.threat_mask[x, y]):
                    self.s[x, y] = 1.0


cdef class MetricsStep:
    """One snapshot of the metrics (gcs/metrics.py), bound once to its grids (uint8 views,
    updated in place), the sensor disc's offsets and an all-zero scratch grid."""

    cdef unsigned char[:, ::1] searched
    cdef unsigned char[:, ::1] with_threats
    cdef const unsigned char[:, ::1] inside_any
    cdef const unsigned char[:, ::1] inside_known
    cdef const long[:, ::1] offsets
    cdef long[:, ::1] scratch

    def __init__(
        self, unsigned char[:, ::1] searched, unsigned char[:, ::1] with_threats,
        const unsigned char[:, ::1] inside_any, const unsigned char[:, ::1] inside_known,
        const long[:, ::1] offsets, long[:, ::1] scratch,
    ):
        self.searched = searched
        self.with_threats = with_threats
        self.inside_any = inside_any
        self.inside_known = inside_known
        self.offsets = offsets
        self.scratch = scratch

    def record(self, const long[:, ::1] live_cells):
        """The live UAVs at `live_cells`: returns the cells newly sensed, those newly counted
        with the known threats, the live UAVs inside any true threat and inside a known one,
        and the cells holding two or more live UAVs. `scratch` is left all zero."""
        cdef long i, j, x, y, nx = self.searched.shape[0], ny = self.searched.shape[1]
        cdef long new_s = 0, new_w = 0, viol = 0, viol_known = 0, shared = 0
        cdef const long[:, ::1] offsets = self.offsets
        with nogil:
            for i in range(live_cells.shape[0]):
                for j in range(offsets.shape[0]):
                    x = live_cells[i, 0] + offsets[j, 0]
                    y = live_cells[i, 1] + offsets[j, 1]
                    if 0 <= x < nx and 0 <= y < ny:
                        if not self.searched[x, y]:
                            self.searched[x, y] = 1
                            new_s += 1
                        if not self.with_threats[x, y]:
                            self.with_threats[x, y] = 1
                            new_w += 1
                x = live_cells[i, 0]
                y = live_cells[i, 1]
                if self.inside_any[x, y]:
                    viol += 1
                if self.inside_known[x, y]:
                    viol_known += 1
                self.scratch[x, y] += 1
                if self.scratch[x, y] == 2:
                    shared += 1
            for i in range(live_cells.shape[0]):
                self.scratch[live_cells[i, 0], live_cells[i, 1]] = 0
        return new_s, new_w, viol, viol_known, shared
