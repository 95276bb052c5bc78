"""Entry point of `gcs`."""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence

from gcs.cli.commands import COMMANDS
from gcs.cli.common import UsageError, report_error, stdout_closed
from protocol.quick_exit import exit_at_once
from scenarios import ScenarioError


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # type: ignore[override]
        self.print_usage(sys.stderr)
        print(f"{self.prog}: error: {message}", file=sys.stderr)
        raise SystemExit(2)


def build_parser(argv: Sequence[str] | None = None) -> argparse.ArgumentParser:
    """The `gcs` command line; given `argv`, only the command it names is built in full.

    Every other command is its help line alone, so a run imports the modules of
    its own command only (`gcs.cli.commands`); without `argv`, all are built.
    """
    chosen = _command_of(argv) if argv is not None else None
    parser = _Parser(prog="gcs", description="HL-APF ground station and experiments.")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    for name, command in COMMANDS.items():
        if argv is None or name == chosen:
            importlib.import_module(command.module).add_parser(sub)
        else:
            sub.add_parser(name, help=command.help)
    return parser


def _command_of(argv: Sequence[str]) -> str | None:
    """The sub-command `argv` names (its first word that is not an option), if any."""
    return next((word for word in argv if not word.startswith("-")), None)


def main(argv: Sequence[str] | None = None) -> int:
    """Run `gcs`; usage errors and bad scenarios exit with 2 and a one-line message."""
    words = sys.argv[1:] if argv is None else list(argv)
    args = build_parser(words).parse_args(words)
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


def entry() -> None:
    """The `gcs` program: `main`, then exit; at once (`os._exit`, no teardown) after a command
    that `exits_at_once` when nothing else runs in the process, its output flushed first."""
    code = main()
    command = COMMANDS.get(_command_of(sys.argv[1:]) or "")
    if command is None or not command.exits_at_once:
        sys.exit(code)
    exit_at_once(code)


if __name__ == "__main__":
    entry()
