"""`gcs reproduce paper`: every Section 3 experiment, the figures and EXPERIMENTS.md.

    gcs reproduce paper --out results/paper [--runs 100] [--workers N | --dask ADDR]

Resumable like `gcs experiment` (one store for all four experiments); the
report is written once every run is stored. Only a full reproduction (the
published settings, `paper.shortfall`) writes `--report` (EXPERIMENTS.md) and
`--figures`; a reduced one (`--runs 2 --steps 50`) writes both beside its
results in `--out`, unless `--report PATH` is given, so a trial never
overwrites the committed report and figures.
"""

from __future__ import annotations

import argparse
import os
import sys
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from gcs.cli.commands import COMMANDS
from gcs.cli.common import fail_usage
from gcs.cli.experiment import (
    EXIT_INTERRUPTED,
    add_executor_options,
    command_line,
    executor_from_args,
    grid_error,
    note,
)
from gcs.experiments.grid import Grid, GridError
from gcs.experiments.paper import paper_experiments, shortfall
from gcs.experiments.report import headline_table
from gcs.experiments.reproduce import reproduce_paper
from gcs.experiments.runner import outcome_lines, progress_enabled
from gcs.experiments.store import RUNS_FILE, StoreBusyError

DEFAULT_REPORT = "EXPERIMENTS.md"


def add_parser(sub: Any) -> None:
    """Register `reproduce`."""
    p = sub.add_parser(
        "reproduce",
        help=COMMANDS["reproduce"].help,
        description="Run Sect. 3.2-3.5 (Figs. 4-9, Table 4) with shared, resumable runs; write "
        "the figures into --out and the report to --report.",
    )
    p.add_argument("what", choices=["paper"], help="what to reproduce")
    p.add_argument("--out", default="results/paper", metavar="DIR", help="(default: results/paper)")
    p.add_argument(
        "--report",
        metavar="PATH",
        help=f"where to write the report (default: {DEFAULT_REPORT} in the current directory for "
        f"a full reproduction, OUT/{DEFAULT_REPORT} for a reduced one)",
    )
    p.add_argument(
        "--discussion",
        default="docs/experiments-discussion.md",
        metavar="PATH",
        help="human discussion included verbatim if it exists "
        "(default: docs/experiments-discussion.md)",
    )
    p.add_argument(
        "--figures",
        metavar="DIR",
        help="where the PNG figures go (default: --out), e.g. docs/figures to commit them; "
        "a reduced run puts them in --out unless --report is given",
    )
    p.add_argument(
        "--runs",
        type=int,
        metavar="N",
        help="runs per setting (default: each experiment's published number, "
        "gcs.experiments.paper.EXPERIMENT_RUNS); fewer is a reduced run",
    )
    p.add_argument("--seed", type=int, default=0, metavar="BASE", help="first seed (default: 0)")
    p.add_argument(
        "--scenario", default="paper", help="scenario name or YAML path (default: paper)"
    )
    p.add_argument(
        "--steps",
        type=int,
        metavar="N",
        help="iterations per run, for a quick smoke run only (the paper: 250; "
        "Fig. 9's failure steps are scaled)",
    )
    add_executor_options(p)
    p.set_defaults(func=run)


def destinations(args: argparse.Namespace, grids: Mapping[str, Grid]) -> tuple[Path, Path]:
    """(report, figures directory): the asked-for places for a full reproduction, else --out.

    A reduced run writes into the committed places only where --report says.
    """
    out = Path(args.out)
    short = shortfall(grids)
    if short and args.report is None:
        note(
            args,
            f"a reduced run ({'; '.join(short)}): the report and the figures go to "
            f"{out}/, not {DEFAULT_REPORT}{' or ' + args.figures if args.figures else ''}; "
            "--report PATH writes them where you say",
        )
        return out / DEFAULT_REPORT, out
    return Path(args.report or DEFAULT_REPORT), Path(args.figures) if args.figures else out


def _unwritable(path: Path, *, folder: bool) -> str | None:
    """Why `path` (a file, or a folder to create) cannot be written, or None."""
    if path.exists():
        if path.is_dir() != folder:
            return "is a folder" if path.is_dir() else "is a file, not a folder"
        return None if os.access(path if folder else path.parent, os.W_OK) else "not writable"
    parent = next(p for p in path.parents if p.exists() or p == Path(p.anchor))
    if not parent.is_dir():
        return f"{str(parent)!r} is not a folder"
    return None if os.access(parent, os.W_OK) else f"cannot write in {parent}"


def run(args: argparse.Namespace) -> int:
    """Execute `gcs reproduce paper`."""
    if args.runs is not None and args.runs < 1:
        fail_usage(f"--runs must be >= 1, got {args.runs}")
    executor = executor_from_args(args)
    try:
        grids = paper_experiments(
            runs=args.runs, base_seed=args.seed, steps=args.steps, scenario=args.scenario
        )
    except GridError as exc:
        raise grid_error(exc) from None
    report, figures = destinations(args, grids)
    for flag, path, folder in (
        ("--out", Path(args.out), True),
        ("--report", report, False),
        ("--figures", figures, True),
    ):
        unwritable = _unwritable(path, folder=folder)
        if unwritable is not None:  # now, not after hours of runs
            fail_usage(f"{flag} {path}: {unwritable}")
    messages: list[str] = []
    note(args, f"Section 3 into {args.out} on {executor.description}")
    try:
        rep = reproduce_paper(
            grids=grids,
            out_dir=args.out,
            report_path=report,
            executor=executor,
            command=command_line(),
            discussion_path=args.discussion,
            max_new_runs=args.max_runs,
            progress=progress_enabled(args.quiet),
            store_messages=messages,
            figures_dir=figures,
        )
    except (NotADirectoryError, PermissionError, StoreBusyError) as exc:
        fail_usage(f"--out {args.out}: {exc}")
    for m in messages:
        print(f"gcs: warning: {m}", file=sys.stderr)
    outcome = rep.outcome
    problem = outcome.interrupted or outcome.broken or outcome.failures
    for line in outcome_lines(outcome, Path(args.out) / RUNS_FILE):
        if problem:
            print(f"gcs: {line}", file=sys.stderr)
        else:
            note(args, line)
    if not outcome.complete:
        print(
            "gcs: the figures and the report are written once every run is stored",
            file=sys.stderr,
        )
        return EXIT_INTERRUPTED if outcome.interrupted else (1 if problem else 0)
    for name, path in {**rep.figures, **rep.tables}.items():
        note(args, f"wrote {name}: {path}")
    if rep.report is not None:
        note(args, f"wrote {rep.report}")
    print(headline_table(rep.numbers))
    return 1 if problem else 0
