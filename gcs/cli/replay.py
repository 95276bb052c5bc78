"""`gcs replay RUN_DIR --web HOST:PORT`: a served mission on the live map, from its records.

    gcs replay runs/serve-3-20261216-101500 --web 127.0.0.1:8080

Every step is rebuilt from the run's tlogs (mission.tlog, and mission-net<j>.tlog
of a swarm in several networks) the way `gcs check` does it
(`gcs.web.replay.history_from_run`), then the page is served, with its time
slider and play/pause, until Ctrl-C. Exit code 0 after Ctrl-C or SIGTERM, 2
when the folder cannot be read (what is missing is named) or the port cannot
be opened.
"""

from __future__ import annotations

import argparse
import asyncio
import socket
import sys
from typing import TYPE_CHECKING, Any

from gcs.cli.commands import COMMANDS
from gcs.cli.common import fail_usage
from gcs.web.address import bind_web
from gcs.web.errors import WebOpenError
from gcs.web.options import add_web_options, web_settings_from_args

if TYPE_CHECKING:
    from gcs.web.history import MissionHistory


def add_parser(sub: Any) -> None:
    """Register `replay`."""
    p = sub.add_parser(
        "replay",
        help=COMMANDS["replay"].help,
        description="Rebuild every step of a `gcs serve` run folder from its tlogs (as "
        "gcs check does) and serve the live map of it, with a time slider, until Ctrl-C.",
    )
    p.add_argument("run_dir", metavar="RUN_DIR", help="a folder `gcs serve` wrote (runs/serve-*)")
    add_web_options(p, required=True)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Rebuild the run, then serve it until stopped."""
    from gcs.check import CheckError
    from gcs.web.replay import history_from_run

    sock = bind_web_option(args)
    assert sock is not None  # --web is required
    try:
        history = history_from_run(args.run_dir)
    except CheckError as exc:
        sock.close()
        fail_usage(str(exc))
    print(
        f"gcs replay: {args.run_dir}: {history.steps} steps rebuilt from the log",
        file=sys.stderr,
        flush=True,
    )
    return serve_history(history, args, sock, "gcs replay")


def bind_web_option(args: argparse.Namespace) -> socket.socket | None:
    """The socket of `--web` bound now, before any work (None without --web; UsageError)."""
    settings = web_settings_from_args(args)
    if settings is None:
        return None
    try:
        return bind_web(settings.address)
    except WebOpenError as exc:
        fail_usage(f"--web {exc.address}: {exc.reason}")


def serve_history(
    history: MissionHistory, args: argparse.Namespace, sock: socket.socket, prog: str
) -> int:
    """Serve a finished mission on the bound `--web` socket until Ctrl-C or SIGTERM (0)."""
    from gcs.web.standalone import serve_finished  # aiohttp: imported only when serving

    settings = web_settings_from_args(args)
    assert settings is not None

    def announce(url: str) -> None:
        print(f"{prog}: web page on {url} (Ctrl-C to stop)", file=sys.stderr, flush=True)

    asyncio.run(serve_finished(history, settings.address, announce=announce, sock=sock))
    print(f"{prog}: stopped", file=sys.stderr)
    return 0
