"""`gcs keygen FILE`: make a MAVLink 2 signing key, and read one for `--signing-key`."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from gcs.cli.commands import COMMANDS
from gcs.cli.common import fail_usage
from protocol.signing import SigningKey, SigningKeyError, generate_key, key_file_is_private
from protocol.signing import read_key as _read_key
from protocol.signing import write_key as _write_key


def add_parser(sub: Any) -> None:
    """Register `keygen`."""
    p = sub.add_parser(
        "keygen",
        help=COMMANDS["keygen"].help,
        description=(
            "Write 32 random bytes as 64 hex digits to FILE, readable by its owner only. "
            "Give the same file to gcs serve and to every vehicle (--signing-key FILE); "
            "the key itself is never printed or logged, only its fingerprint."
        ),
    )
    p.add_argument("file", metavar="FILE", type=Path, help="where to write the key")
    p.add_argument("--force", action="store_true", help="replace FILE if it exists")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Execute `gcs keygen`."""
    key = generate_key()
    try:
        path = _write_key(args.file, key, overwrite=args.force)
    except SigningKeyError as exc:
        fail_usage(f"keygen: {exc}")
    print(f"wrote signing key {key.fingerprint} to {path}", file=sys.stderr)
    return 0


def signing_key_option(path: Path | None, flag: str = "--signing-key") -> SigningKey | None:
    """The key of `--signing-key FILE` (None without it); a bad file is a usage error."""
    if path is None:
        return None
    try:
        key = _read_key(path)
    except SigningKeyError as exc:
        fail_usage(f"{flag}: {exc}")
    if not key_file_is_private(path):
        print(
            f"gcs: warning: {flag} {path}: other users may read the key (chmod 600 {path})",
            file=sys.stderr,
        )
    return key
