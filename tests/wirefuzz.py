"""Hostile datagrams for the fuzz and spoof tests and for `benchmarks/fuzz_wire.py`.

`WireFuzzer(rng)` makes one datagram at a time from a seeded `random.Random`
(so a failing run is reproduced by its seed; the hypothesis tests draw the
`Random` from hypothesis). Each datagram is one of `KINDS`:

- ``garbage``: random bytes, including MAVLink magic bytes in odd places;
- ``packet``: a well-formed packet (good CRC) of a random message of our dialect
  with edge values in every field (NaN, infinities, extremes, control
  characters in strings), from a random or a spoofed system id;
- ``mutated``: such a packet with bytes flipped, cut short or repeated;
- ``command``: a COMMAND_LONG/COMMAND_INT from the ground station's ids (255, 190)
  to a vehicle, any command id, nasty parameters;
- ``private``: an HLAPF message carrying the mission's id and a vehicle's id
  (a forged report, tick, relay or announcement);
- ``bundle``: several packets in one datagram;
- ``bad_signature``: a packet flagged as signed with a random signature block.

Test code; the package never imports it.
"""

from __future__ import annotations

import math
import random
import struct
from collections.abc import Sequence
from typing import Any

from protocol import codec

KINDS = ("garbage", "packet", "mutated", "command", "private", "bundle", "bad_signature")
"""Every kind of datagram `WireFuzzer.datagram` makes."""

_HANDLED = (
    "HEARTBEAT",
    "COMMAND_LONG",
    "COMMAND_INT",
    "COMMAND_ACK",
    "SET_MODE",
    "SET_POSITION_TARGET_GLOBAL_INT",
    "PARAM_REQUEST_LIST",
    "PARAM_REQUEST_READ",
    "PARAM_SET",
    "REQUEST_DATA_STREAM",
    "MISSION_COUNT",
    "MISSION_ITEM",
    "MISSION_ITEM_INT",
    "MISSION_REQUEST_LIST",
    "MISSION_REQUEST_INT",
    "MISSION_REQUEST",
    "MISSION_ACK",
    "MISSION_CLEAR_ALL",
    "MISSION_SET_CURRENT",
    "STATUSTEXT",
    "GLOBAL_POSITION_INT",
    "SETUP_SIGNING",
)
"""Messages a vehicle or the ground station acts on: drawn more often."""

_COMMANDS = (16, 17, 20, 21, 22, 176, 178, 183, 185, 192, 224, 300, 400, 410, 510, 511, 512, 520)

_FLOATS = (math.nan, math.inf, -math.inf, 0.0, -0.0, 1.0, -1.0, 1e38, -1e38, 3.4e38, 1e-45)
_INT_LIMITS = {
    "int8_t": (-(2**7), 2**7 - 1),
    "uint8_t": (0, 2**8 - 1),
    "int16_t": (-(2**15), 2**15 - 1),
    "uint16_t": (0, 2**16 - 1),
    "int32_t": (-(2**31), 2**31 - 1),
    "uint32_t": (0, 2**32 - 1),
    "int64_t": (-(2**63), 2**63 - 1),
    "uint64_t": (0, 2**64 - 1),
}


class WireFuzzer:
    """Makes hostile datagrams for one mission (its id and system ids, if known)."""

    def __init__(
        self,
        rng: random.Random,
        *,
        mission_id: int | None = None,
        vehicle_sysids: Sequence[int] = (1, 2),
        gcs_ids: tuple[int, int] = (255, 190),
    ) -> None:
        self.rng = rng
        self.mission_id = mission_id
        self.vehicle_sysids = tuple(vehicle_sysids)
        self.gcs_ids = gcs_ids
        m = codec.mavlink_module()
        self._m = m
        self._all = sorted(m.mavlink_map.values(), key=lambda t: t.id)
        by_name = {t.msgname: t for t in self._all}
        self._handled = [by_name[n] for n in _HANDLED if n in by_name]
        self._private = [t for t in self._all if 60100 <= t.id < 60200]

    # --- one datagram ---------------------------------------------------------------

    def datagram(self, kind: str | None = None) -> tuple[str, bytes]:
        """(kind, bytes) of one datagram, of `kind` or a random one."""
        kind = kind or self.rng.choice(KINDS)
        make = {
            "garbage": self._garbage,
            "packet": self._packet,
            "mutated": self._mutated,
            "command": self._command,
            "private": self._private_packet,
            "bundle": self._bundle,
            "bad_signature": self._bad_signature,
        }[kind]
        return kind, make()

    def _garbage(self) -> bytes:
        r = self.rng
        data = bytearray(r.randbytes(r.randrange(0, 300)))
        for _ in range(r.randrange(0, 4)):  # magic bytes mid-datagram start false packets
            if data:
                data[r.randrange(len(data))] = r.choice((0xFD, 0xFE))
        return bytes(data)

    def _packet(self) -> bytes:
        r = self.rng
        pool = self._handled if r.random() < 0.7 else self._all
        source = self._source()
        return self.pack(self.message(r.choice(pool)), source)

    def _mutated(self) -> bytes:
        r = self.rng
        data = bytearray(self._packet())
        how = r.randrange(3)
        if how == 0:
            for _ in range(r.randrange(1, 4)):
                data[r.randrange(len(data))] ^= r.randrange(1, 256)
        elif how == 1:
            data = data[: r.randrange(len(data))]
        else:
            data = data + data[: r.randrange(len(data))]
        return bytes(data)

    def _command(self) -> bytes:
        r = self.rng
        m = self._m
        target = r.choice(self.vehicle_sysids)
        params = [self._float() for _ in range(7)]
        command = r.choice(_COMMANDS) if r.random() < 0.9 else r.randrange(0, 65536)
        if r.random() < 0.5:
            msg = m.MAVLink_command_long_message(target, 1, command, r.randrange(256), *params)
        else:
            x, y = (self._int("int32_t") for _ in range(2))
            msg = m.MAVLink_command_int_message(
                target, 1, r.randrange(256), command, 0, 0, *params[:4], x, y, params[6]
            )
        return self.pack(msg, self.gcs_ids)

    def _private_packet(self) -> bytes:
        r = self.rng
        msg = self.message(r.choice(self._private))
        if self.mission_id is not None and hasattr(msg, "mission_id") and r.random() < 0.8:
            msg.mission_id = self.mission_id
        vehicle = getattr(msg, "vehicle_id", None)
        if isinstance(vehicle, list):  # a squadron's entries: mostly of the vehicles here
            msg.vehicle_id = [
                r.choice(self.vehicle_sysids) if r.random() < 0.8 else v for v in vehicle
            ]
            vehicle = msg.vehicle_id[0]
        elif vehicle is not None and r.random() < 0.8:
            msg.vehicle_id = vehicle = r.choice(self.vehicle_sysids)
        if hasattr(msg, "step") and r.random() < 0.8:
            msg.step = r.randrange(0, 300)
        source = self.gcs_ids if r.random() < 0.5 else (vehicle or 1, 1)
        return self.pack(msg, source)

    def _bundle(self) -> bytes:
        return b"".join(self._packet() for _ in range(self.rng.randrange(2, 8)))

    def _bad_signature(self) -> bytes:
        r = self.rng
        data = bytearray(self._packet())
        if data[0] != 0xFD:
            return bytes(data)
        data[2] |= 0x01  # claims a signature ...
        return bytes(data) + r.randbytes(13)  # ... that no key made (its CRC is now wrong too)

    # --- messages -------------------------------------------------------------------

    def message(self, msgtype: Any) -> Any:
        """An instance of `msgtype` with an edge value in every field."""
        values = []
        # array_lengths follow the wire order (ordered_fieldnames), fieldtypes the declared one
        lengths = dict(zip(msgtype.ordered_fieldnames, msgtype.array_lengths, strict=True))
        for name, ftype in zip(msgtype.fieldnames, msgtype.fieldtypes, strict=True):
            length = lengths[name]
            if ftype == "char":
                values.append(self._text(length))
            elif length:
                values.append([self._value(ftype) for _ in range(length)])
            else:
                values.append(self._value(ftype))
        return msgtype(*values)

    def pack(self, msg: Any, source: tuple[int, int]) -> bytes:
        """`msg` packed (good CRC) as sent by `source` (system, component)."""
        return codec.pack(codec.make_mavlink(*source), msg)

    def _source(self) -> tuple[int, int]:
        r = self.rng
        pick = r.random()
        if pick < 0.3:
            return self.gcs_ids
        if pick < 0.6:
            return (r.choice(self.vehicle_sysids), r.choice((1, 191)))
        return (r.randrange(256), r.randrange(256))

    def _value(self, ftype: str) -> float | int:
        if ftype in ("float", "double"):
            return self._float()
        return self._int(ftype)

    def _float(self) -> float:
        r = self.rng
        if r.random() < 0.6:
            return r.choice(_FLOATS)
        return struct.unpack("<f", struct.pack("<f", r.uniform(-1e6, 1e6)))[0]

    def _int(self, ftype: str) -> int:
        r = self.rng
        low, high = _INT_LIMITS[ftype]
        pick = r.random()
        if pick < 0.4:
            return r.choice((low, high, 0, 1))
        return r.randint(low, high)

    def _text(self, length: int) -> bytes:
        r = self.rng
        alphabet = b"HLAPF: scenario mismatch \x1b[2J\x07\x00\xff\xfe accepted SYSID_MYGCS"
        return bytes(r.choice(alphabet) for _ in range(r.randrange(0, length + 1)))
