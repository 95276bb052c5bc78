"""Outages (`outages:`, `--outage UAV@STEP:BACK`): parsed, checked, left out of old hashes."""

from __future__ import annotations

import pytest

from scenarios import ScenarioError, load_scenario, scenario_hash
from scenarios.failures import OutageSchedule, parse_outage


def test_an_outage_parses_and_a_bad_one_says_what_is_expected() -> None:
    assert parse_outage(" 2 @ 40 : 55 ") == (2, 40, 55)
    with pytest.raises(ValueError, match=r"'2@40': expected UAV@STEP:BACK, e\.g\. 2@40:55"):
        parse_outage("2@40")


def test_a_scenario_without_outages_keeps_its_hash() -> None:
    plain = load_scenario("paper", steps=60)
    assert plain.outages == ()
    out = load_scenario("paper", steps=60, outages=[(2, 10, 20)])
    assert scenario_hash(plain) == scenario_hash(load_scenario("paper", steps=60))
    assert scenario_hash(out) != scenario_hash(plain)


def test_the_schedule_says_who_is_out_and_back_at_each_step() -> None:
    s = load_scenario("paper", steps=60, outages=[(5, 10, 20), (2, 10, 12), (2, 30, 40)])
    schedule = OutageSchedule.of(s)
    assert schedule.out == {10: [2, 5], 30: [2]}
    assert schedule.back == {12: [2], 20: [5], 40: [2]}


@pytest.mark.parametrize(
    ("outages", "message"),
    [
        ([(10, 5, 9)], r"outages\[0\]\.uav: must be in \[0, 9\], got 10"),
        ([(1, 0, 9)], r"outages\[0\]\.step: must be in \[1, 60\], got 0"),
        ([(1, 9, 9)], r"outages\[0\]\.back: must be in \[10, 60\] \(after its step\), got 9"),
        ([(1, 9, 61)], r"outages\[0\]\.back: must be in \[10, 60\]"),
        (
            [(1, 5, 20), (1, 10, 30)],
            r"outages\[1\]\.step: UAV 1 is out until step 20 \(outages\[0\]\), got 10",
        ),
    ],
)
def test_a_bad_outage_is_one_error_naming_it(
    outages: list[tuple[int, int, int]], message: str
) -> None:
    with pytest.raises(ScenarioError, match=message):
        load_scenario("paper", steps=60, outages=outages)
