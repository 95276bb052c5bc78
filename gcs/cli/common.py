"""Options and error handling shared by the sub-commands.

The scenario options, their parsing and `UsageError` are `scenarios.options`'s
(one definition for gcs and vehicles); they are named here too, for the
sub-commands.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import sys

from protocol.states import PLANNER_NAMES, Planner
from scenarios.options import (
    UsageError,
    add_scenario_options,
    fail_usage,
    parse_failures,
    scenario_args,
    scenario_from_args,
)

__all__ = [
    "UsageError",
    "add_scenario_options",
    "fail_usage",
    "parse_failures",
    "planner_option",
    "report_error",
    "scenario_args",
    "scenario_from_args",
    "stdout_closed",
]


def planner_option(name: str) -> Planner:
    """argparse's `type` of `--planner` (with ``choices=list(Planner)``): the name read once,
    the enum inside; a bad name is argparse's one-line ``invalid choice`` (exit 2)."""
    found = PLANNER_NAMES.get(name)
    if found is None:
        listed = ", ".join(repr(n) for n in PLANNER_NAMES)
        raise argparse.ArgumentTypeError(f"invalid choice: {name!r} (choose from {listed})")
    return found


def report_error(prog: str, exc: Exception) -> int:
    """Print a user's error without a traceback; return exit code 2."""
    print(f"{prog}: error: {exc}", file=sys.stderr)
    return 2


def stdout_closed(prog: str) -> int:
    """The reader of stdout left (`gcs simulate --json | head -c 100`): say so once, exit 1.

    stdout is pointed at /dev/null, so that Python's final flush does not
    complain a second time.
    """
    devnull = os.open(os.devnull, os.O_WRONLY)
    os.dup2(devnull, sys.stdout.fileno())
    os.close(devnull)
    with contextlib.suppress(OSError):
        print(f"{prog}: stdout was closed before all output was written", file=sys.stderr)
    return 1
