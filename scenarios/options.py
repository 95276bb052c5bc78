"""The scenario's command-line options, defined once for every command that loads a scenario.

`gcs simulate`, `gcs serve`, `gcs experiment` and `vehicles spawn|run|attach`
take the same ``--scenario``, ``--uavs``, ``--steps``, ``--set``, ``--fail``
and ``--outage``: the vehicles must load the very scenario the ground station
announces (its SHA-256 is checked), so the flags, their parsing and their
errors are one definition, here below both command lines. A bad value is a
`UsageError`: one line ``PROG: error: ...`` and exit code 2, no traceback.
"""

from __future__ import annotations

import argparse
import re
from pathlib import Path
from typing import NoReturn

from scenarios.failures import parse_outage
from scenarios.load import load_scenario
from scenarios.model import Scenario
from scenarios.seeding import MAX_SEED

_FAIL = re.compile(r"^\s*(\d+)\s*@\s*(\d+)\s*$")


class UsageError(Exception):
    """A bad command line: shown as ``PROG: error: ...``, exit code 2."""


def fail_usage(message: str) -> NoReturn:
    """Raise a UsageError with `message`."""
    raise UsageError(message)


def _add_repeatable(
    g: argparse._ActionsContainer, flag: str, metavar: str, text: str, note: str | None
) -> None:
    g.add_argument(
        flag,
        action="append",
        default=[],
        metavar=metavar,
        dest="overrides" if flag == "--set" else flag[2:],
        help=(text if note is None else f"{text}, {note}") + " (repeatable)",
    )


def add_scenario_name(g: argparse._ActionsContainer) -> None:
    """--scenario NAME|PATH."""
    g.add_argument(
        "--scenario",
        default="paper",
        help="scenario name (paper, paper-15, paper-20), a YAML path or a resolved scenario's "
        "JSON (a gcs serve run's scenario.json) (default: paper)",
    )


def add_steps(g: argparse._ActionsContainer) -> None:
    """--steps N."""
    g.add_argument("--steps", type=int, metavar="N", help="override the number of iterations")


def add_overrides(g: argparse._ActionsContainer, *, note: str | None = None) -> None:
    """--set PATH=VALUE (repeatable, into ``overrides``); `note` ends the help."""
    text = "override a scenario value by dotted path, e.g. iapf.k_att=8"
    _add_repeatable(g, "--set", "PATH=VALUE", text, note)


def add_failures(g: argparse._ActionsContainer, *, note: str | None = None) -> None:
    """--fail N@STEP (repeatable); `note` ends the help."""
    text = "disable N UAVs, drawn from the seed, at iteration STEP"
    _add_repeatable(g, "--fail", "N@STEP", text, note)


def add_scenario_options(
    p: argparse.ArgumentParser, *, title: str = "scenario", seed: bool = True
) -> None:
    """--scenario, --uavs, --steps, --set, --fail, --outage (and --seed) in a group `title`."""
    g = p.add_argument_group(title)
    add_scenario_name(g)
    g.add_argument("--uavs", type=int, metavar="N", help="override uavs.count")
    add_steps(g)
    add_overrides(g)
    add_failures(g)
    text = (
        "UAV (index) out of the mission from iteration STEP, back at BACK: a lost link "
        "that returns, as gcs serve re-admits it"
    )
    _add_repeatable(g, "--outage", "UAV@STEP:BACK", text, None)
    if seed:
        g.add_argument("--seed", type=int, default=0, help="run seed (default: 0)")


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
    """Load the scenario the options describe (UsageError for a flag, ScenarioError for the
    scenario)."""
    seed = getattr(args, "seed", None)
    if seed is not None and not 0 <= seed <= MAX_SEED:
        fail_usage(f"--seed must be in 0..{MAX_SEED} (a uint64), got {seed}")
    for name in ("uavs", "steps"):
        value = getattr(args, name)
        if value is not None and value < 1:
            fail_usage(f"--{name} must be >= 1, got {value}")
    return load_scenario(
        args.scenario,
        overrides=args.overrides,
        uavs=args.uavs,
        steps=args.steps,
        failures=parse_failures(args.fail),
        outages=parse_outages(args.outage),
    )


def scenario_args(args: argparse.Namespace) -> list[str]:
    """The scenario options again, for a child that must load the same scenario (a YAML path
    made absolute: the child may run elsewhere)."""
    name = args.scenario
    out = ["--scenario", str(Path(name).resolve()) if _is_path(name) else name]
    if args.uavs is not None:
        out += ["--uavs", str(args.uavs)]
    if args.steps is not None:
        out += ["--steps", str(args.steps)]
    repeated = (("--set", args.overrides), ("--fail", args.fail), ("--outage", args.outage))
    for flag, texts in repeated:
        out += [part for text in texts for part in (flag, text)]
    return out


def _is_path(name: str) -> bool:
    return name.endswith((".yaml", ".yml")) or Path(name).exists()
