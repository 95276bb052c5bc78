"""A live mission through a real mosquitto broker: everything published, commands answered."""

from __future__ import annotations

import asyncio
import json
from typing import Any

import pytest
from paho.mqtt.packettypes import PacketTypes
from paho.mqtt.properties import Properties

from gcs.mqtt import MissionControl, MissionInfo, MqttBridge, MqttSettings
from gcs.mqtt.replay import REPLAY_UNSUPPORTED, replay, replay_info
from gcs.result import RunResult
from gcs.sim import simulate
from protocol.states import Planner
from scenarios import load_scenario

pytestmark = [pytest.mark.mqtt, pytest.mark.integration]

FAST = {"reconnect_min_s": 0.05, "reconnect_max_s": 0.2, "flush_timeout_s": 5.0}
CONTROL = {"control": True, "username": "gcs"}
"""Commands need --mqtt-control and credentials (the test broker takes any user name)."""


def one_run(steps: int) -> RunResult:
    return simulate(load_scenario("paper", steps=steps), Planner.HL_APF, 0)


def state(c: MissionControl) -> tuple[object, ...]:
    return (c.paused, c.aborted, dict(c.disabled), set(c.prior_ids))


def test_commands_are_applied_at_step_boundaries_and_bad_ones_change_nothing(
    broker: Any, recorder: Any, arun: Any
) -> None:
    """A ground station's loop (as gcs serve runs it) with every command the bridge takes."""
    info = MissionInfo(
        mission_id=5, scenario=load_scenario("paper", steps=40), planner=Planner.HL_APF, seed=0
    )
    control = MissionControl(info)
    prior_lat, prior_lon = info.geo.km_to_latlon(30.2, 40.7)
    new_target = next(t.id for t in info.scenario.targets if not t.has_prior)
    settings = MqttSettings.from_url(broker.url, prefix="t/cmd", **FAST, **CONTROL)

    async def body() -> dict[str, dict[str, Any]]:
        async with recorder(broker.port, "t/cmd/#") as rec, MqttBridge(settings, info) as bridge:
            assert await bridge.wait_connected(5)
            step = 0
            replies: dict[str, dict[str, Any]] = {}

            async def send(key: str, name: str, payload: bytes) -> dict[str, Any]:
                """Publish a command, wait for its reply (matched by id; null if unreadable)."""
                await rec.client.publish(f"t/cmd/cmd/{name}", payload, qos=1)
                reply_id = None if payload.startswith(b"!") else key
                reply = await rec.wait_for(
                    lambda m: m.topic == f"t/cmd/cmd/{name}/reply" and m.json()["id"] == reply_id
                )
                replies[key] = reply.json()
                return replies[key]

            async def ground_station() -> None:
                nonlocal step
                while True:
                    bridge.apply_commands(step, control.apply)
                    step += 1
                    await asyncio.sleep(0.01)

            gs = asyncio.create_task(ground_station())
            plan: list[tuple[str, str, dict[str, Any] | bytes]] = [
                ("p1", "pause", {}),
                ("p2", "pause", {}),
                ("r1", "resume", {}),
                ("r2", "resume", {}),
                (
                    "a1",
                    "add_target_prior",
                    {"target_id": new_target, "lat_deg": prior_lat, "lon_deg": prior_lon},
                ),
                (
                    "a2",
                    "add_target_prior",
                    {"target_id": new_target, "lat_deg": prior_lat, "lon_deg": prior_lon},
                ),
                ("a3", "add_target_prior", {"target_id": 99, "lat_deg": 0.0, "lon_deg": 0.0}),
                ("d1", "disable_vehicle", {"sysid": 3, "reason": "motor"}),
                ("d2", "disable_vehicle", {"sysid": 3}),
                ("d3", "disable_vehicle", {"sysid": 42}),
                ("x1", "land", {}),
                ("x2", "abort", {"reason": "x", "extra": 1}),
                ("x3", "pause", b'!{"id": "x3"}'),
                ("x4", "abort", {"reason": "weather"}),
                ("x5", "resume", {}),
            ]
            for key, name, fields in plan:
                payload = (
                    fields
                    if isinstance(fields, bytes)
                    else json.dumps({"id": key, **fields}).encode()
                )
                before = state(control)
                reply = await send(key, name, payload)
                if reply["result"] == "error":
                    assert state(control) == before, f"{key}: a refused command changed the mission"
            gs.cancel()
            await asyncio.gather(gs, return_exceptions=True)
            return replies

    replies = arun(body(), 30)
    ok = {k for k, r in replies.items() if r["result"] == "ok"}
    assert ok == {"p1", "r1", "a1", "d1", "x4"}
    reasons = {k: r["reason"] for k, r in replies.items() if k not in ok}
    assert reasons["p2"] == "already paused"
    assert reasons["r2"] == "not paused"
    assert reasons["a2"] == f"target {new_target} already has a prior"
    assert "outside the search area" in reasons["a3"]
    assert reasons["d2"] == "vehicle 3 is already disabled"
    assert "42 is not in the fleet" in reasons["d3"]
    assert "unknown command 'land'" in reasons["x1"]
    assert "extra: unknown field" in reasons["x2"]
    assert "not JSON" in reasons["x3"]
    assert reasons["x5"] == "the mission has ended"
    assert all(r["applied_at_step"] is not None for k, r in replies.items() if k in ok)
    assert replies["p1"]["applied_at_step"] < replies["r1"]["applied_at_step"]
    # what the ground station now acts on
    assert control.aborted is not None and control.aborted.reason == "weather"
    assert list(control.disabled) == [2] and control.take_disabled() == [2]
    (prior,) = control.take_priors()
    assert prior.target_id == new_target
    assert prior.position_km == pytest.approx((30.2, 40.7), abs=1e-6)


def test_mqtt5_response_topic_and_correlation_data(broker: Any, recorder: Any, arun: Any) -> None:
    info = replay_info(one_run(5))
    settings = MqttSettings.from_url(broker.url, prefix="t/v5", **FAST, **CONTROL)

    async def body() -> Any:
        async with recorder(broker.port, "ops/#") as rec, MqttBridge(settings, info) as bridge:
            assert await bridge.wait_connected(5)
            props = Properties(PacketTypes.PUBLISH)
            props.ResponseTopic = "ops/answers/7"
            props.CorrelationData = b"\x00req-7"
            await rec.client.publish("t/v5/cmd/pause", b"{}", qos=1, properties=props)
            assert await bridge.wait_for_commands(5)
            bridge.apply_commands(3, MissionControl(info).apply)
            return await rec.wait_for(lambda m: m.topic == "ops/answers/7")

    reply = arun(body(), 20)
    assert reply.correlation_data == b"\x00req-7"
    assert reply.json()["result"] == "ok" and reply.json()["applied_at_step"] == 3


def test_the_replay_pauses_resumes_and_aborts(broker: Any, recorder: Any, arun: Any) -> None:
    result = one_run(200)
    info = replay_info(result, mission_id=77)
    settings = MqttSettings.from_url(broker.url, prefix="t/rp", **FAST, **CONTROL)

    async def body() -> tuple[int, Any, dict[str, Any]]:
        async with recorder(broker.port, "t/rp/#") as rec:
            control = MissionControl(info, unsupported=REPLAY_UNSUPPORTED)
            async with MqttBridge(settings, info) as bridge:
                task = asyncio.create_task(replay(result, bridge, control, step_s=0.01))
                replies: dict[str, Any] = {}

                async def send(name: str, body: dict[str, Any]) -> Any:
                    await rec.client.publish(f"t/rp/cmd/{name}", json.dumps(body), qos=1)
                    m = await rec.wait_for(
                        lambda m: (
                            m.topic == f"t/rp/cmd/{name}/reply" and m.json()["id"] == body["id"]
                        )
                    )
                    replies[body["id"]] = m.json()
                    return m.json()

                await rec.wait_for(lambda m: m.topic == "t/rp/metrics" and m.json()["step"] >= 5)
                paused = await send("pause", {"id": "p"})
                at = paused["applied_at_step"]
                status = await rec.wait_for(
                    lambda m: m.topic == "t/rp/status" and m.json()["status"] == "paused"
                )
                assert status.json()["step"] == at
                await asyncio.sleep(0.3)  # 30 steps' worth: none may come while paused
                assert max(m["step"] for m in rec.on("t/rp/metrics")) == at
                for name, fields in (
                    ("add_target_prior", {"target_id": 1, "lat_deg": -35.3, "lon_deg": 149.2}),
                    ("disable_vehicle", {"sysid": 1}),
                ):
                    refused = await send(name, {"id": name, **fields})
                    assert refused["result"] == "error"
                    assert "replays a finished in-process run" in refused["reason"]
                assert (await send("resume", {"id": "r"}))["result"] == "ok"
                await rec.wait_for(
                    lambda m: m.topic == "t/rp/metrics" and m.json()["step"] > at + 5
                )
                aborted = await send("abort", {"id": "a", "reason": "enough"})
                last = await asyncio.wait_for(task, 5)
            status = rec.on("t/rp/status")[-1]
            await asyncio.sleep(0.1)
            return last, aborted, status, rec

    last, aborted, status, rec = arun(body(), 30)
    assert aborted["result"] == "ok" and last == aborted["applied_at_step"] < 200
    assert status["status"] == "aborted" and status["reason"] == "enough" and status["step"] == last
    assert max(m["step"] for m in rec.on("t/rp/metrics")) == last
    assert rec.on("t/rp/summary") == [], "an aborted replay has no summary of the full run"


@pytest.mark.fuzz
def test_without_mqtt_control_the_bridge_takes_no_commands(
    broker: Any, recorder: Any, arun: Any
) -> None:
    info = replay_info(one_run(5))
    settings = MqttSettings.from_url(broker.url, prefix="t/ro", **FAST)  # read-only

    async def body() -> tuple[bool, list[str], Any]:
        async with recorder(broker.port, "t/ro/#") as rec, MqttBridge(settings, info) as bridge:
            assert await bridge.wait_connected(5)
            await rec.client.publish("t/ro/cmd/abort", b'{"id": "a"}', qos=1)
            waiting = await bridge.wait_for_commands(1.0)
            await asyncio.sleep(0.2)
            return waiting, [m.topic for m in rec.messages], bridge.stats()

    waiting, topics, stats = arun(body(), 20)
    assert not waiting and "t/ro/cmd/abort/reply" not in topics
    assert (stats.commands_applied, stats.commands_refused, stats.commands_ignored) == (0, 0, 0)


@pytest.mark.fuzz
def test_a_retained_command_delivered_live_is_ignored(
    broker: Any, recorder: Any, arun: Any
) -> None:
    info = replay_info(one_run(5))
    settings = MqttSettings.from_url(broker.url, prefix="t/rt", **FAST, **CONTROL)

    async def body() -> tuple[bool, Any, Any]:
        async with recorder(broker.port, "t/rt/cmd/#") as rec, MqttBridge(settings, info) as bridge:
            assert await bridge.wait_connected(5)
            await rec.client.publish("t/rt/cmd/abort", b'{"id": "r"}', qos=1, retain=True)
            await rec.client.publish("t/rt/cmd/abort", b"", qos=1, retain=True)  # cleared
            await rec.client.publish("t/rt/cmd/pause", b'{"id": "live"}', qos=1)
            assert await bridge.wait_for_commands(5)
            await asyncio.sleep(0.3)  # the retained ones came first, if at all
            (pause,) = bridge.take_commands()
            return waiting_replies(rec), pause, bridge.stats()

    replies, pause, stats = arun(body(), 20)
    assert pause.route.request_id == "live"
    assert replies == [] and stats.commands_ignored == 2


def waiting_replies(rec: Any) -> list[Any]:
    return [m for m in rec.messages if m.topic.endswith("/reply")]


@pytest.mark.fuzz
def test_a_flood_of_commands_gets_a_reply_for_every_one(
    broker: Any, recorder: Any, arun: Any
) -> None:
    info = replay_info(one_run(5))
    settings = MqttSettings.from_url(
        broker.url, prefix="t/fl", command_limit=8, **{**FAST, "flush_timeout_s": 20.0}, **CONTROL
    )
    n = 3000

    async def body() -> tuple[dict[Any, str], Any]:
        async with recorder(broker.port, "t/fl/cmd/+/reply") as rec:
            async with MqttBridge(settings, info) as bridge:
                assert await bridge.wait_connected(5)
                for i in range(n):
                    await rec.client.publish("t/fl/cmd/pause", json.dumps({"id": i}), qos=0)
                await rec.wait_for(lambda m: len(rec.messages) >= n - 8, timeout_s=30)
                bridge.apply_commands(0, MissionControl(info).apply)
                await rec.wait_for(lambda m: len(rec.messages) >= n, timeout_s=30)
                stats = bridge.stats()
            by_id = {}
            for m in rec.messages:
                reply = m.json()
                by_id[reply["id"]] = reply["reason"] or reply["result"]
            return by_id, stats

    by_id, stats = arun(body(), 60)
    assert sorted(by_id) == list(range(n))  # every command answered, exactly once
    answers = set(by_id.values())
    assert "ok" in answers and any(a.startswith("busy") for a in answers)
    assert stats.commands_applied + stats.commands_refused == n
