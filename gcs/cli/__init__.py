"""The `gcs` command line: one module per sub-command, errors handled in one place."""

from gcs.cli.main import entry, main

__all__ = ["entry", "main"]
