# cython: language_level=3, boundscheck=False, wraparound=False, cdivision=True
# cython: initializedcheck=False, nonecheck=False
"""Compiled hot loops of the onboard step (docs/architecture.md, "One step").

Plain arrays in, plain arrays out: no Python objects in the loops, no I/O, no
clock, no random state. `vehicles.iapf`, `vehicles.airframe` and
`vehicles.step` are the Python faces of these functions and document them;
every equation is cited where it is computed. The typed signatures are in
`_kernels.pyi`.

Grid conventions (scenarios/model.py): cell (ix, iy) has its centre at
((ix + 0.5) L, (iy + 0.5) L) km with square cells of side L; heading h is the
45-degree sector h counter-clockwise from east; the 8 candidate moves are in
`TURNS` order (straight, left, right, wider left, ...), the fixed tie-break.

Sums run over sources in ascending index order, so a UAV's force depends only
on its own inputs and the shared snapshot: a vehicle deciding alone computes
the same bits as the simulator deciding for the whole swarm.
"""

from libc.math cimport INFINITY, NAN, acos, ceil, exp, floor, isnan, log, sqrt
from libc.stdlib cimport free, malloc

import numpy as np

cdef long[8] DX = [1, 1, 0, -1, -1, -1, 0, 1]
cdef long[8] DY = [0, 1, 1, 1, 0, -1, -1, -1]
cdef long[8] TURNS = [0, 1, -1, 2, -2, 3, -3, 4]
cdef double[8] UX
cdef double[8] UY
cdef double PI = 3.141592653589793
cdef long[9] NX = [0, 1, 1, 0, -1, -1, -1, 0, 1]
cdef long[9] NY = [0, 0, 1, 1, 1, 0, -1, -1, -1]

cdef long _h
for _h in range(8):
    _n = sqrt(<double>(DX[_h] * DX[_h] + DY[_h] * DY[_h]))
    UX[_h] = DX[_h] / _n
    UY[_h] = DY[_h] / _n

INFEASIBLE = 99
"""Tier of a move out of the area or into a known threat."""
cdef long C_INFEASIBLE = 99
cdef long MAX_LOCAL = 4096
"""Most sources of one kind a UAV may see at once (beyond: an error, never a silent cut)."""


cdef struct KParams:
    double cell_km, k_srp, beta, l_srp1_km, l_srp2_km, k_trp, d_max_km, d0_km
    double threat_floor_km, urp_b, urp_c_km, d_min_km, urp_margin_km
    double urp_range_km, std_limit_rad, l_max_km, diag_km, srp_bucket_km, uav_bucket_km
    long cells_x, cells_y, max_turn_steps, n_srp, srp_age_in_periods, urp_at_uav
    long srp_nbx, srp_nby, uav_nbx, uav_nby


cdef class IapfParams:
    """The scalar parameters of the IAPF kernels, by name (`vehicles.iapf.kernel_params`)."""

    cdef KParams c

    def __init__(self, **values):
        self.c = values  # every field of KParams, or a TypeError naming the missing one

    def as_dict(self):
        """The parameters as a mapping (for tests and error messages)."""
        return self.c

    def __reduce__(self):
        return (_params_from, (self.c,))


def _params_from(values):
    return IapfParams(**values)


# -- fields at one point (Sect. 2.2) ------------------------------------------------

cdef inline double _inv(double d) nogil:
    return 0.0 if d == 0.0 else 1.0 / d


def uav_repulsion_magnitude(double d_km, double b, double c_km, double d_min_km, double margin_km):
    """eq. (10): b e^(d/c) / (c (e^(d/c) - e^(d_min/c))^2), d clamped to d_min + margin."""
    return _urp_mag(d_km, b, c_km, d_min_km, margin_km)


cdef inline double _urp_mag(double d, double b, double c, double d_min, double margin) nogil:
    cdef double dd = d if d > d_min + margin else d_min + margin
    cdef double e = exp(dd / c)
    cdef double q = e - exp(d_min / c)
    return b * e / (c * (q * q))  # eq. (10)


def field_at(
    double x_km, double y_km, double vx, double vy,
    const double[:, ::1] prior_km, const double[::1] prior_gain, const double[::1] prior_luc,
    const double[:, ::1] srp_km, const double[::1] srp_decay,
    const double[:, ::1] thr_km, const double[::1] thr_r,
    const double[:, ::1] uav_km,
    IapfParams p,
):
    """The four IAPF fields (att, srp, trp, urp) at one point, each a (fx, fy) pair.

    For tests and tools: the kernels below compute the same sums, source by
    source in index order, over only the sources within reach.
    """
    cdef double a[2]
    cdef double s[2]
    cdef double t[2]
    cdef double u[2]
    cdef long i
    a[0] = 0.0; a[1] = 0.0; s[0] = 0.0; s[1] = 0.0
    t[0] = 0.0; t[1] = 0.0; u[0] = 0.0; u[1] = 0.0
    cdef double near_a = 0.0, near_s = 0.0
    cdef KParams* k = &p.c
    for i in range(prior_km.shape[0]):
        near_a += _attraction(x_km, y_km, prior_km[i, 0], prior_km[i, 1], prior_gain[i],
                              prior_luc[i], k.l_max_km, a)
    a[0] += near_a * vx; a[1] += near_a * vy
    for i in range(srp_km.shape[0]):
        near_s += _search_repulsion(x_km, y_km, srp_km[i, 0], srp_km[i, 1], srp_decay[i], k, s)
    s[0] += near_s * vx; s[1] += near_s * vy
    for i in range(thr_km.shape[0]):
        _threat_repulsion(x_km, y_km, thr_km[i, 0], thr_km[i, 1], thr_r[i], k, t)
    for i in range(uav_km.shape[0]):
        _uav_repulsion(x_km, y_km, uav_km[i, 0], uav_km[i, 1], k, u)
    return (a[0], a[1]), (s[0], s[1]), (t[0], t[1]), (u[0], u[1])


cdef inline double _attraction(
    double x, double y, double tx, double ty, double gain, double luc, double l_max,
    double* acc
) nogil:
    """eq. (5), one target: adds the 2nd case to acc, returns the 1st case's gain.

    Within L_uc the force is k_att along the UAV's own motion (the caller adds
    the returned gain times v_j); out to L_max it is k_att L_uc^2 / d^2 towards
    the target; beyond L_max, zero.
    """
    cdef double dx = tx - x, dy = ty - y
    cdef double d = sqrt(dx * dx + dy * dy)
    cdef double mag, inv
    if d <= luc:
        return gain  # eq. (5), 1st case
    if d <= l_max:
        mag = gain * (luc * luc) / (d * d)  # eq. (5), 2nd case
        inv = _inv(d)
        acc[0] += mag * (dx * inv)
        acc[1] += mag * (dy * inv)
    return 0.0


cdef inline double _search_repulsion(
    double x, double y, double cx, double cy, double decay, KParams* p, double* acc
) nogil:
    """eq. (8), one searched-path centre (eq. 7): subtracts the 2nd case, returns the 1st's gain.

    Within L_srp1 the force is k_srp e^(-beta t) along the UAV's motion; out to
    L_srp2 it is k_srp e^(-beta t) L_srp1^2 / d^2 from the centre to the UAV.
    """
    cdef double dx = cx - x, dy = cy - y
    cdef double d = sqrt(dx * dx + dy * dy)
    cdef double mag, inv
    if d <= p.l_srp1_km:
        return p.k_srp * decay  # eq. (8), 1st case
    if d <= p.l_srp2_km:
        mag = p.k_srp * decay * (p.l_srp1_km * p.l_srp1_km) / (d * d)  # eq. (8), 2nd case
        inv = _inv(d)
        acc[0] -= mag * (dx * inv)
        acc[1] -= mag * (dy * inv)
    return 0.0


cdef inline void _threat_repulsion(
    double x, double y, double cx, double cy, double r, KParams* p, double* acc
) noexcept nogil:
    """eq. (9), one known threat: d is the distance to its edge, floored; away from the centre."""
    cdef double dx = cx - x, dy = cy - y
    cdef double dc = sqrt(dx * dx + dy * dy)
    cdef double d = dc - r
    cdef double mag, inv, q
    if d < p.threat_floor_km:
        d = p.threat_floor_km
    if d > p.d_max_km:
        return
    q = p.d_max_km - p.d0_km
    mag = p.k_trp * (1.0 / (d * d) - 1.0 / (q * q))  # eq. (9)
    if mag <= 0.0:
        return
    inv = _inv(dc)
    acc[0] -= mag * (dx * inv)
    acc[1] -= mag * (dy * inv)


cdef inline void _uav_repulsion(
    double x, double y, double ox, double oy, KParams* p, double* acc
) noexcept nogil:
    """eq. (10), one other UAV, within its range; away from it."""
    cdef double dx = ox - x, dy = oy - y
    cdef double d = sqrt(dx * dx + dy * dy)
    cdef double mag, inv
    if d > p.urp_range_km:
        return
    mag = _urp_mag(d, p.urp_b, p.urp_c_km, p.d_min_km, p.urp_margin_km)
    inv = _inv(d)
    acc[0] -= mag * (dx * inv)
    acc[1] -= mag * (dy * inv)


cdef double _circular_std(const double* fx, const double* fy, long n) noexcept nogil:
    """sqrt(-2 ln R), R the length of the mean unit vector of n forces (zero forces count 0)."""
    cdef double sx = 0.0, sy = 0.0, m, r
    cdef long q
    for q in range(n):
        m = sqrt(fx[q] * fx[q] + fy[q] * fy[q])
        if m > 1e-12:
            sx += fx[q] / m
            sy += fy[q] / m
    sx = sx / n
    sy = sy / n
    r = sqrt(sx * sx + sy * sy)
    if r > 1.0:
        r = 1.0
    return INFINITY if r == 0.0 else sqrt(-2.0 * log(r))


def circular_std(const double[:, ::1] forces):
    """eq. (15)'s std(F_i): the circular standard deviation of the directions of forces (P, 2).

    sqrt(-2 ln R) with R the length of the mean unit vector; a zero force has
    no direction and counts as a zero vector, which lowers R; all zero gives
    infinity. The rank kernel applies it to a UAV's cell and its 8 neighbours.
    """
    cdef long n = forces.shape[0], q
    cdef double* fx = <double*>malloc((n if n > 0 else 1) * sizeof(double))
    cdef double* fy = <double*>malloc((n if n > 0 else 1) * sizeof(double))
    for q in range(n):
        fx[q] = forces[q, 0]
        fy[q] = forces[q, 1]
    cdef double out = _circular_std(fx, fy, n) if n > 0 else INFINITY
    free(fx)
    free(fy)
    return out


def repulsion_at(
    const long[::1] chain, const long[:, ::1] cells, const unsigned char[::1] alive,
    const double[:, ::1] thr_km, const double[::1] thr_r, IapfParams p,
    double[:, ::1] out_trp, double[:, ::1] out_urp,
):
    """eq. (9) and eq. (10) fields (C, 2) each at the cells of UAVs `chain` (for HAPF-ACO)."""
    _repulsion_rows(chain, cells, alive, thr_km, thr_r, p, out_trp, out_urp)


cdef int _repulsion_rows(
    const long[::1] chain, const long[:, ::1] cells, const unsigned char[::1] alive,
    const double[:, ::1] thr_km, const double[::1] thr_r, object params,
    double[:, ::1] out_trp, double[:, ::1] out_urp,
) except -1:
    """`repulsion_at` on typed views (`vehicles._aco.AcoStep.decide` binds them once);
    `params` an `IapfParams`."""
    cdef IapfParams p = params
    cdef long c, u, i, k, m = 0
    cdef double x, y
    cdef double t[2]
    cdef double v[2]
    cdef double L = p.c.cell_km
    cdef double reach = p.c.urp_range_km + sqrt(2.0) * L
    cdef _UavBuckets ub = _UavBuckets()
    ub.build(cells, alive, L, p.c.uav_bucket_km, p.c.uav_nbx, p.c.uav_nby)
    cdef long* near = <long*>malloc(MAX_LOCAL * sizeof(long))
    if near == NULL:
        raise MemoryError("repulsion_at")
    cdef const double[:, ::1] pos = ub.pos
    cdef long* starts = ub.starts
    cdef long* order = ub.order
    with nogil:
        for c in range(chain.shape[0]):
            u = chain[c]
            x = pos[u, 0]
            y = pos[u, 1]
            t[0] = 0.0; t[1] = 0.0; v[0] = 0.0; v[1] = 0.0
            for i in range(thr_km.shape[0]):
                _threat_repulsion(x, y, thr_km[i, 0], thr_km[i, 1], thr_r[i], &p.c, t)
            m = _gather(x, y, reach, pos, starts, order, ub.bucket_km, ub.nbx, ub.nby, u, near,
                        MAX_LOCAL)
            for k in range(m):
                i = near[k]
                _uav_repulsion(x, y, pos[i, 0], pos[i, 1], &p.c, v)
            out_trp[c, 0] = t[0]
            out_trp[c, 1] = t[1]
            out_urp[c, 0] = v[0]
            out_urp[c, 1] = v[1]
            if m < 0:
                break
    free(near)
    if m < 0:
        raise RuntimeError(f"repulsion_at: more than {MAX_LOCAL} UAVs within reach of one")
    return 0


# -- buckets: who is near whom, in linear time ---------------------------------------

cdef inline long _bucket_of(double x, double y, double bucket_km, long nbx, long nby) nogil:
    cdef long bx = <long>floor(x / bucket_km)
    cdef long by = <long>floor(y / bucket_km)
    if bx < 0:
        bx = 0
    elif bx >= nbx:
        bx = nbx - 1
    if by < 0:
        by = 0
    elif by >= nby:
        by = nby - 1
    return bx * nby + by


cdef inline double _coarse_side(
    double side_km, double extent_x_km, double extent_y_km, long n,
) noexcept nogil:
    """A bucket side of at least `side_km` giving about `n` buckets or fewer over the extent:
    a few points need few buckets (building B buckets costs O(B), and a query scans the
    buckets its reach overlaps, whatever their size, so the points found are the same)."""
    cdef double per_axis = ceil(sqrt(<double>(n if n > 1 else 1)))
    cdef double coarse = (extent_x_km if extent_x_km > extent_y_km else extent_y_km) / per_axis
    return coarse if coarse > side_km else side_km


cdef long _fill_buckets(
    const double[:, ::1] pts, const unsigned char* keep, double bucket_km, long nbx, long nby,
    long* starts, long* order,
) nogil:
    """Counting sort of the kept points into buckets: CSR `starts` (B + 1), `order` (kept).

    Within a bucket the points keep ascending index order. Returns -1 if out of memory.
    """
    cdef long n = pts.shape[0], nb = nbx * nby, i, b
    cdef long* cursor = <long*>malloc(nb * sizeof(long))
    if cursor == NULL:
        return -1
    for b in range(nb + 1):
        starts[b] = 0
    for i in range(n):
        if keep == NULL or keep[i]:
            starts[_bucket_of(pts[i, 0], pts[i, 1], bucket_km, nbx, nby) + 1] += 1
    for b in range(nb):
        starts[b + 1] += starts[b]
        cursor[b] = starts[b]
    for i in range(n):
        if keep == NULL or keep[i]:
            b = _bucket_of(pts[i, 0], pts[i, 1], bucket_km, nbx, nby)
            order[cursor[b]] = i
            cursor[b] += 1
    free(cursor)
    return 0


def bucket_index(
    const double[:, ::1] pts_km, double bucket_km, long nbx, long nby,
    long[::1] starts, long[::1] order,
):
    """Bucket all points (for the searched-path centres): fills `starts` (B + 1,) and `order`."""
    if starts.shape[0] != nbx * nby + 1 or order.shape[0] < pts_km.shape[0]:
        raise ValueError("bucket_index: output arrays of the wrong size")
    if pts_km.shape[0] == 0:
        starts[:] = 0
        return
    if _fill_buckets(pts_km, NULL, bucket_km, nbx, nby, &starts[0], &order[0]) < 0:
        raise MemoryError("bucket_index")


cdef long _gather(
    double x, double y, double reach_km, const double[:, ::1] pts,
    const long* starts, const long* order, double bucket_km, long nbx, long nby,
    long skip, long* out, long cap,
) nogil:
    """Indices (ascending) of the points within reach_km of (x, y), without `skip`.

    Returns how many, or -1 when more than `cap` are in reach.
    """
    cdef long bx0 = <long>floor((x - reach_km) / bucket_km)
    cdef long bx1 = <long>floor((x + reach_km) / bucket_km)
    cdef long by0 = <long>floor((y - reach_km) / bucket_km)
    cdef long by1 = <long>floor((y + reach_km) / bucket_km)
    cdef long bx, by, b, j, i, n = 0, a
    cdef double dx, dy, r2 = reach_km * reach_km
    if bx0 < 0:
        bx0 = 0
    if by0 < 0:
        by0 = 0
    if bx1 >= nbx:
        bx1 = nbx - 1
    if by1 >= nby:
        by1 = nby - 1
    for bx in range(bx0, bx1 + 1):
        for by in range(by0, by1 + 1):
            b = bx * nby + by
            for j in range(starts[b], starts[b + 1]):
                i = order[j]
                if i == skip:
                    continue
                dx = pts[i, 0] - x
                dy = pts[i, 1] - y
                if dx * dx + dy * dy <= r2:
                    if n >= cap:
                        return -1
                    a = n  # insertion: ascending index order, whatever the bucket order
                    while a > 0 and out[a - 1] > i:
                        out[a] = out[a - 1]
                        a -= 1
                    out[a] = i
                    n += 1
    return n


cdef class _UavBuckets:
    """The live UAVs' positions (km) bucketed, for one call of a kernel."""

    cdef double[:, ::1] pos
    cdef long* starts
    cdef long* order
    cdef long nbx, nby
    cdef double bucket_km

    def __cinit__(self):
        self.starts = NULL
        self.order = NULL

    def __dealloc__(self):
        free(self.starts)
        free(self.order)

    cdef int build(
        self, const long[:, ::1] cells, const unsigned char[::1] alive, double cell_km,
        double bucket_km, long nbx, long nby,
    ) except -1:
        cdef long n = cells.shape[0], i
        import numpy
        self.pos = numpy.empty((n, 2), dtype=numpy.float64)
        for i in range(n):
            self.pos[i, 0] = (cells[i, 0] + 0.5) * cell_km
            self.pos[i, 1] = (cells[i, 1] + 0.5) * cell_km
        cdef double side = _coarse_side(bucket_km, nbx * bucket_km, nby * bucket_km, n)
        if side > bucket_km:  # the same extent in fewer buckets
            nbx = max(1, <long>ceil(nbx * bucket_km / side))
            nby = max(1, <long>ceil(nby * bucket_km / side))
        self.nbx = nbx
        self.nby = nby
        self.bucket_km = side
        self.starts = <long*>malloc((nbx * nby + 1) * sizeof(long))
        self.order = <long*>malloc((n if n > 0 else 1) * sizeof(long))
        if self.starts == NULL or self.order == NULL:
            raise MemoryError("UAV buckets")
        if _fill_buckets(self.pos, &alive[0] if n > 0 else NULL, side, nbx, nby,
                         self.starts, self.order) < 0:
            raise MemoryError("UAV buckets")
        return 0


# -- the release of an assignment (Sect. 2.4, vehicles/assignment.py) ----------------

def release(
    const long[::1] chain, const long[:, ::1] cells, double cell_km, double[:, ::1] goals_km,
    const double[:, ::1] thr_km, const double[::1] thr_r, double arrival_km,
    long[::1] out_state,
):
    """Each UAV of `chain` checks its goal before deciding (`_release_rows`)."""
    with nogil:
        _release_rows(chain, cells, cell_km, goals_km, thr_km, thr_r, arrival_km, out_state)


cdef void _release_rows(
    const long[::1] chain, const long[:, ::1] cells, double cell_km, double[:, ::1] goals_km,
    const double[:, ::1] thr_km, const double[::1] thr_r, double arrival_km,
    long[::1] out_state,
) noexcept nogil:
    """Each UAV of `chain` checks its goal (row of `goals_km`, NaN for none) before deciding.

    Arrived (within `arrival_km` of the goal) or the goal inside a known threat:
    the goal is cleared (NaN) and the state says why (2 RELEASED_ARRIVED, 3
    RELEASED_THREAT); a goal kept is 1 ACTIVE; none is 0 NONE.
    """
    cdef long c, u, m
    cdef double gx, gy, dx, dy
    cdef bint in_threat, arrived
    for c in range(chain.shape[0]):
        gx = goals_km[c, 0]
        gy = goals_km[c, 1]
        if isnan(gx):
            out_state[c] = 0
            continue
        u = chain[c]
        dx = (cells[u, 0] + 0.5) * cell_km - gx
        dy = (cells[u, 1] + 0.5) * cell_km - gy
        arrived = sqrt(dx * dx + dy * dy) <= arrival_km + 1e-9
        in_threat = False
        for m in range(thr_km.shape[0]):
            dx = gx - thr_km[m, 0]
            dy = gy - thr_km[m, 1]
            if sqrt(dx * dx + dy * dy) < thr_r[m]:
                in_threat = True
                break
        if in_threat:
            out_state[c] = 3
        elif arrived:
            out_state[c] = 2
        else:
            out_state[c] = 1
        if out_state[c] >= 2:
            goals_km[c, 0] = NAN
            goals_km[c, 1] = NAN


# -- candidate moves and their constraint tiers (vehicles/airframe.py) ----------------

cdef inline long _candidate(
    long cx, long cy, long h, long j, const unsigned char[:, ::1] blocked,
    const unsigned char[:, :, ::1] viable, long cells_x, long cells_y, long max_turn_steps,
    long* ix, long* iy, long* pair,
) noexcept nogil:
    """Move j (TURNS order) from (cx, cy) heading h: its cell, tier pair, and new heading.

    Pairs: 0 within the turn limit and viable; 1 within the turn limit, in the
    area, outside known threats, not viable; 2 beyond the turn limit (C_m), in
    the area, outside threats; 3 outside the area (C_b) or in a known threat
    (C_r). The tier is 2 * pair, plus 1 when the move breaks C_c.
    """
    cdef long t = TURNS[j]
    cdef long nh = ((h + t) % 8 + 8) % 8
    cdef long x = cx + DX[nh], y = cy + DY[nh]
    cdef bint hard = 0 <= x < cells_x and 0 <= y < cells_y and not blocked[x, y]
    cdef bint ok_turn = (t if t >= 0 else -t) <= max_turn_steps
    ix[0] = x
    iy[0] = y
    if hard and ok_turn and viable[nh, x, y]:
        pair[0] = 0
    elif hard and ok_turn:
        pair[0] = 1
    elif hard:
        pair[0] = 2
    else:
        pair[0] = 3
    return nh


cdef inline void _lose_move(
    unsigned char* out, unsigned char* moves, long* queue, long* tail, long s,
) noexcept nogil:
    """State `s` lost one of its moves into the set; with none left it leaves the set."""
    if out[s]:
        moves[s] -= 1
        if moves[s] == 0:
            out[s] = 0
            queue[tail[0]] = s
            tail[0] += 1


def viability(const unsigned char[:, ::1] blocked, long max_turn_steps,
              unsigned char[:, :, ::1] out):
    """The viability kernel into `out` (8, cells_x, cells_y) as 0/1 (`vehicles.airframe.
    viability_kernel` documents it): the greatest set of unblocked (heading, cell) states
    each of which has a move within the turn limit to a state of the set.

    By removal: every unblocked state starts in the set with all 2 m + 1 of its moves;
    each move into a blocked cell or off the grid is taken away (they are found from the
    blocked cells and the ring of cells around the grid, not by visiting every state); a
    state with no move left leaves the set, and each of its predecessors loses a move.
    The greatest fixed point is unique, so this is the set the whole-grid iteration
    reaches, whatever the order of the removals.
    """
    cdef long nx = blocked.shape[0], ny = blocked.shape[1]
    if out.shape[0] != 8 or out.shape[1] != nx or out.shape[2] != ny:
        raise ValueError(f"viability: out must be (8, {nx}, {ny})")
    if not 0 <= max_turn_steps <= 100:
        raise ValueError(f"viability: max_turn_steps must be in 0..100, got {max_turn_steps}")
    cdef long plane = nx * ny, states = 8 * nx * ny, turns = 2 * max_turn_steps + 1
    cdef long h, h2, x, y, t, x2, y2, s, k, head = 0, tail = 0
    if states == 0:
        return
    cdef unsigned char* flat = &out[0, 0, 0]
    cdef const unsigned char* bl = &blocked[0, 0]
    cdef unsigned char* moves = <unsigned char*>malloc(states)
    cdef long* queue = <long*>malloc(states * sizeof(long))
    if moves == NULL or queue == NULL:
        free(moves); free(queue)
        raise MemoryError()
    with nogil:
        for h in range(8):
            for k in range(plane):
                flat[h * plane + k] = bl[k] == 0
        for s in range(states):
            moves[s] = <unsigned char>turns
        # the moves that end in a blocked cell or off the grid (x2 or y2 one cell outside)
        for x2 in range(-1, nx + 1):
            for y2 in range(-1, ny + 1):
                if 0 <= x2 < nx and 0 <= y2 < ny and not bl[x2 * ny + y2]:
                    continue
                for h2 in range(8):
                    x = x2 - DX[h2]
                    y = y2 - DY[h2]
                    if not (0 <= x < nx and 0 <= y < ny):
                        continue
                    for t in range(-max_turn_steps, max_turn_steps + 1):
                        h = (h2 - t) & 7
                        _lose_move(flat, moves, queue, &tail, (h * nx + x) * ny + y)
        while head < tail:  # a state left: each of its predecessors loses a move
            s = queue[head]
            head += 1
            h2 = s // plane
            x = (s // ny) % nx - DX[h2]
            y = s % ny - DY[h2]
            if not (0 <= x < nx and 0 <= y < ny):
                continue
            for t in range(-max_turn_steps, max_turn_steps + 1):
                h = (h2 - t) & 7
                _lose_move(flat, moves, queue, &tail, (h * nx + x) * ny + y)
    free(moves); free(queue)


def candidate_pairs(
    const long[::1] chain, const long[:, ::1] cells, const long[::1] headings,
    const unsigned char[:, ::1] blocked, const unsigned char[:, :, ::1] viable,
    long max_turn_steps, long[:, :, ::1] out_cells, long[:, ::1] out_headings,
    long[:, ::1] out_pair,
):
    """The 8 moves of each UAV of `chain`: cells, headings and tier pairs (`_candidate`)."""
    with nogil:
        _candidate_rows(chain, cells, headings, blocked, viable, max_turn_steps, out_cells,
                        out_headings, out_pair)


cdef void _candidate_rows(
    const long[::1] chain, const long[:, ::1] cells, const long[::1] headings,
    const unsigned char[:, ::1] blocked, const unsigned char[:, :, ::1] viable,
    long max_turn_steps, long[:, :, ::1] out_cells, long[:, ::1] out_headings,
    long[:, ::1] out_pair,
) noexcept nogil:
    """`candidate_pairs` (its C face, `_kernels.pxd`)."""
    cdef long c, u, j, ix, iy
    cdef long cells_x = blocked.shape[0], cells_y = blocked.shape[1]
    for c in range(chain.shape[0]):
        u = chain[c]
        for j in range(8):
            out_headings[c, j] = _candidate(cells[u, 0], cells[u, 1], headings[u], j,
                                            blocked, viable, cells_x, cells_y,
                                            max_turn_steps, &ix, &iy, &out_pair[c, j])
            out_cells[c, j, 0] = ix
            out_cells[c, j, 1] = iy


# -- the IAPF ranking of candidate moves (Sect. 2.2, eqs. 14-15) ---------------------

def iapf_rank(
    const long[::1] chain,
    const long[:, ::1] cells, const long[::1] headings, const unsigned char[::1] alive,
    const double[:, ::1] goals_km,
    const double[:, ::1] prior_km, const double[::1] prior_gain, const double[::1] prior_luc,
    const double[:, ::1] srp_km, const double[::1] srp_birth,
    const long[::1] srp_start, const long[::1] srp_order,
    const double[:, ::1] thr_km, const double[::1] thr_r,
    const unsigned char[:, ::1] blocked, const unsigned char[:, :, ::1] viable,
    long step, IapfParams p,
    long[:, :, ::1] out_cells, long[:, ::1] out_headings, long[:, ::1] out_pair,
    double[:, ::1] out_pref, double[::1] out_mag, long[::1] out_mode,
):
    """Rank the 8 moves of each UAV of `chain` (vehicles.iapf.IapfPlanner.rank documents it)."""
    _iapf_rank(chain, cells, headings, alive, goals_km, prior_km, prior_gain, prior_luc,
               srp_km, srp_birth, srp_start, srp_order, thr_km, thr_r, blocked, viable, step,
               p, out_cells, out_headings, out_pair, out_pref, out_mag, out_mode)


cdef int _iapf_rank(
    const long[::1] chain,
    const long[:, ::1] cells, const long[::1] headings, const unsigned char[::1] alive,
    const double[:, ::1] goals_km,
    const double[:, ::1] prior_km, const double[::1] prior_gain, const double[::1] prior_luc,
    const double[:, ::1] srp_km, const double[::1] srp_birth,
    const long[::1] srp_start, const long[::1] srp_order,
    const double[:, ::1] thr_km, const double[::1] thr_r,
    const unsigned char[:, ::1] blocked, const unsigned char[:, :, ::1] viable,
    long step, IapfParams p,
    long[:, :, ::1] out_cells, long[:, ::1] out_headings, long[:, ::1] out_pair,
    double[:, ::1] out_pref, double[::1] out_mag, long[::1] out_mode,
) except -1:
    cdef long n_chain = chain.shape[0]
    if n_chain == 0:
        return 0
    cdef _UavBuckets ub = _UavBuckets()
    ub.build(cells, alive, p.c.cell_km, p.c.uav_bucket_km, p.c.uav_nbx, p.c.uav_nby)
    cdef long* near_srp = <long*>malloc(MAX_LOCAL * sizeof(long))
    cdef long* near_uav = <long*>malloc(MAX_LOCAL * sizeof(long))
    cdef double* decay = <double*>malloc(MAX_LOCAL * sizeof(double))
    if near_srp == NULL or near_uav == NULL or decay == NULL:
        free(near_srp); free(near_uav); free(decay)
        raise MemoryError("iapf_rank")
    cdef long status = 0
    cdef const long* s_start = &srp_start[0] if srp_km.shape[0] > 0 else NULL
    cdef const long* s_order = &srp_order[0] if srp_km.shape[0] > 0 else NULL
    cdef KParams kp = p.c  # with the UAV buckets as built
    kp.uav_bucket_km = ub.bucket_km
    kp.uav_nbx = ub.nbx
    kp.uav_nby = ub.nby
    with nogil:
        status = _rank_all(chain, cells, headings, goals_km, prior_km, prior_gain, prior_luc,
                           srp_km, srp_birth, s_start, s_order, thr_km, thr_r, blocked,
                           viable, step, &kp, ub.pos, ub.starts, ub.order, near_srp,
                           near_uav, decay, out_cells, out_headings, out_pair, out_pref,
                           out_mag, out_mode)
    free(near_srp); free(near_uav); free(decay)
    if status < 0:
        raise RuntimeError(
            f"iapf_rank: more than {MAX_LOCAL} field sources within reach of one UAV"
        )
    return 0


cdef long _rank_all(
    const long[::1] chain,
    const long[:, ::1] cells, const long[::1] headings,
    const double[:, ::1] goals_km,
    const double[:, ::1] prior_km, const double[::1] prior_gain, const double[::1] prior_luc,
    const double[:, ::1] srp_km, const double[::1] srp_birth,
    const long* srp_start, const long* srp_order,
    const double[:, ::1] thr_km, const double[::1] thr_r,
    const unsigned char[:, ::1] blocked, const unsigned char[:, :, ::1] viable,
    long step, KParams* p, const double[:, ::1] uav_pos, const long* uav_start,
    const long* uav_order, long* near_srp, long* near_uav, double* decay,
    long[:, :, ::1] out_cells, long[:, ::1] out_headings, long[:, ::1] out_pair,
    double[:, ::1] out_pref, double[::1] out_mag, long[::1] out_mode,
) nogil:
    cdef long c, u, k, i, q, j, h, nh, ix, iy, cx, cy, n_srp_near, n_uav_near
    cdef double L = p.cell_km
    cdef double diag_cell = sqrt(2.0) * L
    cdef double x0, y0, vx, vy, x, y, near, age, mag, std, fhx, fhy, cosv, ang
    cdef double gx, gy, ddx, ddy, urp_x = 0.0, urp_y = 0.0
    cdef double fx[9]
    cdef double fy[9]
    cdef double a[2]
    cdef double s[2]
    cdef double tt[2]
    cdef double uu[2]
    cdef bint consistent, assigned
    cdef double reach_srp = p.l_srp2_km + diag_cell
    cdef double reach_uav = p.urp_range_km + diag_cell
    cdef double reach_prior = p.l_max_km + diag_cell + 1e-9
    cdef long n_prior_near, n_thr_near, np_all = prior_km.shape[0], nt_all = thr_km.shape[0]
    cdef long* near_prior = <long*>malloc((np_all if np_all > 0 else 1) * sizeof(long))
    cdef long* near_thr = <long*>malloc((nt_all if nt_all > 0 else 1) * sizeof(long))
    cdef double ddx2, ddy2
    if near_prior == NULL or near_thr == NULL:
        free(near_prior); free(near_thr)
        return -1
    for c in range(chain.shape[0]):
        u = chain[c]
        h = headings[u]
        cx = cells[u, 0]
        cy = cells[u, 1]
        x0 = (cx + 0.5) * L
        y0 = (cy + 0.5) * L
        vx = UX[h]
        vy = UY[h]
        # the sources within reach of this UAV, in index order
        n_srp_near = 0
        if srp_km.shape[0] > 0:
            n_srp_near = _gather(x0, y0, reach_srp, srp_km, srp_start, srp_order,
                                 p.srp_bucket_km, p.srp_nbx, p.srp_nby, -1, near_srp, MAX_LOCAL)
            if n_srp_near < 0:
                free(near_prior); free(near_thr)
                return -1
        for k in range(n_srp_near):
            age = <double>step - srp_birth[near_srp[k]]
            if p.srp_age_in_periods:
                age = age / p.n_srp
            decay[k] = exp(-p.beta * age)  # e^(-beta t) of eq. (8)
        n_uav_near = _gather(x0, y0, reach_uav, uav_pos, uav_start, uav_order,
                             p.uav_bucket_km, p.uav_nbx, p.uav_nby, u, near_uav, MAX_LOCAL)
        if n_uav_near < 0:
            free(near_prior); free(near_thr)
            return -1
        # priors and threats that can act on the 9 cells (the others add exactly nothing)
        n_prior_near = 0
        for i in range(np_all):
            ddx2 = prior_km[i, 0] - x0
            ddy2 = prior_km[i, 1] - y0
            if sqrt(ddx2 * ddx2 + ddy2 * ddy2) <= reach_prior:
                near_prior[n_prior_near] = i
                n_prior_near += 1
        n_thr_near = 0
        for i in range(nt_all):
            ddx2 = thr_km[i, 0] - x0
            ddy2 = thr_km[i, 1] - y0
            if sqrt(ddx2 * ddx2 + ddy2 * ddy2) <= thr_r[i] + p.d_max_km + diag_cell + 1e-9:
                near_thr[n_thr_near] = i
                n_thr_near += 1
        # the total field at the UAV's cell and its 8 neighbours (eqs. 5 + 8 + 9 + 10)
        for q in range(9):
            x = (cx + NX[q] + 0.5) * L
            y = (cy + NY[q] + 0.5) * L
            a[0] = 0.0; a[1] = 0.0; s[0] = 0.0; s[1] = 0.0
            tt[0] = 0.0; tt[1] = 0.0; uu[0] = 0.0; uu[1] = 0.0
            near = 0.0
            for k in range(n_prior_near):
                i = near_prior[k]
                near += _attraction(x, y, prior_km[i, 0], prior_km[i, 1], prior_gain[i],
                                    prior_luc[i], p.l_max_km, a)
            a[0] += near * vx
            a[1] += near * vy
            near = 0.0
            for k in range(n_srp_near):
                i = near_srp[k]
                near += _search_repulsion(x, y, srp_km[i, 0], srp_km[i, 1], decay[k], p, s)
            s[0] += near * vx
            s[1] += near * vy
            for k in range(n_thr_near):
                i = near_thr[k]
                _threat_repulsion(x, y, thr_km[i, 0], thr_km[i, 1], thr_r[i], p, tt)
            if q == 0 or not p.urp_at_uav:
                for k in range(n_uav_near):
                    i = near_uav[k]
                    _uav_repulsion(x, y, uav_pos[i, 0], uav_pos[i, 1], p, uu)
                urp_x = uu[0]
                urp_y = uu[1]
            fx[q] = ((a[0] + s[0]) + tt[0]) + urp_x
            fy[q] = ((a[1] + s[1]) + tt[1]) + urp_y
        std = _circular_std(fx, fy, 9)  # std(F_i) of eq. (15)
        mag = sqrt(fx[0] * fx[0] + fy[0] * fy[0])
        out_mag[c] = mag
        consistent = std < p.std_limit_rad and mag > 0.0
        gx = goals_km[c, 0]
        gy = goals_km[c, 1]
        assigned = not isnan(gx)
        if mag > 0.0:
            fhx = fx[0] / mag
            fhy = fy[0] / mag
        else:
            fhx = fx[0]
            fhy = fy[0]
        for j in range(8):
            nh = _candidate(cx, cy, h, j, blocked, viable, p.cells_x, p.cells_y,
                            p.max_turn_steps, &ix, &iy, &out_pair[c, j])
            out_headings[c, j] = nh
            out_cells[c, j, 0] = ix
            out_cells[c, j, 1] = iy
            if assigned:  # eq. (14): the move closest to the sub-area centre
                ddx = (ix + 0.5) * L - gx
                ddy = (iy + 0.5) * L - gy
                out_pref[c, j] = 10.0 * sqrt(ddx * ddx + ddy * ddy) / p.diag_km
                continue
            cosv = UX[nh] * fhx + UY[nh] * fhy
            if cosv > 1.0:
                cosv = 1.0
            elif cosv < -1.0:
                cosv = -1.0
            ang = acos(cosv)
            if consistent:  # eq. (15): the move closest to the field direction
                out_pref[c, j] = ang
            elif j == 0:  # otherwise keep the heading (Sect. 2.4)
                out_pref[c, j] = 0.0
            else:
                out_pref[c, j] = PI + (ang if mag > 0.0 else 1.0)
        out_mode[c] = 2 if assigned else (1 if consistent else 0)
    free(near_prior); free(near_thr)
    return 0


# -- the whole IAPF step of a set of UAVs, in one call ---------------------------------

cdef class IapfStep:
    """`release`, `iapf_rank` and `resolve` in one call (`vehicles.iapf.IapfPlanner.decide`),
    bound once to a knowledge's swarm arrays (cells, headings, alive flags and the
    all-zero grid C_c counts in) and to a planner's parameters; it keeps its own work
    arrays. A step passes only what changes."""

    cdef const long[:, ::1] cells
    cdef const long[::1] headings
    cdef const unsigned char[::1] alive
    cdef long[:, ::1] occupied
    cdef IapfParams p
    cdef double arrival_km, reach_km
    cdef long rule, rows
    cdef long[:, :, ::1] work_cells
    cdef long[:, ::1] work_headings
    cdef long[:, ::1] work_pair
    cdef double[:, ::1] work_pref
    # the knowledge's arrays that change only now and then, converted when they do
    cdef object srp_src, thr_src, obstacles_src
    cdef const double[:, ::1] srp_km
    cdef const double[::1] srp_birth
    cdef const long[::1] srp_start, srp_order
    cdef const double[:, ::1] thr_km
    cdef const double[::1] thr_r
    cdef const unsigned char[:, ::1] blocked
    cdef const unsigned char[:, :, ::1] viable

    def __init__(
        self, const long[:, ::1] cells, const long[::1] headings,
        const unsigned char[::1] alive, long[:, ::1] occupied, IapfParams p,
        double arrival_km, long rule, double reach_km,
    ):
        self.cells = cells
        self.headings = headings
        self.alive = alive
        self.occupied = occupied
        self.p = p
        self.arrival_km = arrival_km
        self.rule = rule
        self.reach_km = reach_km
        self.rows = 0

    def step(
        self, const long[::1] chain, double[:, ::1] goals_km,
        const double[:, ::1] prior_km, const double[::1] prior_gain,
        const double[::1] prior_luc, tuple srp, tuple threats, tuple obstacles, long step,
        long[:, ::1] out_cells, long[:, ::1] out_rows, double[::1] out_mag,
    ):
        """Decide UAVs `chain`: their moves into `out_cells` (C, 2), |F_i| into `out_mag`
        (C,), and into the rows of `out_rows` (4, C) the headings, tiers, assignment states
        and modes. `goals_km` (C, 2): released goals become NaN. `srp`, `threats` and
        `obstacles` are the knowledge's `srp_sources()`, `threat_arrays()` and
        `obstacle_flags()`: the same tuple as the last step's is not converted again."""
        cdef long n = chain.shape[0]
        if srp is not self.srp_src:
            self.srp_km, self.srp_birth, self.srp_start, self.srp_order = srp
            self.srp_src = srp
        if threats is not self.thr_src:
            self.thr_km, self.thr_r = threats
            self.thr_src = threats
        if obstacles is not self.obstacles_src:
            self.blocked, self.viable = obstacles
            self.obstacles_src = obstacles
        if n > self.rows:
            self.work_cells = np.empty((n, 8, 2), dtype=np.int64)
            self.work_headings = np.empty((n, 8), dtype=np.int64)
            self.work_pair = np.empty((n, 8), dtype=np.int64)
            self.work_pref = np.empty((n, 8), dtype=np.float64)
            self.rows = n
        cdef long[::1] out_headings = out_rows[0]
        cdef long[::1] out_tier = out_rows[1]
        cdef long[::1] out_state = out_rows[2]
        cdef long[::1] out_mode = out_rows[3]
        with nogil:
            _release_rows(
                chain, self.cells, self.p.c.cell_km, goals_km, self.thr_km, self.thr_r,
                self.arrival_km, out_state,
            )
        _iapf_rank(chain, self.cells, self.headings, self.alive, goals_km, prior_km, prior_gain,
                   prior_luc, self.srp_km, self.srp_birth, self.srp_start, self.srp_order,
                   self.thr_km, self.thr_r, self.blocked, self.viable, step, self.p,
                   self.work_cells, self.work_headings, self.work_pair, self.work_pref, out_mag,
                   out_mode)
        _resolve(chain, self.work_cells, self.work_headings, self.work_pair, self.work_pref,
                 self.cells, self.headings, self.alive, self.rule, self.p.c.d_min_km,
                 self.p.c.cell_km, self.reach_km, self.occupied, out_cells, out_headings,
                 out_tier)


# -- constraint C_c among the moves of one step --------------------------------------

cdef inline bint _close(
    long ix, long iy, long[:, ::1] occupied, long own_x, long own_y, long radius_cells,
    double d_min_km, double cell_km, long cells_x, long cells_y,
) nogil:
    """Some occupied cell (not counting one occupant at (own_x, own_y)) is within d_min."""
    cdef long qx, qy, count
    cdef double dx, dy, lim = d_min_km - 1e-9
    for qx in range(ix - radius_cells, ix + radius_cells + 1):
        if qx < 0 or qx >= cells_x:
            continue
        for qy in range(iy - radius_cells, iy + radius_cells + 1):
            if qy < 0 or qy >= cells_y:
                continue
            count = occupied[qx, qy]
            if qx == own_x and qy == own_y:
                count -= 1
            if count <= 0:
                continue
            dx = (qx - ix) * cell_km
            dy = (qy - iy) * cell_km
            if sqrt(dx * dx + dy * dy) < lim:
                return True
    return False


RESOLVE_BUDGET = 20000
"""Most candidate tries the search of one conflict component may make before it falls back."""
cdef long C_RESOLVE_BUDGET = 20000


cdef inline void _claim(long[:, ::1] occupied, long x, long y, long d) noexcept nogil:
    occupied[x, y] += d


cdef inline void _chosen_cell(
    const long[:, :, ::1] cand_cells, const long[:, ::1] cells, const long[::1] chain,
    long c, long j, long* x, long* y,
) noexcept nogil:
    if j < 0:  # no feasible move: the UAV stays
        x[0] = cells[chain[c], 0]
        y[0] = cells[chain[c], 1]
    else:
        x[0] = cand_cells[c, j, 0]
        y[0] = cand_cells[c, j, 1]


cdef bint _search(
    const long* rows, long m, const long[::1] chain, const long[:, :, ::1] cand_cells,
    const long[:, ::1] cells, const long* ranked, const long* n_feasible,
    long[:, ::1] occupied, long radius, double d_min_km, double cell_km, long* chosen,
) noexcept nogil:
    """Depth-first, rows in order, each row's moves in rank order: the first assignment
    in which no chosen cell is within d_min of another chosen cell or of another UAV's
    cell before the step (`occupied` holds those). Leaves its cells claimed on success,
    nothing claimed on failure (or past the budget)."""
    cdef long r = 0, c, k, j, x, y, tries = 0
    cdef long cells_x = occupied.shape[0], cells_y = occupied.shape[1]
    cdef long* ptr = <long*>malloc((m if m > 0 else 1) * sizeof(long))
    cdef bint* claimed = <bint*>malloc((m if m > 0 else 1) * sizeof(bint))
    cdef bint found
    if ptr == NULL or claimed == NULL:
        free(ptr); free(claimed)
        return False
    for k in range(m):
        ptr[k] = 0
        claimed[k] = False
    while 0 <= r < m:
        c = rows[r]
        if claimed[r]:
            _chosen_cell(cand_cells, cells, chain, c, chosen[r], &x, &y)
            _claim(occupied, x, y, -1)
            claimed[r] = False
        found = False
        while ptr[r] < (n_feasible[c] if n_feasible[c] > 0 else 1):
            j = ranked[c * 8 + ptr[r]] if n_feasible[c] > 0 else -1
            ptr[r] += 1
            tries += 1
            _chosen_cell(cand_cells, cells, chain, c, j, &x, &y)
            if not _close(x, y, occupied, cells[chain[c], 0], cells[chain[c], 1], radius,
                          d_min_km, cell_km, cells_x, cells_y):
                chosen[r] = j
                _claim(occupied, x, y, 1)
                claimed[r] = True
                found = True
                break
        if tries > C_RESOLVE_BUDGET:
            break
        if found:
            r += 1
        else:
            ptr[r] = 0
            r -= 1
    if r < m:  # no fully separated assignment (or out of budget): release every claim
        for k in range(m):
            if claimed[k]:
                _chosen_cell(cand_cells, cells, chain, rows[k], chosen[k], &x, &y)
                _claim(occupied, x, y, -1)
        free(ptr); free(claimed)
        return False
    free(ptr); free(claimed)
    return True


def resolve(
    const long[::1] chain, const long[:, :, ::1] cand_cells,
    const long[:, ::1] cand_headings, const long[:, ::1] pair, const double[:, ::1] pref,
    const long[:, ::1] cells, const long[::1] headings, const unsigned char[::1] alive,
    long rule, double d_min_km, double cell_km, double reach_km, long[:, ::1] occupied,
    long[:, ::1] out_cells, long[::1] out_headings, long[::1] out_tier,
):
    """Choose each UAV's move: best constraint tier first, then the lowest preference (`_resolve`)."""
    _resolve(chain, cand_cells, cand_headings, pair, pref, cells, headings, alive, rule,
             d_min_km, cell_km, reach_km, occupied, out_cells, out_headings, out_tier)


cdef int _resolve(
    const long[::1] chain, const long[:, :, ::1] cand_cells,
    const long[:, ::1] cand_headings, const long[:, ::1] pair, const double[:, ::1] pref,
    const long[:, ::1] cells, const long[::1] headings, const unsigned char[::1] alive,
    long rule, double d_min_km, double cell_km, double reach_km, long[:, ::1] occupied,
    long[:, ::1] out_cells, long[::1] out_headings, long[::1] out_tier,
) except -1:
    """Choose each UAV's move: best constraint tier first, then the lowest preference.

    `rule` 0 ("step"): C_c holds among the moves of this step. Within each
    conflict component (the UAVs of `chain` linked by being within `reach_km`
    of each other, and those they link to), the UAVs take, in index order, their best
    moves such that every UAV of the component keeps d_min from the others' new
    cells: a lower-indexed UAV yields its best move only when a later one would
    be left with no separated move. The search first allows each UAV only moves
    of its best tier pair, then non-viable ones, then ones beyond the turn
    limit. Where even that finds no assignment, each UAV in index order takes
    its best move given the cells taken before it (then C_c is broken and the
    tier says so). Both rules keep d_min from the other live UAVs' cells
    before the step too, which also rules out two UAVs swapping cells (they
    would pass through each other); 1 ("snapshot", release 0.1) keeps only that. `occupied`
    (cells_x, cells_y) must be all zero; it is left so.
    """
    cdef long n = chain.shape[0], c, u, j, k, r, best, tier, i, start, m, x, y
    cdef long cells_x = occupied.shape[0], cells_y = occupied.shape[1]
    cdef long radius = <long>ceil(d_min_km / cell_km) if d_min_km > 0.0 else -1
    cdef long own_x, own_y
    cdef double key, best_key, key_k
    cdef bint sep_on = d_min_km > 0.0, ok
    cdef long* ranked = <long*>malloc((n * 8 if n > 0 else 1) * sizeof(long))
    cdef long* n_feasible = <long*>malloc((n if n > 0 else 1) * sizeof(long))
    cdef long* rows = <long*>malloc((n if n > 0 else 1) * sizeof(long))
    cdef long* chosen = <long*>malloc((n if n > 0 else 1) * sizeof(long))
    cdef long* n_allowed = <long*>malloc((n if n > 0 else 1) * sizeof(long))
    cdef long* label = <long*>malloc((n if n > 0 else 1) * sizeof(long))
    cdef long* near = <long*>malloc((n if n > 0 else 1) * sizeof(long))
    cdef long limit
    if (ranked == NULL or n_feasible == NULL or rows == NULL or chosen == NULL
            or n_allowed == NULL or label == NULL or near == NULL):
        free(ranked); free(n_feasible); free(rows); free(chosen); free(n_allowed)
        free(label); free(near)
        raise MemoryError("resolve")
    # the chain's cells, bucketed, to find the conflict components
    cdef double side_km = (
        _coarse_side(reach_km, cells_x * cell_km, cells_y * cell_km, n) if reach_km > 0.0 else 1.0
    )
    cdef long nbx = <long>ceil(cells_x * cell_km / side_km) if reach_km > 0.0 else 1
    cdef long nby = <long>ceil(cells_y * cell_km / side_km) if reach_km > 0.0 else 1
    if nbx < 1:
        nbx = 1
    if nby < 1:
        nby = 1
    cdef double[:, ::1] pos = _chain_positions(chain, cells, cell_km)
    cdef long* bstarts = <long*>malloc((nbx * nby + 1) * sizeof(long))
    cdef long* border = <long*>malloc((n if n > 0 else 1) * sizeof(long))
    if bstarts == NULL or border == NULL:
        free(ranked); free(n_feasible); free(rows); free(chosen); free(n_allowed)
        free(label); free(near); free(bstarts); free(border)
        raise MemoryError("resolve")
    if n > 0 and reach_km > 0.0:
        _fill_buckets(pos, NULL, side_km, nbx, nby, bstarts, border)
    with nogil:
        # each row's feasible moves by (pair, preference, TURNS order)
        for c in range(n):
            m = 0
            for j in range(8):
                if pair[c, j] >= 3:
                    continue
                key = pair[c, j] * 2000.0 + pref[c, j]
                k = m
                while k > 0:
                    key_k = pair[c, ranked[c * 8 + k - 1]] * 2000.0 + pref[c, ranked[c * 8 + k - 1]]
                    if key_k <= key:
                        break
                    ranked[c * 8 + k] = ranked[c * 8 + k - 1]
                    k -= 1
                ranked[c * 8 + k] = j
                m += 1
            n_feasible[c] = m
        if sep_on:  # both rules keep d_min from the cells occupied before the step
            for i in range(cells.shape[0]):
                if alive[i]:
                    occupied[cells[i, 0], cells[i, 1]] += 1
        # conflict components one by one, each in ascending index order
        for c in range(n):
            label[c] = -1
        for start in range(n):
            if label[start] >= 0:
                continue
            m = 0
            if rule == 0 and sep_on:
                # breadth-first over the rows within reach: the component of `start`
                label[start] = start
                rows[0] = start
                m = 1
                r = 0
                while r < m:
                    k = _gather(pos[rows[r], 0], pos[rows[r], 1], reach_km, pos, bstarts, border,
                                side_km, nbx, nby, rows[r], near, n)
                    for i in range(k):
                        if label[near[i]] < 0:
                            label[near[i]] = start
                            rows[m] = near[i]
                            m += 1
                    r += 1
                for r in range(1, m):  # rows ascending: system-id order
                    k = rows[r]
                    i = r
                    while i > 0 and rows[i - 1] > k:
                        rows[i] = rows[i - 1]
                        i -= 1
                    rows[i] = k
            else:
                label[start] = start
                rows[0] = start
                m = 1
            ok = False
            if rule == 0 and sep_on and m > 1:
                # first with each UAV's best pair only, then allowing non-viable moves,
                # then moves beyond the turn limit: C_c is the last constraint given up
                for limit in range(3):
                    for r in range(m):
                        c = rows[r]
                        n_allowed[c] = 0
                        while n_allowed[c] < n_feasible[c] and (
                            pair[c, ranked[c * 8 + n_allowed[c]]] <= limit
                            or pair[c, ranked[c * 8 + n_allowed[c]]] == pair[c, ranked[c * 8]]
                        ):
                            n_allowed[c] += 1
                    ok = _search(rows, m, chain, cand_cells, cells, ranked, n_allowed,
                                 occupied, radius, d_min_km, cell_km, chosen)
                    if ok:
                        break
            if ok:
                for r in range(m):
                    c = rows[r]
                    j = chosen[r]
                    _chosen_cell(cand_cells, cells, chain, c, j, &x, &y)
                    out_cells[c, 0] = x
                    out_cells[c, 1] = y
                    out_headings[c] = headings[chain[c]] if j < 0 else cand_headings[c, j]
                    out_tier[c] = C_INFEASIBLE if j < 0 else 2 * pair[c, j]
            else:
                for r in range(m):
                    c = rows[r]
                    u = chain[c]
                    own_x = cells[u, 0]
                    own_y = cells[u, 1]
                    best = -1
                    best_key = INFINITY
                    for j in range(8):
                        if pair[c, j] >= 3:
                            tier = C_INFEASIBLE
                        else:
                            tier = 2 * pair[c, j]
                            if sep_on and _close(cand_cells[c, j, 0], cand_cells[c, j, 1],
                                                 occupied, own_x, own_y, radius, d_min_km,
                                                 cell_km, cells_x, cells_y):
                                tier += 1
                        key = tier * 1000.0 + pref[c, j]
                        if key < best_key:
                            best_key = key
                            best = j
                            out_tier[c] = tier
                    if best < 0 or out_tier[c] >= C_INFEASIBLE:
                        out_tier[c] = C_INFEASIBLE  # no feasible move: the UAV stays
                        out_cells[c, 0] = cells[u, 0]
                        out_cells[c, 1] = cells[u, 1]
                        out_headings[c] = headings[u]
                    else:
                        out_cells[c, 0] = cand_cells[c, best, 0]
                        out_cells[c, 1] = cand_cells[c, best, 1]
                        out_headings[c] = cand_headings[c, best]
                    if rule == 0 and sep_on:
                        occupied[out_cells[c, 0], out_cells[c, 1]] += 1
        # leave the scratch grid as it came: all zero
        if sep_on:
            for i in range(cells.shape[0]):
                if alive[i]:
                    occupied[cells[i, 0], cells[i, 1]] -= 1
        if rule == 0 and sep_on:
            for c in range(n):
                occupied[out_cells[c, 0], out_cells[c, 1]] -= 1
    free(ranked); free(n_feasible); free(rows); free(chosen); free(n_allowed)
    free(label); free(near); free(bstarts); free(border)
    return 0


cdef double[:, ::1] _chain_positions(const long[::1] chain, const long[:, ::1] cells, double cell_km):
    import numpy
    cdef long c
    cdef double[:, ::1] pos = numpy.empty((chain.shape[0], 2), dtype=numpy.float64)
    for c in range(chain.shape[0]):
        pos[c, 0] = (cells[chain[c], 0] + 0.5) * cell_km
        pos[c, 1] = (cells[chain[c], 1] + 0.5) * cell_km
    return pos


def snapshot_close(
    const long[::1] chain, const long[:, :, ::1] cand_cells, const long[:, ::1] cells,
    const unsigned char[::1] alive, double d_min_km, double cell_km, long[:, ::1] occupied,
    unsigned char[:, ::1] out_close,
):
    """Which moves come within d_min of another live UAV's cell before the step ("snapshot").

    What `resolve` computes under rule 1, for planners that must know it before
    they choose (HAPF-ACO's transition rule draws among the best tier only).
    """
    with nogil:
        _snapshot_close_rows(chain, cand_cells, cells, alive, d_min_km, cell_km, occupied,
                             out_close)


cdef void _snapshot_close_rows(
    const long[::1] chain, const long[:, :, ::1] cand_cells, const long[:, ::1] cells,
    const unsigned char[::1] alive, double d_min_km, double cell_km, long[:, ::1] occupied,
    unsigned char[:, ::1] out_close,
) noexcept nogil:
    """`snapshot_close` (its C face, `_kernels.pxd`)."""
    cdef long c, u, j, i
    cdef long cells_x = occupied.shape[0], cells_y = occupied.shape[1]
    cdef long radius = <long>ceil(d_min_km / cell_km) if d_min_km > 0.0 else -1
    for c in range(chain.shape[0]):
        for j in range(8):
            out_close[c, j] = 0
    if d_min_km > 0.0:
        for i in range(cells.shape[0]):
            if alive[i]:
                occupied[cells[i, 0], cells[i, 1]] += 1
        for c in range(chain.shape[0]):
            u = chain[c]
            for j in range(8):
                out_close[c, j] = _close(cand_cells[c, j, 0], cand_cells[c, j, 1],
                                         occupied, cells[u, 0], cells[u, 1], radius,
                                         d_min_km, cell_km, cells_x, cells_y)
        for i in range(cells.shape[0]):
            if alive[i]:
                occupied[cells[i, 0], cells[i, 1]] -= 1


def conflict_components(
    const long[::1] seeds, const long[:, ::1] cells, const unsigned char[::1] alive,
    double reach_km, double cell_km, double bucket_km, long nbx, long nby,
    long[::1] out_label,
):
    """Label the conflict components of the live UAVs that hold one of `seeds`.

    Two live UAVs are linked when they are within `reach_km` (they could end
    within d_min of each other after one move each); a component is what the
    links join. out_label[u] is the smallest index of u's component, or -1 for
    UAVs in no seed's component. Under the "step" rule a UAV's move depends on
    the whole of its component, so this is the set a vehicle ranks to resolve
    its own UAVs' moves exactly as the simulator resolves the whole swarm's.
    """
    cdef long n = cells.shape[0], k, i, u, head, tail, m, s0, smallest
    cdef _UavBuckets ub = _UavBuckets()
    ub.build(cells, alive, cell_km, bucket_km, nbx, nby)
    cdef const double[:, ::1] pos = ub.pos
    cdef long* starts = ub.starts
    cdef long* order = ub.order
    cdef long* queue = <long*>malloc((n if n > 0 else 1) * sizeof(long))
    cdef long* near = <long*>malloc((n if n > 0 else 1) * sizeof(long))
    if queue == NULL or near == NULL:
        free(queue); free(near)
        raise MemoryError("conflict_components")
    with nogil:
        for i in range(n):
            out_label[i] = -1
        for k in range(seeds.shape[0]):
            s0 = seeds[k]
            if out_label[s0] >= 0 or not alive[s0]:
                continue
            # breadth-first from s0; label with the smallest member afterwards
            out_label[s0] = n
            queue[0] = s0
            head = 0
            tail = 1
            smallest = s0
            while head < tail:
                u = queue[head]
                head += 1
                m = _gather(pos[u, 0], pos[u, 1], reach_km, pos, starts, order, ub.bucket_km,
                            ub.nbx, ub.nby, u, near, n)
                for i in range(m):
                    if out_label[near[i]] < 0:
                        out_label[near[i]] = n
                        queue[tail] = near[i]
                        tail += 1
                        if near[i] < smallest:
                            smallest = near[i]
            for i in range(tail):
                out_label[queue[i]] = smallest
    free(queue); free(near)


# -- the mock sensor ------------------------------------------------------------------

cdef inline bint _aliased(object flags):
    """`np.ascontiguousarray(flags).view(np.uint8)` is a view of `flags` itself."""
    return isinstance(flags, np.ndarray) and flags.flags.c_contiguous and flags.itemsize == 1


cdef class Sense:
    """The mock sensor's disc test (`vehicles.sensor.MockSensor.sense` documents it), bound
    once to the true threats, the cell size, R and its output arrays."""

    cdef const double[:, ::1] thr_km
    cdef const double[::1] thr_r
    cdef double cell_km, radius_km
    cdef long n_targets, rows
    cdef long[:, ::1] _out_t
    cdef long[:, ::1] _out_h
    cdef readonly object out_targets
    cdef readonly object out_threats
    cdef object tk_src, hk_src  # the flags last given, when the views below alias them
    cdef const unsigned char[::1] tk, hk

    def __init__(
        self, const double[:, ::1] thr_km, const double[::1] thr_r, double cell_km,
        double radius_km, long n_targets,
    ):
        self.thr_km = thr_km
        self.thr_r = thr_r
        self.cell_km = cell_km
        self.radius_km = radius_km
        self.n_targets = n_targets
        self.rows = -1
        self._room(0)

    cdef _room(self, long n):
        """Outputs for every (UAV, target) and (UAV, threat) pair of `n` UAVs."""
        if n > self.rows:
            self.out_targets = np.empty((n * self.n_targets, 2), dtype=np.int64)
            self.out_threats = np.empty((n * self.thr_km.shape[0], 2), dtype=np.int64)
            self._out_t = self.out_targets
            self._out_h = self.out_threats
            self.rows = n

    def sense(
        self, const long[::1] uavs, const long[:, ::1] cells, const double[:, ::1] targets_km,
        target_known, thr_known,
    ):
        """(row, target) pairs within R and (row, threat) pairs whose discs touch, unknown
        ones only, into `out_targets` and `out_threats`; returns the two counts.

        Rows are positions in `uavs`; pairs come row by row, then by index. The known
        flags (bool or uint8 arrays) are viewed once while the same C-contiguous arrays
        come back (changed in place or not).
        """
        cdef long nt = 0, nh = 0, c, u, i
        cdef double x, y, dx, dy, d
        if target_known is not self.tk_src:
            self.tk = np.ascontiguousarray(target_known).view(np.uint8)
            self.tk_src = target_known if _aliased(target_known) else None
        if thr_known is not self.hk_src:
            self.hk = np.ascontiguousarray(thr_known).view(np.uint8)
            self.hk_src = thr_known if _aliased(thr_known) else None
        cdef const unsigned char[::1] target_flags = self.tk
        cdef const unsigned char[::1] thr_flags = self.hk
        if targets_km.shape[0] > self.n_targets:
            raise ValueError(f"Sense: {targets_km.shape[0]} targets, built for {self.n_targets}")
        self._room(uavs.shape[0])
        cdef long[:, ::1] out_targets = self._out_t
        cdef long[:, ::1] out_threats = self._out_h
        with nogil:
            for c in range(uavs.shape[0]):
                u = uavs[c]
                x = (cells[u, 0] + 0.5) * self.cell_km
                y = (cells[u, 1] + 0.5) * self.cell_km
                for i in range(targets_km.shape[0]):
                    if target_flags[i]:
                        continue
                    dx = x - targets_km[i, 0]
                    dy = y - targets_km[i, 1]
                    if sqrt(dx * dx + dy * dy) <= self.radius_km:
                        out_targets[nt, 0] = c
                        out_targets[nt, 1] = i
                        nt += 1
                for i in range(self.thr_km.shape[0]):
                    if thr_flags[i]:
                        continue
                    dx = x - self.thr_km[i, 0]
                    dy = y - self.thr_km[i, 1]
                    d = sqrt(dx * dx + dy * dy)
                    if d - self.thr_r[i] <= self.radius_km:
                        out_threats[nh, 0] = c
                        out_threats[nh, 1] = i
                        nh += 1
        return nt, nh



cdef class Observer:
    """One snapshot's positions into the knowledge (`SwarmKnowledge._observe` documents it),
    bound once to the knowledge's arrays, so a snapshot passes only its own four.

    `observe` copies the cells, headings and alive flags; takes the goal cells
    that changed, with their centres (NaN for `no_goal`); a UAV that is not
    alive leaves the block of eq. (7) (`block_alive`), and every UAV's cell
    centre is added to its block sum.
    """

    cdef long[:, ::1] cells
    cdef long[::1] headings
    cdef unsigned char[::1] alive
    cdef long[:, ::1] goal_cells
    cdef double[:, ::1] goals_km
    cdef double[:, ::1] block
    cdef long[::1] block_count
    cdef unsigned char[::1] block_alive
    cdef double cell_km_x, cell_km_y
    cdef long no_goal

    def __init__(
        self, long[:, ::1] cells, long[::1] headings, unsigned char[::1] alive,
        long[:, ::1] goal_cells, double[:, ::1] goals_km, double[:, ::1] block,
        long[::1] block_count, unsigned char[::1] block_alive, double cell_km_x,
        double cell_km_y, long no_goal,
    ):
        self.cells = cells
        self.headings = headings
        self.alive = alive
        self.goal_cells = goal_cells
        self.goals_km = goals_km
        self.block = block
        self.block_count = block_count
        self.block_alive = block_alive
        self.cell_km_x = cell_km_x
        self.cell_km_y = cell_km_y
        self.no_goal = no_goal

    def observe(
        self, const long[:, ::1] cells_in, const long[::1] headings_in,
        const unsigned char[::1] alive_in, const long[:, ::1] goals_in,
    ):
        """Take in one snapshot's rows (one per UAV, or a ValueError); returns whether any goal
        changed."""
        cdef long n = self.cells.shape[0], u
        cdef bint changed = False
        if not (
            cells_in.shape[0] == headings_in.shape[0] == alive_in.shape[0]
            == goals_in.shape[0] == n
        ):
            raise ValueError(
                f"snapshot of {cells_in.shape[0]} cells, {headings_in.shape[0]} headings, "
                f"{alive_in.shape[0]} alive flags and {goals_in.shape[0]} goals for {n} UAVs"
            )
        with nogil:
            for u in range(n):
                self.cells[u, 0] = cells_in[u, 0]
                self.cells[u, 1] = cells_in[u, 1]
                self.headings[u] = headings_in[u]
                self.alive[u] = alive_in[u]
                if (
                    goals_in[u, 0] != self.goal_cells[u, 0]
                    or goals_in[u, 1] != self.goal_cells[u, 1]
                ):
                    changed = True
                    self.goal_cells[u, 0] = goals_in[u, 0]
                    self.goal_cells[u, 1] = goals_in[u, 1]
                    if self.goal_cells[u, 0] == self.no_goal:
                        self.goals_km[u, 0] = NAN
                        self.goals_km[u, 1] = NAN
                    else:
                        self.goals_km[u, 0] = (<double> self.goal_cells[u, 0] + 0.5) * self.cell_km_x
                        self.goals_km[u, 1] = (<double> self.goal_cells[u, 1] + 0.5) * self.cell_km_y
                self.block_alive[u] = self.block_alive[u] and self.alive[u]
                # eq. (7): the block's sum of cell centres
                self.block[u, 0] = self.block[u, 0] + (<double> self.cells[u, 0] + 0.5) * self.cell_km_x
                self.block[u, 1] = self.block[u, 1] + (<double> self.cells[u, 1] + 0.5) * self.cell_km_y
                self.block_count[u] += 1
        return changed
