"""The `vehicles` command's entry point: the process settings of a vehicle, then the CLI.

A vehicle's arrays have tens of elements and it makes no BLAS call worth a
thread, so OpenBLAS's thread pool (one thread per core, started when numpy is
imported) is start-up CPU and memory for nothing: at N = 1,000 that is paid
by every vehicle process. It is turned off before numpy is imported, unless
the user set it. `gcs` is untouched (a researcher's process keeps its BLAS).

The program (`run`) ends at once once the command has returned, as `gcs serve`
does (`gcs.cli.main.entry`): a vehicle process stopped at the end of a mission
spent more time in Python's teardown of numpy and its modules than in
stopping (60-100 ms against a few), and the ground station waits for it.
"""

from __future__ import annotations

import contextlib
import logging
import os
import sys
import threading
from collections.abc import Sequence

BLAS_THREADS_ENV = "OPENBLAS_NUM_THREADS"
"""Set to 1 for the `vehicles` command and the processes it starts, unless already set."""


def main(argv: Sequence[str] | None = None) -> int:
    """Run the `vehicles` command; its exit code."""
    os.environ.setdefault(BLAS_THREADS_ENV, "1")
    from vehicles.cli import main as cli_main

    return cli_main(argv)


def run() -> None:
    """The `vehicles` program: `main`, then exit; at once (`os._exit`, no teardown) when no
    other thread of ours is left, the logs and output flushed first."""
    code = main()
    others = [t for t in threading.enumerate() if t is not threading.main_thread()]
    if any(not t.daemon for t in others):
        sys.exit(code)
    logging.shutdown()
    for stream in (sys.stdout, sys.stderr):
        with contextlib.suppress(OSError, ValueError):  # a reader gone: nothing to tell it
            stream.flush()
    os._exit(code)
