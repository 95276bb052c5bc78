"""`--web` and its companions, shared by `gcs serve`, `gcs simulate` and `gcs replay`.

A bad value is a `UsageError` (exit code 2, one line naming the option)
before anything runs.
"""

from __future__ import annotations

import argparse
import math
from dataclasses import dataclass

from gcs.cli.common import fail_usage
from gcs.web.address import WebAddress, parse_web_address


@dataclass(frozen=True, kw_only=True)
class WebSettings:
    """How to serve the page."""

    address: WebAddress
    """`--web HOST:PORT`."""
    control: bool = False
    """`--web-control`: take pause, resume and disable_vehicle from the page (with a token)."""
    linger_s: float = 0.0
    """`--web-linger S`: `gcs serve` keeps serving the finished mission this long."""


def add_web_options(
    p: argparse.ArgumentParser, *, live: bool = False, required: bool = False
) -> argparse._ArgumentGroup:
    """--web HOST:PORT; with `live` (gcs serve) also --web-control and --web-linger."""
    g = p.add_argument_group("live map (docs/ground-station.md, The live map)")
    g.add_argument(
        "--web",
        metavar="HOST:PORT",
        required=required,
        help="serve the mission's map on http://HOST:PORT/ (port 0: a free one; the address "
        "is printed)",
    )
    if live:
        g.add_argument(
            "--web-control",
            action="store_true",
            help="take pause, resume and disable_vehicle from the page; a token is made and "
            "printed in the page's address (off: read-only)",
        )
        g.add_argument(
            "--web-linger",
            type=float,
            default=0.0,
            metavar="S",
            help="keep serving the finished mission for S seconds (Ctrl-C ends it sooner; "
            "default: 0)",
        )
    return g


def web_settings_from_args(args: argparse.Namespace) -> WebSettings | None:
    """The settings the options describe, None without --web; raises UsageError."""
    control = bool(getattr(args, "web_control", False))
    linger_s = float(getattr(args, "web_linger", 0.0))
    if args.web is None:
        if control:
            fail_usage("--web-control: needs --web HOST:PORT")
        if linger_s:
            fail_usage("--web-linger: needs --web HOST:PORT")
        return None
    try:
        address = parse_web_address(args.web)
    except ValueError as exc:
        fail_usage(f"--web {args.web!r}: {exc}")
    if not (math.isfinite(linger_s) and linger_s >= 0):
        fail_usage(f"--web-linger must be >= 0 and finite, got {linger_s}")
    return WebSettings(address=address, control=control, linger_s=linger_s)
