"""Which CPUs a process may run on: a lockstep pair kept on one core.

In lockstep the ground station and a vehicle process hand each step to each
other: one computes while the other waits in `epoll`, so the two never need
two cores at once. Left to the scheduler, each waits on a core of its own,
and every hand-over wakes an idle core (an inter-processor interrupt; on a
virtual machine, the host must run that core's thread again). On the 2-core
reference machine those wake-ups made the paper's 10-UAV mission's steps
a third slower than with both processes on one core (0.57 s against 0.42 s:
`benchmarks/bench_serve.py --lockstep-cpu off`; docs/lockstep.md, One core
for the pair).

`gcs serve --spawn` therefore runs `vehicles spawn --cpus C` (its vehicle
processes inherit the set), keeps off C while they start (`step_aside`: both
sides import and set up at once) and moves onto C when the steps start, when
the swarm is one vehicle process (`lockstep_cpu`). A swarm of several
processes computes on every core at once and is left alone.

Linux only (`os.sched_setaffinity`); elsewhere nothing is pinned.
"""

from __future__ import annotations

import os

AUTO = "auto"
"""`--lockstep-cpu auto`: one CPU for the pair when the swarm is one vehicle process."""

OFF = "off"
"""`--lockstep-cpu off`: the scheduler places every process."""


def supported() -> bool:
    """Whether this platform can pin a process (Linux's `sched_setaffinity`)."""
    return hasattr(os, "sched_setaffinity") and hasattr(os, "sched_getaffinity")


def allowed_cpus() -> frozenset[int]:
    """The CPUs this process may run on now (empty where that cannot be asked)."""
    return frozenset(os.sched_getaffinity(0)) if supported() else frozenset()


def cpus_text(cpus: frozenset[int] | set[int]) -> str:
    """'1', '0-3' or '0,2,5-7' (the kernel's `Cpus_allowed_list` form)."""
    runs: list[list[int]] = []
    for cpu in sorted(cpus):
        if runs and runs[-1][-1] == cpu - 1:
            runs[-1].append(cpu)
        else:
            runs.append([cpu])
    return ",".join(str(r[0]) if len(r) == 1 else f"{r[0]}-{r[-1]}" for r in runs)


def parse_cpus(text: str) -> frozenset[int]:
    """A CPU list, '1', '0,2' or '0-3' (ValueError saying what is wrong in `text`)."""
    cpus: set[int] = set()
    for part in text.split(","):
        first, dash, last = part.strip().partition("-")
        try:
            low = int(first)
            high = int(last) if dash else low
        except ValueError:
            low, high = -1, -1
        if low < 0 or high < low:
            where = "" if part == text else f" (in {text!r})"
            raise ValueError(f"{part.strip()!r} is not a CPU number or range{where}")
        cpus.update(range(low, high + 1))
    return frozenset(cpus)


def check_allowed(cpus: frozenset[int]) -> None:
    """ValueError unless every CPU of `cpus` is one this process may run on."""
    if not supported():
        raise ValueError("this platform cannot pin a process to CPUs (no sched_setaffinity)")
    allowed = allowed_cpus()
    outside = cpus - allowed
    if outside:
        raise ValueError(
            f"CPU{'s' if len(outside) > 1 else ''} {cpus_text(outside)} not among those this "
            f"process may run on ({cpus_text(allowed)})"
        )


def pin(cpus: frozenset[int]) -> frozenset[int]:
    """Run this process (its calling thread, and every process it starts after) on `cpus`;
    the set the kernel reports afterwards.

    `cpus` may hold CPUs outside the current set (this process stepped aside, `step_aside`):
    the kernel takes any of the machine's that its cpuset allows, and refuses with
    ValueError a set it holds none of. A user's choice is checked against the CPUs the
    process was started with first (`check_allowed`)."""
    try:
        os.sched_setaffinity(0, cpus)
    except OSError as exc:
        raise ValueError(f"cannot run on CPU {cpus_text(cpus)}: {exc.strerror}") from None
    return allowed_cpus()


def step_aside(cpu: int) -> None:
    """Run this process on every CPU it may use but `cpu`, if there is another: while the
    processes just started on `cpu` import and bind, ours must not hold that core (the
    scheduler leaves a busy process where it is for a while)."""
    others = allowed_cpus() - {cpu}
    if others:
        pin(others)


def lockstep_cpu(choice: str, *, vehicle_processes: int | None, lockstep: bool) -> int | None:
    """The CPU for the ground station and its one vehicle process, or None: leave both to the
    scheduler.

    `choice` is `--lockstep-cpu`: `AUTO`, `OFF` or a CPU number (ValueError
    names a bad one). `vehicle_processes`: how many the spawned swarm has (None:
    the vehicles are not ours). `AUTO` pins only a lockstep mission of one
    spawned vehicle process on a machine where this process may use two CPUs
    or more: the highest of them (`allowed_cpus`).
    """
    if choice == OFF:
        return None
    if choice != AUTO:
        try:
            cpu = int(choice)
        except ValueError:
            raise ValueError(f"must be 'auto', 'off' or a CPU number, got {choice!r}") from None
        check_allowed(frozenset({cpu}))
        return cpu
    allowed = allowed_cpus()
    if not lockstep or vehicle_processes != 1 or len(allowed) < 2:
        return None
    return max(allowed)
