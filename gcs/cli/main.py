"""Entry point of `gcs`."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from gcs.cli import check, experiment, keygen, replay, reproduce, serve, simulate
from gcs.cli.common import UsageError, report_error, stdout_closed
from scenarios import ScenarioError


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # type: ignore[override]
        self.print_usage(sys.stderr)
        print(f"{self.prog}: error: {message}", file=sys.stderr)
        raise SystemExit(2)


def build_parser() -> argparse.ArgumentParser:
    """The whole `gcs` command line."""
    parser = _Parser(prog="gcs", description="HL-APF ground station and experiments.")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    simulate.add_parser(sub)
    serve.add_parser(sub)
    experiment.add_parser(sub)
    reproduce.add_parser(sub)
    check.add_parser(sub)
    replay.add_parser(sub)
    keygen.add_parser(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run `gcs`; usage errors and bad scenarios exit with 2 and a one-line message."""
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        code = int(args.func(args))
        sys.stdout.flush()  # here, so that a closed pipe is reported below, not at exit
        return code
    except (ScenarioError, UsageError) as exc:
        return report_error("gcs", exc)
    except BrokenPipeError:
        return stdout_closed("gcs")
    except KeyboardInterrupt:
        print("gcs: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
