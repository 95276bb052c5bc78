"""The one supervisor of child processes: who exited, and a stop that always ends them."""

from __future__ import annotations

import asyncio
import signal
import sys
import time
from pathlib import Path

import pytest

from protocol.supervisor import Supervisor, describe_exit

pytestmark = [pytest.mark.integration, pytest.mark.timeout(30)]

STUBBORN = """
import signal, sys, time
signal.signal(signal.SIGTERM, signal.SIG_IGN)
print("ready", flush=True)
time.sleep(60)
"""


def test_exited_names_the_child_that_died_and_stop_ends_the_rest() -> None:
    async def scenario() -> tuple[str, int, list[int | None]]:
        supervisor = Supervisor()
        await supervisor.start([sys.executable, "-c", "import time; time.sleep(60)"], name="a")
        await supervisor.start([sys.executable, "-c", "raise SystemExit(3)"], name="b")
        died = await supervisor.exited(asyncio.Event())
        assert died is not None
        stopped = await supervisor.stop()
        return died.name, died.exit.result(), [c.returncode for c in stopped]

    name, code, stopped = asyncio.run(scenario())
    assert (name, code) == ("b", 3)
    assert stopped == [-signal.SIGTERM]


def test_a_child_that_ignores_sigterm_is_killed_after_the_grace_period(tmp_path: Path) -> None:
    log = tmp_path / "child.log"

    async def scenario() -> tuple[float, int | None]:
        supervisor = Supervisor(grace_s=0.5)
        child = await supervisor.start(
            [sys.executable, "-c", STUBBORN], name="stubborn", session=True, log_path=log
        )
        while "ready" not in log.read_text():
            await asyncio.sleep(0.02)
        t0 = time.monotonic()
        await supervisor.stop()
        return time.monotonic() - t0, child.returncode

    took_s, code = asyncio.run(scenario())
    assert code == -signal.SIGKILL and describe_exit(code) == "killed by SIGKILL"
    assert 0.5 <= took_s < 2.0


def test_exited_returns_none_once_stop_is_set() -> None:
    async def scenario() -> object:
        supervisor = Supervisor()
        await supervisor.start([sys.executable, "-c", "import time; time.sleep(60)"], name="a")
        stop = asyncio.Event()
        asyncio.get_running_loop().call_later(0.2, stop.set)
        result = await supervisor.exited(stop)
        await supervisor.stop()
        return result

    assert asyncio.run(scenario()) is None
