"""The broker is never on the mission's critical path: down, slow, restarted, killed, refusing."""

from __future__ import annotations

import asyncio
import time
from typing import Any

import pytest

from gcs.mqtt import MissionStatus, MqttBridge, MqttSettings
from gcs.mqtt.control import MissionControl
from gcs.mqtt.records import StepMetrics
from gcs.mqtt.replay import REPLAY_UNSUPPORTED, replay, replay_info
from gcs.sim import simulate
from protocol.states import Planner
from scenarios import load_scenario

pytestmark = [pytest.mark.mqtt, pytest.mark.integration]

FAST = {
    "reconnect_min_s": 0.05,
    "reconnect_max_s": 0.2,
    "connect_timeout_s": 2.0,
    "publish_timeout_s": 0.5,
    "flush_timeout_s": 3.0,
}


def metrics(step: int) -> StepMetrics:
    return StepMetrics(
        step=step,
        targets_found=0,
        targets_value=0.0,
        coverage_fraction=0.0,
        threat_violations=0,
        alive=10,
        threats_known=0,
        cs_activated_step=None,
    )


def test_a_broker_restarted_mid_mission_is_survived(broker: Any, recorder: Any, arun: Any) -> None:
    scenario = load_scenario("paper", steps=120)
    result = simulate(scenario, Planner.HL_APF, 0)
    reference = simulate(scenario, Planner.HL_APF, 0).summary()
    info = replay_info(result)
    settings = MqttSettings.from_url(broker.url, prefix="t/rs", **FAST)
    step_s = 0.02

    async def body() -> Any:
        async with MqttBridge(settings, info, rng_seed=1) as bridge:
            control = MissionControl(info, unsupported=REPLAY_UNSUPPORTED)
            t0 = time.monotonic()
            task = asyncio.create_task(replay(result, bridge, control, step_s=step_s))
            ended: list[float] = []
            task.add_done_callback(lambda _: ended.append(time.monotonic() - t0))
            async with recorder(broker.port, "t/rs/#") as before:
                await before.wait_for(
                    lambda m: m.topic == "t/rs/metrics" and m.json()["step"] >= 20
                )
                await asyncio.to_thread(broker.stop)
            await asyncio.sleep(0.1)
            first = bridge.stats()
            await asyncio.sleep(0.3)
            down = bridge.stats()
            await asyncio.to_thread(broker.start)  # a new broker: it has no retained message
            async with recorder(broker.port, "t/rs/#") as after:
                await after.wait_for(
                    lambda m: m.topic == "t/rs/status" and b"finished" in m.payload
                )
                last = await task
        async with recorder(broker.port, "t/rs/#") as late:
            await late.wait_for(lambda m: m.topic == "t/rs/vehicles/10/link")
            await late.wait_for(lambda m: m.topic == "t/rs/summary")
        return first, down, after, late, last, ended[0], bridge.stats()

    first, down, after, late, last, replay_s, stats = arun(body(), 40)
    assert not down.connected
    assert down.pending > first.pending > 0, "with the broker down the mission goes on, queueing"
    assert last == 120
    assert replay_s < 121 * step_s + 10.0, "the replay never waits for the broker"
    assert stats.connections >= 2 and stats.dropped == 0 and stats.pending == 0
    steps = [m["step"] for m in after.on("t/rs/metrics")]
    assert steps and steps[-1] == 120 and steps == list(range(steps[0], 121)), (
        "after the restart every later step arrives, in order"
    )
    # links were published once, at step 0, to the old broker: the new one has them
    # only because the bridge republished its retained state after reconnecting
    retained = {m.topic: m.json() for m in late.messages if m.retain}
    for sysid in range(1, 11):
        assert retained[f"t/rs/vehicles/{sysid}/link"]["status"] == "up"
    assert retained["t/rs/status"]["status"] == "finished"
    assert retained["t/rs/summary"]["summary"] == reference, "the mission's result is unchanged"


def test_the_queue_is_bounded_drops_are_counted_and_catch_up_follows(
    broker: Any, recorder: Any, tcp_proxy: Any, arun: Any
) -> None:
    """The bridge's only way to the broker is a proxy the test opens when it chooses."""
    info = replay_info(simulate(load_scenario("paper", steps=5), Planner.HL_APF, 0))

    async def body() -> Any:
        proxy = tcp_proxy(broker.port)
        settings = MqttSettings.from_url(proxy.url, prefix="t/q", queue_limit=20, **FAST)
        async with recorder(broker.port, "t/q/#") as rec:
            async with MqttBridge(settings, info) as bridge:
                t0 = time.perf_counter()
                for k in range(100):
                    bridge.publish_metrics(metrics(k))
                bridge.publish_mission_status(MissionStatus.RUNNING, step=99)
                spent = time.perf_counter() - t0
                stats = bridge.stats()
                await proxy.start()
                await rec.wait_for(lambda m: m.topic == "t/q/status" and b"running" in m.payload)
                await rec.wait_for(lambda m: m.topic == "t/q/metrics" and m.json()["step"] == 99)
                bridge.publish_mission_status(MissionStatus.FINISHED, step=99)
            await proxy.stop()
            return spent, stats, rec

    spent, stats, rec = arun(body(), 20)
    assert spent < 0.5, "publishing must not wait for a broker"
    assert stats.dropped == 80 and stats.pending == 21 and not stats.connected
    assert [m["step"] for m in rec.on("t/q/metrics")] == list(range(80, 100))
    (status,) = [m for m in rec.on("t/q/status") if m["status"] == "running"]
    assert status["mqtt_dropped_count"] == 80


def test_a_broker_that_stops_answering_never_stalls_the_mission(
    broker: Any, recorder: Any, tcp_proxy: Any, arun: Any
) -> None:
    info = replay_info(simulate(load_scenario("paper", steps=5), Planner.HL_APF, 0))

    async def body() -> Any:
        proxy = tcp_proxy(broker.port)
        await proxy.start()
        settings = MqttSettings.from_url(proxy.url, prefix="t/slow", **FAST)
        async with recorder(broker.port, "t/slow/#") as rec, MqttBridge(settings, info) as bridge:
            assert await bridge.wait_connected(5)
            bridge.publish_mission_status(MissionStatus.RUNNING, step=0)
            proxy.hold()  # connected, but nothing gets through any more
            worst = 0.0
            for k in range(200):  # a mission loop that yields to the bridge every step
                t = time.perf_counter()
                bridge.publish_metrics(metrics(k))
                worst = max(worst, time.perf_counter() - t)
                await asyncio.sleep(0.005)
            pending_while_stalled = bridge.stats().pending
            proxy.release()
            await rec.wait_for(
                lambda m: m.topic == "t/slow/metrics" and m.json()["step"] == 199, timeout_s=10
            )
            bridge.publish_mission_status(MissionStatus.FINISHED, step=199)
            stats = bridge.stats()
        await proxy.stop()
        return worst, pending_while_stalled, rec, stats

    worst, pending_while_stalled, rec, stats = arun(body(), 30)
    assert worst < 0.05 and pending_while_stalled > 100
    assert stats.connect_failures >= 1, "a PUBACK that never comes ends the session"
    got = sorted({m["step"] for m in rec.on("t/slow/metrics")})
    assert got == list(range(200)), "nothing is lost when the queue has room"


def test_credentials_are_passed_to_the_broker(auth_broker: Any, recorder: Any, arun: Any) -> None:
    info = replay_info(simulate(load_scenario("paper", steps=5), Planner.HL_APF, 0))
    good = MqttSettings.from_url(
        f"mqtt://gcs:s3cret@127.0.0.1:{auth_broker.port}", prefix="t/auth", **FAST
    )
    bad = MqttSettings.from_url(
        f"mqtt://127.0.0.1:{auth_broker.port}",
        username="gcs",
        password="wrong",
        prefix="t/auth-bad",
        **{**FAST, "flush_timeout_s": 0.5},
    )

    async def body() -> Any:
        async with recorder(auth_broker.port, "t/#", username="gcs", password="s3cret") as rec:
            async with MqttBridge(good, info) as bridge:
                assert await bridge.wait_connected(5)
                bridge.publish_mission_status(MissionStatus.FINISHED, step=5)
            await rec.wait_for(lambda m: m.topic == "t/auth/status" and b"finished" in m.payload)
            t0 = time.monotonic()
            async with MqttBridge(bad, info) as refused:
                assert not await refused.wait_connected(1.0)
                stats = refused.stats()
            closing = time.monotonic() - t0
            return stats, closing, rec

    stats, closing, rec = arun(body(), 20)
    assert stats.connections == 0 and stats.connect_failures >= 2
    assert closing < 3.0
    assert not [m for m in rec.messages if m.topic.startswith("t/auth-bad/")]


def test_tls_with_a_private_ca(tls_broker: Any, recorder: Any, arun: Any) -> None:
    info = replay_info(simulate(load_scenario("paper", steps=5), Planner.HL_APF, 0))
    url = f"mqtts://127.0.0.1:{tls_broker.tls_port}"
    trusted = MqttSettings.from_url(url, ca_path=tls_broker.ca, prefix="t/tls", **FAST)
    # without --mqtt-ca the system's CAs are used, and they did not sign this broker
    untrusted = MqttSettings.from_url(url, prefix="t/tls-no", **{**FAST, "flush_timeout_s": 0.5})

    async def body() -> Any:
        async with recorder(tls_broker.port, "t/#") as rec:
            async with MqttBridge(trusted, info) as bridge:
                assert await bridge.wait_connected(5)
                bridge.publish_mission_status(MissionStatus.FINISHED, step=5)
            await rec.wait_for(lambda m: m.topic == "t/tls/status" and b"finished" in m.payload)
            async with MqttBridge(untrusted, info) as refused:
                assert not await refused.wait_connected(1.0)
                stats = refused.stats()
            return stats, rec

    stats, rec = arun(body(), 20)
    assert stats.connections == 0 and stats.connect_failures >= 1
    assert not [m for m in rec.messages if m.topic.startswith("t/tls-no/")]
