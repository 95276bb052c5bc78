"""A vehicle that hears nothing says so after SILENCE_WARNING_S, then every SILENCE_REPEAT_S."""

from __future__ import annotations

import logging

import pytest

from protocol.connection import parse_connection
from vehicles.mavlink.runner import SILENCE_REPEAT_S, SILENCE_WARNING_S, SilenceWatch


def warnings(caplog: pytest.LogCaptureFixture) -> list[str]:
    return [r.getMessage() for r in caplog.records if r.levelno == logging.WARNING]


def test_silence_is_said_then_repeated_and_hearing_again_rearms(
    caplog: pytest.LogCaptureFixture,
) -> None:
    caplog.set_level(logging.INFO, logger="vehicles")
    watch = SilenceWatch(name="3", connection=parse_connection("udpout:127.0.0.1:14550"), heard_s=0)
    watch.check(SILENCE_WARNING_S - 0.1)
    assert warnings(caplog) == []
    watch.check(SILENCE_WARNING_S)
    assert warnings(caplog) == [
        "vehicle 3: nothing heard on udpout:127.0.0.1:14550 for 5 s: "
        "is a ground station (gcs serve) listening there?"
    ]
    watch.check(SILENCE_WARNING_S + SILENCE_REPEAT_S - 1)
    assert len(warnings(caplog)) == 1
    watch.check(SILENCE_WARNING_S + SILENCE_REPEAT_S)
    assert warnings(caplog)[-1].endswith(
        "for 65 s: is a ground station (gcs serve) listening there?"
    )
    watch.heard(100.0)
    assert "vehicle 3: hearing udpout:127.0.0.1:14550 again" in caplog.text
    watch.check(100.0 + SILENCE_WARNING_S - 0.1)
    assert len(warnings(caplog)) == 2


def test_a_listening_vehicle_says_it_waits_to_be_sent_to(caplog: pytest.LogCaptureFixture) -> None:
    watch = SilenceWatch(name="1", connection=parse_connection("udpin:0.0.0.0:14551"), heard_s=0)
    watch.check(SILENCE_WARNING_S)
    assert warnings(caplog) == [
        "vehicle 1: nothing heard on udpin:0.0.0.0:14551 for 5 s: "
        "waiting for a ground station to send to it"
    ]
