"""Commands without a broker: parsing, refusals with reasons, reply routes, MissionControl."""

from __future__ import annotations

import json

import pytest

from gcs.mqtt.commands import (
    Abort,
    AddTargetPrior,
    Command,
    DisableVehicle,
    Ignored,
    Pause,
    Refusal,
    Resume,
    json_depth,
    parse_command,
)
from gcs.mqtt.control import MissionControl
from gcs.mqtt.errors import CommandError
from gcs.mqtt.info import MissionInfo
from gcs.mqtt.topics import Topics
from protocol.states import Planner
from scenarios import Scenario, load_scenario

TOPICS = Topics("swarm/7/")


@pytest.fixture(scope="module")
def info() -> MissionInfo:
    return MissionInfo(
        mission_id=7,
        scenario=load_scenario("paper"),
        planner=Planner.HL_APF,
        seed=0,
        first_sysid=11,
    )


def parse(
    info: MissionInfo, name: str, payload: object = None, **kw: object
) -> Command | Refusal | Ignored:
    data = (
        b""
        if payload is None
        else payload
        if isinstance(payload, bytes)
        else json.dumps(payload).encode()
    )
    return parse_command(info, TOPICS, name, data, **kw)  # type: ignore[arg-type]


def refusal(result: Command | Refusal | Ignored) -> str:
    assert isinstance(result, Refusal), result
    return result.reason


def inside(info: MissionInfo, x_km: float, y_km: float) -> tuple[float, float]:
    ll = info.geo.km_to_latlon(x_km, y_km)
    return ll.lat_deg, ll.lon_deg


def test_each_command_parses(info: MissionInfo) -> None:
    lat, lon = inside(info, 40.25, 60.75)
    cases = {
        "pause": (b"{}", Pause()),
        "resume": ({}, Resume()),
        "abort": ({"reason": "weather"}, Abort(reason="weather")),
        "disable_vehicle": ({"sysid": 13}, DisableVehicle(sysid=13, uav=2)),
    }
    for name, (payload, action) in cases.items():
        got = parse(info, name, payload)
        assert isinstance(got, Command) and got.action == action
        assert got.route.topic == f"swarm/7/cmd/{name}/reply"
    got = parse(
        info,
        "add_target_prior",
        {"target_id": 3, "lat_deg": lat, "lon_deg": lon, "speed_m_s": 5, "heading_rad": 1.5},
    )
    assert isinstance(got, Command) and isinstance(got.action, AddTargetPrior)
    prior = got.action.to_prior()
    assert prior.target_id == 3 and prior.speed_m_s == 5.0 and prior.heading_rad == 1.5
    assert prior.position_km == pytest.approx((40.25, 60.75), abs=1e-6)
    assert prior.value == 1.0


@pytest.mark.parametrize(
    ("name", "payload", "reason"),
    [
        ("land", {}, "unknown command 'land'"),
        ("pause", b"{not json", "payload: not JSON"),
        ("pause", b"\xff\xfe", "payload: not JSON"),
        ("pause", [1, 2], "must be a JSON object, got list"),
        ("pause", {"force": True}, "force: unknown field"),
        ("pause", {"schema": 2}, "speaks schema 1, got 2"),
        ("pause", b"x" * 20_000, "larger than 16384 bytes"),
        ("abort", {"reason": 5}, "reason: must be a string"),
        ("disable_vehicle", {}, "sysid: required"),
        ("disable_vehicle", {"sysid": "11"}, "sysid: must be an integer"),
        ("disable_vehicle", {"sysid": True}, "sysid: must be an integer"),
        ("disable_vehicle", {"sysid": 10}, "sysid: 10 is not in the fleet (11..20)"),
        ("disable_vehicle", {"sysid": 21}, "not in the fleet"),
        ("add_target_prior", {"lat_deg": 0, "lon_deg": 0}, "target_id: required"),
        ("add_target_prior", {"target_id": 70000, "lat_deg": 0, "lon_deg": 0}, "0..65535"),
        ("add_target_prior", {"target_id": 1, "lat_deg": -35.3}, "lon_deg: required"),
        ("add_target_prior", {"target_id": 1, "lat_deg": "x", "lon_deg": 1}, "finite number"),
        ("add_target_prior", {"target_id": 1, "lat_deg": 95, "lon_deg": 1}, "not a position"),
        (
            "add_target_prior",
            {"target_id": 1, "lat_deg": 48.0, "lon_deg": 2.0},
            "outside the search area",
        ),
        ("pause", {"id": {"a": 1}}, "id: must be a string"),
        ("pause", {"reply_to": "a/+/b"}, "reply_to: 'a/+/b': must not contain the wildcards"),
    ],
)
def test_bad_commands_are_refused_with_a_reason(
    info: MissionInfo, name: str, payload: object, reason: str
) -> None:
    assert reason in refusal(parse(info, name, payload))


def test_prior_fields_are_range_checked(info: MissionInfo) -> None:
    lat, lon = inside(info, 10, 10)
    base = {"target_id": 1, "lat_deg": lat, "lon_deg": lon}
    assert "speed_m_s: must be >= 0" in refusal(
        parse(info, "add_target_prior", {**base, "speed_m_s": -1})
    )
    assert "value: must be > 0" in refusal(parse(info, "add_target_prior", {**base, "value": 0}))
    assert "finite number" in refusal(
        parse(info, "add_target_prior", b'{"target_id":1,"lat_deg":NaN,"lon_deg":1}')
    )


def test_retained_and_empty_messages_are_not_commands(info: MissionInfo) -> None:
    for got in (
        parse(info, "pause", {}, retained=True),
        parse(info, "pause", None),  # what clearing a retained message delivers
        parse(info, "abort", b"  \n"),
    ):
        assert isinstance(got, Ignored), got


def test_deeply_nested_json_is_refused_before_it_is_parsed(info: MissionInfo) -> None:
    deep = b"[" * 100_000 + b"]" * 100_000  # json.loads would raise RecursionError
    assert "nested deeper than 8 levels" in refusal(parse(info, "pause", deep[:16_000]))
    nested = {"id": "n", "reason": "x"}
    for _ in range(8):
        nested = {"reason": nested}  # type: ignore[dict-item]
    assert "nested deeper" in refusal(parse(info, "abort", nested))
    # brackets inside strings do not nest
    assert json_depth(b'{"reason": "[[[[[[[[[[[[{{{{{{\\"]]]]"}') == 1
    got = parse(info, "abort", {"reason": "[[[[[[[[[[[[[[[[[[[["})
    assert isinstance(got, Command)


def test_replies_go_to_the_response_topic_then_reply_to_then_the_default(info: MissionInfo) -> None:
    got = parse(info, "pause", {"id": "op-1", "reply_to": "ops/replies"})
    assert isinstance(got, Command)
    assert (got.route.topic, got.route.request_id) == ("ops/replies", "op-1")
    got = parse(
        info,
        "pause",
        {"reply_to": "ops/replies"},
        response_topic="v5/answer",
        correlation_data=b"\x01\x02",
    )
    assert isinstance(got, Command)
    assert (got.route.topic, got.route.correlation_data) == ("v5/answer", b"\x01\x02")
    # a refusal still says where to go: the caller is told why, where it listens
    bad = parse(info, "land", {"id": 9, "reply_to": "ops/replies"})
    assert isinstance(bad, Refusal) and (bad.route.topic, bad.route.request_id) == (
        "ops/replies",
        9,
    )


def snapshot(c: MissionControl) -> tuple[object, ...]:
    return (c.paused, c.aborted, c.ended, dict(c.disabled), set(c.prior_ids), list(c._new_priors))


def apply_refused(c: MissionControl, action: object, reason: str) -> None:
    before = snapshot(c)
    with pytest.raises(CommandError, match=reason):
        c.apply(action, 5)  # type: ignore[arg-type]
    assert snapshot(c) == before, "a refused command must change nothing"


def test_control_pause_resume_abort(info: MissionInfo) -> None:
    c = MissionControl(info)
    apply_refused(c, Resume(), "not paused")
    c.apply(Pause(), 3)
    assert c.paused
    apply_refused(c, Pause(), "already paused")
    c.apply(Resume(), 4)
    assert not c.paused
    c.apply(Pause(), 5)
    c.apply(Abort(reason="done"), 5)
    assert c.aborted == Abort(reason="done") and not c.paused
    apply_refused(c, Resume(), "the mission has ended")
    apply_refused(c, Abort(), "the mission has ended")


def test_control_disable_and_priors(info: MissionInfo, paper: Scenario) -> None:
    with_prior = next(t.id for t in paper.targets if t.has_prior)
    new_id, found_id = [t.id for t in paper.targets if not t.has_prior][:2]
    c = MissionControl(info, found={found_id: 12})
    c.apply(DisableVehicle(sysid=13, uav=2), 7)
    assert c.take_disabled() == [2] and c.take_disabled() == [] and c.disabled == {2: 7}
    apply_refused(c, DisableVehicle(sysid=13, uav=2), "already disabled")
    c.vehicle_down(4, "link lost at step 6")
    apply_refused(c, DisableVehicle(sysid=15, uav=4), "already out: link lost at step 6")

    def prior(target_id: int) -> AddTargetPrior:
        return AddTargetPrior(target_id=target_id, lat_deg=0, lon_deg=0, position_km=(1.0, 2.0))

    c.apply(prior(new_id), 8)
    assert [p.target_id for p in c.take_priors()] == [new_id] and c.take_priors() == []
    apply_refused(c, prior(new_id), f"target {new_id} already has a prior")
    apply_refused(c, prior(with_prior), f"target {with_prior} already has a prior")
    apply_refused(c, prior(found_id), f"target {found_id} was already found at step 12")
    c.end()
    apply_refused(c, Pause(), "the mission has ended")


def test_control_refuses_what_the_driver_cannot_do(info: MissionInfo) -> None:
    c = MissionControl(info, unsupported={"disable_vehicle": "not in a replay"})
    apply_refused(c, DisableVehicle(sysid=11, uav=0), "disable_vehicle: not in a replay")
    c.apply(Pause(), 1)
    assert c.paused
