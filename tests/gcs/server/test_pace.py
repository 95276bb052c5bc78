"""`gcs.server.pace`: mission time from the autopilots' time_boot_ms."""

from __future__ import annotations

import pytest

from gcs.server.pace import AutopilotClocks


def test_the_slowest_autopilot_sets_mission_time() -> None:
    clocks = AutopilotClocks(speedup=10.0)
    clocks.heard(1, 100_000)
    clocks.heard(2, 50_000)
    clocks.start(0.0)
    clocks.heard(1, 160_000)  # 60 s flown
    clocks.heard(2, 90_000)  # 40 s flown: SITL slower than asked
    assert clocks.elapsed_s([1, 2], 1.0) == pytest.approx(40.0)
    assert clocks.elapsed_s([1], 1.0) == pytest.approx(60.0)


def test_a_vehicle_without_a_clock_counts_on_the_wall_clock() -> None:
    clocks = AutopilotClocks(speedup=5.0)
    clocks.start(10.0)
    assert clocks.elapsed_s([7], 12.0) == pytest.approx(10.0)
    assert not clocks.stamped(7)


def test_late_packets_and_reboots_never_turn_mission_time_back() -> None:
    clocks = AutopilotClocks(speedup=1.0)
    clocks.heard(1, 10_000)
    clocks.start(0.0)
    clocks.heard(1, 30_000)
    clocks.heard(1, 29_500)  # an older packet, late
    assert clocks.elapsed_s([1], 0.0) == pytest.approx(20.0)
    clocks.heard(1, 2_000)  # rebooted: time since boot starts again
    clocks.heard(1, 7_000)
    assert clocks.elapsed_s([1], 0.0) == pytest.approx(25.0)


def test_an_autopilot_heard_after_the_start_counts_from_its_first_time() -> None:
    clocks = AutopilotClocks(speedup=1.0)
    clocks.start(0.0)
    clocks.heard(3, 500_000)
    assert clocks.elapsed_s([3], 0.0) == pytest.approx(0.0)
    clocks.heard(3, 503_000)
    assert clocks.elapsed_s([3], 0.0) == pytest.approx(3.0)
