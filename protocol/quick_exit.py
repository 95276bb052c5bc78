"""Ending a process at once when its command is done: no teardown of its modules.

Python's teardown of numpy and the rest of a mission's modules takes longer
than the command's own stop: 0.1 s of `gcs serve`, 30 ms of `gcs simulate`, and
60-100 ms of a vehicle process, which the ground station waits for at the end
of a mission. `gcs` (`gcs.cli.main.entry`) and `vehicles` (`vehicles.entry.run`)
exit through here. Standard-library modules only, which both have loaded by
then: importing it costs nothing at exit.
"""

from __future__ import annotations

import contextlib
import logging
import os
import sys
import threading


def exit_at_once(code: int) -> None:
    """End the process with `code`: at once (`os._exit`) once the logs and the output are
    flushed, unless a thread of ours that is not a daemon still runs (then `sys.exit`, which
    waits for it)."""
    others = [t for t in threading.enumerate() if t is not threading.main_thread()]
    if any(not t.daemon for t in others):
        sys.exit(code)
    logging.shutdown()
    for stream in (sys.stdout, sys.stderr):
        with contextlib.suppress(OSError, ValueError):  # a reader gone: nothing to tell it
            stream.flush()
    os._exit(code)
