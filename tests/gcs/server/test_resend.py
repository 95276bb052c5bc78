"""The resend pacing of lockstep (gcs.server.resend)."""

from __future__ import annotations

import pytest

from gcs.server.resend import MAX_RESEND_S, REPORT_FACTOR, STEP_FACTOR, WINDOW, ResendPacer


def test_a_fast_swarm_is_resent_to_at_the_configured_interval_doubling_to_the_cap() -> None:
    pacer = ResendPacer(base_s=0.2)
    pacer.step_took(0.01)
    assert pacer.first_s() == 0.2
    intervals = [pacer.first_s()]
    for _ in range(4):
        intervals.append(pacer.next_s(intervals[-1]))
    assert intervals == [0.2, 0.4, 0.8, MAX_RESEND_S, MAX_RESEND_S]


def test_a_slow_swarm_waits_for_its_step_time_before_any_resend() -> None:
    pacer = ResendPacer(base_s=0.2)
    pacer.step_took(0.9)  # e.g. a thousand UAVs on two cores
    assert pacer.first_s() == pytest.approx(STEP_FACTOR * 0.9)
    assert pacer.next_s(pacer.first_s()) == pytest.approx(STEP_FACTOR * 0.9)  # cap: never below


def test_the_longest_of_the_recent_steps_sets_the_pace_and_old_ones_age_out() -> None:
    pacer = ResendPacer(base_s=0.2)
    pacer.step_took(0.5)
    for _ in range(WINDOW - 1):
        pacer.step_took(0.01)
    assert pacer.first_s() == pytest.approx(1.0)
    pacer.step_took(0.01)  # the slow step is WINDOW steps old now
    assert pacer.first_s() == 0.2


def test_resends_are_counted_per_vehicle() -> None:
    pacer = ResendPacer(base_s=0.2)
    pacer.resent(3)
    pacer.resent(1)
    assert pacer.bundles == 4


def test_the_report_timeout_stretches_with_a_slow_swarm_never_below_the_configured() -> None:
    pacer = ResendPacer(base_s=0.2)
    assert pacer.report_timeout_s(10.0) == 10.0
    pacer.step_took(0.5)
    assert pacer.report_timeout_s(10.0) == 10.0
    pacer.step_took(2.5)  # a loaded machine: 25 s before a report is overdue
    assert pacer.report_timeout_s(10.0) == pytest.approx(REPORT_FACTOR * 2.5)
