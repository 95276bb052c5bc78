# cython: language_level=3, boundscheck=False, wraparound=False, cdivision=True
# cython: initializedcheck=False, nonecheck=False
"""Compiled rules of the HAPF-ACO baseline: the maps (R2)-(R4), the force (R5), the ACS rule (R6)-(R8).

`vehicles.aco_maps` and `vehicles.aco` document the rules; these loops
compute the bits of their numpy forms (release 0.2) in the same order of operations (the separable 3 x 3
box sum adds the cell, the one before it, then the one after it, along x and
then along y, as the array shifts do), and `tests/vehicles/test_aco_kernels.py`
checks them against those forms bit for bit. One call per snapshot
instead of about twenty numpy calls on whole grids, and two per decision of
all UAVs (`candidate_weights`, `acs_choose`) instead of about forty on (U, 8) arrays. The typed signatures are
in `_aco.pyi`.
"""

cimport cython
from libc.math cimport hypot, isnan, sqrt
from cpython.sequence cimport PySequence_GetItem
from libc.stdlib cimport free, malloc

from vehicles._kernels cimport (
    _candidate_rows, _release_rows, _repulsion_rows, _resolve, _snapshot_close_rows,
)

# The whole-grid loops of a snapshot in C, compiled twice: for AVX2 and for the baseline,
# the loader picking one for the CPU (GCC's target_clones). Four doubles per instruction
# instead of two; the same additions and products in the same order (no contraction into
# fused multiply-adds: setup.py builds with -ffp-contract=off), so the same bits. The two
# loops that need AVX2 by name (a gather, a movemask: `aco_pull`, `aco_sources`) are
# intrinsics in a function compiled for AVX2, run when the CPU has it, else plain C.
cdef extern from *:
    """
    #if defined(__GNUC__) && defined(__x86_64__) && !defined(__clang__) && defined(__GLIBC__)
    #define ACO_CLONES __attribute__((target_clones("avx2", "default")))
    #else
    #define ACO_CLONES
    #endif
    ACO_CLONES static void aco_add3(const double* a, const double* b, const double* c,
                                    double* restrict out, Py_ssize_t n) {
        #pragma GCC unroll 4
        for (Py_ssize_t k = 0; k < n; k++) out[k] = (a[k] + b[k]) + c[k];
    }
    ACO_CLONES static void aco_add2(const double* a, const double* b, double* restrict out,
                                    Py_ssize_t n) {
        #pragma GCC unroll 4
        for (Py_ssize_t k = 0; k < n; k++) out[k] = a[k] + b[k];
    }
    ACO_CLONES static void aco_diffuse(double* restrict p, const double* restrict r,
                                       Py_ssize_t n, double kept, double share) {
        #pragma GCC unroll 4
        for (Py_ssize_t j = 0; j < n; j++)
            p[j] = kept * p[j] + share * (((r[j] + r[j - 1]) + r[j + 1]) - p[j]);
    }
    ACO_CLONES static void aco_relax(double* t, Py_ssize_t n, double keep, double rest) {
        #pragma GCC unroll 4
        for (Py_ssize_t k = 0; k < n; k++) t[k] = keep * t[k] + rest;
    }
    /* tau_0 + f (t - tau_0) written as tau_0 - f (tau_0 - t): the same number (x - y is
       -(y - x) exactly, and a + -b is a - b), with t the second operand of a subtraction,
       which the instruction reads from memory: one load fewer per four cells. */
    ACO_CLONES static void aco_relax_skipped(double* t, Py_ssize_t n, double keep,
                                             double rest, double tau0, double factor) {
        if (factor == 1.0) {  /* no iteration skipped: 1 x is x */
            #pragma GCC unroll 4
            for (Py_ssize_t k = 0; k < n; k++) t[k] = keep * (tau0 - (tau0 - t[k])) + rest;
        } else {
            #pragma GCC unroll 4
            for (Py_ssize_t k = 0; k < n; k++)
                t[k] = keep * (tau0 - factor * (tau0 - t[k])) + rest;
        }
    }
    /* One block of numpy's pairwise sum, 8 <= n <= 128: eight accumulators (a[k], then
       + a[k + 8], + a[k + 16], ... each), combined as ((0 + 1) + (2 + 3)) + ((4 + 5) + (6 + 7)),
       then the n % 8 last ones added in turn. The accumulators are two vectors of four:
       the same additions in the same order. */
    ACO_CLONES static double aco_pairwise_block(const double* a, Py_ssize_t n) {
        double r[8], res;
        Py_ssize_t i, k, stop = n - n % 8;
        for (k = 0; k < 8; k++) r[k] = a[k];
        for (i = 8; i < stop; i += 8)
            for (k = 0; k < 8; k++) r[k] = r[k] + a[i + k];
        res = ((r[0] + r[1]) + (r[2] + r[3])) + ((r[4] + r[5]) + (r[6] + r[7]));
        for (i = stop; i < n; i++) res = res + a[i];
        return res;
    }
    /* `aco_pairwise_block` of centre[offset[0]], ..., centre[offset[n - 1]] (8 <= n <= 128):
       the TPM mass of a disc, read where it lies. */
    static double aco_disc_block(const double* centre, const Py_ssize_t* offset,
                                 Py_ssize_t n) {
        double r[8], res;
        Py_ssize_t i, k, stop = n - n % 8;
        for (k = 0; k < 8; k++) r[k] = centre[offset[k]];
        for (i = 8; i < stop; i += 8)
            for (k = 0; k < 8; k++) r[k] = r[k] + centre[offset[i + k]];
        res = ((r[0] + r[1]) + (r[2] + r[3])) + ((r[4] + r[5]) + (r[6] + r[7]));
        for (i = stop; i < n; i++) res = res + centre[offset[i]];
        return res;
    }
    /* (R5) the pull w dx, w dy of n sources (cells sx, sy; k_att p_c in ks) on a UAV at cell
       (cx, cy) in the grid: w = ks / d within reach (0 < d <= reach), else 0, d from the
       distance table (rows of `stride` entries) at |sx - cx|, |sy - cy|. The AVX2 form takes
       four sources per step, the table read by a gather: lane by lane the scalar operations
       (the integer offsets and their conversions are exact). */
    static void aco_pull_scalar(const int* sx, const int* sy, const double* ks, Py_ssize_t n,
                                int cx, int cy, double cell_x, double cell_y,
                                const double* table, Py_ssize_t stride, double reach,
                                double* px, double* py) {
        for (Py_ssize_t s = 0; s < n; s++) {
            int di = sx[s] - cx, dj = sy[s] - cy;
            double dx = (double)di * cell_x, dy = (double)dj * cell_y;
            double d = table[(Py_ssize_t)(di >= 0 ? di : -di) * stride + (dj >= 0 ? dj : -dj)];
            double w = ks[s] / (d > 0.0 ? d : 1.0);
            w = d > 0.0 && d <= reach ? w : 0.0;
            px[s] = w * dx;
            py[s] = w * dy;
        }
    }
    #if defined(__GNUC__) && defined(__x86_64__) && !defined(__clang__) && defined(__GLIBC__)
    #include <immintrin.h>
    #define ACO_PULL_AVX2 1
    __attribute__((target("avx2")))
    static void aco_pull_avx2(const int* sx, const int* sy, const double* ks, Py_ssize_t n,
                              int cx, int cy, double cell_x, double cell_y,
                              const double* table, Py_ssize_t stride, double reach,
                              double* px, double* py) {
        Py_ssize_t s = 0;
        const __m128i cx4 = _mm_set1_epi32(cx), cy4 = _mm_set1_epi32(cy);
        const __m128i stride4 = _mm_set1_epi32((int)stride);
        const __m256d cellx4 = _mm256_set1_pd(cell_x), celly4 = _mm256_set1_pd(cell_y);
        const __m256d zero4 = _mm256_setzero_pd(), one4 = _mm256_set1_pd(1.0);
        const __m256d reach4 = _mm256_set1_pd(reach);
        for (; s + 4 <= n; s += 4) {
            __m128i di = _mm_sub_epi32(_mm_loadu_si128((const __m128i*)(sx + s)), cx4);
            __m128i dj = _mm_sub_epi32(_mm_loadu_si128((const __m128i*)(sy + s)), cy4);
            __m256d dx = _mm256_mul_pd(_mm256_cvtepi32_pd(di), cellx4);
            __m256d dy = _mm256_mul_pd(_mm256_cvtepi32_pd(dj), celly4);
            __m128i at = _mm_add_epi32(_mm_mullo_epi32(_mm_abs_epi32(di), stride4),
                                       _mm_abs_epi32(dj));
            __m256d d = _mm256_i32gather_pd(table, at, 8);
            __m256d pos = _mm256_cmp_pd(d, zero4, _CMP_GT_OQ);
            __m256d w = _mm256_div_pd(_mm256_loadu_pd(ks + s), _mm256_blendv_pd(one4, d, pos));
            w = _mm256_and_pd(w, _mm256_and_pd(pos, _mm256_cmp_pd(d, reach4, _CMP_LE_OQ)));
            _mm256_storeu_pd(px + s, _mm256_mul_pd(w, dx));
            _mm256_storeu_pd(py + s, _mm256_mul_pd(w, dy));
        }
        aco_pull_scalar(sx + s, sy + s, ks + s, n - s, cx, cy, cell_x, cell_y, table, stride,
                        reach, px + s, py + s);
    }
    #endif
    static void aco_pull(const int* sx, const int* sy, const double* ks, Py_ssize_t n,
                         int cx, int cy, double cell_x, double cell_y, const double* table,
                         Py_ssize_t stride, double reach, double* px, double* py) {
    #ifdef ACO_PULL_AVX2
        if (__builtin_cpu_supports("avx2")) {
            aco_pull_avx2(sx, sy, ks, n, cx, cy, cell_x, cell_y, table, stride, reach, px, py);
            return;
        }
    #endif
        aco_pull_scalar(sx, sy, ks, n, cx, cy, cell_x, cell_y, table, stride, reach, px, py);
    }
    /* The indices j of t[0 .. n) with t[j] > threshold and not b[j], ascending, into cols;
       their number. Blocks of 32 cells with one test each: most hold no source (AVX2: the
       block's largest values against the threshold, then the lanes above it). */
    static Py_ssize_t aco_sources_scalar(const double* t, const unsigned char* b,
                                         Py_ssize_t n, double threshold, long* cols) {
        Py_ssize_t m = 0, j0 = 0, j;
        for (; j0 + 32 <= n; j0 += 32) {
            int any = 0;
            for (j = j0; j < j0 + 32; j++) any |= t[j] > threshold;
            if (!any) continue;
            for (j = j0; j < j0 + 32; j++)
                if (t[j] > threshold && !b[j]) cols[m++] = j;
        }
        for (j = j0; j < n; j++)
            if (t[j] > threshold && !b[j]) cols[m++] = j;
        return m;
    }
    #ifdef ACO_PULL_AVX2
    __attribute__((target("avx2")))
    static Py_ssize_t aco_sources_avx2(const double* t, const unsigned char* b, Py_ssize_t n,
                                       double threshold, long* cols) {
        Py_ssize_t m = 0, j0 = 0, j, k;
        const __m256d limit = _mm256_set1_pd(threshold);
        for (; j0 + 32 <= n; j0 += 32) {
            /* the block's largest cell per lane: max(x, top) keeps top where x is NaN, and
               top starts at -inf, so it is never NaN and a cell above the threshold shows */
            __m256d top = _mm256_set1_pd(-__builtin_inf());
            for (k = 0; k < 32; k += 4) top = _mm256_max_pd(_mm256_loadu_pd(t + j0 + k), top);
            __m256d hit = _mm256_cmp_pd(top, limit, _CMP_GT_OQ);
            if (_mm256_testz_pd(hit, hit)) continue;
            for (k = 0; k < 32; k += 4) {
                int lanes = _mm256_movemask_pd(_mm256_cmp_pd(_mm256_loadu_pd(t + j0 + k), limit,
                                                             _CMP_GT_OQ));
                while (lanes) {
                    j = j0 + k + __builtin_ctz(lanes);
                    lanes &= lanes - 1;
                    if (!b[j]) cols[m++] = j;
                }
            }
        }
        for (j = j0; j < n; j++)
            if (t[j] > threshold && !b[j]) cols[m++] = j;
        return m;
    }
    #endif
    static Py_ssize_t aco_sources(const double* t, const unsigned char* b, Py_ssize_t n,
                                  double threshold, long* cols) {
    #ifdef ACO_PULL_AVX2
        if (__builtin_cpu_supports("avx2"))
            return aco_sources_avx2(t, b, n, threshold, cols);
    #endif
        return aco_sources_scalar(t, b, n, threshold, cols);
    }
    /* (R3) the looks and (R4) the reduction of the cells base + offset[k] (k < n) of a disc
       inside the grid, each cell once: one with n_d = n_e = 0 is done already (or was never
       counted) and stays; the others get `_look` and `_reduce` of `_aco.pyx`, the same
       operations, and their counts back to 0. The AVX2 form takes four cells at a time
       (the cells of one disc are distinct), read by gathers, lane by lane the scalar
       operations, the results written back one lane at a time. */
    static inline void aco_look_cell(double* p, double* t, long* nd, long* ne, Py_ssize_t i,
                                     const double* dp, const double* mp, const double* fp,
                                     const double* rp, double xi, double tau_min) {
        long a = nd[i], b = ne[i];
        double q, num, den, v, r;
        if (a == 0 && b == 0) return;
        q = p[i];
        if (a <= 0 && b <= 0) {
            v = q;
        } else {
            num = (dp[a] * mp[b]) * q;
            den = num + (fp[a] * rp[b]) * (1.0 - q);
            v = den > 0.0 ? num / den : q;
            if (v < 0.0) v = 0.0;
            else if (v > 1.0) v = 1.0;
        }
        p[i] = v;
        r = (1.0 - xi) * t[i];
        t[i] = !(r < tau_min) ? r : tau_min;
        nd[i] = 0;
        ne[i] = 0;
    }
    static void aco_looks_scalar(double* p, double* t, long* nd, long* ne,
                                 const Py_ssize_t* offset, Py_ssize_t n, Py_ssize_t base,
                                 const double* dp, const double* mp, const double* fp,
                                 const double* rp, double xi, double tau_min) {
        for (Py_ssize_t k = 0; k < n; k++)
            aco_look_cell(p, t, nd, ne, base + offset[k], dp, mp, fp, rp, xi, tau_min);
    }
    #ifdef ACO_PULL_AVX2
    __attribute__((target("avx2")))
    static void aco_looks_avx2(double* p, double* t, long* nd, long* ne,
                               const Py_ssize_t* offset, Py_ssize_t n, Py_ssize_t base,
                               const double* dp, const double* mp, const double* fp,
                               const double* rp, double xi, double tau_min) {
        Py_ssize_t k = 0;
        int l, todo, neg;
        long long at[4];
        double pv[4], tv[4];
        const __m256i base4 = _mm256_set1_epi64x((long long)base);
        const __m256d one4 = _mm256_set1_pd(1.0), zero4 = _mm256_setzero_pd();
        const __m256d keep4 = _mm256_set1_pd(1.0 - xi), floor4 = _mm256_set1_pd(tau_min);
        for (; k + 4 <= n; k += 4) {
            __m256i idx = _mm256_add_epi64(base4,
                                           _mm256_loadu_si256((const __m256i*)(offset + k)));
            __m256i a = _mm256_i64gather_epi64((const long long*)nd, idx, 8);
            __m256i b = _mm256_i64gather_epi64((const long long*)ne, idx, 8);
            __m256i ab = _mm256_or_si256(a, b);
            todo = ~_mm256_movemask_pd(_mm256_castsi256_pd(
                _mm256_cmpeq_epi64(ab, _mm256_setzero_si256()))) & 15;
            if (!todo) continue;  /* all four done already */
            neg = _mm256_movemask_pd(_mm256_castsi256_pd(ab));  /* a count below 0: scalar */
            _mm256_storeu_si256((__m256i*)at, idx);
            if (neg) {
                for (l = 0; l < 4; l++)
                    aco_look_cell(p, t, nd, ne, (Py_ssize_t)at[l], dp, mp, fp, rp, xi,
                                  tau_min);
                continue;
            }
            __m256d q = _mm256_i64gather_pd(p, idx, 8);
            __m256d num = _mm256_mul_pd(_mm256_mul_pd(_mm256_i64gather_pd(dp, a, 8),
                                                      _mm256_i64gather_pd(mp, b, 8)), q);
            __m256d den = _mm256_add_pd(num, _mm256_mul_pd(
                _mm256_mul_pd(_mm256_i64gather_pd(fp, a, 8), _mm256_i64gather_pd(rp, b, 8)),
                _mm256_sub_pd(one4, q)));
            __m256d v = _mm256_blendv_pd(q, _mm256_div_pd(num, den),
                                         _mm256_cmp_pd(den, zero4, _CMP_GT_OQ));
            v = _mm256_blendv_pd(v, zero4, _mm256_cmp_pd(v, zero4, _CMP_LT_OQ));
            v = _mm256_blendv_pd(v, one4, _mm256_cmp_pd(v, one4, _CMP_GT_OQ));
            __m256d r = _mm256_mul_pd(keep4, _mm256_i64gather_pd(t, idx, 8));
            r = _mm256_blendv_pd(r, floor4, _mm256_cmp_pd(r, floor4, _CMP_LT_OQ));
            _mm256_storeu_pd(pv, v);
            _mm256_storeu_pd(tv, r);
            for (l = 0; l < 4; l++) {
                if (!(todo >> l & 1)) continue;
                p[at[l]] = pv[l];
                t[at[l]] = tv[l];
                nd[at[l]] = 0;
                ne[at[l]] = 0;
            }
        }
        aco_looks_scalar(p, t, nd, ne, offset + k, n - k, base, dp, mp, fp, rp, xi, tau_min);
    }
    #endif
    static void aco_looks(double* p, double* t, long* nd, long* ne, const Py_ssize_t* offset,
                          Py_ssize_t n, Py_ssize_t base, const double* dp, const double* mp,
                          const double* fp, const double* rp, double xi, double tau_min) {
    #ifdef ACO_PULL_AVX2
        if (__builtin_cpu_supports("avx2")) {
            aco_looks_avx2(p, t, nd, ne, offset, n, base, dp, mp, fp, rp, xi, tau_min);
            return;
        }
    #endif
        aco_looks_scalar(p, t, nd, ne, offset, n, base, dp, mp, fp, rp, xi, tau_min);
    }
    /* The products w dx of the sources that do not pull (w = +0.0): -0.0 for the `before`
       first ones, left of the UAV (dx < 0), else +0.0. */
    ACO_CLONES static void aco_split_zeros(double* out, Py_ssize_t before, Py_ssize_t n) {
        for (Py_ssize_t k = 0; k < n; k++) out[k] = k < before ? -0.0 : 0.0;
    }
    ACO_CLONES static void aco_signed_zeros(const int* sy, int cy, double* out, Py_ssize_t n) {
        for (Py_ssize_t k = 0; k < n; k++) out[k] = sy[k] < cy ? -0.0 : 0.0;
    }
    """
    void aco_add3(const double* a, const double* b, const double* c, double* out,
                  Py_ssize_t n) noexcept nogil
    void aco_add2(const double* a, const double* b, double* out, Py_ssize_t n) noexcept nogil
    void aco_diffuse(double* p, const double* r, Py_ssize_t n, double kept,
                     double share) noexcept nogil
    void aco_relax(double* t, Py_ssize_t n, double keep, double rest) noexcept nogil
    void aco_relax_skipped(double* t, Py_ssize_t n, double keep, double rest, double tau0,
                           double factor) noexcept nogil
    Py_ssize_t aco_sources(const double* t, const unsigned char* b, Py_ssize_t n,
                           double threshold, long* cols) noexcept nogil
    double aco_pairwise_block(const double* a, Py_ssize_t n) noexcept nogil
    double aco_disc_block(const double* centre, const Py_ssize_t* offset,
                          Py_ssize_t n) noexcept nogil
    void aco_looks(double* p, double* t, long* nd, long* ne, const Py_ssize_t* offset,
                   Py_ssize_t n, Py_ssize_t base, const double* dp, const double* mp,
                   const double* fp, const double* rp, double xi, double tau_min) noexcept nogil
    void aco_split_zeros(double* out, Py_ssize_t before, Py_ssize_t n) noexcept nogil
    void aco_signed_zeros(const int* sy, int cy, double* out, Py_ssize_t n) noexcept nogil
    void aco_pull(const int* sx, const int* sy, const double* ks, Py_ssize_t n, int cx, int cy,
                  double cell_x, double cell_y, const double* table, Py_ssize_t stride,
                  double reach, double* px, double* py) noexcept nogil


cdef void _rows3(const double[:, ::1] g, double* rows) noexcept nogil:
    """The x half of `vehicles.aco_maps._box3` of g into rows (nx * ny): the cell, plus the
    one before, plus the one after, along x.

    The interior rows run as one loop without a test (`aco_add3`), the first
    and the last as another (`aco_add2`): the same additions in the same order.
    """
    cdef Py_ssize_t nx = g.shape[0], ny = g.shape[1], j
    if nx > 2:
        aco_add3(&g[1, 0], &g[0, 0], &g[2, 0], rows + ny, (nx - 2) * ny)
    if nx > 1 and ny > 0:  # the first row has no row before it, the last none after it
        aco_add2(&g[0, 0], &g[1, 0], rows, ny)
        aco_add2(&g[nx - 1, 0], &g[nx - 2, 0], rows + (nx - 1) * ny, ny)
    elif nx == 1:
        for j in range(ny):
            rows[j] = g[0, j]


cdef inline double _kept(
    Py_ssize_t i, Py_ssize_t j, Py_ssize_t nx, Py_ssize_t ny, double diffusion, double share
) noexcept nogil:
    """(R2) the share a cell keeps: 1 - d plus d / 8 per cell of its 3 x 3 block outside
    the grid (`_outside_neighbours`)."""
    cdef double outside = 9.0 - <double>((1 + (i > 0) + (i < nx - 1)) * (1 + (j > 0) + (j < ny - 1)))
    return (1.0 - diffusion) + share * outside


cdef inline double _box_y(const double* r, Py_ssize_t j, Py_ssize_t ny) noexcept nogil:
    """The y half of the 3 x 3 box sum at j of a row of x sums (the cell, before, after)."""
    cdef double v = r[j]
    if j > 0:
        v = v + r[j - 1]
    if j < ny - 1:
        v = v + r[j + 1]
    return v


cdef int _predict(double[:, ::1] tpm, long times, double diffusion, double* rows) noexcept nogil:
    """(R2) `times` predict steps of the TPM in place (scratch rows: nx * ny + 2 nx).

    Per cell ((1 - d) + (d / 8) o) p + (d / 8) (B - p), B the 3 x 3 box sum
    of the old map (x, then y); each row is written after the x sums of the
    whole map are taken, so the box reads only old values.
    """
    cdef Py_ssize_t nx = tpm.shape[0], ny = tpm.shape[1], i, j, t
    cdef double share = diffusion / 8.0
    cdef double b
    cdef double* p
    cdef double* r
    cdef double* edges = rows + nx * ny
    cdef double kept_inner = _kept(1, 1, 3, 3, diffusion, share)
    cdef bint flat = nx > 2 and ny > 2  # C order: row i + 1 follows row i
    for t in range(times):
        _rows3(tpm, rows)
        if flat:
            # the inner rows as one loop from (1, 1) to (nx - 2, ny - 2): their first and last
            # cells come out wrong there, so they are kept before and done after it
            for i in range(1, nx - 1):
                edges[2 * i] = tpm[i, 0]
                edges[2 * i + 1] = tpm[i, ny - 1]
            aco_diffuse(&tpm[1, 1], rows + ny + 1, (nx - 2) * ny - 2, kept_inner, share)
            for i in range(1, nx - 1):
                r = rows + i * ny
                b = _box_y(r, 0, ny)
                tpm[i, 0] = (_kept(i, 0, nx, ny, diffusion, share) * edges[2 * i]
                             + share * (b - edges[2 * i]))
                b = _box_y(r, ny - 1, ny)
                tpm[i, ny - 1] = (_kept(i, ny - 1, nx, ny, diffusion, share) * edges[2 * i + 1]
                                  + share * (b - edges[2 * i + 1]))
        for i in range(nx):
            if flat and 0 < i < nx - 1:
                continue
            p = &tpm[i, 0]
            r = rows + i * ny
            if ny > 2:  # (R2), j = 1 .. ny - 2 in one loop: one kept share along the row
                b = _box_y(r, 0, ny)
                p[0] = _kept(i, 0, nx, ny, diffusion, share) * p[0] + share * (b - p[0])
                aco_diffuse(p + 1, r + 1, ny - 2, _kept(i, 1, nx, ny, diffusion, share), share)
                j = ny - 1
                b = _box_y(r, j, ny)
                p[j] = _kept(i, j, nx, ny, diffusion, share) * p[j] + share * (b - p[j])
            else:
                for j in range(ny):
                    b = _box_y(r, j, ny)
                    p[j] = _kept(i, j, nx, ny, diffusion, share) * p[j] + share * (b - p[j])
    return 0


def tpm_predict(double[:, ::1] tpm, long times, double diffusion):
    """(R2) `times` predict steps of the TPM in place (`vehicles.aco_maps.tpm_predict`)."""
    cdef Py_ssize_t nx = tpm.shape[0], ny = tpm.shape[1]
    if times <= 0 or nx == 0 or ny == 0:
        return
    cdef double* rows = <double*>malloc((nx * ny + 2 * nx) * sizeof(double))
    if rows == NULL:
        raise MemoryError("tpm_predict")
    with nogil:
        _predict(tpm, times, diffusion, rows)
    free(rows)


cdef inline void _count(
    long cx, long cy, const long[:, ::1] disc, long[:, ::1] looks
) noexcept nogil:
    """Add one to every cell of `looks` in the disc around (cx, cy) (outside dropped)."""
    cdef Py_ssize_t nx = looks.shape[0], ny = looks.shape[1], k
    cdef long x, y
    for k in range(disc.shape[0]):
        x = cx + disc[k, 0]
        y = cy + disc[k, 1]
        if 0 <= x < nx and 0 <= y < ny:
            looks[x, y] += 1


cdef Py_ssize_t* _disc_offsets(const long[:, ::1] disc, Py_ssize_t row, long* reach) noexcept nogil:
    """The disc's cells as offsets disc[k, 0] row + disc[k, 1] into a C-ordered grid with rows
    of `row` cells (malloc'd, NULL when out of memory), and in reach[0], reach[1] how far it
    reaches along x and y: around (x, y) with reach[0] <= x < nx - reach[0] and reach[1] <=
    y < ny - reach[1] it lies inside the grid (`_inside`)."""
    cdef Py_ssize_t k, k_n = disc.shape[0]
    cdef Py_ssize_t* offset = <Py_ssize_t*>malloc((k_n if k_n > 0 else 1) * sizeof(Py_ssize_t))
    reach[0] = 0
    reach[1] = 0
    if offset == NULL:
        return NULL
    for k in range(k_n):
        offset[k] = disc[k, 0] * row + disc[k, 1]
        reach[0] = max(reach[0], disc[k, 0], -disc[k, 0])
        reach[1] = max(reach[1], disc[k, 1], -disc[k, 1])
    return offset


cdef inline bint _inside(long x, long y, Py_ssize_t nx, Py_ssize_t ny, const long* reach) noexcept nogil:
    """Whether the disc of `_disc_offsets` around (x, y) lies inside the nx x ny grid."""
    return reach[0] <= x < nx - reach[0] and reach[1] <= y < ny - reach[1]


def count_looks(
    const long[:, ::1] cells, const long[:, ::1] disc, long[:, ::1] looks
):
    """Add to `looks` (cells_x, cells_y) one per disc `disc` around each of `cells` (D, 2)
    covering a cell (`vehicles.aco_maps.disc_looks`; parts outside the area dropped)."""
    cdef Py_ssize_t d
    with nogil:
        for d in range(cells.shape[0]):
            _count(cells[d, 0], cells[d, 1], disc, looks)


cpdef long count_sensed_looks(
    const long[:, ::1] cells,
    const unsigned char[::1] detected,
    const long[:, ::1] disc,
    long[:, ::1] detection_looks,
    long[:, ::1] empty_looks,
) except -1:
    """Count the discs around `cells` (S, 2) into the all-zero grids: a `detected` one into
    `detection_looks`, the others into `empty_looks` (`disc_looks` of each part);
    `snapshot_maps` leaves them zero again.

    Returns 1 + the largest count in either grid: the length of the power
    tables of (R3) (`vehicles.aco_maps.tpm_update`).
    """
    cdef Py_ssize_t nx = empty_looks.shape[0], ny = empty_looks.shape[1], d, k, base
    cdef long top = 0, x, y, c
    cdef long reach[2]
    cdef Py_ssize_t* offset = NULL
    cdef long* looks
    cdef bint flat = (nx > 0 and ny > 0 and detection_looks.shape[0] == nx  # one index for both
                      and detection_looks.shape[1] == ny)
    if detected.shape[0] != cells.shape[0]:
        raise ValueError("count_sensed_looks: one detected flag per cell")
    if flat:
        offset = _disc_offsets(disc, ny, reach)
        if offset == NULL:
            raise MemoryError("count_sensed_looks")
    with nogil:
        for d in range(cells.shape[0]):
            if flat and _inside(cells[d, 0], cells[d, 1], nx, ny, reach):  # no test per cell
                looks = &detection_looks[0, 0] if detected[d] else &empty_looks[0, 0]
                base = cells[d, 0] * ny + cells[d, 1]
                for k in range(disc.shape[0]):
                    c = looks[base + offset[k]] + 1
                    looks[base + offset[k]] = c
                    if c > top:
                        top = c
                continue
            for k in range(disc.shape[0]):
                x = cells[d, 0] + disc[k, 0]
                y = cells[d, 1] + disc[k, 1]
                if 0 <= x < nx and 0 <= y < ny:
                    if detected[d]:
                        detection_looks[x, y] += 1
                        c = detection_looks[x, y]
                    else:
                        empty_looks[x, y] += 1
                        c = empty_looks[x, y]
                    if c > top:
                        top = c
    free(offset)
    return top + 1


cdef inline double _look(
    double p, long n_d, long n_e, const double* detect_pow, const double* miss_pow,
    const double* false_pow, const double* reject_pow,
) noexcept nogil:
    """(R3) one cell after n_d detections and n_e empty looks (unchanged without a look)."""
    cdef double num, den, v
    if n_d <= 0 and n_e <= 0:
        return p
    num = (detect_pow[n_d] * miss_pow[n_e]) * p  # (R3)
    den = num + (false_pow[n_d] * reject_pow[n_e]) * (1.0 - p)
    v = num / den if den > 0.0 else p
    if v < 0.0:
        v = 0.0
    elif v > 1.0:
        v = 1.0
    return v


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
    with nogil:
        for i in range(nx):
            for j in range(ny):
                tpm[i, j] = _look(tpm[i, j], detection_looks[i, j], empty_looks[i, j],
                                  &detect_pow[0], &miss_pow[0], &false_pow[0], &reject_pow[0])


cdef inline double _relax(
    double t, double skipped_factor, bint relax_skipped, double tau0, double rho
) noexcept nogil:
    """(R4) the relaxation of one cell: the skipped iterations' tau_0 + f (tau - tau_0), then
    one iteration."""
    if relax_skipped:
        t = tau0 + skipped_factor * (t - tau0)
    return (1.0 - rho) * t + rho * tau0  # (R4) over the whole area


cdef inline double _reduce(double t, double xi, double tau_min) noexcept nogil:
    """(R4) the reduction of a cell in a sensor disc: max((1 - xi) tau, tau_min)."""
    cdef double reduced = (1.0 - xi) * t
    return reduced if not reduced < tau_min else tau_min  # np.maximum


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
    with nogil:
        for i in range(nx):
            for j in range(ny):
                tau[i, j] = _relax(tau[i, j], skipped_factor, relax_skipped, tau0, rho)
                if searched[i, j]:
                    tau[i, j] = _reduce(tau[i, j], xi, tau_min)


cdef void _relax_all(
    double[:, ::1] tau, double skipped_factor, bint relax_skipped, double tau0, double rho
) noexcept nogil:
    """(R4) `_relax` of every cell, as one vectorised loop (the same operations: 1 - rho and
    rho tau_0 are the same numbers computed once as per cell)."""
    cdef Py_ssize_t n = tau.shape[0] * tau.shape[1]
    cdef double keep = 1.0 - rho, rest = rho * tau0
    if n == 0:
        return
    if relax_skipped:
        aco_relax_skipped(&tau[0, 0], n, keep, rest, tau0, skipped_factor)
    else:
        aco_relax(&tau[0, 0], n, keep, rest)


cpdef void snapshot_maps(
    double[:, ::1] tpm,
    long times,
    double diffusion,
    const long[:, ::1] cells,
    const long[:, ::1] disc,
    long[:, ::1] detection_looks,
    long[:, ::1] empty_looks,
    const double[::1] detect_pow,
    const double[::1] miss_pow,
    const double[::1] false_pow,
    const double[::1] reject_pow,
    double[:, ::1] tau,
    double skipped_factor,
    bint relax_skipped,
    double tau0,
    double rho,
    double xi,
    double tau_min,
):
    """Both maps of `AcoPlanner.after_sensing` in place, in one call: `times` (R2) predict
    steps; the (R4) relaxation of every cell; then, once per cell of the discs around
    `cells` (counted by `count_sensed_looks`), the (R3) looks (`tpm_update`) and the (R4)
    reduction (`pheromone_update`). The look grids are left zero."""
    cdef Py_ssize_t nx = tpm.shape[0], ny = tpm.shape[1], d, k, i, base
    cdef long x, y
    cdef long reach[2]
    cdef double* rows = NULL
    cdef Py_ssize_t* offset = NULL
    cdef double* p = NULL
    cdef double* t = NULL
    cdef long* n_d = NULL
    cdef long* n_e = NULL
    cdef const double* dp = &detect_pow[0]
    cdef const double* mp = &miss_pow[0]
    cdef const double* fp = &false_pow[0]
    cdef const double* rp = &reject_pow[0]
    cdef bint flat = (nx > 0 and ny > 0 and tau.shape[0] == nx and tau.shape[1] == ny  # one index
                      and detection_looks.shape[0] == nx and detection_looks.shape[1] == ny
                      and empty_looks.shape[0] == nx and empty_looks.shape[1] == ny)
    if flat:
        offset = _disc_offsets(disc, ny, reach)
        if offset == NULL:
            raise MemoryError("snapshot_maps")
    if times > 0 and nx > 0 and ny > 0:
        rows = <double*>malloc((nx * ny + 2 * nx) * sizeof(double))  # `_predict`'s scratch
        if rows == NULL:
            free(offset)
            raise MemoryError("snapshot_maps")
    with nogil:
        if rows != NULL:
            _predict(tpm, times, diffusion, rows)  # (R2)
        _relax_all(tau, skipped_factor, relax_skipped, tau0, rho)  # (R4)
        if flat:
            p = &tpm[0, 0]
            t = &tau[0, 0]
            n_d = &detection_looks[0, 0]
            n_e = &empty_looks[0, 0]
        for d in range(cells.shape[0]):
            if flat and _inside(cells[d, 0], cells[d, 1], nx, ny, reach):  # no test per cell
                base = cells[d, 0] * ny + cells[d, 1]
                aco_looks(p, t, n_d, n_e, offset, disc.shape[0], base, dp, mp, fp, rp, xi,
                          tau_min)  # (R3) and (R4) in a sensor disc, as below
                continue
            for k in range(disc.shape[0]):
                x = cells[d, 0] + disc[k, 0]
                y = cells[d, 1] + disc[k, 1]
                if not (0 <= x < nx and 0 <= y < ny):
                    continue
                if detection_looks[x, y] == 0 and empty_looks[x, y] == 0:
                    continue  # done already (or never counted)
                tpm[x, y] = _look(tpm[x, y], detection_looks[x, y], empty_looks[x, y], dp, mp,
                                  fp, rp)  # (R3)
                tau[x, y] = _reduce(tau[x, y], xi, tau_min)  # (R4) in a sensor disc
                detection_looks[x, y] = 0
                empty_looks[x, y] = 0
    free(rows)
    free(offset)


cdef double _pairwise_sum(const double* a, Py_ssize_t n) noexcept nogil:
    """Sum of a[0..n) in numpy's pairwise order (blocks of 128, eight accumulators), so a
    row sums to the bits of `ndarray.sum` over a contiguous axis."""
    cdef Py_ssize_t i, n2
    cdef double res
    if n < 8:
        res = 0.0
        for i in range(n):
            res = res + a[i]
        return res
    if n <= 128:
        return aco_pairwise_block(a, n)
    n2 = n // 2
    n2 -= n2 % 8
    return _pairwise_sum(a, n2) + _pairwise_sum(a + n2, n - n2)


def pairwise_sum(const double[::1] a):
    """`_pairwise_sum` of a vector (for the tests against numpy)."""
    return _pairwise_sum(&a[0] if a.shape[0] > 0 else NULL, a.shape[0])


def cell_distances(double cell_km_x, double cell_km_y, double[:, ::1] out):
    """out[a, b] = hypot(a cell_km_x, b cell_km_y): the centre distance of cells a apart along
    x and b along y, the table `tpm_attraction` reads instead of calling hypot per pair."""
    cdef Py_ssize_t a, b
    with nogil:
        for a in range(out.shape[0]):
            for b in range(out.shape[1]):
                out[a, b] = hypot(<double>a * cell_km_x, <double>b * cell_km_y)


cdef Py_ssize_t _sources(
    const double[:, ::1] tpm, const unsigned char[:, ::1] blocked, double threshold,
    double k_att, long* sx, long* sy, double* ks, long* row_start,
) noexcept nogil:
    """The (R5) sources, the cells above `threshold` outside the known threats, in ascending
    (ix, iy) order: their cells and k_att p_c into the buffers (room for every cell), and
    `row_start` (cells_x + 1): the sources of row i are row_start[i] .. row_start[i + 1] - 1.
    Returns their number."""
    cdef Py_ssize_t nx = tpm.shape[0], ny = tpm.shape[1], i, s, m = 0
    if nx == 0 or ny == 0:
        for i in range(nx + 1):
            row_start[i] = 0
        return 0
    m = aco_sources(&tpm[0, 0], &blocked[0, 0], nx * ny, threshold, sy)  # one scan
    i = 0
    for s in range(m):  # the flat indices into rows and columns
        while sy[s] >= (i + 1) * ny:  # the rows before this source's
            i += 1
            row_start[i] = s
        sx[s] = i
        sy[s] -= i * ny
        ks[s] = k_att * tpm[i, sy[s]]  # (R5): k_att p_c / d, left to right
    row_start[0] = 0
    while i < nx:
        i += 1
        row_start[i] = m
    return m


cdef long _reach_cells(const double* table, Py_ssize_t stride, Py_ssize_t n, double reach) noexcept nogil:
    """The first a >= 1 of the distance table's column 0 (rows `stride` apart) with
    table[a] > reach, or n: a source a cells away along x is beyond reach, whatever its
    offset along y (`tpm_attraction` looks one row further, in case hypot rounds below
    its leg)."""
    cdef Py_ssize_t a
    for a in range(1, n):
        if table[a * stride] > reach:
            return a
    return n


cpdef void tpm_attraction(
    const double[:, ::1] tpm,
    const unsigned char[:, ::1] blocked,
    const long[:, ::1] cells,
    double k_att,
    double threshold,
    double range_km,
    double cell_km_x,
    double cell_km_y,
    const double[:, ::1] distances_km,
    double[:, ::1] out,
):
    """(R5) TPM attraction (U, 2) at `cells` into `out` (`vehicles.aco.tpm_attraction`).

    The sources are the cells above `threshold` outside the known threats, in
    ascending (ix, iy) order; each UAV's two sums run over all of them (an
    inactive source adds its signed zero) in numpy's pairwise order. The
    distance of a source d cells away is `distances_km[|dx|, |dy|]`
    (`cell_distances`: hypot ignores the signs), or hypot beyond the table.

    With the whole area in the table, a UAV computes only the sources in the
    rows within reach (plus one), four at a time with AVX2 (`aco_pull`); every
    other source is out of reach and gets the signed zero w dx, w dy of w = 0
    written as such (-0.0 where the offset is negative), so that the sums add
    the same numbers in the same order as over all sources.
    """
    cdef Py_ssize_t nx = tpm.shape[0], ny = tpm.shape[1], n = cells.shape[0]
    cdef Py_ssize_t tx = distances_km.shape[0], ty = distances_km.shape[1]
    cdef Py_ssize_t s, m, u, s0, s1, cap = nx * ny if nx * ny > 0 else 1
    cdef long di, dj, cx, cy, wx = 0, r0, r1
    cdef int* sxi = NULL
    cdef int* syi = NULL
    cdef double dx, dy, d, w, reach = range_km + 1e-9
    cdef bint boxed = (tx >= nx and ty >= ny and tx > 0 and ty > 0  # int offsets into the table
                       and distances_km.strides[0] // sizeof(double) * tx < 2147483647)
    # one block for the sources (cells, gains) and the row starts, one for the products
    cdef long* sx = <long*>malloc(cap * (2 * sizeof(long) + sizeof(double))
                                  + (nx + 1) * sizeof(long))
    cdef long* sy = sx + cap
    cdef double* ks = <double*>(sy + cap)
    cdef long* row_start = <long*>(ks + cap)
    cdef double* px = NULL
    cdef double* py = NULL
    if sx == NULL:
        raise MemoryError("tpm_attraction")
    if blocked.shape[0] != nx or blocked.shape[1] != ny:
        free(sx)
        raise ValueError("tpm_attraction: blocked is not the TPM's grid")
    with nogil:
        m = _sources(tpm, blocked, threshold, k_att, sx, sy, ks, row_start)
    px = <double*>malloc((m + 1) * (2 * sizeof(double) + 2 * sizeof(int)))
    if px == NULL:
        free(sx)
        raise MemoryError("tpm_attraction")
    py = px + (m + 1)
    sxi = <int*>(py + (m + 1))
    syi = sxi + (m + 1)
    with nogil:
        if boxed:  # the rows within reach: |dx| <= wx cells
            wx = _reach_cells(&distances_km[0, 0], distances_km.strides[0] // sizeof(double),
                              tx, reach)
            for s in range(m):
                sxi[s] = sx[s]
                syi[s] = sy[s]
        for u in range(n):
            cx = cells[u, 0]
            cy = cells[u, 1]
            if boxed and 0 <= cx < nx and 0 <= cy < ny:
                # every |dx|, |dy| is in the table: no test but the range
                r0 = cx - wx if cx - wx > 0 else 0
                r1 = cx + wx if cx + wx < nx - 1 else nx - 1
                s0 = row_start[r0]
                s1 = row_start[r1 + 1]
                aco_split_zeros(px, s0, s0)  # w dx, w = 0: -0.0 left of the UAV
                aco_split_zeros(px + s1, 0, m - s1)
                aco_signed_zeros(syi, cy, py, s0)
                aco_signed_zeros(syi + s1, cy, py + s1, m - s1)
                aco_pull(sxi + s0, syi + s0, ks + s0, s1 - s0, cx, cy, cell_km_x, cell_km_y,
                         &distances_km[0, 0], distances_km.strides[0] // sizeof(double), reach,
                         px + s0, py + s0)  # (R5)
            else:
                for s in range(m):
                    di = sx[s] - cx
                    dj = sy[s] - cy
                    dx = <double>di * cell_km_x
                    dy = <double>dj * cell_km_y
                    if di < 0:
                        di = -di
                    if dj < 0:
                        dj = -dj
                    if di < tx and dj < ty:
                        d = distances_km[di, dj]
                    else:
                        d = hypot(dx, dy)
                    if d > 0.0 and d <= reach:
                        w = ks[s] / d  # (R5)
                    else:
                        w = 0.0
                    px[s] = w * dx
                    py[s] = w * dy
            out[u, 0] = _pairwise_sum(px, m)
            out[u, 1] = _pairwise_sum(py, m)
    free(sx)
    free(px)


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


# -- the ACS transition rule (vehicles/aco.py) -----------------------------------------

cdef int _check_rows(str name, Py_ssize_t rows, Py_ssize_t columns, Py_ssize_t want_rows) except -1:
    """Refuse arrays of the ACS rule that are not (U, 8) with U rows as the others."""
    if columns != 8 or rows != want_rows:
        raise ValueError(f"{name}: ({rows}, {columns}), expected ({want_rows}, 8)")
    return 0


cdef inline double _fast_power(double x, int code) noexcept nogil:
    """x ** e for numpy's fast-path exponents (`vehicles.aco.power_code`): 1 x, 2 x * x, 3 sqrt."""
    if code == 1:
        return x  # np.positive
    if code == 2:
        return x * x  # np.square
    return sqrt(x)  # np.sqrt


cdef inline double _eta(
    double mass, double ux, double uy, double hx, double hy, double epsilon
) noexcept nogil:
    """(R6) eta of one move (unit ux, uy) under the unit force (hx, hy) (0 without a force)."""
    cdef double cos = ux * hx + uy * hy  # the einsum, k in order
    if cos < -1.0:  # np.clip: a NaN stays NaN
        cos = -1.0
    elif cos > 1.0:
        cos = 1.0
    return (epsilon + mass) * (epsilon + 0.5 * (1.0 + cos))  # (R6)


cdef inline double _norm2(double fx, double fy) noexcept nogil:
    """np.linalg.norm of (fx, fy): sqrt of the sum of the squares, in order."""
    return sqrt(fx * fx + fy * fy)


def heuristic(
    const double[:, ::1] mass,
    const double[:, :, ::1] move_unit,
    const double[:, ::1] force,
    double epsilon,
    double[:, ::1] out,
):
    """(R6) eta (U, 8) into `out` from the disc masses (U, 8), the moves' unit vectors
    (U, 8, 2) and the force (U, 2) (`vehicles.aco.heuristic`)."""
    cdef Py_ssize_t u, j
    cdef double mag, hx, hy
    if (move_unit.shape[0] != mass.shape[0] or move_unit.shape[1] != mass.shape[1]
            or move_unit.shape[2] != 2 or force.shape[0] != mass.shape[0]
            or out.shape[0] != mass.shape[0] or out.shape[1] != mass.shape[1]):
        raise ValueError("heuristic: mass (U, C), move_unit (U, C, 2), force (U, 2), out (U, C)")
    with nogil:
        for u in range(mass.shape[0]):
            mag = _norm2(force[u, 0], force[u, 1])
            hx = force[u, 0] / (mag if mag > 0.0 else 1.0)
            hy = force[u, 1] / (mag if mag > 0.0 else 1.0)
            for j in range(mass.shape[1]):
                out[u, j] = _eta(mass[u, j], move_unit[u, j, 0], move_unit[u, j, 1], hx, hy,
                                 epsilon)


cpdef bint candidate_weights(
    const double[:, ::1] tpm,
    const double[:, ::1] pheromone,
    const long[:, :, ::1] cand_cells,
    const long[:, ::1] cand_headings,
    const double[:, ::1] unit,
    const long[:, ::1] disc,
    const double[:, ::1] force,
    double epsilon,
    int alpha_code,
    int beta_code,
    double[:, ::1] tau_out,
    double[:, ::1] eta_out,
    double[:, ::1] weight_out,
    double[::1] magnitude_out,
) except -1:
    """Per candidate j of each UAV (U, 8): tau_j, (R6) eta_j and, when both exponents have
    numpy's fast paths (codes > 0), the (R7) weight tau_j^alpha eta_j^beta; |F| (U,).

    tau_j is the pheromone at the candidate cell clipped into the grid, eta_j uses the
    TPM mass in the disc `disc` around the cell (`disc_mass`) and the move's unit vector
    `unit[heading]` (`vehicles.airframe.UNIT_DIRECTIONS`). Returns whether the weights
    were written; if not, the caller raises tau and eta to the powers with numpy.
    """
    cdef Py_ssize_t nx = tpm.shape[0], ny = tpm.shape[1], k_n = disc.shape[0], u, j, k
    cdef Py_ssize_t n = cand_cells.shape[0], stride = tpm.strides[0] // sizeof(double)
    cdef long x, y, h
    cdef long reach[2]
    cdef double mag, hx, hy, mass
    cdef bint fast = alpha_code > 0 and beta_code > 0
    _check_rows("cand_cells", n, cand_cells.shape[1], n)
    _check_rows("cand_headings", cand_headings.shape[0], cand_headings.shape[1], n)
    _check_rows("tau_out", tau_out.shape[0], tau_out.shape[1], n)
    _check_rows("eta_out", eta_out.shape[0], eta_out.shape[1], n)
    _check_rows("weight_out", weight_out.shape[0], weight_out.shape[1], n)
    if force.shape[0] != n or magnitude_out.shape[0] != n or unit.shape[0] != 8:
        raise ValueError("candidate_weights: force, magnitude_out need U rows, unit 8")
    cdef double* row = <double*>malloc((k_n if k_n > 0 else 1) * sizeof(double))
    cdef Py_ssize_t* offset = _disc_offsets(disc, stride, reach)
    if row == NULL or offset == NULL:
        free(row); free(offset)
        raise MemoryError("candidate_weights")
    with nogil:
        for u in range(n):
            mag = _norm2(force[u, 0], force[u, 1])
            magnitude_out[u] = mag
            hx = force[u, 0] / (mag if mag > 0.0 else 1.0)
            hy = force[u, 1] / (mag if mag > 0.0 else 1.0)
            for j in range(8):
                x = cand_cells[u, j, 0]
                y = cand_cells[u, j, 1]
                if 8 <= k_n <= 128 and _inside(x, y, nx, ny, reach):
                    mass = aco_disc_block(&tpm[x, y], offset, k_n)  # the disc inside: no tests
                else:
                    for k in range(k_n):
                        if 0 <= x + disc[k, 0] < nx and 0 <= y + disc[k, 1] < ny:
                            row[k] = tpm[x + disc[k, 0], y + disc[k, 1]]
                        else:
                            row[k] = 0.0
                    mass = _pairwise_sum(row, k_n)
                h = cand_headings[u, j]
                eta_out[u, j] = _eta(mass, unit[h, 0], unit[h, 1], hx, hy, epsilon)  # (R6)
                x = 0 if x < 0 else (nx - 1 if x > nx - 1 else x)
                y = 0 if y < 0 else (ny - 1 if y > ny - 1 else y)
                tau_out[u, j] = pheromone[x, y]
                if fast:  # (R7) numerator
                    weight_out[u, j] = (_fast_power(tau_out[u, j], alpha_code)
                                        * _fast_power(eta_out[u, j], beta_code))
    free(row)
    free(offset)
    return fast


cdef inline void _probabilities_row(
    const double* weight, const unsigned char* feasible, double* p
) noexcept nogil:
    """(R7) one row of 8: the feasible weights over their pairwise sum, else uniform."""
    cdef double w[8]
    cdef double total
    cdef long j, count = 0
    for j in range(8):
        w[j] = weight[j] if feasible[j] else 0.0
        count += feasible[j] != 0
    total = _pairwise_sum(w, 8)
    for j in range(8):
        if total > 0.0:
            p[j] = w[j] / total  # (R7)
        else:
            p[j] = (1.0 if feasible[j] else 0.0) / <double>(count if count > 1 else 1)


cdef inline long _select_row(const double* p, double draw0, double draw1, double q0) noexcept nogil:
    """(R8) one row of 8: argmax P (numpy's ties and NaN) with draw0 < q0, else the roulette."""
    cdef long j, exploit = 0, roulette = 0, last = 7
    cdef double best = p[0], cdf = 0.0
    if not isnan(best):
        for j in range(1, 8):
            if not p[j] <= best:
                best = p[j]
                exploit = j
                if isnan(best):
                    break
    for j in range(8):
        cdf = p[j] if j == 0 else cdf + p[j]  # np.cumsum
        if cdf <= draw1:
            roulette += 1
    # rounding can leave the cdf a hair below 1: no further than the last positive P
    for j in range(7, -1, -1):
        if p[j] > 0.0:
            last = j
            break
    if last < roulette:
        roulette = last
    return exploit if draw0 < q0 else roulette  # (R8)


def pair_tiers(const long[:, ::1] pair, long infeasible, long[:, ::1] out):
    """The tiers (U, 8) of the candidates' pairs without C_c (`vehicles.airframe`): 2 pair,
    `infeasible` for pair 3 and above."""
    cdef Py_ssize_t u, j
    with nogil:
        for u in range(pair.shape[0]):
            for j in range(pair.shape[1]):
                out[u, j] = infeasible if pair[u, j] >= 3 else 2 * pair[u, j]


cdef inline void _best_tier_row(const long* tier, long infeasible, unsigned char* best) noexcept nogil:
    """The candidates of a row's lowest tier, unless that is `infeasible`."""
    cdef long j, lowest = tier[0]
    for j in range(1, 8):
        if tier[j] < lowest:
            lowest = tier[j]
    for j in range(8):
        best[j] = tier[j] == lowest and tier[j] < infeasible


def best_tier(const long[:, ::1] tier, long infeasible, unsigned char[:, ::1] out):
    """The candidates (U, 8) of each UAV's best available tier (`vehicles.aco.best_tier`)."""
    cdef Py_ssize_t u
    _check_rows("tier", tier.shape[0], tier.shape[1], tier.shape[0])
    _check_rows("out", out.shape[0], out.shape[1], tier.shape[0])
    with nogil:
        for u in range(tier.shape[0]):
            _best_tier_row(&tier[u, 0], infeasible, &out[u, 0])


def transition_probabilities(
    const double[:, ::1] weight, const unsigned char[:, ::1] feasible, double[:, ::1] out
):
    """(R7) P (U, 8) from the weights tau^alpha eta^beta (`vehicles.aco.transition_probabilities`)."""
    cdef Py_ssize_t u
    _check_rows("weight", weight.shape[0], weight.shape[1], weight.shape[0])
    _check_rows("feasible", feasible.shape[0], feasible.shape[1], weight.shape[0])
    _check_rows("out", out.shape[0], out.shape[1], weight.shape[0])
    with nogil:
        for u in range(weight.shape[0]):
            _probabilities_row(&weight[u, 0], &feasible[u, 0], &out[u, 0])


def select(const double[:, ::1] p, const double[:, ::1] draws, double q0, long[::1] out):
    """(R8) the chosen candidate (U,) of each row of P (`vehicles.aco.select`)."""
    cdef Py_ssize_t u
    _check_rows("p", p.shape[0], p.shape[1], p.shape[0])
    if draws.shape[0] != p.shape[0] or draws.shape[1] != 2 or out.shape[0] != p.shape[0]:
        raise ValueError("select: draws (U, 2) and out (U,) for P (U, 8)")
    with nogil:
        for u in range(p.shape[0]):
            out[u] = _select_row(&p[u, 0], draws[u, 0], draws[u, 1], q0)


cpdef void acs_choose(
    const double[:, ::1] weight,
    const long[:, ::1] tier,
    const double[:, ::1] draws,
    double q0,
    long infeasible,
    double[:, ::1] p_out,
    double[:, ::1] preference_out,
):
    """(R7)-(R8) for each UAV: P over its best tier, the ACS pick, and the preference of
    `vehicles.aco.AcoPlanner.rank` (0 for the pick, 2 - P_j for the others)."""
    cdef Py_ssize_t n = weight.shape[0], u, j
    cdef long pick
    cdef unsigned char feasible[8]
    _check_rows("weight", n, weight.shape[1], n)
    _check_rows("tier", tier.shape[0], tier.shape[1], n)
    _check_rows("p_out", p_out.shape[0], p_out.shape[1], n)
    _check_rows("preference_out", preference_out.shape[0], preference_out.shape[1], n)
    if draws.shape[0] != n or draws.shape[1] != 2:
        raise ValueError("acs_choose: draws (U, 2) for weights (U, 8)")
    with nogil:
        for u in range(weight.shape[0]):
            _best_tier_row(&tier[u, 0], infeasible, feasible)
            _probabilities_row(&weight[u, 0], feasible, &p_out[u, 0])  # (R7)
            pick = _select_row(&p_out[u, 0], draws[u, 0], draws[u, 1], q0)  # (R8)
            for j in range(8):
                preference_out[u, j] = 2.0 - p_out[u, j]
            preference_out[u, pick] = 0.0


# -- the whole HAPF-ACO step of a set of UAVs, in one call -----------------------------

cpdef void aco_step(
    const long[::1] chain,
    const long[:, ::1] cells,
    const long[::1] headings,
    const unsigned char[::1] alive,
    double[:, ::1] goals_km,
    const double[:, ::1] thr_km,
    const double[::1] thr_r,
    double arrival_km,
    const unsigned char[:, ::1] blocked,
    const unsigned char[:, :, ::1] viable,
    long max_turn_steps,
    long rule,
    double d_min_km,
    double cell_km,
    double reach_km,
    long[:, ::1] occupied,
    const double[:, ::1] tpm,
    const double[:, ::1] pheromone,
    const double[:, ::1] distances_km,
    double k_att,
    double threshold,
    double range_km,
    double cell_km_y,
    const double[:, ::1] f_trp,
    const double[:, ::1] f_urp,
    const double[:, ::1] unit,
    const long[:, ::1] disc,
    double epsilon,
    int alpha_code,
    int beta_code,
    const double[:, ::1] draws,
    double q0,
    long infeasible,
    long[:, ::1] work_at,
    double[:, ::1] work_force,
    long[:, :, ::1] work_cells,
    long[:, ::1] work_headings,
    long[:, ::1] work_pair,
    long[:, ::1] work_tier,
    unsigned char[:, ::1] work_close,
    double[:, ::1] work_tau,
    double[:, ::1] work_eta,
    double[:, ::1] work_weight,
    double[:, ::1] work_p,
    double[:, ::1] work_pref,
    long[:, ::1] out_cells,
    long[::1] out_headings,
    long[::1] out_tier,
    double[::1] out_mag,
    long[::1] out_state,
):
    """`vehicles.aco.AcoPlanner.decide` in one call: the release check (`_kernels`), the
    candidates and their tiers (`vehicles.aco.AcoPlanner.tiers`), the force (R5') from the
    TPM attraction and the repulsion fields `f_trp`, `f_urp` (`_kernels.repulsion_at`), the
    weights (R6)-(R7) (`candidate_weights`), the ACS pick (R8) (`acs_choose`) and C_c
    (`_kernels.resolve`), each as its own function computes it. Only for exponents with
    numpy's fast paths (codes > 0). Raises ValueError if a goal is left after the release
    (HAPF-ACO has no cloud server). `cell_km` is the cells' side along x, `cell_km_y`
    along y (only the attraction reads it)."""
    cdef Py_ssize_t n = chain.shape[0], c, j
    if alpha_code <= 0 or beta_code <= 0:
        raise ValueError("aco_step: alpha and beta need numpy's fast paths (power_code > 0)")
    with nogil:
        _release_rows(chain, cells, cell_km, goals_km, thr_km, thr_r, arrival_km, out_state)
    for c in range(n):
        if not (isnan(goals_km[c, 0]) and isnan(goals_km[c, 1])):
            raise ValueError("hapf-aco has no cloud server: goals_km must be all NaN")
    with nogil:
        _candidate_rows(chain, cells, headings, blocked, viable, max_turn_steps, work_cells,
                        work_headings, work_pair)
        if rule == 1:  # "snapshot": C_c against the cells before the move enters the tier
            _snapshot_close_rows(chain, work_cells, cells, alive, d_min_km, cell_km, occupied,
                                 work_close)
        for c in range(n):
            for j in range(8):
                if work_pair[c, j] >= 3:
                    work_tier[c, j] = infeasible
                elif rule == 1:
                    work_tier[c, j] = 2 * work_pair[c, j] + work_close[c, j]
                else:
                    work_tier[c, j] = 2 * work_pair[c, j]
            work_at[c, 0] = cells[chain[c], 0]
            work_at[c, 1] = cells[chain[c], 1]
    tpm_attraction(tpm, blocked, work_at, k_att, threshold, range_km, cell_km, cell_km_y,
                   distances_km, work_force)  # (R5)
    with nogil:
        for c in range(n):  # (R5'): (F_att + F_trp) + F_urp
            work_force[c, 0] = (work_force[c, 0] + f_trp[c, 0]) + f_urp[c, 0]
            work_force[c, 1] = (work_force[c, 1] + f_trp[c, 1]) + f_urp[c, 1]
    candidate_weights(tpm, pheromone, work_cells, work_headings, unit, disc, work_force,
                      epsilon, alpha_code, beta_code, work_tau, work_eta, work_weight,
                      out_mag)  # (R6), (R7)
    acs_choose(work_weight, work_tier, draws, q0, infeasible, work_p, work_pref)  # (R8)
    _resolve(chain, work_cells, work_headings, work_pair, work_pref, cells, headings, alive,
             rule, d_min_km, cell_km, reach_km, occupied, out_cells, out_headings, out_tier)


# -- the per-run state of the kernels: what a step passes is only what changed ----------

import numpy as np

from vehicles._kernels import IapfParams


cdef class AcoWork:
    """The scratch and output arrays of `AcoStep.decide` for `n` UAVs, made once per n.

    `trp`, `urp` (n, 2) are the repulsion fields `decide` computes
    (`_kernels.repulsion_at`); `cells` (n, 2), `headings`, `tier`,
    `state` (n,) and `magnitude` (n,) hold the last decision (copy them: the
    next `decide` overwrites them).
    """

    cdef readonly object trp, urp, cells, headings, tier, magnitude, state
    cdef double[:, ::1] trp_v, urp_v, force, tau, eta, weight, p, pref, draws
    cdef long[:, ::1] at, cand_headings, pair, tiers, cells_v
    cdef long[:, :, ::1] cand_cells
    cdef unsigned char[:, ::1] close
    cdef long[::1] headings_v, tier_v, state_v
    cdef double[::1] magnitude_v

    def __reduce__(self):
        """Copies and pickles are fresh arrays of the same size (nothing is kept across steps)."""
        return AcoWork, (self.trp_v.shape[0],)

    def __init__(self, Py_ssize_t n):
        self.trp = np.empty((n, 2))
        self.urp = np.empty((n, 2))
        self.cells = np.empty((n, 2), dtype=np.int64)
        self.headings = np.empty(n, dtype=np.int64)
        self.tier = np.empty(n, dtype=np.int64)
        self.magnitude = np.empty(n)
        self.state = np.empty(n, dtype=np.int64)
        self.trp_v = self.trp
        self.urp_v = self.urp
        self.cells_v = self.cells
        self.headings_v = self.headings
        self.tier_v = self.tier
        self.magnitude_v = self.magnitude
        self.state_v = self.state
        self.force = np.empty((n, 2))
        self.draws = np.empty((n, 2))
        self.at = np.empty((n, 2), dtype=np.int64)
        self.cand_cells = np.empty((n, 8, 2), dtype=np.int64)
        self.cand_headings = np.empty((n, 8), dtype=np.int64)
        self.pair = np.empty((n, 8), dtype=np.int64)
        self.tiers = np.empty((n, 8), dtype=np.int64)
        self.close = np.empty((n, 8), dtype=np.uint8)
        self.tau = np.empty((n, 8))
        self.eta = np.empty((n, 8))
        self.weight = np.empty((n, 8))
        self.p = np.empty((n, 8))
        self.pref = np.empty((n, 8))


cdef class _Outputs:
    """Blocks of `slots` rows of `AcoStep.decide_knowledge`'s outputs for `n` UAVs: row s of
    each block is the s-th decision's (cells (n, 2), headings, tiers, |F|, assignment
    states, modes, all (n,)); `used` rows are taken. A decision gets views of its rows, so
    a block lives as long as one of them."""

    cdef readonly object cells, headings, tier, magnitude, state, mode
    cdef long[:, :, ::1] cells_v
    cdef long[:, ::1] headings_v, tier_v, state_v
    cdef double[:, ::1] magnitude_v
    cdef Py_ssize_t used, slots

    def __init__(self, Py_ssize_t n, long mode, Py_ssize_t slots=256):
        self.cells = np.empty((slots, n, 2), dtype=np.int64)
        self.headings = np.empty((slots, n), dtype=np.int64)
        self.tier = np.empty((slots, n), dtype=np.int64)
        self.magnitude = np.empty((slots, n))
        self.state = np.empty((slots, n), dtype=np.int64)
        self.mode = np.full((slots, n), mode, dtype=np.int64)
        self.cells_v = self.cells
        self.headings_v = self.headings
        self.tier_v = self.tier
        self.magnitude_v = self.magnitude
        self.state_v = self.state
        self.used = 0
        self.slots = slots

    def __reduce__(self):
        """Copies and pickles are fresh blocks (a decision's rows are its own already)."""
        return _Outputs, (self.cells.shape[1], int(self.mode.flat[0]) if self.mode.size else 0,
                          self.slots)


cdef class _Powers:
    """The (R3) power tables of one length (`vehicles.aco_maps.look_powers`), as views."""

    cdef const double[::1] detect, miss, false_, reject

    def __init__(self, tables):
        self.detect, self.miss, self.false_, self.reject = tables


cdef object _flags(object grid):
    """A boolean array as the uint8 view the kernels read (`vehicles.airframe.as_flags`)."""
    return np.ascontiguousarray(grid).view(np.uint8)


cdef class AcoStep:
    """The HAPF-ACO kernels of one run with its constants and per-run arrays bound once.

    `aco_step` and `count_sensed_looks` + `snapshot_maps` take about fifty
    arguments, and turning each array into a typed view costs about as much as
    a small kernel; this object converts the constants once, at the planner's
    construction, and the arrays a step reads (the knowledge's cells, the
    maps, the draws) only when the caller passes another object than the
    last time: a view of the same object sees its current contents, so the
    results are those of the plain functions, bit for bit. `look_powers` is
    `vehicles.aco_maps.look_powers` for the scenario's P_D, P_F: called once
    per table length; `params` the repulsion fields' `_kernels.IapfParams`.
    `decide` needs exponents with numpy's fast paths (`alpha_code`,
    `beta_code` > 0), as `aco_step`; `snapshot` does not.
    """

    cdef double arrival_km, d_min_km, cell_km, cell_km_y, reach_km, k_att, threshold
    cdef double range_km, epsilon, q0, diffusion, tau0, rho, xi, tau_min
    cdef long max_turn_steps, rule, infeasible
    cdef int alpha_code, beta_code
    cdef const double[:, ::1] unit, distances_km
    cdef const long[:, ::1] disc
    cdef long[:, ::1] detection_looks, empty_looks
    cdef object look_powers, params
    cdef list powers
    cdef dict arguments, works
    cdef object sensed_cells_of
    cdef const long[:, ::1] sensed_cells
    cdef long[:, ::1] gathered
    cdef unsigned char[::1] flags
    # the per-step arrays, kept while the caller passes the same object
    cdef object cells_of, headings_of, alive_of, thr_km_of, thr_r_of, blocked_of
    cdef object viable_of, occupied_of, tpm_of, pheromone_of, draws_of
    cdef const long[:, ::1] cells
    cdef const long[::1] headings
    cdef const unsigned char[::1] alive
    cdef const double[:, ::1] thr_km
    cdef const double[::1] thr_r
    cdef const unsigned char[:, ::1] blocked
    cdef const unsigned char[:, :, ::1] viable
    cdef long[:, ::1] occupied
    cdef double[:, ::1] tpm, pheromone
    cdef const double[:, :, ::1] draws_all

    def __init__(
        self, *, unit, disc, distances_km, cells_x, cells_y, arrival_km, max_turn_steps, rule,
        d_min_km, cell_km, cell_km_y, reach_km, k_att, threshold, range_km, epsilon,
        alpha_code, beta_code, q0, infeasible, diffusion, tau0, rho, xi, tau_min, look_powers,
        params,
    ):
        self.arguments = dict(
            unit=unit, disc=disc, distances_km=distances_km, cells_x=cells_x, cells_y=cells_y,
            arrival_km=arrival_km, max_turn_steps=max_turn_steps, rule=rule, d_min_km=d_min_km,
            cell_km=cell_km, cell_km_y=cell_km_y, reach_km=reach_km, k_att=k_att,
            threshold=threshold, range_km=range_km, epsilon=epsilon, alpha_code=alpha_code,
            beta_code=beta_code, q0=q0, infeasible=infeasible, diffusion=diffusion, tau0=tau0,
            rho=rho, xi=xi, tau_min=tau_min, look_powers=look_powers, params=params,
        )
        if not isinstance(params, IapfParams):
            raise TypeError("AcoStep: params must be an IapfParams")
        self.params = params
        self.unit = unit
        self.disc = disc
        self.distances_km = distances_km
        self.detection_looks = np.zeros((cells_x, cells_y), dtype=np.int64)
        self.empty_looks = np.zeros((cells_x, cells_y), dtype=np.int64)
        self.arrival_km = arrival_km
        self.max_turn_steps = max_turn_steps
        self.rule = rule
        self.d_min_km = d_min_km
        self.cell_km = cell_km
        self.cell_km_y = cell_km_y
        self.reach_km = reach_km
        self.k_att = k_att
        self.threshold = threshold
        self.range_km = range_km
        self.epsilon = epsilon
        self.alpha_code = alpha_code
        self.beta_code = beta_code
        self.q0 = q0
        self.infeasible = infeasible
        self.diffusion = diffusion
        self.tau0 = tau0
        self.rho = rho
        self.xi = xi
        self.tau_min = tau_min
        self.look_powers = look_powers
        self.powers = []
        self.works = {}
        self.gathered = np.empty((0, 2), dtype=np.int64)
        self.flags = np.zeros(0, dtype=np.uint8)

    def __reduce__(self):
        """Copies and pickles are made anew from the same arguments (the views are a cache)."""
        return _new_step, (self.arguments,)

    cdef int _bind(self, cells, headings, alive, thr_km, thr_r, blocked, viable, occupied,
                   tpm, pheromone) except -1:
        """Views of the arrays that are not the objects of the last call."""
        if cells is not self.cells_of:
            self.cells = cells
            self.cells_of = cells
        if headings is not self.headings_of:
            self.headings = headings
            self.headings_of = headings
        if alive is not self.alive_of:
            self.alive = _flags(alive)
            self.alive_of = alive if alive.flags.c_contiguous else None  # else a copy
        if thr_km is not self.thr_km_of:
            self.thr_km = thr_km
            self.thr_km_of = thr_km
        if thr_r is not self.thr_r_of:
            self.thr_r = thr_r
            self.thr_r_of = thr_r
        if blocked is not self.blocked_of:
            self.blocked = blocked
            self.blocked_of = blocked
        if viable is not self.viable_of:
            self.viable = viable
            self.viable_of = viable
        if occupied is not self.occupied_of:
            self.occupied = occupied
            self.occupied_of = occupied
        return self._bind_maps(tpm, pheromone)

    cdef int _bind_maps(self, tpm, pheromone) except -1:
        """Views of the maps, as `_bind`."""
        if tpm is not self.tpm_of:
            self.tpm = tpm
            self.tpm_of = tpm
        if pheromone is not self.pheromone_of:
            self.pheromone = pheromone
            self.pheromone_of = pheromone
        return 0

    @cython.initializedcheck(True)  # a copy made without __init__ raises, not crashes
    def decide(
        self, AcoWork work not None, const long[::1] chain, cells, headings, alive,
        double[:, ::1] goals_km, thr_km, thr_r, blocked, viable, occupied, tpm, pheromone,
        draws, long step,
    ):
        """`_kernels.repulsion_at` into `work.trp`, `work.urp`, then `aco_step` of UAVs
        `chain` (C,) into `work` (made for C UAVs): the knowledge's `cells`, `headings`,
        `alive` (bool), the threats, the obstacle flags and `occupied` (its scratch grid),
        the maps, and the draws (U, S, 2) of every UAV, of which row `chain[c]`, column
        `step` is UAV c's."""
        self._bind(cells, headings, alive, thr_km, thr_r, blocked, viable, occupied, tpm,
                   pheromone)
        self._run(work, chain, goals_km, draws, step, work.cells_v, work.headings_v,
                  work.tier_v, work.magnitude_v, work.state_v)

    cdef int _run(
        self, AcoWork work, const long[::1] chain, double[:, ::1] goals_km, draws, long step,
        long[:, ::1] out_cells, long[::1] out_headings, long[::1] out_tier,
        double[::1] out_mag, long[::1] out_state,
    ) except -1:
        """`decide` with the arrays bound (`_bind`), into the given outputs."""
        cdef Py_ssize_t n = chain.shape[0], c
        if work.trp_v.shape[0] != n or goals_km.shape[0] != n:
            raise ValueError(f"AcoStep.decide: work and goals_km for {n} UAVs")
        if draws is not self.draws_of:
            self.draws_all = draws
            self.draws_of = draws
        if not 0 <= step < self.draws_all.shape[1] or self.draws_all.shape[2] != 2:
            raise ValueError(f"AcoStep.decide: no draws of step {step}")
        for c in range(n):
            if not 0 <= chain[c] < self.draws_all.shape[0]:
                raise ValueError(f"AcoStep.decide: no draws of UAV {chain[c]}")
            work.draws[c, 0] = self.draws_all[chain[c], step, 0]
            work.draws[c, 1] = self.draws_all[chain[c], step, 1]
        _repulsion_rows(chain, self.cells, self.alive, self.thr_km, self.thr_r, self.params,
                        work.trp_v, work.urp_v)  # eq. (9), eq. (10)
        aco_step(chain, self.cells, self.headings, self.alive, goals_km, self.thr_km,
                 self.thr_r, self.arrival_km, self.blocked, self.viable, self.max_turn_steps,
                 self.rule, self.d_min_km, self.cell_km, self.reach_km, self.occupied,
                 self.tpm, self.pheromone, self.distances_km, self.k_att, self.threshold,
                 self.range_km, self.cell_km_y, work.trp_v, work.urp_v, self.unit, self.disc,
                 self.epsilon, self.alpha_code, self.beta_code, work.draws, self.q0,
                 self.infeasible, work.at, work.force, work.cand_cells, work.cand_headings,
                 work.pair, work.tiers, work.close, work.tau, work.eta, work.weight, work.p,
                 work.pref, out_cells, out_headings, out_tier, out_mag, out_state)
        return 0

    @cython.initializedcheck(True)
    def decide_knowledge(self, knowledge, chain, goals_km, tpm, pheromone, draws, decided,
                         long mode):
        """`decide` of UAVs `chain` with the arrays of `knowledge` (a `SwarmKnowledge` at the
        step of the draws), as a new `decided` (`vehicles.iapf.Decided`) whose arrays are
        fresh rows of this object's output blocks (`_Outputs`: one block of rows per number
        of UAVs, a new one when it is used up, so no row is ever written twice) and whose
        modes are all `mode`. One call instead of the planner's dozen: the work arrays per
        number of UAVs are kept here."""
        cdef const long[::1] ch
        cdef _Outputs outs
        cdef AcoWork work
        cdef Py_ssize_t n, s
        try:
            ch = chain
        except (ValueError, TypeError, BufferError):
            ch = np.ascontiguousarray(chain, dtype=np.int64).reshape(-1)
        n = ch.shape[0]
        pair = self.works.get(n)
        if pair is None:
            pair = self.works[n] = (AcoWork(n), _Outputs(n, mode))
        work, outs = pair
        if outs.used == outs.slots:
            outs = _Outputs(n, mode)
            self.works[n] = (work, outs)
        s = outs.used
        thr_km, thr_r = knowledge.threat_arrays()
        blocked, viable = knowledge.obstacle_flags()
        self._bind(knowledge.cells, knowledge.headings, knowledge.alive, thr_km, thr_r,
                   blocked, viable, knowledge.scratch, tpm, pheromone)
        self._run(work, ch, goals_km, draws, knowledge.step, outs.cells_v[s],
                  outs.headings_v[s], outs.tier_v[s], outs.magnitude_v[s], outs.state_v[s])
        outs.used = s + 1
        d = decided.__new__(decided)
        d.cells = PySequence_GetItem(outs.cells, s)
        d.headings = PySequence_GetItem(outs.headings, s)
        d.tier = PySequence_GetItem(outs.tier, s)
        d.field_magnitude = PySequence_GetItem(outs.magnitude, s)
        d.assignment_state = PySequence_GetItem(outs.state, s)
        d.mode = PySequence_GetItem(outs.mode, s)
        return d

    @cython.initializedcheck(True)
    def snapshot(
        self, tpm, long times, const long[:, ::1] cells, const unsigned char[::1] detected,
        pheromone, double skipped_factor,
    ):
        """`count_sensed_looks` of the discs around `cells` (S, 2) into the object's look
        grids, then `snapshot_maps` of both maps with the power tables of that length and
        the scenario's constants (`relax_skipped`)."""
        self._bind_maps(tpm, pheromone)
        self._snapshot(times, cells, detected, skipped_factor)

    cdef int _snapshot(
        self, long times, const long[:, ::1] cells, const unsigned char[::1] detected,
        double skipped_factor,
    ) except -1:
        """`snapshot` with the maps bound (`_bind_maps`)."""
        cdef long top
        cdef _Powers tables
        if (self.tpm.shape[0] != self.detection_looks.shape[0]
                or self.tpm.shape[1] != self.detection_looks.shape[1]
                or self.pheromone.shape[0] != self.tpm.shape[0]
                or self.pheromone.shape[1] != self.tpm.shape[1]):
            raise ValueError("AcoStep.snapshot: the maps are not the area's grid")
        top = count_sensed_looks(cells, detected, self.disc, self.detection_looks,
                                 self.empty_looks)
        while len(self.powers) <= top:
            self.powers.append(None)
        if self.powers[top] is None:
            self.powers[top] = _Powers(self.look_powers(top))
        tables = self.powers[top]
        snapshot_maps(self.tpm, times, self.diffusion, cells, self.disc, self.detection_looks,
                      self.empty_looks, tables.detect, tables.miss, tables.false_,
                      tables.reject, self.pheromone, skipped_factor, True, self.tau0,
                      self.rho, self.xi, self.tau_min)
        return 0

    @cython.initializedcheck(True)
    def snapshot_sensed(
        self, tpm, long times, cells, sensed, long n_new, pheromone, double skipped_factor,
    ):
        """`snapshot` of the discs of UAVs `sensed` (S,) whose cells are rows of `cells`
        (the knowledge's (N, 2); every UAV, in order, when S = N), `n_new` of them flagged
        as detections: the discs holding the most TPM mass after the `times` predict steps
        (`vehicles.aco.AcoPlanner.after_sensing`; ties to the lowest index). The rows and
        the flags are gathered into buffers of this object, not new arrays."""
        cdef const long[::1] idx
        cdef const long[:, ::1] rows
        cdef Py_ssize_t n_sensed, n_all, d, u
        try:
            idx = sensed
        except (ValueError, TypeError, BufferError):
            idx = np.asarray(sensed, dtype=np.int64).reshape(-1)
        self._bind_maps(tpm, pheromone)
        if cells is not self.sensed_cells_of:
            self.sensed_cells = cells
            self.sensed_cells_of = cells
        n_sensed = idx.shape[0]
        n_all = self.sensed_cells.shape[0]
        if self.gathered.shape[0] < n_sensed:
            self.gathered = np.empty((n_sensed, 2), dtype=np.int64)
            self.flags = np.zeros(n_sensed, dtype=np.uint8)
        if n_sensed == n_all:  # every UAV, in order: no copy
            rows = self.sensed_cells
        else:  # knowledge.cells[sensed]
            for d in range(n_sensed):
                u = idx[d] + n_all if idx[d] < 0 else idx[d]
                if not 0 <= u < n_all:
                    raise IndexError(f"index {idx[d]} is out of bounds for {n_all} UAVs")
                self.gathered[d, 0] = self.sensed_cells[u, 0]
                self.gathered[d, 1] = self.sensed_cells[u, 1]
            rows = self.gathered[:n_sensed]
        if not (n_new and n_sensed):
            self._snapshot(times, rows, self.flags[:n_sensed], skipped_factor)
            return
        # the detectors by the predicted map
        tpm_predict(self.tpm, times, self.diffusion)  # (R2)
        mass = np.empty(n_sensed)
        disc_mass(self.tpm, rows, self.disc, mass)
        detected = np.zeros(n_sensed, dtype=np.uint8)
        detected[np.argsort(-mass, kind="stable")[:n_new]] = 1
        self._snapshot(0, rows, detected, skipped_factor)


def _new_step(arguments):
    """`AcoStep(**arguments)`: how a copy or a pickle of one is made."""
    return AcoStep(**arguments)
