"""The steps' CPU (`gcs.server.serve._pin_steps`): pinned in lockstep, else told why not."""

from __future__ import annotations

import logging
import os
import subprocess
import sys

import pytest

from gcs.server.config import ServeConfig
from gcs.server.serve import _pin_steps

pytestmark = pytest.mark.skipif(not hasattr(os, "sched_setaffinity"), reason="Linux only")

PIN = """
import os
from gcs.server.config import ServeConfig
from gcs.server.serve import _pin_steps
cpu = max(os.sched_getaffinity(0))
print(_pin_steps(ServeConfig(lockstep_cpu=cpu)) == [cpu] == sorted(os.sched_getaffinity(0)))
print(_pin_steps(ServeConfig(lockstep_cpu=cpu, realtime=True)))
print(_pin_steps(ServeConfig()))
"""


def test_the_steps_run_on_the_cpu_asked_for_in_lockstep_only() -> None:
    out = subprocess.run(
        [sys.executable, "-c", PIN], capture_output=True, text=True, check=True, timeout=60
    ).stdout.split()
    assert out == ["True", "[]", "[]"]


class _Said(logging.Handler):
    def __init__(self) -> None:
        super().__init__(logging.WARNING)
        self.texts: list[str] = []

    def emit(self, record: logging.LogRecord) -> None:
        self.texts.append(record.getMessage())


def test_a_cpu_the_kernel_refuses_leaves_the_steps_to_the_scheduler() -> None:
    before = os.sched_getaffinity(0)
    said = _Said()
    logger = logging.getLogger("gcs.server")  # the CLI's logger, which may not propagate
    logger.addHandler(said)
    try:
        assert _pin_steps(ServeConfig(lockstep_cpu=4096)) == []
    finally:
        logger.removeHandler(said)
    assert os.sched_getaffinity(0) == before
    assert said.texts == [
        "the steps run where the scheduler puts them: cannot run on CPU 4096: Invalid argument"
    ]
