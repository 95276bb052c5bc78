"""Make the helpers beside these tests (`tools.py`) importable.

The suite runs with `--import-mode=importlib`, which puts no test directory on
`sys.path`; the helper module is plain test code, not a package to install.
"""

from __future__ import annotations

import sys
from pathlib import Path

_HERE = str(Path(__file__).resolve().parent)
if _HERE not in sys.path:
    sys.path.insert(0, _HERE)
