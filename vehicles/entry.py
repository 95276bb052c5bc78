"""The `vehicles` command's entry point: the process settings of a vehicle, then the CLI.

A vehicle's arrays have tens of elements and it makes no BLAS call worth a
thread, so OpenBLAS's thread pool (one thread per core, started when numpy is
imported) is start-up CPU and memory for nothing: at N = 1,000 that is paid
by every vehicle process. It is turned off before numpy is imported, unless
the user set it. `gcs` is untouched (a researcher's process keeps its BLAS).

The program (`run`) ends at once once the command has returned, as `gcs serve`
does: a vehicle process stopped at the end of a mission spent more time in
Python's teardown of numpy and its modules than in stopping (60-100 ms
against a few), and the ground station waits for it.
"""

from __future__ import annotations

import os
from collections.abc import Sequence

BLAS_THREADS_ENV = "OPENBLAS_NUM_THREADS"
"""Set to 1 for the `vehicles` command and the processes it starts, unless already set."""


def main(argv: Sequence[str] | None = None) -> int:
    """Run the `vehicles` command; its exit code."""
    os.environ.setdefault(BLAS_THREADS_ENV, "1")
    from vehicles.cli import main as cli_main

    return cli_main(argv)


def preload() -> None:
    """Import the modules `vehicles spawn` and `vehicles run` run on (`protocol.forking`),
    and what the vehicles load when they start (`vehicles.mavlink.runner.preload`): the
    processes forked after share them.

    Called in a process forked for `vehicles` before numpy is imported
    (`protocol.forking.prefork`), it turns OpenBLAS's threads off first, as `main` does."""
    os.environ.setdefault(BLAS_THREADS_ENV, "1")
    from vehicles import cli, spawn  # noqa: F401
    from vehicles.mavlink import runner

    runner.preload()


def run() -> None:
    """The `vehicles` program: `main`, then exit at once (`protocol.quick_exit`)."""
    code = main()
    from protocol.quick_exit import exit_at_once

    exit_at_once(code)
