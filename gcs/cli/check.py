"""`gcs check RUN_DIR`: recompute a served mission from its .tlog and compare with its summary.

    gcs check runs/serve-3-20261216-101500 [--json]

Exit code 0 when every figure recomputed from the log equals the summary's, 1
when one differs, 2 when the folder cannot be checked (what is missing is
named). `gcs.check` documents what is read and how.
"""

from __future__ import annotations

import json
import sys
from typing import Any

from gcs.check import CheckError, check_run
from gcs.cli.commands import COMMANDS
from gcs.cli.common import fail_usage


def add_parser(sub: Any) -> None:
    """Register `check`."""
    p = sub.add_parser(
        "check",
        help=COMMANDS["check"].help,
        description="Read a `gcs serve` run folder (mission.tlog, scenario.json, serve.json, "
        "summary.json), rebuild every step's reports from the log, recompute the mission's "
        "records and compare each figure with summary.json.",
    )
    p.add_argument("run_dir", metavar="RUN_DIR", help="a folder `gcs serve` wrote (runs/serve-*)")
    p.add_argument("--json", action="store_true", help="one JSON object instead of the table")
    p.set_defaults(func=run)


def run(args: Any) -> int:
    """Check the folder; 0 all equal, 1 a figure differs."""
    try:
        report = check_run(args.run_dir)
    except CheckError as exc:
        fail_usage(str(exc))
    if args.json:
        print(
            json.dumps(
                {
                    "run_dir": str(report.run_dir),
                    "equal": report.equal,
                    "realtime": report.realtime,
                    "packets": report.packets,
                    "reports": report.reports,
                    "shared_cells_from_positions": report.shared_cells_from_positions,
                    "differing": [
                        {"name": f.name, "recorded": f.recorded, "recomputed": f.recomputed}
                        for f in report.figures
                        if not f.equal
                    ],
                    "figures": len(report.figures),
                },
                sort_keys=True,
            )
        )
    else:
        print("\n".join(report.lines()), file=sys.stdout)
    return 0 if report.equal else 1
