"""`gcs simulate --mqtt`: a finished in-process run published step by step.

The simulator (`gcs.sim.simulate`) runs a whole mission in one call with no
per-step hook, and it is fast, so the run is flown first and then replayed
through the same bridge interface `gcs serve` uses, one step every `step_s`
seconds, with operator commands applied at each step boundary. The summary
printed by `gcs simulate` is therefore identical with and without `--mqtt`.

Pause, resume and abort act on the replay. Adding a prior or disabling a
vehicle would change the run, which is already decided, so they are refused
with that reason (`gcs serve` disables vehicles: docs/mqtt.md).
"""

from __future__ import annotations

import asyncio
from dataclasses import dataclass

from gcs.mqtt.bridge import BridgeStats, MqttBridge
from gcs.mqtt.commands import Abort
from gcs.mqtt.control import MissionControl
from gcs.mqtt.info import MissionInfo, replay_mission_id
from gcs.mqtt.payloads import LinkStatus, MissionStatus
from gcs.mqtt.records import step_from_result
from gcs.mqtt.settings import MqttSettings
from gcs.result import RunResult

_CANNOT_CHANGE = "gcs simulate replays a finished in-process run, which this command cannot change"
REPLAY_UNSUPPORTED = {"add_target_prior": _CANNOT_CHANGE, "disable_vehicle": _CANNOT_CHANGE}
"""Commands the replay refuses, and why."""


@dataclass(frozen=True, kw_only=True)
class ReplayOutcome:
    """How a replay went."""

    last_step: int
    """Last step published."""
    aborted: Abort | None
    """The operator's abort, if any."""
    topics_prefix: str
    stats: BridgeStats
    """The bridge's counters after closing."""


def replay_info(result: RunResult, *, mission_id: int | None = None) -> MissionInfo:
    """The mission a replay publishes (a stable id from scenario, planner and seed)."""
    planner = result.planner
    if planner is None:
        raise ValueError("replay_info: a run of the environment's agents has no planner to publish")
    return MissionInfo(
        mission_id=(
            replay_mission_id(result.scenario, planner, result.seed)
            if mission_id is None
            else mission_id
        ),
        scenario=result.scenario,
        planner=planner,
        seed=result.seed,
    )


async def replay(
    result: RunResult, bridge: MqttBridge, control: MissionControl, *, step_s: float
) -> int:
    """Publish `result` step by step; return the last step published (earlier on abort)."""
    info = bridge.info
    failed: dict[int, list[int]] = {}
    for u, k in result.failures:
        failed.setdefault(k, []).append(u)
    bridge.publish_mission_status(MissionStatus.RUNNING, step=0)
    for u in range(info.uav_count):
        bridge.publish_link(info.sysid(u), LinkStatus.UP, step=0)
    for step in range(result.scenario.steps + 1):
        bridge.publish_step(step_from_result(result, step))
        for u in failed.get(step, []):
            bridge.publish_link(
                info.sysid(u), LinkStatus.FAILED, step=step, reason="scenario failure"
            )
            control.vehicle_down(u, f"failed at step {step}")
        await _boundary(bridge, control, step)
        if control.aborted is not None:
            bridge.publish_mission_status(
                MissionStatus.ABORTED, step=step, reason=control.aborted.reason or "operator abort"
            )
            return step
        await asyncio.sleep(step_s)
    control.end()
    bridge.publish_summary(result.summary())
    bridge.publish_mission_status(MissionStatus.FINISHED, step=result.scenario.steps)
    return result.scenario.steps


async def _boundary(bridge: MqttBridge, control: MissionControl, step: int) -> None:
    """Apply the waiting commands; while paused, wait for more (resume or abort)."""
    bridge.apply_commands(step, control.apply)
    if not control.paused:
        return
    bridge.publish_mission_status(MissionStatus.PAUSED, step=step, reason="operator pause")
    while control.paused:
        await bridge.wait_for_commands()
        bridge.apply_commands(step, control.apply)
    if control.aborted is None:
        bridge.publish_mission_status(MissionStatus.RUNNING, step=step)


async def replay_over_mqtt(
    result: RunResult,
    settings: MqttSettings,
    *,
    step_s: float,
    mission_id: int | None = None,
) -> ReplayOutcome:
    """Open a bridge, replay `result` through it, close it (flushing for a bounded time)."""
    info = replay_info(result, mission_id=mission_id)
    control = MissionControl(info, unsupported=REPLAY_UNSUPPORTED)
    async with MqttBridge(settings, info) as bridge:
        last = await replay(result, bridge, control, step_s=step_s)
    return ReplayOutcome(
        last_step=last,
        aborted=control.aborted,
        topics_prefix=bridge.topics.prefix,
        stats=bridge.stats(),
    )
