# The C face of vehicles._kernels for other kernels (vehicles._aco.aco_step): the release
# check, the candidate moves, C_c against the snapshot and the resolution of C_c; the
# repulsion fields (vehicles._aco.AcoStep.decide).

cdef void _release_rows(
    const long[::1] chain, const long[:, ::1] cells, double cell_km, double[:, ::1] goals_km,
    const double[:, ::1] thr_km, const double[::1] thr_r, double arrival_km,
    long[::1] out_state,
) noexcept nogil

cdef void _candidate_rows(
    const long[::1] chain, const long[:, ::1] cells, const long[::1] headings,
    const unsigned char[:, ::1] blocked, const unsigned char[:, :, ::1] viable,
    long max_turn_steps, long[:, :, ::1] out_cells, long[:, ::1] out_headings,
    long[:, ::1] out_pair,
) noexcept nogil

cdef void _snapshot_close_rows(
    const long[::1] chain, const long[:, :, ::1] cand_cells, const long[:, ::1] cells,
    const unsigned char[::1] alive, double d_min_km, double cell_km, long[:, ::1] occupied,
    unsigned char[:, ::1] out_close,
) noexcept nogil

cdef int _resolve(
    const long[::1] chain, const long[:, :, ::1] cand_cells,
    const long[:, ::1] cand_headings, const long[:, ::1] pair, const double[:, ::1] pref,
    const long[:, ::1] cells, const long[::1] headings, const unsigned char[::1] alive,
    long rule, double d_min_km, double cell_km, double reach_km, long[:, ::1] occupied,
    long[:, ::1] out_cells, long[::1] out_headings, long[::1] out_tier,
) except -1

cdef int _repulsion_rows(
    const long[::1] chain, const long[:, ::1] cells, const unsigned char[::1] alive,
    const double[:, ::1] thr_km, const double[::1] thr_r, object params,
    double[:, ::1] out_trp, double[:, ::1] out_urp,
) except -1
