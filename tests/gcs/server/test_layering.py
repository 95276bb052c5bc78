"""The ground-station server never imports `vehicles` (import-linter checks the source too)."""

from __future__ import annotations

import subprocess
import sys


def test_importing_the_server_loads_no_vehicle_code() -> None:
    code = (
        "import sys, gcs.server, gcs.server.loop, gcs.server.records, "
        "gcs.server.progress, gcs.server.spawn, gcs.result; "
        "print(sorted(m for m in sys.modules if m.split('.')[0] == 'vehicles'))"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True, timeout=60
    )
    assert out.stdout.strip() == "[]"
