"""Typed private messages <-> pymavlink message objects and bytes.

The mapping of every field (degrees vs degE7, ``None`` vs NaN or -1, ``alive``
vs a bit of a flags bitmask, ``heading_sector`` vs ``heading``) is declared
once, in the message's field table (``protocol.messages``, read by
``protocol.table``); this module only finds the table and pymavlink's class.
"""

from __future__ import annotations

from typing import Any

from protocol import codec
from protocol.messages import (
    ALIVE_BIT,
    FLAG_ALIVE,
    NO_GOAL,
    NO_MOVE,
    NO_SUBAREA,
    PrivateMessage,
)
from protocol.table import TABLES, Table, from_wire, table_of, to_wire

__all__ = [
    "ALIVE_BIT",
    "FLAG_ALIVE",
    "NO_GOAL",
    "NO_MOVE",
    "NO_SUBAREA",
    "PRIVATE_MESSAGE_IDS",
    "decode",
    "encode",
    "from_mavlink",
    "to_mavlink",
]

PRIVATE_MESSAGE_IDS = frozenset(table.msg_id for table in TABLES.values())
"""Message ids of the dialect's private messages."""


def mavlink_class(table: Table) -> Any:
    """pymavlink's generated message class of a private message's table."""
    return getattr(codec.mavlink_module(), f"MAVLink_{table.name.lower()}_message")


def to_mavlink(message: PrivateMessage) -> codec.MavlinkMessage:
    """The generated pymavlink message object for a typed private message."""
    try:
        table = table_of(message)
    except KeyError:
        raise TypeError(f"not a private message: {message!r}") from None
    message_class: Any = mavlink_class(table)
    made: codec.MavlinkMessage = message_class(**to_wire(message))
    return made


def encode(message: PrivateMessage, mav: Any) -> bytes:
    """One MAVLink 2 packet for ``message``, from ``mav``'s system/component ids."""
    return codec.pack(mav, to_mavlink(message))


def from_mavlink(msg: codec.MavlinkMessage) -> PrivateMessage | None:
    """The typed form of a parsed private message, or None for any other message.

    Raises ValueError (naming the field) when a message of ours carries values
    our types refuse, e.g. an unknown assignment state from a newer peer.
    """
    table = TABLES.get(msg.get_type())
    if table is None:
        return None
    typed: PrivateMessage = from_wire(table, msg)
    return typed


def decode(data: bytes, mav: Any) -> list[PrivateMessage]:
    """Every private message in ``data`` (one or more packets), in order.

    Other messages and bad data are skipped; use ``mav.parse_buffer`` directly to
    see them. ``mav`` should be a fresh or robust codec from ``codec.make_mavlink``.
    """
    decoded: list[PrivateMessage] = []
    for msg in mav.parse_buffer(data) or []:
        typed = from_mavlink(msg)
        if typed is not None:
            decoded.append(typed)
    return decoded
