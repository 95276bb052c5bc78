# cython: language_level=3, boundscheck=False, wraparound=False, cdivision=True
# cython: initializedcheck=False, nonecheck=False
"""Compiled map updates of the HAPF-ACO baseline: (R2) predict, (R3) update, (R4) pheromone.

`vehicles.aco_maps` holds the same rules in numpy, documented; these loops
compute the same bits in the same order of operations (the separable 3 x 3
box sum adds the cell, the one before it, then the one after it, along x and
then along y, as the array shifts do), and `tests/vehicles/test_aco_kernels.py`
checks them against those functions bit for bit. One call per snapshot
instead of about twenty numpy calls on whole grids. The typed signatures are
in `_aco.pyi`.
"""

from libc.math cimport hypot
from libc.stdlib cimport free, malloc


cdef void _box3(const double[:, ::1] g, double* rows, double* out) noexcept nogil:
    """`vehicles.aco_maps._box3` of g into out (rows: scratch), both nx * ny."""
    cdef Py_ssize_t nx = g.shape[0], ny = g.shape[1], i, j
    cdef double v
    for i in range(nx):
        for j in range(ny):
            v = g[i, j]
            if i > 0:
                v = v + g[i - 1, j]
            if i < nx - 1:
                v = v + g[i + 1, j]
            rows[i * ny + j] = v
    for i in range(nx):
        for j in range(ny):
            v = rows[i * ny + j]
            if j > 0:
                v = v + rows[i * ny + j - 1]
            if j < ny - 1:
                v = v + rows[i * ny + j + 1]
            out[i * ny + j] = v


def tpm_predict(double[:, ::1] tpm, long times, double diffusion):
    """(R2) `times` predict steps of the TPM in place (`vehicles.aco_maps.tpm_predict`)."""
    cdef Py_ssize_t nx = tpm.shape[0], ny = tpm.shape[1], i, j, t
    cdef double share = diffusion / 8.0, kept, outside
    if times <= 0 or nx == 0 or ny == 0:
        return
    cdef double* rows = <double*>malloc(nx * ny * sizeof(double))
    cdef double* box = <double*>malloc(nx * ny * sizeof(double))
    if rows == NULL or box == NULL:
        free(rows)
        free(box)
        raise MemoryError("tpm_predict")
    with nogil:
        for t in range(times):
            _box3(tpm, rows, box)
            for i in range(nx):
                for j in range(ny):
                    # 9 minus the cells of the 3 x 3 block inside the grid (_outside_neighbours)
                    outside = 9.0 - <double>(
                        (1 + (i > 0) + (i < nx - 1)) * (1 + (j > 0) + (j < ny - 1))
                    )
                    kept = (1.0 - diffusion) + share * outside
                    tpm[i, j] = kept * tpm[i, j] + share * (box[i * ny + j] - tpm[i, j])  # (R2)
    free(rows)
    free(box)


def count_looks(
    const long[:, ::1] cells, const long[:, ::1] disc, long[:, ::1] looks
):
    """Add to `looks` (cells_x, cells_y) one per disc `disc` around each of `cells` (D, 2)
    covering a cell (`vehicles.aco_maps.disc_looks`; parts outside the area dropped)."""
    cdef Py_ssize_t nx = looks.shape[0], ny = looks.shape[1], d, k, x, y
    with nogil:
        for d in range(cells.shape[0]):
            for k in range(disc.shape[0]):
                x = cells[d, 0] + disc[k, 0]
                y = cells[d, 1] + disc[k, 1]
                if 0 <= x < nx and 0 <= y < ny:
                    looks[x, y] += 1


def tpm_update(
    double[:, ::1] tpm,
    const long[:, ::1] detection_looks,
    const long[:, ::1] empty_looks,
    const double[::1] detect_pow,
    const double[::1] miss_pow,
    const double[::1] false_pow,
    const double[::1] reject_pow,
):
    """(R3) The Bayesian look update in place (`vehicles.aco_maps.tpm_update`).

    The tables are the powers 0, 1, ... of P_D, 1 - P_D, P_F and 1 - P_F, as
    that function builds them, long enough for every count.
    """
    cdef Py_ssize_t nx = tpm.shape[0], ny = tpm.shape[1], i, j
    cdef long n_d, n_e
    cdef double p, num, den, v
    with nogil:
        for i in range(nx):
            for j in range(ny):
                n_d = detection_looks[i, j]
                n_e = empty_looks[i, j]
                if n_d <= 0 and n_e <= 0:
                    continue
                p = tpm[i, j]
                num = (detect_pow[n_d] * miss_pow[n_e]) * p  # (R3)
                den = num + (false_pow[n_d] * reject_pow[n_e]) * (1.0 - p)
                v = num / den if den > 0.0 else p
                if v < 0.0:
                    v = 0.0
                elif v > 1.0:
                    v = 1.0
                tpm[i, j] = v


def pheromone_update(
    double[:, ::1] tau,
    const unsigned char[:, ::1] searched,
    double skipped_factor,
    bint relax_skipped,
    double tau0,
    double rho,
    double xi,
    double tau_min,
):
    """(R4) in place (`vehicles.aco_maps.pheromone_update`): with `relax_skipped`, first
    tau_0 + f (tau - tau_0) for the iterations without a snapshot (f = (1 - rho)^skipped),
    then one iteration, the `searched` cells reduced."""
    cdef Py_ssize_t nx = tau.shape[0], ny = tau.shape[1], i, j
    cdef double t, relaxed, reduced
    with nogil:
        for i in range(nx):
            for j in range(ny):
                t = tau[i, j]
                if relax_skipped:
                    t = tau0 + skipped_factor * (t - tau0)
                relaxed = (1.0 - rho) * t + rho * tau0  # (R4) over the whole area
                if searched[i, j]:
                    reduced = (1.0 - xi) * relaxed
                    relaxed = reduced if not reduced < tau_min else tau_min  # np.maximum
                tau[i, j] = relaxed


cdef double _pairwise_sum(const double* a, Py_ssize_t n) noexcept nogil:
    """Sum of a[0..n) in numpy's pairwise order (blocks of 128, eight accumulators), so a
    row sums to the bits of `ndarray.sum` over a contiguous axis."""
    cdef Py_ssize_t i, n2
    cdef double res, r0, r1, r2, r3, r4, r5, r6, r7
    if n < 8:
        res = 0.0
        for i in range(n):
            res = res + a[i]
        return res
    if n <= 128:
        r0 = a[0]; r1 = a[1]; r2 = a[2]; r3 = a[3]
        r4 = a[4]; r5 = a[5]; r6 = a[6]; r7 = a[7]
        i = 8
        while i < n - (n % 8):
            r0 = r0 + a[i]; r1 = r1 + a[i + 1]; r2 = r2 + a[i + 2]; r3 = r3 + a[i + 3]
            r4 = r4 + a[i + 4]; r5 = r5 + a[i + 5]; r6 = r6 + a[i + 6]; r7 = r7 + a[i + 7]
            i += 8
        res = ((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7))
        while i < n:
            res = res + a[i]
            i += 1
        return res
    n2 = n // 2
    n2 -= n2 % 8
    return _pairwise_sum(a, n2) + _pairwise_sum(a + n2, n - n2)


def pairwise_sum(const double[::1] a):
    """`_pairwise_sum` of a vector (for the tests against numpy)."""
    return _pairwise_sum(&a[0] if a.shape[0] > 0 else NULL, a.shape[0])


def tpm_attraction(
    const double[:, ::1] tpm,
    const unsigned char[:, ::1] blocked,
    const long[:, ::1] cells,
    double k_att,
    double threshold,
    double range_km,
    double cell_km_x,
    double cell_km_y,
    double[:, ::1] out,
):
    """(R5) TPM attraction (U, 2) at `cells` into `out` (`vehicles.aco.tpm_attraction`).

    The sources are the cells above `threshold` outside the known threats, in
    ascending (ix, iy) order; each UAV's two sums run over all of them (an
    inactive source adds its signed zero) in numpy's pairwise order.
    """
    cdef Py_ssize_t nx = tpm.shape[0], ny = tpm.shape[1], n = cells.shape[0]
    cdef Py_ssize_t i, j, s, m = 0, u
    cdef double dx, dy, d, w, reach = range_km + 1e-9
    for i in range(nx):
        for j in range(ny):
            if tpm[i, j] > threshold and not blocked[i, j]:
                m += 1
    cdef long* sx = <long*>malloc((m if m > 0 else 1) * sizeof(long))
    cdef long* sy = <long*>malloc((m if m > 0 else 1) * sizeof(long))
    cdef double* px = <double*>malloc((m if m > 0 else 1) * sizeof(double))
    cdef double* py = <double*>malloc((m if m > 0 else 1) * sizeof(double))
    if sx == NULL or sy == NULL or px == NULL or py == NULL:
        free(sx); free(sy); free(px); free(py)
        raise MemoryError("tpm_attraction")
    with nogil:
        s = 0
        for i in range(nx):
            for j in range(ny):
                if tpm[i, j] > threshold and not blocked[i, j]:
                    sx[s] = i
                    sy[s] = j
                    s += 1
        for u in range(n):
            for s in range(m):
                dx = <double>(sx[s] - cells[u, 0]) * cell_km_x
                dy = <double>(sy[s] - cells[u, 1]) * cell_km_y
                d = hypot(dx, dy)
                if d > 0.0 and d <= reach:
                    w = k_att * tpm[sx[s], sy[s]] / d  # (R5)
                else:
                    w = 0.0
                px[s] = w * dx
                py[s] = w * dy
            out[u, 0] = _pairwise_sum(px, m)
            out[u, 1] = _pairwise_sum(py, m)
    free(sx); free(sy); free(px); free(py)


def disc_mass(
    const double[:, ::1] tpm, const long[:, ::1] cells, const long[:, ::1] disc, double[::1] out
):
    """TPM mass in the disc `disc` around each of `cells` (M, 2) into `out` (M,), 0 outside
    the grid (`vehicles.aco.disc_mass`: numpy's pairwise sum over the disc's cells)."""
    cdef Py_ssize_t nx = tpm.shape[0], ny = tpm.shape[1], k_n = disc.shape[0], c, k
    cdef long x, y
    cdef double* row = <double*>malloc((k_n if k_n > 0 else 1) * sizeof(double))
    if row == NULL:
        raise MemoryError("disc_mass")
    with nogil:
        for c in range(cells.shape[0]):
            for k in range(k_n):
                x = cells[c, 0] + disc[k, 0]
                y = cells[c, 1] + disc[k, 1]
                row[k] = tpm[x, y] if 0 <= x < nx and 0 <= y < ny else 0.0
            out[c] = _pairwise_sum(row, k_n)
    free(row)
