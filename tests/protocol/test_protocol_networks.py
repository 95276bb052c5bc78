"""A swarm past 254 vehicles: networks, system ids and swarm indices agree both ways."""

from __future__ import annotations

import pytest

from protocol.networks import SwarmLayout, keys_text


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
