# cython: language_level=3, boundscheck=False, wraparound=False, cdivision=True
# cython: initializedcheck=False, nonecheck=False
"""The cloud server's books and choice, compiled: releases, readiness, eq. (12) and eq. (13).

`gcs.cs.scheduler.CloudScheduler` is the Python face and documents them.
"""

from libc.math cimport INFINITY, isfinite
from libc.stdlib cimport free, malloc

import numpy as np

from scenarios._grid cimport block_sums_into

# eq. (13) for every (sub-area, UAV) in C, compiled for AVX2 and for the baseline (GCC's
# target_clones, picked at load; setup.py's -fno-math-errno lets sqrt vectorise): the same
# operations in the same order for each entry (no fused multiply-adds: -ffp-contract=off;
# sqrt is correctly rounded either way), so the same bits.
cdef extern from *:
    """
    #include <math.h>
    #if defined(__GNUC__) && defined(__x86_64__) && !defined(__clang__) && defined(__GLIBC__)
    #define PRIO_CLONES __attribute__((target_clones("avx2", "default")))
    #else
    #define PRIO_CLONES
    #endif
    PRIO_CLONES static void prio_table(
        const double* restrict centres_km, const double* restrict part_value, Py_ssize_t nk,
        const double* restrict px, const double* restrict py, const double* restrict field,
        Py_ssize_t nu, double w_p0, double w_p1, double w_p2, double* restrict out
    ) {
        for (Py_ssize_t k = 0; k < nk; k++) {
            double cx = centres_km[2 * k], cy = centres_km[2 * k + 1];
            double a = w_p0 * part_value[k];
            double* restrict row = out + k * nu;
            for (Py_ssize_t i = 0; i < nu; i++) {
                double dx = cx - px[i], dy = cy - py[i];
                /* eq. (13): w_p0 part_value_k + w_p1 d_ik + w_p2 F_i */
                row[i] = (a + w_p1 * sqrt(dx * dx + dy * dy)) + w_p2 * field[i];
            }
        }
    }
    """
    void prio_table(
        const double* centres_km, const double* part_value, Py_ssize_t nk, const double* px,
        const double* py, const double* field, Py_ssize_t nu, double w_p0, double w_p1,
        double w_p2, double* out,
    ) noexcept nogil


def let_go(
    const long[::1] holding, const long[::1] state, const unsigned char[::1] alive,
    long released, long[::1] out,
):
    """How many UAVs let their assignment go, listed ascending in `out`.

    UAV u holds one when `holding[u] >= 0`; it lets it go when it reports a
    state from `released` on (arrived, goal in a threat) or is no longer alive.
    """
    cdef long n = holding.shape[0], u, count = 0
    with nogil:
        for u in range(n):
            if holding[u] >= 0 and (state[u] >= released or not alive[u]):
                out[count] = u
                count += 1
    return count


cdef class Chooser:
    """eq. (12)-(13) over one partition, with the weights and the cool-down rule held once.

    Built once per scheduler and bound to its search map and books (`subarea`,
    `released_step`: arrays never replaced), so a step passes only the UAVs'
    reports. `made_subarea`, `made_uav` and `made_priority` (max_count,) hold
    the last `assign`'s choices; `part_values` (K,) eq. (12) of the last call
    that summed it (`assign` does not when no UAV is ready).
    """

    cdef const long[::1] x_edges
    cdef const long[::1] y_edges
    cdef const double[:, ::1] centres_km
    cdef const double[:, ::1] s_map
    cdef long[::1] subarea
    cdef const long[::1] released_step
    cdef bint mean, use_cooldown
    cdef double cell_km, w_p0, w_p1, w_p2
    cdef long n_cool, max_count
    cdef double[::1] part_value
    cdef long[::1] _k
    cdef long[::1] _u
    cdef double[::1] _value
    cdef readonly object made_subarea
    cdef readonly object made_uav
    cdef readonly object made_priority
    cdef readonly object part_values

    def __init__(
        self, x_edges, y_edges, centres_km, const double[:, ::1] s_map, long[::1] subarea,
        const long[::1] released_step, *, bint mean, double cell_km, double w_p0,
        double w_p1, double w_p2, bint use_cooldown, long n_cool, long max_count,
    ):
        self.x_edges = np.ascontiguousarray(x_edges, dtype=np.int64)
        self.y_edges = np.ascontiguousarray(y_edges, dtype=np.int64)
        self.centres_km = np.ascontiguousarray(centres_km, dtype=np.float64)
        self.s_map = s_map
        self.subarea = subarea
        self.released_step = released_step
        self.mean = mean
        self.cell_km = cell_km
        self.w_p0 = w_p0
        self.w_p1 = w_p1
        self.w_p2 = w_p2
        self.use_cooldown = use_cooldown
        self.n_cool = n_cool
        self.max_count = max_count
        k = (self.x_edges.shape[0] - 1) * (self.y_edges.shape[0] - 1)
        self.part_values = np.empty(k, dtype=np.float64)
        self.part_value = self.part_values
        self.made_subarea = np.empty(max_count, dtype=np.int64)
        self.made_uav = np.empty(max_count, dtype=np.int64)
        self.made_priority = np.empty(max_count, dtype=np.float64)
        self._k = self.made_subarea
        self._u = self.made_uav
        self._value = self.made_priority

    cdef inline bint _ready(
        self, unsigned char alive, long subarea, long released_step, long step
    ) noexcept nogil:
        """Sect. 2.3.5: alive and not assigned; Sect. 2.4: not in the N_cool iterations after
        its release (when the cool-down is on)."""
        if not alive or subarea >= 0:
            return False
        return not self.use_cooldown or released_step < 0 or step > released_step + self.n_cool

    def ready(self, const unsigned char[::1] alive, long step, unsigned char[::1] out):
        """out[u]: UAV u is ready (`_ready`) by the books."""
        cdef long u
        with nogil:
            for u in range(alive.shape[0]):
                out[u] = self._ready(alive[u], self.subarea[u], self.released_step[u], step)

    cdef bint _part_values(self, const double[:, ::1] s_map) noexcept nogil:
        """eq. (12): part_value_k, the sum (or mean) of s_map over sub-area k (row-major k),
        summed along x then y as `np.add.reduceat` does; False when out of memory."""
        cdef long n = self.x_edges.shape[0] - 1, c, r
        if not block_sums_into(s_map, self.x_edges, self.y_edges, self.part_value):
            return False
        if self.mean:
            for r in range(n):
                for c in range(n):
                    self.part_value[r * n + c] = self.part_value[r * n + c] / (
                        (self.x_edges[c + 1] - self.x_edges[c])
                        * (self.y_edges[r + 1] - self.y_edges[r])
                    )
        return True

    cdef double* _table(
        self, const long[:, ::1] cells, const double[::1] field, const long* rows, long nr,
    ) noexcept nogil:
        """eq. (13), w_p0 part_value_k + w_p1 d_ik + w_p2 F_i, for every sub-area k and the
        UAVs `rows` (ascending rows of `cells` and `field`): a (K, nr) row-major table to
        free; NULL when out of memory. The search map and the reports do not change within
        a step."""
        cdef long nk = self.part_value.shape[0], j
        cdef double* table = <double*> malloc((nk * nr + 3 * nr + 1) * sizeof(double))
        cdef double* px
        cdef double* py
        cdef double* f
        if table == NULL:
            return NULL
        px = table + nk * nr
        py = px + nr
        f = py + nr
        for j in range(nr):
            px[j] = (cells[rows[j], 0] + 0.5) * self.cell_km
            py[j] = (cells[rows[j], 1] + 0.5) * self.cell_km
            f[j] = field[rows[j]]
        prio_table(
            &self.centres_km[0, 0], &self.part_value[0], nk, px, py, f, nr, self.w_p0,
            self.w_p1, self.w_p2, table,
        )
        return table

    cdef long _choose(
        self, const double* table, long nr, const unsigned char* free_row,
        const unsigned char* taken, double* value,
    ) noexcept nogil:
        """The index k * nr + j of the smallest entry of `_table` over the free sub-areas k
        and the rows j still `free_row`; -1 when none. Ties: the lower sub-area, then the
        lower row. `value` gets it (inf for none)."""
        cdef long nk = self.part_value.shape[0], k, j, best_k = -1, best_j = -1
        cdef double v, best = INFINITY
        for k in range(nk):
            if taken[k]:
                continue
            for j in range(nr):
                if not free_row[j]:
                    continue
                v = table[k * nr + j]
                if v < best:  # eq. (13)
                    best = v
                    best_k = k
                    best_j = j
        value[0] = best
        if best_k < 0:
            return -1
        return best_k * nr + best_j

    cdef long _assign(
        self, const long[:, ::1] cells, const double[::1] field, const unsigned char* ready,
        unsigned char* taken, long max_count, long* out_k, long* out_u, double* out_value,
    ) noexcept nogil:
        """Up to `max_count` choices, each the smallest eq. (13) left over the sub-areas not
        `taken` and the UAVs flagged `ready` (each choice takes its sub-area in `taken`);
        returns how many, or -1 when out of memory."""
        cdef long nu = cells.shape[0], nr = 0, u, count = 0, pick
        cdef double value
        cdef double* table = NULL
        cdef long* rows = <long*> malloc((nu + 1) * sizeof(long))
        cdef unsigned char* free_row = <unsigned char*> malloc(nu + 1)
        if rows == NULL or free_row == NULL:
            free(rows)
            free(free_row)
            return -1
        for u in range(nu):
            if ready[u]:
                rows[nr] = u
                free_row[nr] = 1
                nr += 1
        if nr > 0:  # else eq. (12) and (13) would choose nothing
            if self._part_values(self.s_map):  # eq. (12)
                table = self._table(cells, field, rows, nr)
            if table == NULL:
                count = -1
        while 0 < nr and 0 <= count < max_count:
            pick = self._choose(table, nr, free_row, taken, &value)
            if pick < 0 or not isfinite(value):
                break
            out_k[count] = pick // nr
            out_u[count] = rows[pick % nr]
            out_value[count] = value
            taken[pick // nr] = 1
            free_row[pick % nr] = 0
            count += 1
        free(rows)
        free(free_row)
        free(table)
        return count

    def best(
        self, const long[:, ::1] cells, const double[::1] field,
        const unsigned char[::1] ready, const unsigned char[::1] taken,
    ):
        """(k, u, priority) of the smallest priority_value_k over the sub-areas not `taken`
        and the UAVs flagged `ready`; (-1, -1, inf) when nothing can be assigned."""
        cdef long k = -1, u = -1, count
        cdef double value = INFINITY
        cdef unsigned char* free_k = <unsigned char*> malloc(taken.shape[0] + 1)
        if free_k == NULL:
            raise MemoryError("Chooser.best: no memory for the flags")
        with nogil:
            for k in range(taken.shape[0]):
                free_k[k] = taken[k]
            count = self._assign(cells, field, &ready[0], free_k, 1, &k, &u, &value)
        free(free_k)
        if count < 0:
            raise MemoryError("Chooser.best: out of memory")
        if count == 0:
            return -1, -1, INFINITY
        return k, u, value

    def assign(
        self, const long[:, ::1] cells, const double[::1] field, const unsigned char[::1] alive,
        long step,
    ):
        """Up to `max_count` assignments of one step, each the `best` of what is left.

        The ready UAVs and the free sub-areas come from the books; the search
        map does not change within a step, so eq. (12) is summed once. Each
        choice takes its sub-area and its UAV out of the next ones and is
        written to `subarea`; the loop stops when no finite priority is left.
        Returns how many were made (`made_*`).
        """
        cdef long nu = cells.shape[0], nk = self.part_value.shape[0], u, count, c
        cdef unsigned char* ready = <unsigned char*> malloc(nu + nk + 1)
        cdef unsigned char* taken
        cdef long[::1] subarea = self.subarea
        if ready == NULL:
            raise MemoryError("Chooser.assign: no memory for the flags")
        taken = ready + nu
        with nogil:
            for u in range(nk):
                taken[u] = 0
            for u in range(nu):
                ready[u] = self._ready(alive[u], subarea[u], self.released_step[u], step)
                if subarea[u] >= 0:
                    taken[subarea[u]] = 1
            count = self._assign(
                cells, field, ready, taken, self.max_count, &self._k[0], &self._u[0],
                &self._value[0],
            )
            for c in range(count):
                subarea[self._u[c]] = self._k[c]
        free(ready)
        if count < 0:
            raise MemoryError("Chooser.assign: out of memory")
        return count
