"""Why a networked mission could not be flown, one exception per cause.

Every message names the vehicles involved by system id, because that is what
an operator sees on the wire and in the .tlog. The command line prints these
without a traceback and exits with 1 (the mission failed), keeping 2 for a bad
command line or scenario.
"""

from __future__ import annotations

import errno
import socket


class MissionError(Exception):
    """The mission was aborted; the message says why and who."""


class CheckpointError(Exception):
    """A run folder whose checkpoint cannot be resumed; the message says why, in one line.

    Here, not in `gcs.server.checkpoint` (which has it too), so that the command line
    catches it without importing the station.
    """


class LinkOpenError(Exception):
    """The ground station's UDP port could not be opened (in use, no such address or host).

    Not a MissionError: nothing was flown, and the command line blames the
    option that named the port (exit code 2).
    """

    def __init__(self, connection: str, exc: OSError) -> None:
        self.connection = connection
        reason = _REASONS.get(exc.errno or 0) or exc.strerror or str(exc)
        if isinstance(exc, socket.gaierror):
            reason = f"cannot resolve the host ({exc.strerror})"
        self.reason = reason
        super().__init__(f"{connection}: {reason}")


_REASONS = {
    errno.EADDRINUSE: "the port is in use (another gcs serve, MAVProxy or mavlink-router?)",
    errno.EADDRNOTAVAIL: "not an address of this machine",
    errno.EACCES: "permission denied (ports below 1024 need root)",
}


class DiscoveryTimeoutError(MissionError):
    """Not every expected vehicle sent a HEARTBEAT in time."""

    def __init__(
        self, missing: list[int], timeout_s: float, *, contested: list[int] | None = None
    ) -> None:
        self.missing = sorted(missing)
        self.contested = sorted(contested or [])
        ids = ", ".join(str(s) for s in self.missing)
        rivals = ", ".join(str(s) for s in self.contested)
        claimed = f"; heartbeating from two addresses: {rivals}" if self.contested else ""
        super().__init__(
            f"no HEARTBEAT within {timeout_s:g} s from system id(s) {ids} "
            f"({len(self.missing)} of the expected vehicles missing{claimed})"
        )


class NoVehicleLeftError(MissionError):
    """Every vehicle left the mission during its set-up (refused, silent, lost)."""
