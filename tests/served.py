"""`gcs serve` as a child process whose stderr is read as it comes (to learn ports and ids).

For `tests/integration/test_spoof.py` and `benchmarks/fuzz_wire.py`: both play
a rogue that learns the ground station's port, the vehicles' ports and the
mission id from the ground station's log, as a sniffer would from the wire.
The live map's test and benchmark read the page's address the same way
(`GcsProcess` runs any `gcs` command so). Test code; the package never imports it.
"""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Sequence
from pathlib import Path


def gcs_command() -> list[str]:
    """How to run `gcs`: the console script beside our interpreter, else the module."""
    beside = Path(sys.executable).with_name("gcs")
    return [str(beside)] if beside.exists() else [sys.executable, "-m", "gcs"]


class GcsProcess:
    """`gcs ARGV...` in a session of its own, its stderr read line by line as it comes."""

    def __init__(self, argv: Sequence[str]) -> None:
        self.proc = subprocess.Popen(
            [*gcs_command(), *argv],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
            start_new_session=True,
        )
        self.lines: list[str] = []
        self._stdout: list[str] = []
        self._seen = threading.Condition()
        self._readers = [
            threading.Thread(target=self._read_stderr, daemon=True),
            threading.Thread(target=self._read_stdout, daemon=True),
        ]
        for reader in self._readers:
            reader.start()

    def _read_stderr(self) -> None:
        assert self.proc.stderr is not None
        for line in self.proc.stderr:
            with self._seen:
                self.lines.append(line)
                self._seen.notify_all()

    def _read_stdout(self) -> None:
        assert self.proc.stdout is not None
        self._stdout.append(self.proc.stdout.read())

    @property
    def running(self) -> bool:
        """Whether it has not exited yet."""
        return self.proc.poll() is None

    @property
    def stderr(self) -> str:
        """Its stderr so far."""
        with self._seen:
            return "".join(self.lines)

    def find(self, pattern: str) -> list[re.Match[str]]:
        """Every match of `pattern` in the stderr lines so far."""
        rx = re.compile(pattern)
        with self._seen:
            return [m for line in self.lines if (m := rx.search(line))]

    def wait_for(
        self, pattern: str, *, count: int = 1, timeout_s: float = 30.0
    ) -> list[re.Match[str]]:
        """The matches of `pattern` once there are `count` (fewer if it exits first)."""
        deadline = time.monotonic() + timeout_s
        while True:
            found = self.find(pattern)
            if len(found) >= count or not self.running:
                return found
            if time.monotonic() > deadline:
                raise AssertionError(f"no {pattern!r} in gcs serve's stderr:\n{self.stderr}")
            with self._seen:
                self._seen.wait(0.05)

    def finish(self, timeout_s: float = 120.0) -> tuple[int, str]:
        """Exit code (-9 if it had to be killed after `timeout_s`) and stdout."""
        try:
            self.proc.wait(timeout=timeout_s)
        except subprocess.TimeoutExpired:
            pass
        finally:
            if self.running:
                os.killpg(self.proc.pid, signal.SIGKILL)
                self.proc.wait()
        for reader in self._readers:
            reader.join(timeout=10)
        return self.proc.returncode, "".join(self._stdout)


class ServedProcess(GcsProcess):
    """`gcs serve --out FOLDER ARGS...` in a session of its own."""

    def __init__(self, args: Sequence[str], out: Path) -> None:
        self.out = out
        super().__init__(["serve", "--out", str(out), *args])
