"""Clean stops: SIGHUP, SIGTERM and SIGINT to any process of a mission leave no process behind.

Every process a test starts carries a marker in its environment, which its
children inherit; "no process of the mission left" means no process on the
machine has it. The signals go to the process the test started, at several
points of its start-up and during the mission; a SIGKILL of the ground
station must leave nothing either (the parent-death signal).
"""

from __future__ import annotations

import contextlib
import os
import signal
import subprocess
import time
import uuid
from collections.abc import Iterator, Sequence
from pathlib import Path

import pytest
from tools import gcs_command

from gcs.server.spawn import vehicles_executable

pytestmark = [pytest.mark.integration, pytest.mark.timeout(90)]

GONE_WITHIN_S = 3.0
"""The issue's bound: no process of the mission three seconds after the signal."""


def marked(marker: str) -> list[int]:
    """Pids of the live processes whose environment holds `marker`."""
    needle = f"HLAPF_TEST_MARK={marker}".encode()
    out = []
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            environ = (entry / "environ").read_bytes()
            state = (entry / "stat").read_text().rsplit(")", 1)[1].split()[0]
        except OSError:
            continue
        if needle in environ.split(b"\0") and state != "Z":
            out.append(int(entry.name))
    return out


class Started:
    """A command started with a marker; its stderr goes to a file that can be waited on.

    `ignore`: signals it starts ignoring (SIGHUP: as `nohup` starts it).
    """

    def __init__(self, argv: Sequence[str], tmp: Path, *, ignore: Sequence[int] = ()) -> None:
        if not Path("/proc/self/environ").exists():
            pytest.skip("needs Linux /proc to find the processes of the mission")
        self.marker = uuid.uuid4().hex
        self.err = tmp / f"stderr-{self.marker[:8]}.txt"
        with self.err.open("wb") as err:
            self.proc = subprocess.Popen(
                list(argv),
                stdout=subprocess.DEVNULL,
                stderr=err,
                env={**os.environ, "HLAPF_TEST_MARK": self.marker},
                preexec_fn=(lambda: [signal.signal(s, signal.SIG_IGN) for s in ignore])
                if ignore
                else None,
            )

    def wait_for(self, text: str, timeout_s: float = 60.0) -> None:
        deadline = time.monotonic() + timeout_s
        while text not in self.err.read_text():
            assert self.proc.poll() is None, f"exited before {text!r}:\n{self.err.read_text()}"
            assert time.monotonic() < deadline, f"no {text!r}:\n{self.err.read_text()}"
            time.sleep(0.02)

    def processes(self) -> list[int]:
        return marked(self.marker)

    def signal_and_wait_gone(self, signum: int) -> float:
        """Send `signum` to the started process; seconds until no marked process is left."""
        t0 = time.monotonic()
        self.proc.send_signal(signum)
        while self.processes():
            if time.monotonic() - t0 > GONE_WITHIN_S:
                raise AssertionError(
                    f"processes {self.processes()} still there {GONE_WITHIN_S} s after "
                    f"{signal.Signals(signum).name}:\n{self.err.read_text()}"
                )
            time.sleep(0.02)
        return time.monotonic() - t0

    def kill_all(self) -> None:
        for pid in self.processes():
            with contextlib.suppress(ProcessLookupError):
                os.kill(pid, signal.SIGKILL)
        if self.proc.poll() is None:
            self.proc.kill()
        self.proc.wait(timeout=10)


@pytest.fixture
def started(tmp_path: Path) -> Iterator[list[Started]]:
    runs: list[Started] = []
    try:
        yield runs
    finally:
        for run in runs:
            run.kill_all()


def serve_spawn(
    tmp: Path,
    runs: list[Started],
    *extra: str,
    ignore: Sequence[int] = (),
    steps: int = 100000,
) -> Started:
    run = Started(
        [
            *gcs_command(),
            "serve",
            "--spawn",
            "10",
            "--steps",
            str(steps),
            "--out",
            str(tmp / "run"),
            *extra,
        ],
        tmp,
        ignore=ignore,
    )
    runs.append(run)
    return run


def test_gcs_serve_under_nohup_flies_on_when_the_terminal_closes(
    tmp_path: Path, started: list[Started]
) -> None:
    """`nohup gcs serve --spawn 10 &`: SIGHUP ignored, as nohup asked; SIGTERM still stops it."""
    run = serve_spawn(tmp_path, started, ignore=[signal.SIGHUP])
    run.wait_for("10 vehicle(s) present")
    before = set(run.processes())
    run.proc.send_signal(signal.SIGHUP)
    run.wait_for("flying 100000 step(s)")  # the set-up goes on to the mission
    time.sleep(1.0)
    assert run.proc.poll() is None and set(run.processes()) == before
    run.signal_and_wait_gone(signal.SIGTERM)
    assert run.proc.wait(timeout=5) == 128 + signal.SIGTERM


def test_a_long_missions_vehicles_are_not_lost_at_its_start(
    tmp_path: Path, started: list[Started]
) -> None:
    """100,000 steps, ten vehicle processes on this machine's cores: each draws its truth a
    chunk at a time (`scenarios.truth.TrackChunks`), so none falls silent past the 5 s link
    timeout while the mission starts (the whole truth held each for seconds)."""
    run = serve_spawn(tmp_path, started, "--per-process", "1", "--link-timeout", "5")
    run.wait_for("flying 100000 step(s) in lockstep with 10 vehicle(s)")
    time.sleep(7.0)  # past the link timeout, and the report timeout's first steps
    err = run.err.read_text()
    assert run.proc.poll() is None, err
    assert "link lost" not in err and "no complete report" not in err, err
    run.signal_and_wait_gone(signal.SIGTERM)


@pytest.mark.parametrize(
    "when", ["importing", "spawning", "discovery", "mission"], ids=lambda w: f"at-{w}"
)
def test_sighup_to_gcs_serve_spawn_10_leaves_no_process(
    when: str, tmp_path: Path, started: list[Started]
) -> None:
    """Closing the terminal of `gcs serve --spawn 10`, at any point of its start-up."""
    run = serve_spawn(tmp_path, started)
    if when == "importing":
        time.sleep(0.3)  # Python is still loading: the default action ends it, no child yet
    elif when == "spawning":
        run.wait_for("started ")  # the spawner runs, its vehicles are starting
    elif when == "discovery":
        run.wait_for("system id 1 heard")
    else:
        run.wait_for("10 vehicle(s) present")
        time.sleep(1.0)
    took_s = run.signal_and_wait_gone(signal.SIGHUP)
    assert run.proc.wait(timeout=5) in (128 + signal.SIGHUP, -signal.SIGHUP)
    assert "Traceback" not in run.err.read_text()
    print(f"{when}: no process left {took_s:.2f} s after SIGHUP")


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_sigint_and_sigterm_to_gcs_serve_stop_the_mission(
    signum: int, tmp_path: Path, started: list[Started]
) -> None:
    run = serve_spawn(tmp_path, started)
    run.wait_for("10 vehicle(s) present")
    run.signal_and_wait_gone(signum)
    assert run.proc.wait(timeout=5) == 128 + signum
    text = run.err.read_text()
    assert f"gcs: stopped by {signal.Signals(signum).name}" in text and "Traceback" not in text


def test_sigkill_of_gcs_serve_takes_its_vehicles_along(
    tmp_path: Path, started: list[Started]
) -> None:
    """No orphan ever: the spawner and every vehicle have the parent-death signal."""
    run = serve_spawn(tmp_path, started, "--per-process", "1")
    run.wait_for("10 vehicle(s) present")
    assert len(run.processes()) >= 12  # gcs serve, vehicles spawn, ten vehicles
    run.signal_and_wait_gone(signal.SIGKILL)


@pytest.mark.parametrize(
    "signum", [signal.SIGHUP, signal.SIGINT, signal.SIGTERM], ids=["SIGHUP", "SIGINT", "SIGTERM"]
)
@pytest.mark.parametrize("when", ["starting", "running"])
def test_vehicles_spawn_stops_every_child(
    signum: int, when: str, tmp_path: Path, started: list[Started]
) -> None:
    run = Started(
        [
            *vehicles_executable(),
            "spawn",
            "-n",
            "4",
            "--per-process",
            "2",
            "--gcs",
            "udpout:127.0.0.1:9",  # nobody there: the vehicles wait, heartbeating
        ],
        tmp_path,
    )
    started.append(run)
    if when == "starting":
        time.sleep(0.5)
    else:
        run.wait_for("vehicles spawn: 4 vehicles")
        time.sleep(0.5)
    run.signal_and_wait_gone(signum)
    assert run.proc.wait(timeout=5) in (0, -signum)  # by its handler, or still importing
    assert "Traceback" not in run.err.read_text()


@pytest.mark.parametrize(
    "signum", [signal.SIGHUP, signal.SIGINT, signal.SIGTERM], ids=["SIGHUP", "SIGINT", "SIGTERM"]
)
def test_vehicles_run_stops_on_every_stop_signal(
    signum: int, tmp_path: Path, started: list[Started]
) -> None:
    run = Started(
        [
            *vehicles_executable(),
            "run",
            "--sysid",
            "1",
            "--count",
            "2",
            "--gcs",
            "udpout:127.0.0.1:9",
            "--log-level",
            "info",
        ],
        tmp_path,
    )
    started.append(run)
    run.wait_for("vehicle 1..2 on udpout")
    run.signal_and_wait_gone(signum)
    assert run.proc.wait(timeout=5) == 0
    assert "vehicle 1..2 stopped" in run.err.read_text()
