"""`protocol.affinity`: CPU lists, and when the lockstep pair shares one CPU."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

from protocol import affinity

pytestmark = pytest.mark.skipif(not affinity.supported(), reason="no sched_setaffinity here")


@pytest.mark.parametrize(
    "text,cpus",
    [("1", {1}), ("0,2", {0, 2}), ("0-3", {0, 1, 2, 3}), ("5-7, 1", {1, 5, 6, 7}), ("2-2", {2})],
)
def test_cpu_lists_read_as_the_kernel_writes_them(text: str, cpus: set[int]) -> None:
    assert affinity.parse_cpus(text) == cpus
    assert affinity.parse_cpus(affinity.cpus_text(cpus)) == cpus


def test_a_cpu_list_is_written_in_runs() -> None:
    assert affinity.cpus_text({0, 1, 2, 5, 7, 8}) == "0-2,5,7-8"
    assert affinity.cpus_text({3}) == "3"


@pytest.mark.parametrize(
    "text,message",
    [
        ("x", "'x' is not a CPU number or range"),
        ("3-1", "'3-1' is not a CPU number or range"),
        ("-1", "'-1' is not a CPU number or range"),
        ("0,,1", "'' is not a CPU number or range (in '0,,1')"),
        ("1,a-b", "'a-b' is not a CPU number or range (in '1,a-b')"),
    ],
)
def test_a_bad_cpu_list_is_refused_naming_the_part(text: str, message: str) -> None:
    with pytest.raises(ValueError) as info:
        affinity.parse_cpus(text)
    assert str(info.value) == message


def test_a_cpu_this_process_may_not_use_is_refused() -> None:
    allowed = affinity.allowed_cpus()
    beyond = max(allowed) + 1
    with pytest.raises(
        ValueError, match=rf"CPU {beyond} not among those .*\({affinity.cpus_text(allowed)}\)"
    ):
        affinity.check_allowed(frozenset({beyond}))
    with pytest.raises(ValueError, match=rf"CPUs {beyond}-{beyond + 1} not among"):
        affinity.check_allowed(frozenset({beyond, beyond + 1}))
    affinity.check_allowed(allowed)  # every allowed one is


@pytest.fixture
def four_cpus(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(os, "sched_getaffinity", lambda pid: {0, 1, 2, 3})


@pytest.mark.usefixtures("four_cpus")
def test_auto_pins_a_lockstep_mission_of_one_vehicle_process_to_the_highest_cpu() -> None:
    assert affinity.lockstep_cpu("auto", vehicle_processes=1, lockstep=True) == 3


@pytest.mark.usefixtures("four_cpus")
@pytest.mark.parametrize(
    "processes,lockstep",
    [
        (2, True),  # processes that compute side by side keep every core
        (None, True),  # vehicles not ours: nothing to put beside the station
        (1, False),  # real time: the clock paces the steps, not the hand-overs
    ],
)
def test_auto_leaves_everything_else_to_the_scheduler(
    processes: int | None, lockstep: bool
) -> None:
    assert affinity.lockstep_cpu("auto", vehicle_processes=processes, lockstep=lockstep) is None


def test_auto_on_a_single_cpu_has_nothing_to_choose(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(os, "sched_getaffinity", lambda pid: {2})
    assert affinity.lockstep_cpu("auto", vehicle_processes=1, lockstep=True) is None


@pytest.mark.usefixtures("four_cpus")
def test_off_and_an_explicit_cpu_are_taken_as_said() -> None:
    assert affinity.lockstep_cpu("off", vehicle_processes=1, lockstep=True) is None
    assert affinity.lockstep_cpu("2", vehicle_processes=5, lockstep=False) == 2
    with pytest.raises(ValueError, match="must be 'auto', 'off' or a CPU number, got 'two'"):
        affinity.lockstep_cpu("two", vehicle_processes=1, lockstep=True)
    with pytest.raises(ValueError, match="CPU 4 not among those"):
        affinity.lockstep_cpu("4", vehicle_processes=1, lockstep=True)


PINNED_CHILD = """
import os, sys
from protocol import affinity
print(sorted(affinity.pin(frozenset({int(sys.argv[1])}))), flush=True)
pid = os.fork()
if pid == 0:
    print(sorted(os.sched_getaffinity(0)), flush=True)
    os._exit(0)
os.waitpid(pid, 0)
"""


def _lines_of(script: str, cpu: int) -> list[str]:
    """What `script` prints, run with `cpu` as its argument in a process of its own (what it
    pins is its own, not the test run's)."""
    return subprocess.run(
        [sys.executable, "-c", script, str(cpu)],
        capture_output=True,
        text=True,
        check=True,
        timeout=60,
    ).stdout.split("\n")


def test_pinning_holds_the_process_and_what_it_starts_after() -> None:
    cpu = max(affinity.allowed_cpus())
    assert _lines_of(PINNED_CHILD, cpu)[:2] == [f"[{cpu}]", f"[{cpu}]"]


ASIDE_CHILD = """
import os, sys
from protocol import affinity
affinity.step_aside(int(sys.argv[1]))
print(sorted(os.sched_getaffinity(0)), flush=True)
print(sorted(affinity.pin(frozenset({int(sys.argv[1])}))), flush=True)  # and back onto it
"""


def test_stepping_aside_leaves_the_cpu_to_the_processes_starting_there() -> None:
    allowed = affinity.allowed_cpus()
    cpu = max(allowed)
    # on a single CPU there is nowhere else to go: it stays
    assert _lines_of(ASIDE_CHILD, cpu)[:2] == [str(sorted(allowed - {cpu} or allowed)), f"[{cpu}]"]


def test_a_set_the_kernel_holds_no_cpu_of_is_refused() -> None:
    with pytest.raises(ValueError, match="cannot run on CPU 4096-4097: Invalid argument"):
        affinity.pin(frozenset({4096, 4097}))
