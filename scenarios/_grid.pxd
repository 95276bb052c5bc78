# The C face of scenarios._grid for other kernels (gcs.cs._priority).

cdef bint block_sums_into(
    const double[:, ::1] grid, const long[::1] x_edges, const long[::1] y_edges,
    double[::1] out,
) noexcept nogil
