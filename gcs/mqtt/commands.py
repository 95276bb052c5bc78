"""Operator commands from `<prefix>cmd/<name>`: parsed and checked before anyone sees them.

A command is a JSON object (`{}` for none of the fields) with optional `id`
(echoed in the reply), `reply_to` (a topic for the reply) and `schema`, plus
the fields of its name. Anything else is refused with a reason: unknown names
and fields, wrong types, JSON larger than `MAX_COMMAND_BYTES` or nested deeper
than `MAX_JSON_DEPTH`, positions outside the area, system ids not in the
fleet. What needs the mission's state (is it paused? is that vehicle still
flying?) is checked by `MissionControl` when the command is applied.

Two kinds of message are not commands at all and are ignored without a reply
(`Ignored`): a retained message (it would be applied again on every
reconnect, and clearing it publishes an empty retained one) and an empty
payload (what clearing a retained message delivers).

Replies go to, in order: the MQTT 5 response topic of the request, else its
`reply_to`, else `<prefix>cmd/<name>/reply`; the MQTT 5 correlation data is
echoed.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import ClassVar

from gcs.mqtt.errors import CommandError
from gcs.mqtt.info import MissionInfo
from gcs.mqtt.topics import Topics, check_topic
from scenarios.grid import quantize_km
from scenarios.priors import TargetPrior

MAX_COMMAND_BYTES = 16_384
"""Larger payloads are refused unread."""
MAX_JSON_DEPTH = 8
"""Deeper nesting of objects and arrays is refused before the JSON is parsed (a command
needs depth 1; Python's parser would recurse once per level)."""
MAX_TEXT_CHARS = 200
"""Longest accepted `id`, `reason` or other string."""
COMMON_FIELDS = frozenset({"schema", "id", "reply_to"})
"""Fields every command may carry."""


@dataclass(frozen=True, kw_only=True)
class Pause:
    """Stop at the next step boundary until resumed or aborted."""

    name: ClassVar[str] = "pause"


@dataclass(frozen=True, kw_only=True)
class Resume:
    """Continue a paused mission."""

    name: ClassVar[str] = "resume"


@dataclass(frozen=True, kw_only=True)
class Abort:
    """End the mission at the next step boundary."""

    name: ClassVar[str] = "abort"
    reason: str = ""
    """Why, for the record (the mission status shows it)."""


@dataclass(frozen=True, kw_only=True)
class AddTargetPrior:
    """Tell the swarm where a target was seen (a prior, as in Sect. 3.1)."""

    name: ClassVar[str] = "add_target_prior"
    target_id: int
    """Target label (uint16, as HLAPF_TARGET_PRIOR)."""
    lat_deg: float
    lon_deg: float
    position_km: tuple[float, float]
    """`lat_deg`/`lon_deg` in planner km, quantised like every prior."""
    speed_m_s: float | None = None
    """Known speed, or None."""
    heading_rad: float | None = None
    """Known heading counter-clockwise from east, or None."""
    value: float = 1.0
    """Target value v_i."""

    def to_prior(self) -> TargetPrior:
        """The planner's form of the prior."""
        return TargetPrior(
            target_id=self.target_id,
            position_km=self.position_km,
            speed_m_s=self.speed_m_s,
            heading_rad=self.heading_rad,
            value=self.value,
        )


@dataclass(frozen=True, kw_only=True)
class DisableVehicle:
    """Take a vehicle out of the mission from the next step (as a failure)."""

    name: ClassVar[str] = "disable_vehicle"
    sysid: int
    uav: int
    """UAV index of `sysid`."""
    reason: str = ""


Action = Pause | Resume | Abort | AddTargetPrior | DisableVehicle
"""What an operator can ask for."""


@dataclass(frozen=True, kw_only=True)
class ReplyRoute:
    """Where and how to answer one command."""

    command: str
    """The command's name (from its topic)."""
    topic: str
    request_id: str | int | None = None
    """The request's `id`, echoed."""
    correlation_data: bytes | None = None
    """MQTT 5 correlation data, echoed."""


@dataclass(frozen=True, kw_only=True)
class Command:
    """A well-formed command waiting for a step boundary."""

    action: Action
    route: ReplyRoute


@dataclass(frozen=True, kw_only=True)
class Refusal:
    """A command refused on arrival; it never reaches the mission."""

    route: ReplyRoute
    reason: str


@dataclass(frozen=True, kw_only=True)
class Ignored:
    """A message on a command topic that is not a command (retained, or empty): no reply."""

    why: str


Fields = dict[str, object]


def json_depth(text: bytes) -> int:
    """How deeply objects and arrays nest in `text` (JSON), without parsing it.

    Brackets inside strings do not count; malformed text gets some number and is
    refused by the parser afterwards.
    """
    depth = deepest = 0
    in_string = escaped = False
    for byte in text:
        if in_string:
            if escaped:
                escaped = False
            elif byte == 0x5C:  # backslash
                escaped = True
            elif byte == 0x22:  # quote
                in_string = False
        elif byte == 0x22:
            in_string = True
        elif byte in (0x7B, 0x5B):  # { [
            depth += 1
            deepest = max(deepest, depth)
        elif byte in (0x7D, 0x5D):  # } ]
            depth -= 1
    return deepest


def _number(fields: Fields, key: str, *, default: float | None = None) -> float | None:
    value = fields.get(key, default)
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise CommandError(f"{key}: must be a finite number, got {value!r}")
    return float(value)


def _required(fields: Fields, key: str) -> float:
    if key not in fields:
        raise CommandError(f"{key}: required")
    value = _number(fields, key)
    if value is None:
        raise CommandError(f"{key}: required, got null")
    return value


def _integer(fields: Fields, key: str) -> int:
    if key not in fields:
        raise CommandError(f"{key}: required")
    value = fields[key]
    if isinstance(value, bool) or not isinstance(value, int):
        raise CommandError(f"{key}: must be an integer, got {value!r}")
    return value


def _text(fields: Fields, key: str) -> str:
    value = fields.get(key, "")
    if not isinstance(value, str) or len(value) > MAX_TEXT_CHARS:
        raise CommandError(f"{key}: must be a string of at most {MAX_TEXT_CHARS} characters")
    return value


def _pause(info: MissionInfo, fields: Fields) -> Action:
    return Pause()


def _resume(info: MissionInfo, fields: Fields) -> Action:
    return Resume()


def _abort(info: MissionInfo, fields: Fields) -> Action:
    return Abort(reason=_text(fields, "reason"))


def _add_target_prior(info: MissionInfo, fields: Fields) -> Action:
    target_id = _integer(fields, "target_id")
    if not 0 <= target_id <= 0xFFFF:
        raise CommandError(f"target_id: must be in 0..65535, got {target_id}")
    lat = _required(fields, "lat_deg")
    lon = _required(fields, "lon_deg")
    if not (-90.0 < lat < 90.0 and -180.0 <= lon <= 180.0):
        raise CommandError(f"lat_deg/lon_deg: not a position on Earth: {lat}, {lon}")
    x_km, y_km = info.geo.latlon_to_km(lat, lon)
    a = info.scenario.area
    if not (0.0 <= x_km < a.size_km_x and 0.0 <= y_km < a.size_km_y):
        raise CommandError(
            f"lat_deg/lon_deg: {lat}, {lon} is outside the search area"
            f" ({x_km:.3f}, {y_km:.3f} km from its south-west corner;"
            f" the area is {a.size_km_x:g} x {a.size_km_y:g} km)"
        )
    speed = _number(fields, "speed_m_s")
    if speed is not None and speed < 0.0:
        raise CommandError(f"speed_m_s: must be >= 0, got {speed}")
    value = _number(fields, "value", default=1.0)
    if value is None or value <= 0.0:
        raise CommandError(f"value: must be > 0, got {value}")
    return AddTargetPrior(
        target_id=target_id,
        lat_deg=lat,
        lon_deg=lon,
        position_km=(quantize_km(x_km), quantize_km(y_km)),
        speed_m_s=speed,
        heading_rad=_number(fields, "heading_rad"),
        value=value,
    )


def _disable_vehicle(info: MissionInfo, fields: Fields) -> Action:
    sysid = _integer(fields, "sysid")
    uav = info.uav(sysid)
    if uav is None:
        raise CommandError(
            f"sysid: {sysid} is not in the fleet"
            f" ({info.first_sysid}..{info.sysid(info.uav_count - 1)})"
        )
    return DisableVehicle(sysid=sysid, uav=uav, reason=_text(fields, "reason"))


_PARSERS: dict[str, tuple[frozenset[str], Callable[[MissionInfo, Fields], Action]]] = {
    "pause": (frozenset(), _pause),
    "resume": (frozenset(), _resume),
    "abort": (frozenset({"reason"}), _abort),
    "add_target_prior": (
        frozenset({"target_id", "lat_deg", "lon_deg", "speed_m_s", "heading_rad", "value"}),
        _add_target_prior,
    ),
    "disable_vehicle": (frozenset({"sysid", "reason"}), _disable_vehicle),
}
COMMAND_NAMES = tuple(_PARSERS)
"""Every command name, as in `<prefix>cmd/<name>`."""


def _route(
    topics: Topics,
    name: str,
    fields: Fields,
    response_topic: str | None,
    correlation_data: bytes | None,
) -> tuple[ReplyRoute, str | None]:
    """Where to reply, and a complaint about `id`/`reply_to` if they were unusable."""
    complaint = None
    request_id = fields.get("id")
    if request_id is not None and (
        isinstance(request_id, bool)
        or not isinstance(request_id, str | int)
        or (isinstance(request_id, str) and len(request_id) > MAX_TEXT_CHARS)
    ):
        complaint = f"id: must be a string of at most {MAX_TEXT_CHARS} characters or an integer"
        request_id = None
    topic = topics.reply(name)
    reply_to = fields.get("reply_to")
    for candidate, label in ((reply_to, "reply_to"), (response_topic, "response topic")):
        if candidate is None:
            continue
        try:
            if not isinstance(candidate, str):
                raise ValueError("must be a string")
            topic = check_topic(candidate)
        except ValueError as exc:
            complaint = complaint or f"{label}: {exc}"
    return (
        ReplyRoute(
            command=name,
            topic=topic,
            request_id=request_id if isinstance(request_id, str | int) else None,
            correlation_data=correlation_data,
        ),
        complaint,
    )


def _json_object(payload: bytes) -> tuple[Fields, str | None]:
    """The payload's JSON object, or {} and why it is not one."""
    if len(payload) > MAX_COMMAND_BYTES:
        return {}, f"payload: larger than {MAX_COMMAND_BYTES} bytes"
    if json_depth(payload) > MAX_JSON_DEPTH:
        return {}, f"payload: JSON nested deeper than {MAX_JSON_DEPTH} levels"
    try:
        decoded = json.loads(payload.decode("utf-8"))
    except (UnicodeDecodeError, ValueError, RecursionError) as exc:
        return {}, f"payload: not JSON ({type(exc).__name__}: {str(exc)[:80]})"
    if not isinstance(decoded, dict):
        return {}, f"payload: must be a JSON object, got {type(decoded).__name__}"
    return decoded, None


def parse_command(
    info: MissionInfo,
    topics: Topics,
    name: str,
    payload: bytes,
    *,
    retained: bool = False,
    response_topic: str | None = None,
    correlation_data: bytes | None = None,
) -> Command | Refusal | Ignored:
    """Check one command message; a `Refusal` carries the reason and where to send it."""
    if retained:
        return Ignored(why="retained (publish commands without the retain flag)")
    if not payload.strip():
        return Ignored(why="empty payload (send {} for a command without fields)")
    fields, reason = _json_object(payload)
    route, complaint = _route(topics, name, fields, response_topic, correlation_data)
    reason = reason or complaint
    if reason is None and "schema" in fields and fields["schema"] != 1:
        reason = f"schema: this ground station speaks schema 1, got {fields['schema']!r}"
    if reason is None and name not in _PARSERS:
        reason = f"unknown command {name!r} (known: {', '.join(COMMAND_NAMES)})"
    if reason is not None:
        return Refusal(route=route, reason=reason)
    allowed, parse = _PARSERS[name]
    unknown = sorted(set(fields) - allowed - COMMON_FIELDS)
    if unknown:
        known = ", ".join(sorted(allowed | COMMON_FIELDS))
        return Refusal(route=route, reason=f"{unknown[0]}: unknown field (allowed: {known})")
    try:
        return Command(action=parse(info, fields), route=route)
    except CommandError as exc:
        return Refusal(route=route, reason=exc.reason)
