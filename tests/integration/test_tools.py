"""The integration tests find MAVProxy where scripts/setup puts it, and may not skip it."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest
from tools import REQUIRE_ENV, find_tool, skip_without


def test_a_program_beside_this_python_is_found_without_path(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    monkeypatch.setenv("PATH", "/nonexistent")
    here = Path(sys.executable)
    assert find_tool(here.name) == str(here.parent / here.name)
    assert find_tool("no-such-program-anywhere") is None


def test_a_required_program_is_not_skipped(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv(REQUIRE_ENV, raising=False)
    assert skip_without(None, "mavproxy.py")
    monkeypatch.setenv(REQUIRE_ENV, "mosquitto, mavproxy.py")
    assert not skip_without(None, "mavproxy.py")  # it runs, and fails on its assert
    assert not skip_without("/usr/bin/x", "x")
