"""Options and error handling shared by the sub-commands."""

from __future__ import annotations

import argparse
import contextlib
import os
import re
import sys
from typing import NoReturn

from scenarios import Scenario, load_scenario
from scenarios.failures import parse_outage
from scenarios.seeding import MAX_SEED


class UsageError(Exception):
    """A bad command line: shown as `gcs: error: ...`, exit code 2."""


def fail_usage(message: str) -> NoReturn:
    """Raise a UsageError with `message`."""
    raise UsageError(message)


def add_scenario_options(p: argparse.ArgumentParser, *, seed: bool = True) -> None:
    """--scenario, --uavs, --steps, --set, --fail (and --seed)."""
    g = p.add_argument_group("scenario")
    g.add_argument(
        "--scenario",
        default="paper",
        help="scenario name (paper, paper-15, paper-20) or a YAML path (default: paper)",
    )
    g.add_argument("--uavs", type=int, metavar="N", help="override uavs.count")
    g.add_argument("--steps", type=int, metavar="N", help="override the number of iterations")
    g.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="PATH=VALUE",
        dest="overrides",
        help="override a scenario value by dotted path, e.g. iapf.k_att=8 (repeatable)",
    )
    g.add_argument(
        "--fail",
        action="append",
        default=[],
        metavar="N@STEP",
        help="disable N UAVs, drawn from the seed, at iteration STEP (repeatable)",
    )
    g.add_argument(
        "--outage",
        action="append",
        default=[],
        metavar="UAV@STEP:BACK",
        help="UAV (index) out of the mission from iteration STEP, back at BACK: a lost link "
        "that returns, as gcs serve re-admits it (repeatable)",
    )
    if seed:
        g.add_argument("--seed", type=int, default=0, help="run seed (default: 0)")


_FAIL = re.compile(r"^\s*(\d+)\s*@\s*(\d+)\s*$")


def parse_failures(texts: list[str]) -> list[tuple[int, int]]:
    """`4@100` -> (4, 100)."""
    out = []
    for text in texts:
        m = _FAIL.match(text)
        if not m:
            fail_usage(f"--fail {text!r}: expected N@STEP, e.g. 4@100")
        out.append((int(m.group(1)), int(m.group(2))))
    return out


def parse_outages(texts: list[str]) -> list[tuple[int, int, int]]:
    """`2@40:55` -> (2, 40, 55)."""
    out = []
    for text in texts:
        try:
            out.append(parse_outage(text))
        except ValueError as exc:
            fail_usage(f"--outage {exc}")
    return out


def scenario_from_args(args: argparse.Namespace) -> Scenario:
    """Load the scenario the common options describe (raises ScenarioError)."""
    seed = getattr(args, "seed", None)
    if seed is not None and not 0 <= seed <= MAX_SEED:
        fail_usage(f"--seed must be in 0..{MAX_SEED} (a uint64), got {seed}")
    if args.uavs is not None and args.uavs < 1:
        fail_usage(f"--uavs must be >= 1, got {args.uavs}")
    if args.steps is not None and args.steps < 1:
        fail_usage(f"--steps must be >= 1, got {args.steps}")
    return load_scenario(
        args.scenario,
        overrides=args.overrides,
        uavs=args.uavs,
        steps=args.steps,
        failures=parse_failures(args.fail),
        outages=parse_outages(getattr(args, "outage", [])),
    )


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
