"""The roster: UAV index <-> system id, and a UAV leaves the mission once."""

from __future__ import annotations

import pytest

from gcs.server.roster import NETWORK_KEY, DropReason, Roster, key_name


def test_indices_and_system_ids_map_both_ways() -> None:
    r = Roster(10, 5)
    assert list(r.sysids) == list(range(5, 15))
    assert r.sysid(0) == 5 and r.uav(14) == 9
    assert r.uav(4) is None and r.uav(15) is None
    with pytest.raises(ValueError, match="UAV index 10"):
        r.sysid(10)


def test_a_uav_leaves_once_and_the_first_reason_stands() -> None:
    r = Roster(4, 1)
    out = r.drop(2, 100, DropReason.FAILURE)
    assert out is not None and out.sysid == 3
    assert r.drop(2, 120, DropReason.LOST) is None
    assert r.dropout(2) == out
    assert r.active() == [0, 1, 3] and not r.is_active(2)


def test_dropouts_are_ordered_by_step_then_uav() -> None:
    r = Roster(4, 1)
    r.drop(3, 10, DropReason.LOST)
    r.drop(1, 20, DropReason.LOST)
    r.drop(0, 10, DropReason.REFUSED)
    assert [(d.uav, d.step) for d in r.dropouts] == [(0, 10), (3, 10), (1, 20)]


def test_a_swarm_past_the_system_ids_flies_in_networks_named_by_key() -> None:
    r = Roster(600, 1, network_size=250)
    assert r.sysids[:2] == [1, 2] and r.sysids[249:251] == [250, 257]
    assert r.sysid(599) == 2 * NETWORK_KEY + 100 and key_name(r.sysid(599)) == (
        "system id 100 of network 2"
    )
    assert r.uav(257) == 250 and r.uav(NETWORK_KEY + 251) is None and r.uav(3 * 256 + 1) is None
    assert key_name(5) == "system id 5"
    with pytest.raises(ValueError, match=r"network size 250: must be in 1\.\.5"):
        Roster(10, 250, network_size=250)
