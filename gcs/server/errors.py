"""Why a networked mission could not be flown, one exception per cause.

Every message names the vehicles involved by system id, because that is what
an operator sees on the wire and in the .tlog. The command line prints these
without a traceback and exits with 1 (the mission failed), keeping 2 for a bad
command line or scenario.
"""

from __future__ import annotations


class MissionError(Exception):
    """The mission was aborted; the message says why and who."""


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
