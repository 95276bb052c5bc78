# cython: language_level=3, boundscheck=False, wraparound=False, cdivision=True
# cython: initializedcheck=False, nonecheck=False
"""Compiled receding-horizon search of the sweep planner (`vehicles.sweep` documents it).

Plain arrays in, plain arrays out: no Python objects in the loops, no I/O, no
clock, no random state. A UAV's scores depend only on its own row and the
shared arrays, so a vehicle scoring its own UAV alone gets the bits the
simulator gets for the whole swarm.

Grid conventions as `vehicles._kernels`: cell (ix, iy) has its centre at
((ix + 0.5) L, (iy + 0.5) L) km; heading h is the 45-degree sector h
counter-clockwise from east; the 8 candidate moves are in TURNS order.
"""

from libc.math cimport INFINITY, isnan, sqrt
from libc.stdlib cimport free, malloc

cdef long[8] DX = [1, 1, 0, -1, -1, -1, 0, 1]
cdef long[8] DY = [0, 1, 1, 1, 0, -1, -1, -1]
cdef long[8] TURNS = [0, 1, -1, 2, -2, 3, -3, 4]
cdef long MAX_DEPTH = 12


cdef struct Search:
    const double* value
    const unsigned char* blocked
    const unsigned char* viable
    const unsigned char* claimed
    long* mark
    long* stack
    const long* disc
    long n_disc, nx, ny, depth, max_turn
    double claim_factor
    double* discount
    double gx, gy, goal_gain, cell_km, d0
    bint has_goal


cdef inline long _idx(long x, long y, long ny) noexcept nogil:
    return x * ny + y


cdef double _dfs(Search* s, long x, long y, long h, long t, long top) noexcept nogil:
    """Best discounted gain of the paths from (x, y) heading h whose move t is next.

    Cells of the paths' earlier discs are marked in `s.mark` and count once;
    the marks this node adds are undone before it returns.
    """
    cdef long j, turn, nh, nx_, ny_, k, cx, cy, i, pushed = top
    cdef double best = -INFINITY, gain, sub, v, ex, ey
    cdef bint any_child = False
    for j in range(8):
        turn = TURNS[j]
        if (turn if turn >= 0 else -turn) > s.max_turn:
            continue
        nh = ((h + turn) % 8 + 8) % 8
        nx_ = x + DX[nh]
        ny_ = y + DY[nh]
        if not (0 <= nx_ < s.nx and 0 <= ny_ < s.ny):
            continue
        if s.blocked[_idx(nx_, ny_, s.ny)] or not s.viable[(nh * s.nx + nx_) * s.ny + ny_]:
            continue
        any_child = True
        gain = 0.0
        pushed = top
        for k in range(s.n_disc):
            cx = nx_ + s.disc[2 * k]
            cy = ny_ + s.disc[2 * k + 1]
            if not (0 <= cx < s.nx and 0 <= cy < s.ny):
                continue
            i = _idx(cx, cy, s.ny)
            if s.mark[i]:
                continue
            v = s.value[i]
            if s.claimed[i]:
                v = v * s.claim_factor
            gain += v
            s.mark[i] = 1
            s.stack[pushed] = i
            pushed += 1
        gain = gain * s.discount[t]
        if t + 1 < s.depth:
            sub = _dfs(s, nx_, ny_, nh, t + 1, pushed)
        elif s.has_goal:
            ex = (nx_ + 0.5) * s.cell_km - s.gx
            ey = (ny_ + 0.5) * s.cell_km - s.gy
            sub = s.goal_gain * (s.d0 - sqrt(ex * ex + ey * ey))
        else:
            sub = 0.0
        for k in range(top, pushed):
            s.mark[s.stack[k]] = 0
        if gain + sub > best:
            best = gain + sub
    if not any_child:
        if s.has_goal:
            ex = (x + 0.5) * s.cell_km - s.gx
            ey = (y + 0.5) * s.cell_km - s.gy
            return s.goal_gain * (s.d0 - sqrt(ex * ex + ey * ey))
        return 0.0
    return best


def horizon_scores(
    const long[::1] chain, const long[:, ::1] cells, const long[::1] headings,
    const unsigned char[::1] alive, const double[:, ::1] value,
    const unsigned char[:, ::1] blocked, const unsigned char[:, :, ::1] viable,
    const long[:, ::1] disc, long depth, double gamma, long max_turn_steps,
    const double[:, ::1] goals_km, double goal_gain, double cell_km,
    long claim_steps, double claim_factor, double claim_reach_km,
    long[:, ::1] mark, unsigned char[:, ::1] claimed, double[:, ::1] out_score,
):
    """out_score (C, 8): for each UAV of `chain` and each move in TURNS order, the best
    discounted value of the `depth`-move paths that start with it (-inf: no such path).

    A path's value is the sum over its moves t of gamma^t times the `value`
    of the cells its disc (`disc` offsets) covers first along the path, a cell
    also claimed by another live UAV (its disc on its straight course over
    the next `claim_steps` moves, for UAVs within `claim_reach_km`) counting
    `claim_factor` of its value; plus, for a UAV with a goal (not NaN),
    `goal_gain` times the distance its last cell gained on the goal. Moves
    beyond the turn limit, out of the area or into `blocked` score -inf; later
    moves keep to `viable` states. `mark` and `claimed` are zero grids left zero.
    """
    cdef long n = chain.shape[0], nx = value.shape[0], ny = value.shape[1]
    cdef long c, u, v_, j, t, turn, nh, x, y, k, cx, cy, i, pushed, n_claim
    cdef double dx, dy, gain, sub, val, ex, ey
    cdef Search s
    if depth < 1 or depth > MAX_DEPTH:
        raise ValueError(f"horizon depth {depth} outside 1..{MAX_DEPTH}")
    cdef long n_disc = disc.shape[0]
    cdef long* stack = <long*>malloc((depth * n_disc + 1) * sizeof(long))
    cdef long* claim_stack = <long*>malloc(((claim_steps + 1) * n_disc * cells.shape[0] + 1) * sizeof(long))
    cdef double* discount = <double*>malloc(depth * sizeof(double))
    if stack == NULL or claim_stack == NULL or discount == NULL:
        free(stack); free(claim_stack); free(discount)
        raise MemoryError()
    discount[0] = 1.0
    for t in range(1, depth):
        discount[t] = discount[t - 1] * gamma
    s.value = &value[0, 0]
    s.blocked = &blocked[0, 0]
    s.viable = &viable[0, 0, 0]
    s.claimed = &claimed[0, 0]
    s.mark = &mark[0, 0]
    s.stack = stack
    s.disc = &disc[0, 0]
    s.n_disc = n_disc
    s.nx = nx
    s.ny = ny
    s.depth = depth
    s.max_turn = max_turn_steps
    s.claim_factor = claim_factor
    s.discount = discount
    s.goal_gain = goal_gain
    s.cell_km = cell_km
    with nogil:
        for c in range(n):
            u = chain[c]
            # the cells other UAVs are about to sense on their present course
            n_claim = 0
            if claim_steps > 0 and claim_factor != 1.0:
                for v_ in range(cells.shape[0]):
                    if v_ == u or not alive[v_]:
                        continue
                    dx = <double>(cells[v_, 0] - cells[u, 0]) * cell_km
                    dy = <double>(cells[v_, 1] - cells[u, 1]) * cell_km
                    if dx * dx + dy * dy > claim_reach_km * claim_reach_km:
                        continue
                    for t in range(1, claim_steps + 1):
                        x = cells[v_, 0] + t * DX[headings[v_]]
                        y = cells[v_, 1] + t * DY[headings[v_]]
                        for k in range(n_disc):
                            cx = x + disc[k, 0]
                            cy = y + disc[k, 1]
                            if 0 <= cx < nx and 0 <= cy < ny and not claimed[cx, cy]:
                                claimed[cx, cy] = 1
                                claim_stack[n_claim] = cx * ny + cy
                                n_claim += 1
            s.has_goal = not isnan(goals_km[c, 0])
            s.gx = goals_km[c, 0]
            s.gy = goals_km[c, 1]
            if s.has_goal:
                ex = (cells[u, 0] + 0.5) * cell_km - s.gx
                ey = (cells[u, 1] + 0.5) * cell_km - s.gy
                s.d0 = sqrt(ex * ex + ey * ey)
            for j in range(8):
                out_score[c, j] = -INFINITY
                turn = TURNS[j]
                if (turn if turn >= 0 else -turn) > max_turn_steps:
                    continue
                nh = ((headings[u] + turn) % 8 + 8) % 8
                x = cells[u, 0] + DX[nh]
                y = cells[u, 1] + DY[nh]
                if not (0 <= x < nx and 0 <= y < ny) or blocked[x, y]:
                    continue
                gain = 0.0
                pushed = 0
                for k in range(n_disc):
                    cx = x + disc[k, 0]
                    cy = y + disc[k, 1]
                    if not (0 <= cx < nx and 0 <= cy < ny):
                        continue
                    i = cx * ny + cy
                    val = value[cx, cy]
                    if claimed[cx, cy]:
                        val = val * claim_factor
                    gain += val
                    s.mark[i] = 1
                    stack[pushed] = i
                    pushed += 1
                if depth > 1:
                    sub = _dfs(&s, x, y, nh, 1, pushed)
                elif s.has_goal:
                    ex = (x + 0.5) * cell_km - s.gx
                    ey = (y + 0.5) * cell_km - s.gy
                    sub = goal_gain * (s.d0 - sqrt(ex * ex + ey * ey))
                else:
                    sub = 0.0
                for k in range(pushed):
                    s.mark[stack[k]] = 0
                out_score[c, j] = gain + sub
            for k in range(n_claim):
                claimed[claim_stack[k] // ny, claim_stack[k] % ny] = 0
    free(stack); free(claim_stack); free(discount)


def diffuse(const double[:, ::1] src, double[:, ::1] dst, double share):
    """One iteration of a target's random walk over the grid: dst = (1 - share) src + share
    times the mean of src's 4 neighbours, a neighbour outside the grid replaced by the cell
    itself (nothing leaves the area, as targets reflect at the borders)."""
    cdef long nx = src.shape[0], ny = src.shape[1], x, y
    cdef double n, keep = 1.0 - share, quarter = 0.25 * share
    with nogil:
        for x in range(nx):
            for y in range(ny):
                n = src[x - 1, y] if x > 0 else src[x, y]
                n = n + (src[x + 1, y] if x + 1 < nx else src[x, y])
                n = n + (src[x, y - 1] if y > 0 else src[x, y])
                n = n + (src[x, y + 1] if y + 1 < ny else src[x, y])
                dst[x, y] = keep * src[x, y] + quarter * n
