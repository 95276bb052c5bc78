"""A package's names imported on first use (PEP 562), for `gcs.mqtt` and `gcs.server`.

A package whose `__init__` imported its modules would load them all for any
one of them: `gcs serve` imports `gcs.server.ports` before the station, and a
run without `--mqtt` never loads aiomqtt.
"""

from __future__ import annotations

import importlib
import sys
from collections.abc import Callable, Mapping
from typing import Any


def lazy_attributes(package: str, homes: Mapping[str, str]) -> Callable[[str], Any]:
    """The module `__getattr__` of `package`: a name of `homes` (name -> the module it lives
    in) imported from there now, then cached in the package."""

    def attribute(name: str) -> Any:
        home = homes.get(name)
        if home is None:
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        value = getattr(importlib.import_module(home), name)
        setattr(sys.modules[package], name, value)
        return value

    return attribute
