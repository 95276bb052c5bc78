"""The cyclic garbage collector during a process's start-up.

A start-up (imports, the MAVLink codec module, the scenario: hundreds of
classes and tens of thousands of objects, almost none of them in a reference
cycle) sets the collector off every 700 allocations, and each older
generation's collection walks everything young again, in `gcs serve`'s own
start before discovery and in a forked vehicle process's preload, for a few
hundred objects collected in a whole mission. `pause` turns the collector
off for such a stretch; at its end (`resume`) what it made is frozen
(`gc.freeze`: no later collection walks it, as at a fork, `protocol.forking`)
and the collector is on again. A collector that was off already stays off:
that was someone else's choice.
"""

from __future__ import annotations

import contextlib
import gc
from collections.abc import Callable, Iterator


def pause() -> Callable[[], None]:
    """Turn the collector off; the function that turns it back on (once; any later call does
    nothing), after freezing what was made meanwhile."""
    was_on = gc.isenabled()
    gc.disable()
    done = False

    def resume() -> None:
        nonlocal done
        if done:
            return
        done = True
        if was_on:
            gc.freeze()
            gc.enable()

    return resume


@contextlib.contextmanager
def paused() -> Iterator[None]:
    """The collector off for the block (`pause`), back on after it, however it ends."""
    resume = pause()
    try:
        yield
    finally:
        resume()
