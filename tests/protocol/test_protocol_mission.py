"""Mission upload and download, both sides, over the in-memory network with loss."""

from __future__ import annotations

import random
from collections.abc import Callable
from typing import Any

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from protocol import codec
from protocol.codec import MavlinkMessage
from protocol.loopback import MemoryNetwork, Packet
from protocol.mission import (
    DownloadDone,
    MissionDownloader,
    MissionItem,
    MissionStored,
    MissionType,
    MissionUploader,
    TransferOutcome,
    UploadDone,
    home_item,
    numbered,
    waypoint,
    with_home,
)
from protocol.mission_server import MissionServer
from protocol.sansio import RetryPolicy, Send

GCS, VEHICLE = 255, 1
Drop = Callable[[Packet], bool]
POLICY = RetryPolicy(timeout_s=0.5, backoff=1.5, max_timeout_s=1.0, max_attempts=6)
HOME = home_item(lat_e7=320000000, lon_e7=1188000000, alt_m=30.0)


def plan(n: int) -> tuple[MissionItem, ...]:
    waypoints = [
        waypoint(seq=0, lat_e7=320000000 + 1000 * i, lon_e7=1188000000 - 777 * i, alt_m=120.0)
        for i in range(n)
    ]
    return with_home(HOME, waypoints)


def setup(drop: Drop | None = None, **server_kwargs: Any) -> tuple[MemoryNetwork, MissionServer]:
    net = MemoryNetwork(drop=drop)
    server = MissionServer(source_system=VEHICLE, policy=POLICY, **server_kwargs)
    net.add(VEHICLE, server)
    return net, server


def upload(
    net: MemoryNetwork, items: tuple[MissionItem, ...], **kwargs: Any
) -> tuple[MissionUploader, list[object]]:
    uploader = MissionUploader(
        target_system=VEHICLE,
        items=items,
        policy=POLICY,
        source_system=GCS,
        **kwargs,
    )
    net.add(GCS, uploader, component_id=190)
    net.dispatch(GCS, uploader.start(net.now_s))
    results = net.run(lambda: uploader.done)
    return uploader, results


def download(net: MemoryNetwork, **kwargs: Any) -> tuple[MissionDownloader, list[object]]:
    downloader = MissionDownloader(
        target_system=VEHICLE,
        policy=POLICY,
        source_system=GCS,
        **kwargs,
    )
    net.add(GCS, downloader, component_id=190)
    net.dispatch(GCS, downloader.start(net.now_s))
    results = net.run(lambda: downloader.done)
    return downloader, results


def drop_once(*keys: tuple[str, int]) -> Drop:
    """Drop the packets of these (message type, index on the network)."""
    wanted = set(keys)

    def drop(packet: Packet) -> bool:
        return (packet.message_type, packet.index) in wanted

    return drop


def test_upload_then_download_round_trip() -> None:
    net, server = setup()
    items = plan(5)
    uploader, results = upload(net, items)
    assert results == [
        MissionStored(items, MissionType.MISSION, GCS),
        UploadDone(TransferOutcome.ACCEPTED, 0, MissionType.MISSION),
    ]
    assert server.items() == items
    assert uploader.requested == set(range(6))
    assert net.now_s == 0.0  # no loss, no waiting

    server.set_home(lat_e7=320000001, lon_e7=1188000002, alt_m=31.0)  # home moved since
    downloader, results = download(net)
    assert downloader.outcome is TransferOutcome.ACCEPTED
    assert downloader.items[0] == home_item(lat_e7=320000001, lon_e7=1188000002, alt_m=31.0)
    assert downloader.items[1:] == items[1:]
    assert isinstance(results[-1], DownloadDone) and results[-1].items == downloader.items
    sent = [p.message_type for p in net.delivered if p.source_system == GCS]
    assert sent[-8:] == ["MISSION_REQUEST_LIST"] + ["MISSION_REQUEST_INT"] * 6 + ["MISSION_ACK"]


def test_upload_survives_lost_packets_in_every_phase() -> None:
    drop = drop_once(
        ("MISSION_COUNT", 0),  # the GCS resends it
        ("MISSION_REQUEST_INT", 2),  # the vehicle re-requests
        ("MISSION_ITEM_INT", 4),  # lost item
        ("MISSION_ACK", 0),  # final ACK lost: the GCS repeats the last item, the vehicle re-acks
    )
    net, server = setup(drop)
    items = plan(4)
    uploader, results = upload(net, items)
    assert uploader.outcome is TransferOutcome.ACCEPTED
    assert server.items() == items
    assert [type(r) for r in results] == [MissionStored, UploadDone]
    assert len(net.dropped) == 4
    assert net.now_s > 0


def test_download_survives_lost_packets() -> None:
    net, server = setup(
        drop_once(
            ("MISSION_REQUEST_LIST", 0),
            ("MISSION_COUNT", 0),
            ("MISSION_REQUEST_INT", 1),
            ("MISSION_ITEM_INT", 2),
        )
    )
    server.set_items(plan(3))
    server.set_home(lat_e7=HOME.x, lon_e7=HOME.y, alt_m=HOME.z)
    downloader, _ = download(net)
    assert downloader.outcome is TransferOutcome.ACCEPTED
    assert downloader.items == plan(3)


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), n=st.integers(0, 12), loss=st.floats(0.0, 0.35))
def test_random_loss_upload_and_download(seed: int, n: int, loss: float) -> None:
    rng = random.Random(seed)
    policy = RetryPolicy(timeout_s=0.5, backoff=1.0, max_timeout_s=0.5, max_attempts=25)
    net = MemoryNetwork(drop=lambda _: rng.random() < loss)
    server = MissionServer(source_system=VEHICLE, policy=policy)
    net.add(VEHICLE, server)
    items = plan(n)
    uploader = MissionUploader(target_system=VEHICLE, items=items, policy=policy)
    net.add(GCS, uploader)
    net.dispatch(GCS, uploader.start(0.0))
    net.run(lambda: uploader.done, max_time_s=1e6)
    if uploader.outcome is TransferOutcome.ACCEPTED:
        assert server.items() == items  # never a half or reordered plan
    else:
        assert uploader.outcome in (TransferOutcome.TIMED_OUT, TransferOutcome.CANCELLED)
        return
    downloader = MissionDownloader(target_system=VEHICLE, policy=policy)
    net.add(GCS, downloader)
    net.dispatch(GCS, downloader.start(net.now_s))
    net.run(lambda: downloader.done, max_time_s=1e6)
    if downloader.outcome is TransferOutcome.ACCEPTED:
        assert downloader.items == items


def test_upload_times_out_without_a_vehicle() -> None:
    net, _ = setup(drop=lambda p: p.target_system == VEHICLE)
    uploader, results = upload(net, plan(2))
    assert results == [UploadDone(TransferOutcome.TIMED_OUT, None, MissionType.MISSION)]
    assert uploader.attempts == POLICY.max_attempts
    # the last thing tried was telling the vehicle we gave up
    assert net.dropped[-1].message_type == "MISSION_ACK"


def test_vehicle_cancels_when_the_uploader_goes_silent() -> None:
    # everything the GCS sends after its second item is lost
    def drop(packet: Packet) -> bool:
        return packet.source_system == GCS and (
            packet.message_type == "MISSION_ITEM_INT" and packet.index >= 2
        )

    net, server = setup(drop)
    uploader, _results = upload(net, plan(4))
    assert uploader.outcome is TransferOutcome.CANCELLED
    assert uploader.result == 15  # MAV_MISSION_OPERATION_CANCELLED
    assert not server.uploading and server.items() == ()


def test_empty_upload_clears_and_empty_download() -> None:
    net, server = setup()
    server.set_items(plan(2))
    uploader, results = upload(net, ())
    assert uploader.outcome is TransferOutcome.ACCEPTED
    assert server.items() == ()
    assert MissionStored((), MissionType.MISSION, GCS) in results
    downloader, _ = download(net)
    assert downloader.outcome is TransferOutcome.ACCEPTED and downloader.items == ()
    # with a home, an empty mission downloads as [home], as on ArduPilot
    server.set_home(lat_e7=HOME.x, lon_e7=HOME.y, alt_m=HOME.z)
    downloader, _ = download(net)
    assert downloader.items == (HOME,)


def test_too_long_plan_is_rejected() -> None:
    net, server = setup(max_items=3)
    uploader, _ = upload(net, plan(5))
    assert uploader.outcome is TransferOutcome.REJECTED
    assert uploader.result == 4  # MAV_MISSION_NO_SPACE
    assert server.items() == ()


def test_second_uploader_is_denied_while_busy() -> None:
    server = MissionServer(source_system=VEHICLE, policy=POLICY)
    m = codec.mavlink_module()
    parser = codec.make_mavlink(0, 0)

    def from_(system: int, msg: MavlinkMessage) -> MavlinkMessage:
        parsed: list[MavlinkMessage] = parser.parse_buffer(
            codec.pack(codec.make_mavlink(system, 190), msg)
        )
        return parsed[0]

    count = m.MAVLink_mission_count_message(target_system=1, target_component=1, count=3)
    first = server.receive(from_(GCS, count), 0.0)
    assert isinstance(first[0], Send) and first[0].message.get_type() == "MISSION_REQUEST_INT"
    other = server.receive(from_(254, count), 0.1)
    assert isinstance(other[0], Send) and other[0].target_system == 254
    assert other[0].message.type == 14  # MAV_MISSION_DENIED
    assert server.uploading


def test_plan_types_are_separate_and_legacy_request_is_answered() -> None:
    net, server = setup()
    fence = numbered(
        [MissionItem(seq=0, frame=0, command=5003, param1=4, x=1, y=2) for _ in range(3)]
    )
    uploader, _ = upload(net, fence, mission_type=MissionType.FENCE)
    assert uploader.outcome is TransferOutcome.ACCEPTED
    assert server.items(MissionType.FENCE) == fence and server.items() == ()

    m = codec.mavlink_module()
    legacy = m.MAVLink_mission_request_message(
        target_system=1, target_component=1, seq=1, mission_type=MissionType.FENCE
    )
    reply = server.receive(
        codec.make_mavlink(0, 0).parse_buffer(codec.pack(codec.make_mavlink(GCS, 190), legacy))[0],
        0.0,
    )
    assert isinstance(reply[0], Send)
    assert reply[0].message.get_type() == "MISSION_ITEM"  # legacy asks, legacy answers (ArduPilot)
    assert MissionItem.from_message(reply[0].message) == fence[1]


def test_messages_for_another_vehicle_are_ignored() -> None:
    server = MissionServer(source_system=VEHICLE)
    m = codec.mavlink_module()
    msg = m.MAVLink_mission_request_list_message(target_system=7, target_component=1)
    assert server.receive(msg, 0.0) == []


def test_item_validation() -> None:
    with pytest.raises(ValueError, match=r"items\[1\]\.seq: must be 1, got 5"):
        MissionUploader(target_system=1, items=[HOME, waypoint(seq=5, lat_e7=0, lon_e7=0, alt_m=1)])
    with pytest.raises(ValueError, match=r"MissionItem\.x: must fit int32"):
        MissionItem(seq=0, frame=0, command=16, x=2**31)
    with pytest.raises(ValueError, match=r"MissionItem\.param2: must be finite or NaN"):
        MissionItem(seq=0, frame=0, command=16, param2=float("-inf"))
    with pytest.raises(ValueError, match=r"MissionItem\.seq: must fit uint16"):
        MissionItem(seq=70000, frame=0, command=16)
    assert [item.seq for item in plan(3)] == [0, 1, 2, 3]


def test_late_accepted_ack_of_an_earlier_upload_is_not_ours() -> None:
    m = codec.mavlink_module()
    late = codec.make_mavlink(0, 0).parse_buffer(
        codec.pack(
            codec.make_mavlink(VEHICLE, 1),
            m.MAVLink_mission_ack_message(target_system=GCS, target_component=190, type=0),
        )
    )[0]
    uploader = MissionUploader(target_system=VEHICLE, items=plan(2))
    uploader.start(0.0)
    assert uploader.receive(late, 0.1) == []
    assert not uploader.done
    downloader = MissionDownloader(target_system=VEHICLE)
    downloader.start(0.0)
    assert downloader.receive(late, 0.1) == []
    assert not downloader.done


def test_clear_all() -> None:
    server = MissionServer(source_system=VEHICLE)
    server.set_items(plan(2))
    server.set_items(plan(1), MissionType.RALLY)
    m = codec.mavlink_module()
    parser = codec.make_mavlink(0, 0)
    clear = m.MAVLink_mission_clear_all_message(
        target_system=VEHICLE, target_component=1, mission_type=MissionType.MISSION
    )
    actions = server.receive(
        parser.parse_buffer(codec.pack(codec.make_mavlink(GCS, 190), clear))[0], 0.0
    )
    assert isinstance(actions[0], Send) and actions[0].message.type == 0
    assert actions[1] == MissionStored((), MissionType.MISSION, GCS)
    assert server.items() == () and server.items(MissionType.RALLY) == plan(1)
    clear_all = m.MAVLink_mission_clear_all_message(
        target_system=VEHICLE, target_component=1, mission_type=255
    )
    server.receive(parser.parse_buffer(codec.pack(codec.make_mavlink(GCS, 190), clear_all))[0], 0.0)
    assert server.items(MissionType.RALLY) == ()


def test_an_upload_of_float_mission_items_is_taken_as_ardupilot_takes_it() -> None:
    """DroneKit answers MISSION_REQUEST(_INT) with the legacy float MISSION_ITEM."""
    _, server = setup()
    m = codec.mavlink_module()
    gcs = codec.make_mavlink(GCS, 190)

    def heard(msg: Any) -> Any:
        return codec.make_mavlink(0, 0).parse_buffer(codec.pack(gcs, msg))[0]

    count = m.MAVLink_mission_count_message(VEHICLE, 1, 2, 0)
    (ask,) = server.receive(heard(count), 0.0)
    assert isinstance(ask, Send) and ask.message.seq == 0
    items = [(-35.3632610, 149.1652300, 0.0), (-35.3600000, 149.1700000, 100.0)]
    answers: list[object] = []
    for seq, (lat, lon, alt) in enumerate(items):
        item = m.MAVLink_mission_item_message(
            VEHICLE, 1, seq, 3, 16, 0, 1, 0, 0, 0, 0, lat, lon, alt, 0
        )
        answers = server.receive(heard(item), 0.1 * (seq + 1))
    assert any(isinstance(a, Send) and a.message.get_type() == "MISSION_ACK" for a in answers)
    stored = server.items()
    assert len(stored) == 2
    # float32 degrees on the wire (3.8e-6 degrees apart at 35 S): within half a metre
    assert abs(stored[1].x - round(items[1][0] * 1e7)) <= 20
    assert abs(stored[1].y - round(items[1][1] * 1e7)) <= 20
