"""A swarm past 254 vehicles: networks, system ids and swarm indices agree both ways."""

from __future__ import annotations

import pytest

from protocol.networks import (
    ONE_PROCESS_MAX_VEHICLES,
    SwarmLayout,
    auto_per_process,
    keys_text,
    parse_per_process,
)


def test_one_network_while_the_system_ids_last() -> None:
    layout = SwarmLayout(uav_count=10)
    assert (layout.networks, layout.size) == (1, 10)
    assert [layout.sysid_of(u) for u in range(10)] == list(range(1, 11))
    assert layout.uav_of(0, 11) is None and layout.uav_of(1, 1) is None


def test_a_thousand_uavs_in_networks_of_254_or_of_a_chosen_size() -> None:
    layout = SwarmLayout(uav_count=1000)
    assert (layout.networks, layout.size) == (4, 254)
    assert [len(layout.uavs(j)) for j in range(4)] == [254, 254, 254, 238]
    chosen = SwarmLayout(uav_count=1000, first_sysid=11, network_size=200)
    assert chosen.networks == 5 and chosen.uavs(4) == range(800, 1000)
    for u in (0, 199, 200, 999):
        j, sysid = chosen.network_of(u), chosen.sysid_of(u)
        assert 11 <= sysid <= 210 and chosen.uav_of(j, sysid) == u
    assert chosen.uav_of(0, 10) is None and chosen.uav_of(0, 211) is None


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"uav_count": 0}, "a swarm of 0 UAVs"),
        ({"uav_count": 5, "first_sysid": 255}, "first system id 255: not in 1..254"),
        ({"uav_count": 5, "first_sysid": 250, "network_size": 6}, "must be in 1..5"),
    ],
)
def test_a_layout_that_cannot_be_is_refused(kwargs: dict[str, int], message: str) -> None:
    with pytest.raises(ValueError, match=message):
        SwarmLayout(**kwargs)


def test_keys_text_joins_runs_per_network() -> None:
    assert keys_text([3, 1, 2, 5]) == "1-3, 5"
    assert keys_text([1, 2, 257, 258, 259, 270]) == "1-2; network 1: 1-3, 14"


@pytest.mark.parametrize("text", ["0", "-3", "2.5", "many", ""])
def test_a_per_process_that_is_not_auto_or_a_count_is_refused_by_name(text: str) -> None:
    with pytest.raises(
        ValueError, match=f"--per-process must be 'auto' or a count >= 1, got {text!r}"
    ):
        parse_per_process(text)


def test_per_process_auto_and_counts() -> None:
    assert parse_per_process("auto") is None
    assert parse_per_process("7") == 7


def test_auto_flies_small_swarms_in_one_process_and_large_ones_one_process_per_core() -> None:
    assert auto_per_process(SwarmLayout(uav_count=10), cpus=2) == 10
    assert auto_per_process(SwarmLayout(uav_count=10), cpus=64) == 10
    cap = ONE_PROCESS_MAX_VEHICLES
    assert auto_per_process(SwarmLayout(uav_count=cap), cpus=2) == cap
    assert auto_per_process(SwarmLayout(uav_count=cap + 1), cpus=2) == -(-(cap + 1) // 2)
    # one process per network: 20 UAVs in networks of 6 are 4 processes
    assert auto_per_process(SwarmLayout(uav_count=20, network_size=6), cpus=2) == 6
    assert auto_per_process(SwarmLayout(uav_count=100), cpus=2) == 50
    assert auto_per_process(SwarmLayout(uav_count=100), cpus=64) == 2
    # never more than a network: 1,000 UAVs on 2 cores are 4 networks, a process each
    assert auto_per_process(SwarmLayout(uav_count=1000), cpus=2) == 254
    assert auto_per_process(SwarmLayout(uav_count=500, network_size=100), cpus=1) == 100
