"""Why the page could not be served."""

from __future__ import annotations

import errno
import socket

_REASONS = {
    errno.EADDRINUSE: "the port is in use (another gcs serve --web, or another web server?)",
    errno.EADDRNOTAVAIL: "not an address of this machine",
    errno.EACCES: "permission denied (ports below 1024 need root)",
}


class WebOpenError(Exception):
    """The page's TCP port could not be opened; the command line blames `--web` (exit 2)."""

    def __init__(self, address: str, exc: OSError) -> None:
        self.address = address
        if isinstance(exc, socket.gaierror):
            self.reason = f"cannot resolve the host ({exc.strerror})"
        else:
            self.reason = _REASONS.get(exc.errno or 0) or exc.strerror or str(exc)
        super().__init__(f"{address}: {self.reason}")
