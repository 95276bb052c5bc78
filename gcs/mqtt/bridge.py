"""The MQTT bridge: the live mission on a broker, operator commands back from it.

    async with MqttBridge(settings, info) as bridge:
        bridge.publish_mission_status(MissionStatus.RUNNING, step=0)
        for step in ...:
            bridge.publish_step(step_from_log(log, step, reports))   # never blocks
            bridge.apply_commands(step, control.apply)              # at the boundary

The broker is never on the mission's critical path. Every `publish_*` is a
plain function that encodes and queues (`Outbox`) and returns; one background
task, `mqtt-connection`, owns the connection: connect, subscribe to the
commands, republish the retained state, then run `mqtt-publish` (drain the
outbox) and `mqtt-commands` (read and check commands) in a TaskGroup until
the connection fails, and reconnect after a capped, jittered back-off. Its
failures are caught and logged there; they never reach the caller.

That task is created with `asyncio.create_task` rather than in a TaskGroup
around the caller, because a TaskGroup cancels its parent when a child
fails, and the parent is the mission.

Commands are taken only with `MqttSettings.control` (`--mqtt-control`);
without it the bridge subscribes to nothing. Every command gets exactly one
reply, also when there is no room for it: more than `command_limit` waiting
for a boundary, or more than the client's incoming queue holds, are answered
"busy" instead of being dropped in silence. Retained and empty messages on a
command topic are not commands and get none (`gcs.mqtt.commands.Ignored`); over
MQTT 5 the subscription asks the broker to keep the retain flag of live
messages (retain-as-published) and not to send stored ones, so that a
retained command is recognised whenever it arrives.

Call everything from the event loop's thread.
"""

from __future__ import annotations

import asyncio
import logging
import random
import secrets
import socket
from collections import deque
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from types import TracebackType
from typing import Self

import aiomqtt
from paho.mqtt.packettypes import PacketTypes
from paho.mqtt.properties import Properties
from paho.mqtt.subscribeoptions import SubscribeOptions

from gcs.cs import Assignment
from gcs.mqtt import payloads
from gcs.mqtt.backoff import Backoff
from gcs.mqtt.commands import Action, Command, Ignored, Refusal, ReplyRoute, parse_command
from gcs.mqtt.errors import CommandError
from gcs.mqtt.info import MissionInfo
from gcs.mqtt.outbox import Outbox, Outgoing
from gcs.mqtt.payloads import LinkStatus, MissionStatus
from gcs.mqtt.records import MissionStep, StepMetrics, VehicleSample
from gcs.mqtt.settings import MqttSettings
from gcs.mqtt.topics import Topics, default_prefix
from gcs.result import Detection

_log = logging.getLogger("gcs.mqtt")

QOS_STATE = 0
"""Vehicle states: one per vehicle per step, the next one supersedes a lost one."""
QOS_EVENT = 1
"""Metrics, detections, assignments, replies, retained state: each one matters."""

ApplyCommand = Callable[[Action, int], None]
"""Applies one action at the boundary after a step; raises CommandError to refuse it."""


@dataclass(frozen=True, kw_only=True)
class BridgeStats:
    """Counters of one bridge (a snapshot)."""

    connected: bool
    connections: int
    """Successful connections (1 + reconnects)."""
    connect_failures: int
    """Connection attempts that failed or sessions that broke."""
    published: int
    """Messages the broker took."""
    dropped: int
    """Messages dropped: the queue was full, or a payload could not be encoded."""
    pending: int
    """Messages still queued (at close: never delivered)."""
    commands_applied: int
    commands_refused: int
    commands_ignored: int = 0
    """Retained or empty messages on a command topic (not commands: no reply)."""


class MqttBridge:
    """Publishes one mission and collects its operator commands (an async context manager)."""

    def __init__(
        self,
        settings: MqttSettings,
        info: MissionInfo,
        *,
        rng_seed: int | None = None,
    ) -> None:
        """`rng_seed` seeds the back-off jitter (tests); None draws it from the OS."""
        self.settings = settings
        self.info = info
        self.topics = Topics(settings.prefix or default_prefix(info.mission_id))
        self.client_id = settings.client_id or f"gcs-{info.mission_id}-{secrets.token_hex(3)}"
        self._outbox = Outbox(limit=settings.queue_limit)
        self._backoff = Backoff(
            min_s=settings.reconnect_min_s,
            max_s=settings.reconnect_max_s,
            rng=random.Random(rng_seed),
        )
        self._wake = asyncio.Event()
        self._is_connected = asyncio.Event()
        self._commands: deque[Command] = deque()
        self._commands_ready = asyncio.Event()
        self._task: asyncio.Task[None] | None = None
        self._closing = False
        self._status: MissionStatus | None = None
        self._status_step: int | None = None
        self._unencodable = 0
        self._connections = 0
        self._connect_failures = 0
        self._applied = 0
        self._refused = 0
        self._ignored = 0

    # --- lifecycle -------------------------------------------------------------------

    async def __aenter__(self) -> Self:
        """Start connecting in the background and return at once (the broker may be down)."""
        if self._task is not None:
            raise RuntimeError("MqttBridge: already entered")
        self.publish_mission_status(MissionStatus.STARTING)
        self._task = asyncio.create_task(self._run(), name="mqtt-connection")
        return self

    async def __aexit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        """Flush for at most `flush_timeout_s`, mark the mission offline if it did not end."""
        if self._status not in payloads.TERMINAL_STATUSES:
            why = f" ({exc_type.__name__})" if exc_type is not None else ""
            self.publish_mission_status(
                MissionStatus.OFFLINE,
                step=self._status_step,
                reason=f"the ground station stopped before the mission ended{why}",
            )
        while self._commands:
            self._answer(
                self._commands.popleft().route,
                error="the mission ended before the command was applied",
                step=None,
            )
        self._closing = True
        self._wake.set()
        task = self._task
        if task is None:
            return
        try:
            await asyncio.wait_for(asyncio.shield(task), timeout=self.settings.flush_timeout_s)
        except TimeoutError:
            task.cancel()
            await asyncio.gather(task, return_exceptions=True)
            _log.warning(
                "mqtt: %d message(s) not delivered to %s within %.1f s",
                len(self._outbox),
                self.settings.url,
                self.settings.flush_timeout_s,
            )

    @property
    def connected(self) -> bool:
        """Whether a session is up now: connected and subscribed to the commands."""
        return self._is_connected.is_set()

    async def wait_connected(self, timeout_s: float) -> bool:
        """Wait at most `timeout_s` for a session; True if one is up."""
        try:
            await asyncio.wait_for(self._is_connected.wait(), timeout_s)
        except TimeoutError:
            return False
        return True

    def stats(self) -> BridgeStats:
        """The counters now."""
        return BridgeStats(
            connected=self.connected,
            connections=self._connections,
            connect_failures=self._connect_failures,
            published=self._outbox.published,
            dropped=self._outbox.dropped + self._unencodable,
            pending=len(self._outbox),
            commands_applied=self._applied,
            commands_refused=self._refused,
            commands_ignored=self._ignored,
        )

    # --- publishing: encode, queue, return -------------------------------------------

    def publish_step(self, step: MissionStep) -> None:
        """Every vehicle's state, the metrics, and the step's detections and assignments."""
        for v in step.vehicles:
            self.publish_vehicle_state(step.step, v)
        self.publish_metrics(step.metrics)
        for d in step.detections:
            self.publish_detection(d)
        for a in step.assignments:
            self.publish_assignment(a)

    def publish_vehicle_state(self, step: int, vehicle: VehicleSample) -> None:
        """`vehicles/<sysid>/state` (QoS 0)."""
        self._put(
            self.topics.vehicle_state(self.info.sysid(vehicle.uav)),
            lambda: payloads.vehicle_state(self.info, step, vehicle),
            qos=QOS_STATE,
        )

    def publish_metrics(self, metrics: StepMetrics) -> None:
        """`metrics` (QoS 1)."""
        self._put(self.topics.metrics, lambda: payloads.metrics(self.info, metrics), qos=QOS_EVENT)

    def publish_detection(self, detection: Detection) -> None:
        """`detections` (QoS 1)."""
        self._put(
            self.topics.detections,
            lambda: payloads.detection(self.info, detection),
            qos=QOS_EVENT,
        )

    def publish_assignment(self, assignment: Assignment) -> None:
        """`assignments` (QoS 1)."""
        self._put(
            self.topics.assignments,
            lambda: payloads.assignment(self.info, assignment),
            qos=QOS_EVENT,
        )

    def publish_link(
        self, sysid: int, status: LinkStatus, *, step: int | None = None, reason: str = ""
    ) -> None:
        """`vehicles/<sysid>/link` (retained, QoS 1): publish on every change."""
        self._put(
            self.topics.link(sysid),
            lambda: payloads.link(self.info, sysid, status, step=step, reason=reason),
            qos=QOS_EVENT,
            retain=True,
        )

    def publish_mission_status(
        self, status: MissionStatus, *, step: int | None = None, reason: str = ""
    ) -> None:
        """`status` (retained, QoS 1): publish on every change of the mission's state."""
        self._status = status
        self._status_step = step if step is not None else self._status_step
        dropped = self._outbox.dropped + self._unencodable
        self._put(
            self.topics.status,
            lambda: payloads.mission_status(
                self.info, status, step=step, reason=reason, dropped_count=dropped
            ),
            qos=QOS_EVENT,
            retain=True,
        )

    def publish_summary(self, run_summary: Mapping[str, object]) -> None:
        """`summary` (retained, QoS 1): `RunResult.summary()` once the mission ends."""
        self._put(
            self.topics.summary,
            lambda: payloads.summary(self.info, run_summary),
            qos=QOS_EVENT,
            retain=True,
        )

    def _put(
        self,
        topic: str,
        build: Callable[[], payloads.Json],
        *,
        qos: int,
        retain: bool = False,
        correlation_data: bytes | None = None,
    ) -> None:
        # A payload bug must not stop the mission: count it as a drop and say so.
        try:
            data = payloads.encode(build())
        except (TypeError, ValueError):
            self._unencodable += 1
            _log.exception("mqtt: cannot encode a payload for %s; dropped", topic)
            return
        self._outbox.put(topic, data, qos=qos, retain=retain, correlation_data=correlation_data)
        self._wake.set()

    # --- commands --------------------------------------------------------------------

    def take_commands(self) -> list[Command]:
        """Commands received and well-formed, oldest first; each must get a `reply`."""
        out = list(self._commands)
        self._commands.clear()
        return out

    def reply(self, command: Command, *, error: str | None, step: int | None) -> None:
        """Answer a taken command: `error=None` is ok (applied at `step`), else why not."""
        self._answer(command.route, error=error, step=step)

    def apply_commands(self, step: int, apply: ApplyCommand) -> list[Command]:
        """Apply the waiting commands at the boundary after `step`, answer each; return the applied.

        `apply(action, step)` raises CommandError to refuse one (and must then
        have changed nothing). Any other exception is answered as an internal
        error and propagates; the commands after it stay queued.
        """
        applied = []
        while self._commands:
            command = self._commands.popleft()
            try:
                apply(command.action, step)
            except CommandError as exc:
                self._answer(command.route, error=exc.reason, step=step)
            except Exception:
                self._answer(command.route, error="internal error of the ground station", step=step)
                raise
            else:
                self._answer(command.route, error=None, step=step)
                applied.append(command)
        return applied

    async def wait_for_commands(self, timeout_s: float | None = None) -> bool:
        """Wait (e.g. while paused) until a command is waiting; False after `timeout_s`."""
        if self._commands:
            return True
        self._commands_ready.clear()
        try:
            await asyncio.wait_for(self._commands_ready.wait(), timeout_s)
        except TimeoutError:
            return False
        return True

    def _answer(self, route: ReplyRoute, *, error: str | None, step: int | None) -> None:
        if error is None:
            self._applied += 1
        else:
            self._refused += 1
        self._put(
            route.topic,
            lambda: payloads.command_reply(
                self.info,
                command=route.command,
                request_id=route.request_id,
                error=error,
                step=step,
            ),
            qos=QOS_EVENT,
            correlation_data=route.correlation_data,
        )

    def _parse(self, message: aiomqtt.Message) -> Command | Refusal | Ignored | None:
        name = self.topics.command_name(message.topic.value)
        if name is None or not self.settings.control:
            return None
        props = message.properties
        response_topic = getattr(props, "ResponseTopic", None) if props is not None else None
        correlation = getattr(props, "CorrelationData", None) if props is not None else None
        raw = message.payload
        payload = raw if isinstance(raw, bytes) else str(raw if raw is not None else "").encode()
        return parse_command(
            self.info,
            self.topics,
            name,
            payload,
            retained=message.retain,
            response_topic=response_topic if isinstance(response_topic, str) else None,
            correlation_data=bytes(correlation) if correlation is not None else None,
        )

    def _on_overflow(self, message: aiomqtt.Message) -> None:
        """The client's incoming queue is full: answer the command instead of dropping it."""
        parsed = self._parse(message)
        if isinstance(parsed, Ignored):
            self._ignored += 1
        elif parsed is not None:
            self._answer(
                parsed.route, error="busy: the command queue is full; send it again", step=None
            )

    def _on_message(self, message: aiomqtt.Message) -> None:
        parsed = self._parse(message)
        if parsed is None:
            return
        if isinstance(parsed, Ignored):
            self._ignored += 1
            _log.debug("mqtt: ignored a message on %s: %s", message.topic.value, parsed.why)
        elif not isinstance(parsed, Command):
            self._answer(parsed.route, error=parsed.reason, step=None)
        elif len(self._commands) >= self.settings.command_limit:
            self._answer(
                parsed.route,
                error=f"busy: {len(self._commands)} commands are waiting for the next step",
                step=None,
            )
        else:
            self._commands.append(parsed)
            self._commands_ready.set()

    # --- the connection task ---------------------------------------------------------

    def _client(self) -> aiomqtt.Client:
        s = self.settings
        v5 = s.protocol_v5
        return aiomqtt.Client(
            s.host,
            s.port,
            username=s.username,
            password=s.password,
            identifier=self.client_id,
            protocol=aiomqtt.ProtocolVersion.V5 if v5 else aiomqtt.ProtocolVersion.V311,
            will=aiomqtt.Will(
                topic=self.topics.status,
                payload=payloads.encode(payloads.last_will(self.info)),
                qos=QOS_EVENT,
                retain=True,
            ),
            clean_session=None if v5 else True,
            timeout=s.connect_timeout_s,
            keepalive=s.keepalive_s,
            tls_params=s.tls_parameters(),
            max_queued_incoming_messages=4 * s.command_limit,
            queue_type=_answering_queue(self._on_overflow),
            # small messages one after another: without this, Nagle's algorithm and
            # the broker's delayed ACK cost up to 40 ms per message
            socket_options=((socket.IPPROTO_TCP, socket.TCP_NODELAY, 1),),
        )

    async def _run(self) -> None:
        while not (self._closing and not self._outbox):
            was_connected = False
            try:
                async with self._client() as client:
                    was_connected = True
                    self._connections += 1
                    self._backoff.reset()
                    await self._session(client)
                return
            except Exception as exc:  # the broker's failures end here, never in the mission
                self._connect_failures += 1
                level = (
                    logging.WARNING
                    if was_connected or self._backoff.attempt == 0
                    else logging.DEBUG
                )
                _log.log(level, "mqtt: %s: %s; reconnecting", self.settings.url, _describe(exc))
            finally:
                self._is_connected.clear()
            await asyncio.sleep(self._backoff.next_delay_s())

    async def _session(self, client: aiomqtt.Client) -> None:
        if self.settings.control and self.settings.protocol_v5:
            # retain-as-published: a live retained command keeps its flag and is ignored;
            # retain handling 2: stored retained commands are not sent at all
            options = SubscribeOptions(qos=QOS_EVENT, retainAsPublished=True, retainHandling=2)
            await client.subscribe(
                self.topics.commands_filter,
                options=options,
                timeout=self.settings.publish_timeout_s,
            )
        elif self.settings.control:
            await client.subscribe(
                self.topics.commands_filter,
                qos=QOS_EVENT,
                timeout=self.settings.publish_timeout_s,
            )
        self._outbox.republish_retained()
        self._is_connected.set()
        _log.info("mqtt: connected to %s", self.settings.url)
        async with asyncio.TaskGroup() as tg:
            listener = tg.create_task(self._listen(client), name="mqtt-commands")
            publisher = tg.create_task(self._publish(client), name="mqtt-publish")
            publisher.add_done_callback(lambda _: listener.cancel())

    async def _listen(self, client: aiomqtt.Client) -> None:
        async for message in client.messages:
            self._on_message(message)

    async def _publish(self, client: aiomqtt.Client) -> None:
        while True:
            item = self._outbox.take()
            if item is None:
                if self._closing:
                    return
                self._wake.clear()
                await self._wake.wait()
                continue
            try:
                await client.publish(
                    item.topic,
                    item.payload,
                    qos=item.qos,
                    retain=item.retain,
                    properties=self._properties(item),
                    timeout=self.settings.publish_timeout_s,
                )
            except BaseException:
                self._outbox.give_back(item)
                raise
            self._outbox.done(item)

    def _properties(self, item: Outgoing) -> Properties | None:
        if item.correlation_data is None or not self.settings.protocol_v5:
            return None
        props = Properties(PacketTypes.PUBLISH)
        props.CorrelationData = item.correlation_data
        return props


def _answering_queue(
    on_overflow: Callable[[aiomqtt.Message], None],
) -> type[asyncio.Queue[aiomqtt.Message]]:
    """aiomqtt's incoming queue, but one that hands a message it has no room for to
    `on_overflow` (which answers it) instead of discarding it with a log line."""

    class AnsweringQueue(asyncio.Queue[aiomqtt.Message]):
        def put_nowait(self, item: aiomqtt.Message) -> None:
            if self.full():
                on_overflow(item)
                return
            super().put_nowait(item)

    return AnsweringQueue


def _describe(exc: BaseException) -> str:
    """One line for a failure that may be an ExceptionGroup from the session's TaskGroup."""
    while isinstance(exc, BaseExceptionGroup) and exc.exceptions:
        exc = exc.exceptions[0]
    return f"{type(exc).__name__}: {exc}" if str(exc) else type(exc).__name__
