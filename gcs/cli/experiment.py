"""`gcs experiment`: run a Monte Carlo grid, resumably, and summarise it.

    gcs experiment --planners hl-apf,iapf,hapf-aco --uavs 10,15,20 --runs 100 --out results/fig8

Everything is validated before the first run (every scenario of the grid is
loaded), so a typo costs nothing. Ctrl-C keeps the finished runs; the same
command resumes. The executor options are shared with `gcs reproduce`.
"""

from __future__ import annotations

import argparse
import os
import re
import shlex
import sys
from pathlib import Path
from typing import Any

from gcs.cli.commands import COMMANDS
from gcs.cli.common import UsageError, fail_usage, parse_failures
from gcs.experiments.executors import DaskExecutor, Executor, ExecutorError, make_executor
from gcs.experiments.grid import (
    FailureSetting,
    GridError,
    GridSpec,
    OverrideSet,
    expand_grid,
    parse_planners,
)
from gcs.experiments.outputs import summary_table, write_outputs
from gcs.experiments.provenance import provenance
from gcs.experiments.results import collect
from gcs.experiments.runner import RunOutcome, outcome_lines, progress_enabled, run_grid
from gcs.experiments.store import RunStore, StoreBusyError
from gcs.sim import PLANNERS
from scenarios.options import add_failures, add_overrides, add_scenario_name, add_steps

EXIT_INTERRUPTED = 130
_ADDRESS = re.compile(r"^([a-z]+://)?[^\s/:]+(:\d+)?$|^[a-z]+://\S+$")


def add_executor_options(p: argparse.ArgumentParser) -> None:
    """--workers | --dask, --max-runs, --quiet."""
    g = p.add_argument_group("execution")
    ex = g.add_mutually_exclusive_group()
    ex.add_argument(
        "--workers",
        type=int,
        metavar="N",
        help=f"worker processes (default: all {os.cpu_count()} cores; 1 runs in process)",
    )
    ex.add_argument(
        "--dask",
        metavar="ADDR",
        help="submit the runs to an existing dask.distributed scheduler, e.g. tcp://HOST:8786",
    )
    g.add_argument(
        "--max-runs",
        type=int,
        metavar="K",
        help="compute at most K new runs, then stop (the same command continues)",
    )
    g.add_argument("--quiet", action="store_true", help="no progress bar and no notes on stderr")


def executor_from_args(args: argparse.Namespace) -> Executor:
    """The executor of the options, checked (a Dask scheduler is contacted once)."""
    if args.workers is not None and args.workers < 1:
        fail_usage(f"--workers must be >= 1, got {args.workers}")
    if args.max_runs is not None and args.max_runs < 0:
        fail_usage(f"--max-runs must be >= 0, got {args.max_runs}")
    if args.dask is not None:
        if not _ADDRESS.match(args.dask):
            fail_usage(
                f"--dask {args.dask!r}: expected a scheduler address such as tcp://HOST:8786"
            )
        try:
            ex = DaskExecutor(args.dask)
            ex.connect().close()
        except ExecutorError as exc:
            raise UsageError(str(exc)) from None
        return ex
    return make_executor(workers=args.workers)


def command_line() -> str:
    """The command as typed (`gcs ...`), for provenance."""
    argv = sys.argv
    if os.path.basename(argv[0]) in ("gcs", "__main__.py"):
        return shlex.join(["gcs", *argv[1:]])
    return shlex.join(argv)


def note(args: argparse.Namespace, text: str) -> None:
    """A line on stderr unless --quiet."""
    if not args.quiet:
        print(text, file=sys.stderr)


def add_parser(sub: Any) -> None:
    """Register `experiment`."""
    p = sub.add_parser(
        "experiment",
        help=COMMANDS["experiment"].help,
        description="Run planners x UAV counts x override sets x failure settings x seeds, "
        "store every run in OUT/runs.jsonl as it finishes, and write finals.csv, "
        "curves.npz, summary.json and summary.md. Re-running resumes.",
    )
    g = p.add_argument_group("grid")
    add_scenario_name(g)
    g.add_argument(
        "--planners",
        default=",".join(PLANNERS),
        metavar="LIST",
        help=f"comma-separated planners (default: {','.join(PLANNERS)})",
    )
    g.add_argument("--uavs", metavar="LIST", help="comma-separated UAV counts, e.g. 10,15,20")
    g.add_argument(
        "--runs", type=int, default=100, metavar="N", help="seeds per setting (default: 100)"
    )
    g.add_argument(
        "--seed", type=int, default=0, metavar="BASE", help="first seed; seeds are BASE..BASE+N-1"
    )
    add_steps(g)
    add_overrides(g, note="in every setting")
    g.add_argument(
        "--sets",
        action="append",
        nargs="+",
        default=[],
        metavar="NAME:PATH=V;PATH=V",
        help="named override sets, one setting each, e.g. 'set2:cs.use_activation=false' "
        "(quote the ';'; 'NAME:' alone is no override)",
    )
    add_failures(g, note="in every setting")
    g.add_argument(
        "--failure-sets",
        metavar="LIST",
        help="failure settings as an axis of the grid, e.g. none,4@50,4@100 ('+' joins two)",
    )
    p.add_argument("--out", required=True, metavar="DIR", help="results directory (resumable)")
    add_executor_options(p)
    p.set_defaults(func=run)


def parse_list(flag: str, text: str) -> list[str]:
    """`a,b` -> ['a', 'b'] (no empty items)."""
    items = [t.strip() for t in text.split(",")]
    if not text.strip() or any(not t for t in items):
        fail_usage(f"{flag} {text!r}: expected a comma-separated list")
    return items


def parse_uavs(text: str | None) -> tuple[int | None, ...]:
    """`10,15,20` -> (10, 15, 20); None keeps the scenario's count."""
    if text is None:
        return (None,)
    out = []
    for item in parse_list("--uavs", text):
        if not item.isdigit() or int(item) < 1:
            fail_usage(f"--uavs {text!r}: expected UAV counts >= 1, got {item!r}")
        out.append(int(item))
    return tuple(out)


def parse_sets(groups: list[list[str]]) -> tuple[OverrideSet, ...]:
    """`NAME:PATH=V;PATH=V` items -> override sets (default: one set `default`)."""
    items = [t for g in groups for t in g]
    if not items:
        return (OverrideSet(name="default"),)
    out = []
    for text in items:
        name, sep, rest = text.partition(":")
        if not sep or not name.strip():
            fail_usage(f"--sets {text!r}: expected NAME:PATH=VALUE;PATH=VALUE")
        overrides = tuple(o.strip() for o in rest.split(";") if o.strip())
        for o in overrides:
            if "=" not in o:
                fail_usage(f"--sets {text!r}: {o!r} is not PATH=VALUE")
        out.append(OverrideSet(name=name.strip(), overrides=overrides))
    return tuple(out)


def parse_failure_sets(args: argparse.Namespace) -> tuple[FailureSetting, ...]:
    """--fail (one setting for all) or --failure-sets (an axis)."""
    if args.fail and args.failure_sets:
        fail_usage("use --fail or --failure-sets, not both")
    if args.failure_sets is None:
        return (tuple(parse_failures(args.fail)),)
    out: list[FailureSetting] = []
    for item in parse_list("--failure-sets", args.failure_sets):
        if item == "none":
            out.append(())
            continue
        try:
            out.append(tuple(parse_failures(item.split("+"))))
        except UsageError:
            fail_usage(f"--failure-sets {item!r}: expected none or N@STEP[+N@STEP]")
    return tuple(out)


_FLAGS = {
    "planners": "--planners",
    "uavs": "--uavs",
    "sets": "--sets",
    "failures": "--fail/--failure-sets",
    "runs": "--runs",
    "seed": "--seed",
    "steps": "--steps",
}


def grid_error(exc: GridError) -> UsageError:
    """A GridError worded with the option's name."""
    return UsageError(f"{_FLAGS.get(exc.field, exc.field)}: {exc.rule}")


def exit_code(outcome: RunOutcome) -> int:
    """130 interrupted, 1 failures or a broken executor, else 0."""
    if outcome.interrupted:
        return EXIT_INTERRUPTED
    if outcome.broken or outcome.failures:
        return 1
    return 0


def open_store(out: str) -> RunStore:
    """Open `out` as a run store; a bad directory is a usage error."""
    store = RunStore(out)
    try:
        store.open()
    except (OSError, StoreBusyError) as exc:  # not a directory, no permission, busy
        raise UsageError(f"--out {out}: {exc}") from None
    return store


def run(args: argparse.Namespace) -> int:
    """Execute `gcs experiment`."""
    try:
        planners = parse_planners(parse_list("--planners", args.planners))
    except GridError as exc:
        raise grid_error(exc) from None
    spec = GridSpec(
        scenario=args.scenario,
        planners=planners,
        uavs=parse_uavs(args.uavs),
        sets=parse_sets(args.sets),
        failures=parse_failure_sets(args),
        overrides=tuple(args.overrides),
        steps=args.steps,
        runs=args.runs,
        base_seed=args.seed,
    )
    try:
        grid = expand_grid(spec)
    except GridError as exc:
        raise grid_error(exc) from None
    executor = executor_from_args(args)
    store = open_store(args.out)
    try:
        for line in store.report.messages(store.path):
            print(f"gcs: warning: {line}", file=sys.stderr)
        runs = grid.runs()
        note(
            args,
            f"{len(grid.settings)} settings x {len(grid.seeds)} seeds; "
            f"{len(store)} runs in {store.path}; running on {executor.description}",
        )
        outcome = run_grid(
            runs,
            store,
            executor,
            max_new_runs=args.max_runs,
            progress=progress_enabled(args.quiet),
            description=Path(args.out).name or "runs",
        )
        results = collect(grid, store)
        paths = write_outputs(results, args.out, spec, provenance(command_line()))
    finally:
        store.close()
    for line in outcome_lines(outcome, store.path):
        if outcome.interrupted or outcome.broken or outcome.failures:
            print(f"gcs: {line}", file=sys.stderr)
        else:
            note(args, line)
    note(
        args,
        f"wrote {paths.finals_csv}, {paths.curves_npz.name}, {paths.summary_json.name}, "
        f"{paths.summary_md.name}",
    )
    print(summary_table(results), end="")
    return exit_code(outcome)
