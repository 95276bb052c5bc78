"""The `vehicles` command's entry point: the process settings of a vehicle, then the CLI.

A vehicle's arrays have tens of elements and it makes no BLAS call worth a
thread, so OpenBLAS's thread pool (one thread per core, started when numpy is
imported) is start-up CPU and memory for nothing: at N = 1,000 that is paid
by every vehicle process. It is turned off before numpy is imported, unless
the user set it. `gcs` is untouched (a researcher's process keeps its BLAS).
"""

from __future__ import annotations

import os
from collections.abc import Sequence

BLAS_THREADS_ENV = "OPENBLAS_NUM_THREADS"
"""Set to 1 for the `vehicles` command and the processes it starts, unless already set."""


def main(argv: Sequence[str] | None = None) -> int:
    """Run the `vehicles` command."""
    os.environ.setdefault(BLAS_THREADS_ENV, "1")
    from vehicles.cli import main as cli_main

    return cli_main(argv)
