"""The one exception a user's bad scenario or override raises."""

from __future__ import annotations

import reprlib
from typing import Any

_SHOWN = reprlib.Repr()
_SHOWN.maxlevel, _SHOWN.maxlist, _SHOWN.maxdict = 3, 6, 6
_SHOWN.maxstring = _SHOWN.maxother = 60


class ScenarioError(ValueError):
    """A scenario file, override or option is wrong.

    `path` is the YAML path of the offending value (`targets[3].speed_m_s`), or
    the file, and `rule` says what is wrong, so the message can be shown to the
    user as it is.
    """

    def __init__(self, path: str, rule: str) -> None:
        self.path = path
        self.rule = rule
        super().__init__(f"{path}: {rule}" if path else rule)


def shown(value: Any) -> str:
    """`repr(value)` cut to one short line: a message quotes bad data, never all of it."""
    return _SHOWN.repr(value)
