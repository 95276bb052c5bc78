"""The fleet registry: discovery by system id, refused duplicates, link timeouts, comebacks."""

from __future__ import annotations

import pytest

from gcs.server.fleet import FleetRegistry, Heard, LinkState

A = ("127.0.0.1", 40001)
B = ("127.0.0.1", 40002)


def test_each_system_id_is_registered_at_its_own_address() -> None:
    fleet = FleetRegistry(link_timeout_s=5.0)
    assert fleet.heard(1, 1, A, 0.0) is Heard.NEW
    assert fleet.heard(2, 1, B, 0.1) is Heard.NEW
    assert fleet.heard(1, 1, A, 0.2) is Heard.KNOWN
    assert fleet.sysids == [1, 2]
    assert fleet[1].address == A and fleet[2].address == B
    assert fleet[1].packets == 2


def test_a_second_address_for_a_system_id_is_refused_and_counted() -> None:
    fleet = FleetRegistry(link_timeout_s=5.0)
    fleet.heard(3, 1, A, 0.0)
    assert fleet.heard(3, 1, B, 0.1) is Heard.DUPLICATE
    assert fleet.heard(3, 1, B, 0.2) is Heard.DUPLICATE
    assert fleet[3].address == A  # the first one keeps its replies
    assert fleet.refused == {(3, B): 2}
    # the refused packets do not keep the registered link alive
    assert fleet.check_links(5.05) == [3]


def test_silence_beyond_the_timeout_loses_the_link_once() -> None:
    fleet = FleetRegistry(link_timeout_s=5.0)
    fleet.heard(1, 1, A, 0.0)
    fleet.heard(2, 1, B, 0.0)
    fleet.heard(2, 1, B, 3.0)
    assert fleet.check_links(5.0) == []  # exactly the timeout is not beyond it
    assert fleet.check_links(5.01) == [1]
    assert fleet.check_links(7.9) == []  # 1 is lost already, 2 spoke at 3.0
    assert fleet[1].state is LinkState.LOST and fleet[1].lost_s == 5.01
    assert fleet.connected() == [2]
    assert fleet.check_links(8.5) == [2]


def test_a_lost_system_that_speaks_again_is_back() -> None:
    fleet = FleetRegistry(link_timeout_s=1.0)
    fleet.heard(1, 1, A, 0.0)
    fleet.check_links(2.0)
    assert fleet.heard(1, 1, A, 3.0) is Heard.BACK
    assert fleet[1].connected and fleet[1].lost_s is None
    assert fleet.heard(1, 1, A, 3.1) is Heard.KNOWN


def test_next_timeout_is_the_earliest_live_link_deadline() -> None:
    fleet = FleetRegistry(link_timeout_s=2.0)
    assert fleet.next_timeout_s() is None
    fleet.heard(1, 1, A, 1.0)
    fleet.heard(2, 1, B, 0.5)
    assert fleet.next_timeout_s() == 2.5
    fleet.check_links(2.6)
    assert fleet.next_timeout_s() == 3.0


def test_components_of_one_system_share_its_address() -> None:
    fleet = FleetRegistry(link_timeout_s=5.0)
    fleet.heard(1, 1, A, 0.0)
    assert fleet.heard(1, 100, A, 0.1) is Heard.KNOWN
    assert fleet[1].components == {1, 100}


def test_a_timeout_must_be_positive() -> None:
    with pytest.raises(ValueError, match="link_timeout_s"):
        FleetRegistry(link_timeout_s=0.0)


def test_only_a_heartbeat_registers_a_system_id() -> None:
    fleet = FleetRegistry(link_timeout_s=5.0)
    assert fleet.heard(2, 1, A, 0.0, heartbeat=False) is Heard.UNREGISTERED
    assert 2 not in fleet and fleet.unregistered == 1
    assert fleet.heard(2, 1, A, 0.1) is Heard.NEW
    assert fleet.heard(2, 1, A, 0.2, heartbeat=False) is Heard.KNOWN


def test_a_first_claimant_that_falls_silent_before_the_mission_gives_way() -> None:
    fleet = FleetRegistry(link_timeout_s=1.0)
    fleet.heard(2, 1, A, 0.0)  # a rogue heartbeats once as vehicle 2
    assert fleet.heard(2, 1, B, 0.5) is Heard.DUPLICATE
    assert fleet.contested(2, 0.5) == [B]
    assert fleet.heard(2, 1, B, 1.5, heartbeat=False) is Heard.DUPLICATE  # not a heartbeat
    assert fleet.heard(2, 1, B, 1.6) is Heard.MOVED
    assert fleet[2].address == B and fleet.contested(2, 1.6) == []
    assert fleet.heard(2, 1, A, 1.7) is Heard.DUPLICATE  # the rogue is the duplicate now


def test_two_live_claimants_contest_a_system_id_until_one_falls_silent() -> None:
    fleet = FleetRegistry(link_timeout_s=1.0)
    for t in (0.0, 0.5, 1.0):
        fleet.heard(4, 1, A, t)
        fleet.heard(4, 1, B, t + 0.1)
    assert fleet.contested(4, 1.1) == [B]
    assert fleet.contested(4, 2.2) == []  # B fell silent: A keeps it


def test_from_the_mission_start_no_system_id_moves() -> None:
    fleet = FleetRegistry(link_timeout_s=1.0)
    fleet.heard(3, 1, A, 0.0)
    fleet.freeze()
    assert fleet.heard(3, 1, B, 5.0) is Heard.DUPLICATE
    assert fleet[3].address == A
