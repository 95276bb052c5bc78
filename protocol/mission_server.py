"""The MAVLink mission protocol, vehicle side, sans I/O.

Charter: ``MissionServer`` holds a vehicle's plans (one per MAV_MISSION_TYPE)
and answers the ground station, as ArduPilot does:

- upload: on MISSION_COUNT it requests items in order with
  MISSION_REQUEST_INT, re-requests on silence or on an out-of-order item,
  stores the plan only when complete, and acknowledges; if the ACK is lost and
  the uploader repeats the last item, it acknowledges again. One upload at a
  time: another ground station meanwhile is DENIED. A silent uploader is
  cancelled with MISSION_ACK(OPERATION_CANCELLED) after the last attempt.
- download: stateless; each MISSION_REQUEST_LIST gets MISSION_COUNT, each
  MISSION_REQUEST_INT its MISSION_ITEM_INT and each legacy MISSION_REQUEST its
  float MISSION_ITEM, so the downloader's retries suffice. An upload takes
  either kind of item.
- home: item 0 of the MISSION plan is reported as the vehicle's home when one
  is set; with a home an empty mission downloads as [home].
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

from protocol import checks, codec
from protocol.codec import MavlinkMessage
from protocol.mission import MissionAction, MissionStored, mission_ack, mission_request
from protocol.mission_items import (
    MAV_MISSION_ACCEPTED,
    MAV_MISSION_DENIED,
    MAV_MISSION_INVALID,
    MAV_MISSION_INVALID_SEQUENCE,
    MAV_MISSION_NO_SPACE,
    MAV_MISSION_OPERATION_CANCELLED,
    MAV_MISSION_TYPE_ALL,
    MissionItem,
    MissionType,
    home_item,
    numbered,
)
from protocol.sansio import RetryPolicy, RetryTimer, Send, addressed_to


@dataclass
class _UploadSession:
    peer_system: int
    peer_component: int
    mission_type: int
    count: int
    items: list[MissionItem]
    retry: RetryTimer


class MissionServer:
    """Vehicle side: holds the plans and answers uploads and downloads."""

    def __init__(
        self,
        *,
        source_system: int,
        source_component: int = 1,
        policy: RetryPolicy | None = None,
        max_items: int = 1000,
    ) -> None:
        self.source_system = checks.check_range("source_system", source_system, 1, 255)
        self.source_component = checks.check_uint("source_component", source_component, 8)
        self._policy = policy if policy is not None else RetryPolicy()
        self.max_items = max_items
        """Largest plan accepted (MAV_MISSION_NO_SPACE beyond)."""
        self.home: MissionItem | None = None
        """Home, reported as item 0 of the MISSION plan on download."""
        self._plans: dict[int, tuple[MissionItem, ...]] = {}
        self._session: _UploadSession | None = None
        self._last_upload: tuple[int, int, int] | None = None  # (peer, type, count)

    def set_home(self, *, lat_e7: int, lon_e7: int, alt_m: float) -> None:
        """Set home (item 0 of the MISSION plan as downloaded)."""
        self.home = home_item(lat_e7=lat_e7, lon_e7=lon_e7, alt_m=alt_m)

    def items(self, mission_type: int = MissionType.MISSION) -> tuple[MissionItem, ...]:
        """The plan as uploaded (item 0 as the uploader sent it)."""
        return self._plans.get(int(mission_type), ())

    def set_items(
        self, items: Sequence[MissionItem], mission_type: int = MissionType.MISSION
    ) -> None:
        """Replace a plan locally (e.g. a vehicle starting with a stored mission)."""
        self._plans[int(mission_type)] = numbered(items)

    def download_items(self, mission_type: int = MissionType.MISSION) -> tuple[MissionItem, ...]:
        """The plan as a download reports it: with home at 0 for MISSION, if home is set."""
        items = self.items(mission_type)
        if int(mission_type) == MissionType.MISSION and self.home is not None:
            return (self.home, *items[1:])
        return items

    @property
    def uploading(self) -> bool:
        """Whether an upload is in progress."""
        return self._session is not None

    @property
    def deadline_s(self) -> float | None:
        """When ``poll`` next has something to do."""
        return self._session.retry.deadline_s if self._session is not None else None

    def receive(self, msg: MavlinkMessage, now_s: float) -> list[MissionAction]:
        """Answer a mission-protocol message addressed to us."""
        kind = msg.get_type()
        if not kind.startswith("MISSION_"):
            return []
        if not addressed_to(msg, self.source_system, self.source_component):
            return []
        peer = (msg.get_srcSystem(), msg.get_srcComponent())
        mission_type = int(getattr(msg, "mission_type", 0))
        if kind == "MISSION_COUNT":
            return self._on_count(peer, mission_type, msg.count, now_s)
        if kind in ("MISSION_ITEM_INT", "MISSION_ITEM"):  # ArduPilot takes either in an upload
            return self._on_item(peer, mission_type, msg, now_s)
        if kind == "MISSION_ACK":
            session = self._session
            if (
                session is not None
                and (session.peer_system, session.peer_component) == peer
                and session.mission_type == mission_type
            ):
                self._session = None  # the uploader cancelled
            return []
        if kind == "MISSION_REQUEST_LIST":
            count = len(self.download_items(mission_type))
            reply = codec.message(
                "mission_count",
                target_system=peer[0],
                target_component=peer[1],
                count=count,
                mission_type=mission_type,
            )
            return [Send(reply, *peer)]
        if kind in ("MISSION_REQUEST_INT", "MISSION_REQUEST"):
            items = self.download_items(mission_type)
            if not 0 <= msg.seq < len(items):
                return [mission_ack(*peer, MAV_MISSION_INVALID_SEQUENCE, mission_type)]
            # MISSION_REQUEST is answered with the legacy float MISSION_ITEM, as ArduPilot does
            build = (
                items[msg.seq].to_message
                if kind.endswith("_INT")
                else items[msg.seq].to_float_message
            )
            item = build(target_system=peer[0], target_component=peer[1], mission_type=mission_type)
            return [Send(item, *peer)]
        if kind == "MISSION_CLEAR_ALL":
            if mission_type == MAV_MISSION_TYPE_ALL:
                self._plans.clear()
            else:
                self._plans.pop(mission_type, None)
            return [
                mission_ack(*peer, MAV_MISSION_ACCEPTED, mission_type),
                MissionStored((), mission_type, peer[0]),
            ]
        return []

    def poll(self, now_s: float) -> list[MissionAction]:
        """Re-request the awaited item on silence; cancel after the last attempt."""
        session = self._session
        if session is None or not session.retry.expired(now_s):
            return []
        if not session.retry.exhausted:
            return [session.retry.resend(now_s)]
        self._session = None
        return [
            mission_ack(
                session.peer_system,
                session.peer_component,
                MAV_MISSION_OPERATION_CANCELLED,
                session.mission_type,
            )
        ]

    def _on_count(
        self, peer: tuple[int, int], mission_type: int, count: int, now_s: float
    ) -> list[MissionAction]:
        session = self._session
        if session is not None and (session.peer_system, session.peer_component) != peer:
            return [mission_ack(*peer, MAV_MISSION_DENIED, mission_type)]  # one upload at a time
        if count > self.max_items:
            self._session = None
            return [mission_ack(*peer, MAV_MISSION_NO_SPACE, mission_type)]
        if count == 0:
            self._session = None
            return self._commit(peer, mission_type, ())
        # A new count from the same uploader (re)starts the upload: it resent
        # MISSION_COUNT because our first request was lost.
        retry = RetryTimer(self._policy)
        self._session = _UploadSession(peer[0], peer[1], mission_type, count, [], retry)
        return [retry.send(mission_request(*peer, 0, mission_type), now_s)]

    def _on_item(
        self, peer: tuple[int, int], mission_type: int, msg: MavlinkMessage, now_s: float
    ) -> list[MissionAction]:
        session = self._session
        if session is None:
            last = self._last_upload
            if last is not None and last == (peer[0], mission_type, msg.seq + 1):
                # The uploader repeats the last item: our ACK was lost.
                return [mission_ack(*peer, MAV_MISSION_ACCEPTED, mission_type)]
            return []
        if (session.peer_system, session.peer_component) != peer:
            return []
        if mission_type != session.mission_type:
            return []
        expected = len(session.items)
        if msg.seq != expected:
            # Out of order or a duplicate: ask again for the one we need.
            return [session.retry.send(mission_request(*peer, expected, mission_type), now_s)]
        try:
            session.items.append(MissionItem.from_message(msg))
        except ValueError:
            self._session = None
            return [mission_ack(*peer, MAV_MISSION_INVALID, mission_type)]
        if len(session.items) < session.count:
            return [
                session.retry.send(mission_request(*peer, len(session.items), mission_type), now_s)
            ]
        self._session = None
        return self._commit(peer, mission_type, tuple(session.items))

    def _commit(
        self, peer: tuple[int, int], mission_type: int, items: tuple[MissionItem, ...]
    ) -> list[MissionAction]:
        self._plans[mission_type] = items
        self._last_upload = (peer[0], mission_type, len(items))
        return [
            mission_ack(*peer, MAV_MISSION_ACCEPTED, mission_type),
            MissionStored(items, mission_type, peer[0]),
        ]
