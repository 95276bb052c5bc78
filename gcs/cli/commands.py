"""The sub-commands of `gcs`: where each is implemented and its line in `gcs --help`.

`gcs.cli.main` imports only the module of the command being run (a run of
`gcs simulate` does not load the experiment machinery, the MAVLink server or
matplotlib); every other command is listed by its help line alone.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True, kw_only=True)
class Command:
    """One sub-command."""

    module: str
    """The module whose `add_parser(sub)` registers it."""
    help: str
    """Its line in `gcs --help`."""
    exits_at_once: bool = False
    """Run as the `gcs` program, the process ends as soon as the command has returned and its
    output is flushed (`gcs.cli.main.entry`), without Python's teardown of every module and
    object (30 ms after `gcs simulate`, 0.1 s after `gcs serve`): only for commands that
    leave no thread, child or file of their own behind when they return."""


COMMANDS = {
    "simulate": Command(
        module="gcs.cli.simulate", help="run one mission in process", exits_at_once=True
    ),
    "serve": Command(
        module="gcs.cli.serve",
        help="fly a mission over MAVLink (the cloud server in this process)",
        exits_at_once=True,
    ),
    "experiment": Command(
        module="gcs.cli.experiment", help="run a Monte Carlo grid of missions (resumable)"
    ),
    "reproduce": Command(
        module="gcs.cli.reproduce",
        help="run every Section 3 experiment of the paper and write EXPERIMENTS.md",
    ),
    "check": Command(
        module="gcs.cli.check",
        help="audit a served mission: recompute its figures from mission.tlog",
    ),
    "replay": Command(
        module="gcs.cli.replay", help="show a served mission on the live map, from its records"
    ),
    "keygen": Command(
        module="gcs.cli.keygen",
        help="write a new MAVLink 2 signing key to a file (for --signing-key)",
    ),
}
"""Every sub-command, in the order of `gcs --help`."""
