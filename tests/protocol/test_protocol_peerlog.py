"""Warnings about peers: their text escaped, their number bounded."""

from __future__ import annotations

import logging

import pytest

from protocol.peerlog import PeerWarnings, escape

pytestmark = [pytest.mark.fuzz]


def test_control_characters_and_bidi_overrides_are_escaped() -> None:
    assert escape("ok \x1b[2J\x07 done") == "ok \\x1b[2J\\x07 done"
    assert escape("a\u202eb\x9bc\u200bd") == "a\\u202eb\\u009bc\\u200bd"
    assert escape(b"\xff\x00x") == "\ufffd\\x00x"
    assert escape("back\\slash") == "back\\\\slash"
    assert escape("x" * 500) == "x" * 160 + "..."
    assert escape("Grüße, 東京") == "Grüße, 東京"


def test_each_kind_of_warning_is_rate_limited_and_the_rest_counted(
    caplog: pytest.LogCaptureFixture,
) -> None:
    now = [0.0]
    log = logging.getLogger("test.peerlog")
    warnings = PeerWarnings(log, burst=3, period_s=10.0, clock=lambda: now[0])
    with caplog.at_level(logging.WARNING, logger="test.peerlog"):
        printed = [warnings.warn("flood", "peer says %s", "\x1b[31mred") for _ in range(100)]
        assert warnings.warn("other", "a different kind %d", 1)
        now[0] = 10.5
        assert warnings.warn("flood", "peer says %s", "again")
    assert printed == [True] * 3 + [False] * 97
    assert warnings.suppressed_total == 97
    lines = [r.getMessage() for r in caplog.records]
    assert lines[0] == "peer says \\x1b[31mred"
    assert lines[-1] == "peer says again (97 more like this left out in the last 10 s)"
    assert len(lines) == 5
