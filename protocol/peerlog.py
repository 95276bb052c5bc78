"""Warnings about what peers sent: rate-limited, and with the peer's text escaped.

Anything a peer controls (a STATUSTEXT, a parameter name, a malformed value in
an exception's message) may hold terminal control sequences that would rewrite
the operator's screen, and a hostile or broken peer can send thousands of bad
packets a second. So every warning about a peer goes through `PeerWarnings`:
each string argument is escaped (`escape`), and each kind of warning (its
`key`) is printed at most `burst` times per `period_s`; the rest are counted
and the next line of that key says how many were left out. The counters of
what was refused live elsewhere (link, station and vehicle stats); this only
keeps stderr readable.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable
from dataclasses import dataclass

MAX_TEXT_CHARS = 160
"""Longer peer texts are cut, with an ellipsis."""


def escape(value: object, *, limit: int = MAX_TEXT_CHARS) -> str:
    """`value` on one printable line: controls as ``\\xNN``/``\\uNNNN``, cut at `limit`."""
    if isinstance(value, bytes | bytearray):
        value = bytes(value).decode("utf-8", "replace")
    text = str(value)
    out = []
    for ch in text[:limit]:
        code = ord(ch)
        if ch == "\\":
            out.append("\\\\")
        elif code < 0x20 or code == 0x7F:
            out.append(f"\\x{code:02x}")
        elif 0x80 <= code < 0xA0 or 0x200B <= code <= 0x200F or 0x202A <= code <= 0x202E:
            out.append(f"\\u{code:04x}")  # C1 controls, zero-width and bidi overrides
        elif 0x2066 <= code <= 0x2069 or code in (0xFEFF, 0x2028, 0x2029):
            out.append(f"\\u{code:04x}")
        else:
            out.append(ch)
    if len(text) > limit:
        out.append("...")
    return "".join(out)


@dataclass(slots=True)
class _Window:
    start_s: float
    printed: int = 0
    suppressed: int = 0


class PeerWarnings:
    """A logger's warnings about peers, at most `burst` per key per `period_s`."""

    def __init__(
        self,
        logger: logging.Logger,
        *,
        burst: int = 5,
        period_s: float = 10.0,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        if burst < 1 or not period_s > 0:
            raise ValueError("burst must be >= 1 and period_s > 0")
        self.logger = logger
        self.burst = burst
        self.period_s = period_s
        self._clock = clock
        self._windows: dict[str, _Window] = {}
        self.suppressed_total = 0
        """Lines left out so far, all keys."""

    def warn(self, key: str, message: str, *args: object, level: int = logging.WARNING) -> bool:
        """Log `message % args` (string arguments escaped) unless `key` is over its rate.

        Returns whether the line was printed.
        """
        now = self._clock()
        window = self._windows.get(key)
        if window is None or now - window.start_s >= self.period_s:
            left_out = 0 if window is None else window.suppressed
            window = _Window(start_s=now)
            self._windows[key] = window
            if left_out:
                message += f" ({left_out} more like this left out in the last {self.period_s:g} s)"
        if window.printed >= self.burst:
            window.suppressed += 1
            self.suppressed_total += 1
            return False
        window.printed += 1
        safe = tuple(escape(a) if isinstance(a, str | bytes | bytearray) else a for a in args)
        self.logger.log(level, message, *safe)
        return True
