"""The MAVLink mission protocol, ground-station side, sans I/O.

Charter: three state machines (two here, the vehicle's in
``protocol.mission_server``) for https://mavlink.io/en/services/mission.html,
integer variant only (MISSION_ITEM_INT, MISSION_REQUEST_INT; a legacy
MISSION_REQUEST is answered with MISSION_ITEM_INT too, as ArduPilot does).

- ``MissionUploader`` (ground station): MISSION_COUNT, then answers each
  MISSION_REQUEST_INT with its MISSION_ITEM_INT, until MISSION_ACK. On silence
  it resends its last message (``RetryPolicy``); on giving up it tells the
  vehicle with MISSION_ACK(OPERATION_CANCELLED).
- ``MissionDownloader`` (ground station): MISSION_REQUEST_LIST, MISSION_COUNT,
  then requests items one by one and acknowledges the last. On silence it
  re-requests.
- ``MissionServer`` (vehicle): answers uploads (requests items in order,
  re-requests on silence or on an out-of-order item, acknowledges, and re-acks
  a repeated last item when its ACK was lost) and downloads (stateless: every
  MISSION_REQUEST_LIST and MISSION_REQUEST_INT is answered as it comes, so the
  downloader's retries suffice).

ArduPilot's convention: in a MISSION-type plan item 0 is home. The server
stores what was uploaded at 0 but reports its own home there on download, and
with a home set an empty mission downloads as [home]. ``with_home`` builds an
upload with a home item first.

Drive them like the command machines: ``start(now_s)``, ``receive(msg,
now_s)``, ``poll(now_s)``; each returns actions (``Send`` and one of
``UploadDone``, ``DownloadDone``, ``MissionStored``).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from enum import Enum
from typing import Any

from protocol import checks, codec
from protocol.codec import MavlinkMessage
from protocol.mission_items import (
    MAV_MISSION_ACCEPTED,
    MAV_MISSION_INVALID,
    MAV_MISSION_OPERATION_CANCELLED,
    MissionItem,
    MissionType,
    home_item,
    numbered,
    waypoint,
    with_home,
)
from protocol.sansio import RetryPolicy, RetryTimer, Send, addressed_to

__all__ = [
    "DownloadDone",
    "MissionAction",
    "MissionDownloader",
    "MissionItem",
    "MissionStored",
    "MissionType",
    "MissionUploader",
    "TransferOutcome",
    "UploadDone",
    "home_item",
    "mission_ack",
    "mission_request",
    "numbered",
    "outcome_of_result",
    "waypoint",
    "with_home",
]


class TransferOutcome(Enum):
    """How a mission transfer ended."""

    ACCEPTED = "accepted"
    """The peer acknowledged MAV_MISSION_ACCEPTED (or we did, downloading)."""
    REJECTED = "rejected"
    """The peer acknowledged with an error; see ``result``."""
    CANCELLED = "cancelled"
    """The peer cancelled (MAV_MISSION_OPERATION_CANCELLED)."""
    TIMED_OUT = "timed_out"
    """No answer after the last attempt."""


@dataclass(frozen=True, slots=True)
class UploadDone:
    """Action: an upload finished."""

    outcome: TransferOutcome
    result: int | None
    """MAV_MISSION_RESULT from the vehicle's MISSION_ACK, None on timeout."""
    mission_type: int


@dataclass(frozen=True, slots=True)
class DownloadDone:
    """Action: a download finished; ``items`` is complete only when ACCEPTED."""

    outcome: TransferOutcome
    items: tuple[MissionItem, ...]
    result: int | None
    """MAV_MISSION_RESULT if the vehicle sent an error ACK."""
    mission_type: int


@dataclass(frozen=True, slots=True)
class MissionStored:
    """Action (vehicle side): a new plan was uploaded (or cleared) and is now current."""

    items: tuple[MissionItem, ...]
    mission_type: int
    source_system: int
    """Who uploaded it."""


MissionAction = Send | UploadDone | DownloadDone | MissionStored
"""What a mission state machine asks its driver to do."""


def _module() -> Any:
    return codec.mavlink_module()


def mission_ack(target_system: int, target_component: int, result: int, mission_type: int) -> Send:
    """A MISSION_ACK with ``result`` (MAV_MISSION_RESULT) to the given peer."""
    msg = codec.message(
        "mission_ack",
        target_system=target_system,
        target_component=target_component,
        type=result,
        mission_type=mission_type,
    )
    return Send(msg, target_system, target_component)


def mission_request(target_system: int, target_component: int, seq: int, mission_type: int) -> Send:
    """A MISSION_REQUEST_INT for item ``seq`` to the given peer."""
    msg = codec.message(
        "mission_request_int",
        target_system=target_system,
        target_component=target_component,
        seq=seq,
        mission_type=mission_type,
    )
    return Send(msg, target_system, target_component)


def outcome_of_result(result: int) -> TransferOutcome:
    """The transfer outcome a MISSION_ACK result means."""
    if result == MAV_MISSION_ACCEPTED:
        return TransferOutcome.ACCEPTED
    if result == MAV_MISSION_OPERATION_CANCELLED:
        return TransferOutcome.CANCELLED
    return TransferOutcome.REJECTED


class _Client:
    """What the two ground-station machines share: the peer, filtering, the timer."""

    def __init__(
        self,
        *,
        target_system: int,
        target_component: int,
        mission_type: int,
        policy: RetryPolicy | None,
        source_system: int | None,
        source_component: int | None,
    ) -> None:
        self.target_system = checks.check_range("target_system", target_system, 1, 255)
        self.target_component = checks.check_uint("target_component", target_component, 8)
        self.mission_type = int(mission_type)
        self._source_system = source_system
        self._source_component = source_component
        self._retry = RetryTimer(policy if policy is not None else RetryPolicy())
        self._started = False
        self.outcome: TransferOutcome | None = None
        """Set when done."""
        self.result: int | None = None
        """MAV_MISSION_RESULT of the ACK that ended the transfer, if any."""

    @property
    def done(self) -> bool:
        """Whether the transfer has finished."""
        return self.outcome is not None

    @property
    def deadline_s(self) -> float | None:
        """When ``poll`` next has something to do."""
        return None if self.done else self._retry.deadline_s

    @property
    def attempts(self) -> int:
        """Attempts of the message now awaiting an answer."""
        return self._retry.attempts

    def _begin(self) -> None:
        if self._started:
            raise RuntimeError("transfer already started")
        self._started = True

    def _from_peer(self, msg: MavlinkMessage) -> bool:
        if self.done or not self._started or msg.get_srcSystem() != self.target_system:
            return False
        if self.target_component and msg.get_srcComponent() != self.target_component:
            return False
        if getattr(msg, "mission_type", 0) != self.mission_type:
            return False
        return addressed_to(msg, self._source_system, self._source_component)

    def _cancel(self) -> Send:
        return mission_ack(
            self.target_system,
            self.target_component,
            MAV_MISSION_OPERATION_CANCELLED,
            self.mission_type,
        )


class MissionUploader(_Client):
    """Ground-station side of an upload of ``items`` (seq 0..n-1 in order) to one vehicle."""

    def __init__(
        self,
        *,
        target_system: int,
        items: Sequence[MissionItem],
        target_component: int = 1,
        mission_type: int = MissionType.MISSION,
        policy: RetryPolicy | None = None,
        source_system: int | None = None,
        source_component: int | None = None,
    ) -> None:
        super().__init__(
            target_system=target_system,
            target_component=target_component,
            mission_type=mission_type,
            policy=policy,
            source_system=source_system,
            source_component=source_component,
        )
        for i, item in enumerate(items):
            if item.seq != i:
                raise ValueError(f"items[{i}].seq: must be {i}, got {item.seq} (see numbered())")
        self.items = tuple(items)
        """The plan being uploaded."""
        self.requested: set[int] = set()
        """Sequence numbers the vehicle has asked for so far."""

    def start(self, now_s: float) -> list[MissionAction]:
        """Send MISSION_COUNT."""
        self._begin()
        msg = codec.message(
            "mission_count",
            target_system=self.target_system,
            target_component=self.target_component,
            count=len(self.items),
            mission_type=self.mission_type,
        )
        return [self._retry.send(Send(msg, self.target_system, self.target_component), now_s)]

    def receive(self, msg: MavlinkMessage, now_s: float) -> list[MissionAction]:
        """Answer item requests; finish on MISSION_ACK."""
        if not self._from_peer(msg):
            return []
        kind = msg.get_type()
        if kind in ("MISSION_REQUEST_INT", "MISSION_REQUEST"):
            seq = msg.seq
            if not 0 <= seq < len(self.items):
                return []
            self.requested.add(seq)
            item = self.items[seq].to_message(
                target_system=self.target_system,
                target_component=self.target_component,
                mission_type=self.mission_type,
            )
            return [self._retry.send(Send(item, self.target_system, self.target_component), now_s)]
        if kind == "MISSION_ACK":
            if msg.type == MAV_MISSION_ACCEPTED and not self._all_requested():
                # A late ACK of an earlier upload (e.g. a re-ack of its last item):
                # ours cannot be complete before the vehicle asked for every item.
                return []
            return [self._finish(outcome_of_result(msg.type), msg.type)]
        return []

    def _all_requested(self) -> bool:
        return not self.items or len(self.items) - 1 in self.requested

    def poll(self, now_s: float) -> list[MissionAction]:
        """Resend the last message on silence; give up after the last attempt."""
        if self.done or not self._retry.expired(now_s):
            return []
        if not self._retry.exhausted:
            return [self._retry.resend(now_s)]
        return [self._cancel(), self._finish(TransferOutcome.TIMED_OUT, None)]

    def _finish(self, outcome: TransferOutcome, result: int | None) -> UploadDone:
        self.outcome, self.result = outcome, result
        self._retry.stop()
        return UploadDone(outcome, result, self.mission_type)


class MissionDownloader(_Client):
    """Ground-station side of a download of a vehicle's plan."""

    def __init__(
        self,
        *,
        target_system: int,
        target_component: int = 1,
        mission_type: int = MissionType.MISSION,
        policy: RetryPolicy | None = None,
        source_system: int | None = None,
        source_component: int | None = None,
    ) -> None:
        super().__init__(
            target_system=target_system,
            target_component=target_component,
            mission_type=mission_type,
            policy=policy,
            source_system=source_system,
            source_component=source_component,
        )
        self.count: int | None = None
        """Number of items, once MISSION_COUNT arrived."""
        self._items: list[MissionItem] = []

    @property
    def items(self) -> tuple[MissionItem, ...]:
        """Items received so far, in order."""
        return tuple(self._items)

    def start(self, now_s: float) -> list[MissionAction]:
        """Send MISSION_REQUEST_LIST."""
        self._begin()
        msg = codec.message(
            "mission_request_list",
            target_system=self.target_system,
            target_component=self.target_component,
            mission_type=self.mission_type,
        )
        return [self._retry.send(Send(msg, self.target_system, self.target_component), now_s)]

    def receive(self, msg: MavlinkMessage, now_s: float) -> list[MissionAction]:
        """Take the count, then items in order; acknowledge the last."""
        if not self._from_peer(msg):
            return []
        kind = msg.get_type()
        if kind == "MISSION_COUNT" and self.count is None:
            self.count = msg.count
            return self._next(now_s)
        if kind == "MISSION_ITEM_INT" and self.count is not None:
            if msg.seq != len(self._items):
                return []  # a duplicate or stray; our timer re-requests what we miss
            try:
                self._items.append(MissionItem.from_message(msg))
            except ValueError:
                return [
                    mission_ack(
                        self.target_system,
                        self.target_component,
                        MAV_MISSION_INVALID,
                        self.mission_type,
                    ),
                    self._finish(TransferOutcome.REJECTED, MAV_MISSION_INVALID),
                ]
            return self._next(now_s)
        if kind == "MISSION_ACK" and msg.type != MAV_MISSION_ACCEPTED:
            # The vehicle refused (e.g. no such plan type). An ACCEPTED one is a
            # late ACK of an earlier upload and means nothing to a download.
            return [self._finish(outcome_of_result(msg.type), msg.type)]
        return []

    def poll(self, now_s: float) -> list[MissionAction]:
        """Re-request on silence; give up after the last attempt."""
        if self.done or not self._retry.expired(now_s):
            return []
        if not self._retry.exhausted:
            return [self._retry.resend(now_s)]
        return [self._cancel(), self._finish(TransferOutcome.TIMED_OUT, None)]

    def _next(self, now_s: float) -> list[MissionAction]:
        assert self.count is not None
        if len(self._items) >= self.count:
            ack = mission_ack(
                self.target_system, self.target_component, MAV_MISSION_ACCEPTED, self.mission_type
            )
            return [ack, self._finish(TransferOutcome.ACCEPTED, None)]
        request = mission_request(
            self.target_system, self.target_component, len(self._items), self.mission_type
        )
        return [self._retry.send(request, now_s)]

    def _finish(self, outcome: TransferOutcome, result: int | None) -> DownloadDone:
        self.outcome, self.result = outcome, result
        self._retry.stop()
        return DownloadDone(outcome, self.items, result, self.mission_type)
