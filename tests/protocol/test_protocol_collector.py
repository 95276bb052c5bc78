"""The cyclic collector off for a start-up, on again after it with the start-up frozen."""

from __future__ import annotations

import gc
from collections.abc import Iterator

import pytest

from protocol import collector


@pytest.fixture(autouse=True)
def _collector_restored() -> Iterator[None]:
    was_on = gc.isenabled()
    yield
    gc.unfreeze()
    if was_on:
        gc.enable()
    else:  # pragma: no cover - the suite runs with it on
        gc.disable()


def test_pause_turns_it_off_and_resume_back_on_once_freezing_the_start_up() -> None:
    gc.enable()
    gc.unfreeze()
    resume = collector.pause()
    assert not gc.isenabled()
    made = [[object()] for _ in range(100)]  # tracked containers, made while paused
    resume()
    assert gc.isenabled()
    assert gc.get_freeze_count() >= len(made)
    assert not any(o is made[0] for o in gc.get_objects())  # frozen: no generation holds it
    gc.disable()
    resume()  # a second call does nothing
    assert not gc.isenabled()


def test_a_collector_that_was_off_stays_off() -> None:
    gc.disable()
    resume = collector.pause()
    resume()
    assert not gc.isenabled()


def test_paused_resumes_however_the_block_ends() -> None:
    gc.enable()
    with pytest.raises(RuntimeError), collector.paused():
        assert not gc.isenabled()
        raise RuntimeError("boom")
    assert gc.isenabled()
