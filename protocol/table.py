"""Field tables: a private message declared once, its checks, encoding and decoding derived.

Each HLAPF message (``protocol.messages``) is a frozen dataclass whose fields
are rows of a table, declared with `wire`: the field's `Kind` (MAVLink type,
unit, range, how None travels) and its wire name where it differs from the
attribute's. `private_message` turns the class into that message and derives
from its table, once for all eight messages:

- the checks (``__post_init__``): each field's kind validates and normalises
  its value, with an error that names ``Class.field``; a class's own
  ``_check`` method adds what relates two fields (``TargetPrior.index`` below
  ``count``);
- the encoding (`to_wire`): the keyword arguments of pymavlink's generated
  message class;
- the decoding (`from_wire`): the typed message of a parsed one.

Why a table rather than a function per message and direction (the way it was
until issue 21): the mappings differ only in data (degrees vs degE7, ``None``
vs a sentinel or NaN, a flag vs a bit of a bitmask), and four hand-written
copies of each message drifted apart. This is h11's lesson (its state machine
is a table read by one function): the rules are data a reader sees in one
screen, the code that applies them is written once.

The three are written here once as loops over the rows (`reference_post_init`,
`reference_to_wire`, `reference_from_wire`), which are their definition; each
class runs them written out for its own rows (`protocol.tablegen`, from each
kind's `Kind.fast_src`, `convert_src`, `encode_src` and `decode_src`).

A row may name two wire fields (a `Pair`: a cell's x and y), take some bits of
a wire field another row shares (``bits``: HLAPF_SWARM_STATE's ``state`` holds
the heading and the alive flag), or be one entry per UAV of the message's
arrays (``per_uav``: the array's used length travels in the ``count`` wire
field named by `private_message`, the rest is zeros). A test checks every
table against the dialect XML (names, types, units, array lengths).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Sequence
from enum import IntEnum
from typing import Any, Literal, TypeVar, dataclass_transform

from protocol import checks, tablegen
from protocol.geo import deg_to_e7, e7_to_deg

T = TypeVar("T")

_KEY = "hlapf.wire"
"""The dataclass field metadata key under which `wire` stores a row."""


class Kind:
    """How a value of one wire field is checked and carried (identity on the wire by default)."""

    mavlink_type: str
    """The wire type as the dialect XML spells it (``uint16_t``, ``double``)."""
    units: str | None = None
    """The wire field's ``units`` attribute in the XML, if any."""

    def check(self, name: str, value: Any) -> Any:
        """``value`` validated and normalised (ValueError naming ``name``)."""
        raise NotImplementedError

    def encode(self, value: Any) -> Any:
        """The wire value of a checked ``value``."""
        return value

    def decode(self, raw: Any) -> Any:
        """The value (still to be checked) of a wire value."""
        return raw

    def check_many(self, name: str, values: Sequence[Any]) -> tuple[Any, ...]:
        """`check` of each of a per-UAV row's entries, named ``name[i]`` (at once when the
        kind `takes_as_is` them)."""
        if self.takes_as_is(values):
            return tuple(values)
        return tuple(self.check(f"{name}[{i}]", v) for i, v in enumerate(values))

    def takes_as_is(self, values: Sequence[Any]) -> bool:
        """Whether `check` would return each of `values` unchanged, told at once (False: ask
        `check` entry by entry)."""
        return False

    def decode_many(self, raws: Sequence[Any]) -> tuple[Any, ...]:
        """`decode` of each of a per-UAV row's entries."""
        return tuple(self.decode(raw) for raw in raws)

    # What `protocol.tablegen` writes out for this kind (``x`` names a local variable).

    def fast_src(self, x: str, ns: dict[str, Any]) -> str | None:
        """A Python expression true only when `check` would return ``x`` itself (so the
        generated check stores nothing); None: always ask `check`."""
        return None

    def encode_src(self, x: str, ns: dict[str, Any]) -> str:
        """A Python expression for `encode` of ``x``."""
        if type(self).encode is Kind.encode:
            return x
        return f"{tablegen.ref(ns, self.encode, 'enc')}({x})"

    def convert_src(self, x: str, ns: dict[str, Any]) -> str | None:
        """A Python expression for what `check` returns for a common ``x`` that `fast_src`
        does not take as it is, None where `check` must say; or None: always ask `check`."""
        return None

    def decode_src(self, x: str, ns: dict[str, Any]) -> str:
        """A Python expression for `decode` of ``x`` (a simple name: it may appear twice)."""
        if type(self).decode is Kind.decode:
            return x
        return f"{tablegen.ref(ns, self.decode, 'dec')}({x})"


def _ints_within(values: Sequence[Any], low: int, high: int) -> bool:
    """Every value a plain int (not a bool, not numpy's) in ``low..high``: the common case,
    checked at C speed; anything else takes the per-entry checks and their messages."""
    return all(type(v) is int for v in values) and (
        not values or (low <= min(values) and max(values) <= high)
    )


class UInt(Kind):
    """An unsigned integer filling its wire type."""

    def __init__(self, bits: int) -> None:
        self.bits = bits
        self.mavlink_type = f"uint{bits}_t"

    def check(self, name: str, value: Any) -> int:
        """An int that fits ``uint<bits>``."""
        return checks.check_uint(name, value, self.bits)

    def takes_as_is(self, values: Sequence[Any]) -> bool:
        """Plain ints that fit."""
        return _ints_within(values, 0, (1 << self.bits) - 1)

    def fast_src(self, x: str, ns: dict[str, Any]) -> str:
        """A plain int that fits."""
        return f"(type({x}) is int and 0 <= {x} <= {(1 << self.bits) - 1})"


class IntRange(Kind):
    """An integer in ``low..high`` of an integer wire type, as ``enum`` when one is given."""

    def __init__(
        self,
        low: int,
        high: int,
        *,
        mavlink_type: str = "uint8_t",
        enum: type[IntEnum] | None = None,
    ) -> None:
        self.low, self.high = low, high
        self.mavlink_type = mavlink_type
        self.enum = enum

    def check(self, name: str, value: Any) -> int:
        """An int (or the enum's member) in the range."""
        result = checks.check_range(name, value, self.low, self.high)
        return result if self.enum is None else self.enum(result)

    def takes_as_is(self, values: Sequence[Any]) -> bool:
        """Plain ints in the range (with no enum to make of them)."""
        return self.enum is None and _ints_within(values, self.low, self.high)

    def encode(self, value: Any) -> int:
        """A plain int (an enum member is one already, but pymavlink packs what it gets)."""
        return int(value)

    def fast_src(self, x: str, ns: dict[str, Any]) -> str:
        """A plain int (or a member of the enum) in the range."""
        kind = "int" if self.enum is None else tablegen.ref(ns, self.enum, "enum")
        return f"(type({x}) is {kind} and {int(self.low)} <= {x} <= {int(self.high)})"

    def convert_src(self, x: str, ns: dict[str, Any]) -> str | None:
        """A plain int in the range: the enum's member of it (None: it has none)."""
        if self.enum is None:
            return None
        members = tablegen.ref(ns, self.enum._value2member_map_, "members")
        low, high = int(self.low), int(self.high)
        return f"({members}.get({x}) if type({x}) is int and {low} <= {x} <= {high} else None)"

    def encode_src(self, x: str, ns: dict[str, Any]) -> str:
        """``int(x)`` for an enum member; a checked plain int is one already."""
        return x if self.enum is None else f"int({x})"

    def decode_src(self, x: str, ns: dict[str, Any]) -> str:
        """The enum's member of a wire value that has one (what `check` would make of it),
        else the wire value, which `check` then refuses."""
        if self.enum is None:
            return x
        members = tablegen.ref(ns, self.enum._value2member_map_, "members")
        return f"({members}.get({x}, {x}) if type({x}) is int else {x})"  # not 0.0, not True


def enum_kind(enum: type[IntEnum]) -> IntRange:
    """A uint8 member of ``enum`` (its values 0..max)."""
    return IntRange(0, max(enum), enum=enum)


class Double(Kind):
    """A finite double (a planner's float must arrive bit for bit), optionally ``>= min_value``."""

    mavlink_type = "double"

    def __init__(self, *, min_value: float | None = None, units: str | None = None) -> None:
        self.min_value = min_value
        self.units = units

    def check(self, name: str, value: Any) -> float:
        """A finite Python float."""
        result = checks.check_finite(name, value)
        if self.min_value is not None and result < self.min_value:
            raise ValueError(f"{name}: must be >= {self.min_value}, got {result}")
        return result

    def fast_src(self, x: str, ns: dict[str, Any]) -> str:
        """A finite Python float (at least the minimum)."""
        at_least = "" if self.min_value is None else f" and {x} >= {float(self.min_value)!r}"
        isfinite = tablegen.ref(ns, math.isfinite, "isfinite")
        return f"(type({x}) is float and {isfinite}({x}){at_least})"


class Degrees(Kind):
    """A WGS84 latitude or longitude in degrees: double degrees or int32 degE7 on the wire."""

    def __init__(self, axis: Literal["lat", "lon"], *, e7: bool) -> None:
        self.axis = axis
        self.e7 = e7
        self.mavlink_type = "int32_t" if e7 else "double"
        self.units = "degE7" if e7 else "deg"

    def check(self, name: str, value: Any) -> float:
        """Finite degrees in -90..90 (latitude) or -180..180 (longitude)."""
        if self.axis == "lat":
            return checks.check_lat_deg(name, value)
        return checks.check_lon_deg(name, value)

    def encode(self, value: Any) -> Any:
        """degE7 rounded to nearest, or the double itself."""
        return deg_to_e7(value) if self.e7 else value

    def decode(self, raw: Any) -> Any:
        """Degrees."""
        return e7_to_deg(raw) if self.e7 else raw

    def fast_src(self, x: str, ns: dict[str, Any]) -> str:
        """A Python float in range (NaN and the infinities are not)."""
        top = 90.0 if self.axis == "lat" else 180.0
        return f"(type({x}) is float and {-top!r} <= {x} <= {top!r})"

    def encode_src(self, x: str, ns: dict[str, Any]) -> str:
        """degE7, or the double."""
        return f"{tablegen.ref(ns, deg_to_e7, 'deg_to_e7')}({x})" if self.e7 else x

    def decode_src(self, x: str, ns: dict[str, Any]) -> str:
        """Degrees."""
        return f"{tablegen.ref(ns, e7_to_deg, 'e7_to_deg')}({x})" if self.e7 else x


class Flag(Kind):
    """A bool: one bit of a uint8 bitmask (the row's ``bits``)."""

    mavlink_type = "uint8_t"

    def check(self, name: str, value: Any) -> bool:
        """``bool(value)``."""
        return bool(value)

    def encode(self, value: Any) -> int:
        """1 or 0."""
        return int(value)

    def decode(self, raw: Any) -> bool:
        """The bit as a bool."""
        return bool(raw)

    def check_many(self, name: str, values: Sequence[Any]) -> tuple[Any, ...]:
        """Each ``bool(value)``."""
        return tuple(map(bool, values))

    def decode_many(self, raws: Sequence[Any]) -> tuple[Any, ...]:
        """Each bit as a bool."""
        return tuple(map(bool, raws))

    def fast_src(self, x: str, ns: dict[str, Any]) -> str:
        """A bool."""
        return f"(type({x}) is bool)"

    def encode_src(self, x: str, ns: dict[str, Any]) -> str:
        """1 or 0."""
        return f"int({x})"

    def decode_src(self, x: str, ns: dict[str, Any]) -> str:
        """The bit as a bool."""
        return f"bool({x})"


class Digest(Kind):
    """A fixed-size digest: ``bytes`` here, a ``uint8_t[size]`` array on the wire."""

    def __init__(self, size: int) -> None:
        self.size = size
        self.mavlink_type = f"uint8_t[{size}]"

    def check(self, name: str, value: Any) -> bytes:
        """Exactly ``size`` bytes."""
        digest = bytes(value)
        if len(digest) != self.size:
            raise ValueError(f"{name}: must be {self.size} bytes (SHA-256), got {len(digest)}")
        return digest

    def encode(self, value: Any) -> list[int]:
        """The bytes as a list, as pymavlink wants an array."""
        return list(value)

    def decode(self, raw: Any) -> bytes:
        """``bytes``."""
        return bytes(raw)

    def fast_src(self, x: str, ns: dict[str, Any]) -> str:
        """``bytes`` of the size."""
        return f"(type({x}) is bytes and len({x}) == {self.size})"

    def encode_src(self, x: str, ns: dict[str, Any]) -> str:
        """A list."""
        return f"list({x})"

    def decode_src(self, x: str, ns: dict[str, Any]) -> str:
        """``bytes``."""
        return f"bytes({x})"


def _is_nan(value: Any) -> bool:
    try:
        return math.isnan(float(value))
    except (TypeError, ValueError):
        return False  # the inner kind's check reports it


class OrNone(Kind):
    """``inner`` or None, which travels as ``wire_none`` (a sentinel, NaN, or a pair of them).

    A pair of sentinels means None when either coordinate is its sentinel. With
    NaN as the sentinel a NaN given here is None too (NaN != NaN, None == None).
    """

    def __init__(self, inner: Kind, wire_none: Any) -> None:
        self.inner = inner
        self.wire_none = wire_none
        self.mavlink_type = inner.mavlink_type
        self.units = inner.units

    def check(self, name: str, value: Any) -> Any:
        """None, or the inner kind's value."""
        if value is None or (_is_nan(self.wire_none) and _is_nan(value)):
            return None
        return self.inner.check(name, value)

    def encode(self, value: Any) -> Any:
        """The sentinel for None."""
        return self.wire_none if value is None else self.inner.encode(value)

    def decode(self, raw: Any) -> Any:
        """None for the sentinel."""
        return None if _means_none(raw, self.wire_none) else self.inner.decode(raw)

    def check_many(self, name: str, values: Sequence[Any]) -> tuple[Any, ...]:
        """Each entry None or the inner kind's value (at once when it takes them as they are)."""
        if not _is_nan(self.wire_none) and self.inner.takes_as_is(
            [v for v in values if v is not None]
        ):
            return tuple(values)
        return tuple(self.check(f"{name}[{i}]", v) for i, v in enumerate(values))

    def decode_many(self, raws: Sequence[Any]) -> tuple[Any, ...]:
        """Each entry None for the sentinel, else the inner kind's."""
        none = self.wire_none
        if not (isinstance(none, tuple) and len(none) == 2) or _is_nan(none[0]) or _is_nan(none[1]):
            return super().decode_many(raws)
        nx, ny = none
        decode = self.inner.decode
        return tuple(None if r[0] == nx or r[1] == ny else decode(r) for r in raws)

    def fast_src(self, x: str, ns: dict[str, Any]) -> str | None:
        """None, or what the inner kind takes as it is (a NaN is not: `check` makes it None)."""
        inner = self.inner.fast_src(x, ns)
        return None if inner is None else f"({x} is None or {inner})"

    def encode_src(self, x: str, ns: dict[str, Any]) -> str:
        """The sentinel for None."""
        none = tablegen.ref(ns, self.wire_none, "none")
        return f"({none} if {x} is None else {self.inner.encode_src(x, ns)})"

    def decode_src(self, x: str, ns: dict[str, Any]) -> str:
        """None for the sentinel (either coordinate of a pair's; NaN for NaN)."""
        none = self.wire_none
        if isinstance(none, tuple):
            if len(none) != 2 or _is_nan(none[0]) or _is_nan(none[1]):
                return super().decode_src(x, ns)
            means = f"{x}[0] == {none[0]!r} or {x}[1] == {none[1]!r}"
        elif _is_nan(none):
            means = f"{x} != {x}"
        elif type(none) is int:
            means = f"{x} == {none!r}"
        else:
            return super().decode_src(x, ns)
        return f"(None if {means} else {self.inner.decode_src(x, ns)})"


def _means_none(raw: Any, none: Any) -> bool:
    if isinstance(none, tuple):
        return any(_means_none(r, n) for r, n in zip(raw, none, strict=True))
    if _is_nan(none):
        return _is_nan(raw)
    return bool(raw == none)


class Pair(Kind):
    """An (x, y) of ``inner`` values, in two wire fields (the row names both)."""

    def __init__(self, inner: Kind) -> None:
        self.inner = inner
        self.mavlink_type = inner.mavlink_type
        self.units = inner.units

    def check(self, name: str, value: Any) -> tuple[Any, Any]:
        """Each coordinate checked, named ``name[0]`` and ``name[1]``."""
        x, y = value
        return (self.inner.check(f"{name}[0]", x), self.inner.check(f"{name}[1]", y))

    def encode(self, value: Any) -> tuple[Any, Any]:
        """Both coordinates' wire values."""
        return (self.inner.encode(value[0]), self.inner.encode(value[1]))

    def decode(self, raw: Any) -> tuple[Any, Any]:
        """Both coordinates."""
        return (self.inner.decode(raw[0]), self.inner.decode(raw[1]))

    def takes_as_is(self, values: Sequence[Any]) -> bool:
        """2-tuples whose coordinates the inner kind takes as they are."""
        if not all(type(v) is tuple and len(v) == 2 for v in values):
            return False
        inner = self.inner
        return inner.takes_as_is([v[0] for v in values]) and inner.takes_as_is(
            [v[1] for v in values]
        )

    def fast_src(self, x: str, ns: dict[str, Any]) -> str | None:
        """A 2-tuple whose coordinates the inner kind takes as they are."""
        first, second = self.inner.fast_src(f"{x}[0]", ns), self.inner.fast_src(f"{x}[1]", ns)
        if first is None or second is None:
            return None
        return f"(type({x}) is tuple and len({x}) == 2 and {first} and {second})"

    def encode_src(self, x: str, ns: dict[str, Any]) -> str:
        """Both coordinates' wire values."""
        inner = self.inner
        return f"({inner.encode_src(f'{x}[0]', ns)}, {inner.encode_src(f'{x}[1]', ns)})"

    def decode_src(self, x: str, ns: dict[str, Any]) -> str:
        """Both coordinates (the inner kind's decoding of a simple name only)."""
        if type(self.inner).decode is Kind.decode:
            return f"({x}[0], {x}[1])"
        return super().decode_src(x, ns)

    def decode_many(self, raws: Sequence[Any]) -> tuple[Any, ...]:
        """Each (x, y); as they come when the inner kind decodes as identity."""
        if type(self.inner).decode is Kind.decode:
            return tuple(tuple(r) for r in raws)
        return super().decode_many(raws)


@dataclasses.dataclass(frozen=True, kw_only=True, slots=True)
class Row:
    """One field of a message's table."""

    name: str
    """The dataclass attribute."""
    kind: Kind
    wire: tuple[str, ...]
    """The wire field, or the two of a `Pair`."""
    bits: int | None
    """The bits of the wire field this value takes (a bitmask several rows share), or all."""
    per_uav: bool
    """An entry per UAV of the message's arrays."""
    none_is_default: bool
    """None stands for a default the class's ``_check`` fills in (not for a wire value)."""

    def check(self, prefix: str, value: Any) -> Any:
        """The checked value of attribute ``prefix.name``."""
        name = f"{prefix}.{self.name}"
        if self.per_uav:
            return self.kind.check_many(name, tuple(value))
        return self.kind.check(name, value)


def wire(
    kind: Kind,
    name: str | tuple[str, str] | None = None,
    *,
    bits: int | None = None,
    per_uav: bool = False,
    default: Any = dataclasses.MISSING,
) -> Any:
    """Declare a message field: its kind, its wire field (default: the attribute's name), and
    optionally the ``bits`` of a shared bitmask it takes, ``per_uav`` arrays, a ``default``."""
    row = {"kind": kind, "wire": name, "bits": bits, "per_uav": per_uav}
    return dataclasses.field(default=default, metadata={_KEY: row})


@dataclasses.dataclass(frozen=True, kw_only=True, slots=True)
class Table:
    """A private message's id, name and rows."""

    msg_id: int
    name: str
    """The dialect's message name, e.g. ``HLAPF_TICK``."""
    cls: type
    rows: tuple[Row, ...]
    count: str | None
    """The wire field holding how many entries of the per-UAV arrays are used."""
    length: int
    """The per-UAV arrays' length on the wire."""
    encode: Callable[[Any], dict[str, Any]] = dataclasses.field(repr=False, compare=False)
    """`reference_to_wire` of this table, written out (`protocol.tablegen`)."""
    decode: Callable[[Any], Any] = dataclasses.field(repr=False, compare=False)
    """`reference_from_wire` of this table, written out."""

    @property
    def wire_fields(self) -> dict[str, tuple[str, str | None]]:
        """Every wire field of the table: (MAVLink type, units); arrays as ``type[length]``."""
        out: dict[str, tuple[str, str | None]] = {}
        if self.count is not None:
            out[self.count] = ("uint8_t", None)
        for row in self.rows:
            kind_type = row.kind.mavlink_type
            wire_type = f"{kind_type}[{self.length}]" if row.per_uav else kind_type
            for name in row.wire:
                out[name] = (wire_type, row.kind.units)
        return out


TABLES: dict[str, Table] = {}
"""Every private message's table, by the dialect's message name."""
_BY_CLASS: dict[type, Table] = {}


@dataclass_transform(kw_only_default=True, frozen_default=True, field_specifiers=(wire,))
def private_message(
    msg_id: int, name: str, *, count: str | None = None, length: int = 0
) -> Callable[[type[T]], type[T]]:
    """Make the class (fields declared with `wire`) the dialect message ``name``: a frozen,
    keyword-only, slotted dataclass that checks itself; `to_wire` and `from_wire` know it."""

    def build(cls: type[T]) -> type[T]:
        setattr(cls, "__post_init__", reference_post_init)  # noqa: B010 - dataclass() looks
        made = dataclasses.dataclass(frozen=True, kw_only=True, slots=True)(cls)
        rows = tuple(_row(f) for f in dataclasses.fields(made))  # type: ignore[arg-type]
        ns: dict[str, Any] = {}
        table = Table(
            msg_id=msg_id,
            name=name,
            cls=made,
            rows=rows,
            count=count,
            length=length,
            encode=tablegen.to_wire(rows, count, length, ns),
            decode=tablegen.from_wire(name, made, rows, count, length, ns),
        )
        # the generated check replaces the reference (dataclass's __init__ calls it by name)
        checked = tablegen.post_init(made.__name__, rows, hasattr(made, "_check"), ns)
        made.__post_init__ = checked  # type: ignore[attr-defined]
        TABLES[name] = table
        _BY_CLASS[made] = table
        return made

    return build


def _row(f: dataclasses.Field[Any]) -> Row:
    """The row a `wire` declaration stored in a dataclass field."""
    spec = f.metadata[_KEY]
    wire_name = spec["wire"]
    if wire_name is None:
        names: tuple[str, ...] = (f.name,)
    else:
        names = (wire_name,) if isinstance(wire_name, str) else tuple(wire_name)
    return Row(
        name=f.name,
        kind=spec["kind"],
        wire=names,
        bits=spec["bits"],
        per_uav=spec["per_uav"],
        none_is_default=f.default is None,
    )


@dataclass_transform(kw_only_default=True, frozen_default=True, field_specifiers=(wire,))
def message_fields(cls: type[T]) -> type[T]:
    """Rows that several messages begin with, as their base class (a frozen dataclass)."""
    return dataclasses.dataclass(frozen=True, kw_only=True, slots=True)(cls)


def reference_post_init(self: Any) -> None:
    """What a message's ``__post_init__`` does: every row's check in order, then the class's
    ``_check`` (the definition; each class runs `protocol.tablegen`'s copy of it written out
    for its rows)."""
    table = _BY_CLASS[type(self)]
    prefix = type(self).__name__
    for row in table.rows:
        value = getattr(self, row.name)
        if value is None and row.none_is_default:
            continue
        object.__setattr__(self, row.name, row.check(prefix, value))
    extra = getattr(self, "_check", None)
    if extra is not None:
        extra()


def table_of(message: object) -> Table:
    """The table of a private message (KeyError for anything else)."""
    return _BY_CLASS[type(message)]


def _put(out: dict[str, Any], name: str, value: Any, bits: int | None) -> None:
    """Store a wire value, or OR it into its ``bits`` of a shared bitmask."""
    if bits is None:
        out[name] = value
    elif isinstance(value, list):
        old = out.get(name, [0] * len(value))
        out[name] = [
            o | ((v << tablegen.shift_of(bits)) & bits) for o, v in zip(old, value, strict=True)
        ]
    else:
        out[name] = out.get(name, 0) | ((value << tablegen.shift_of(bits)) & bits)


def _put_row(out: dict[str, Any], row: Row, value: Any, length: int) -> int:
    """Store a per-UAV row's wire arrays (zero-padded to `length`); how many entries it has."""
    used = len(value)
    encoded = [row.kind.encode(v) for v in value]
    columns = list(map(list, zip(*encoded, strict=True))) if len(row.wire) == 2 else [encoded]
    for name, column in zip(row.wire, columns, strict=True):
        _put(out, name, column + [0] * (length - used), row.bits)
    return used


def _get_row(row: Row, msg: Any, used: int) -> Any:
    """A per-UAV row's decoded entries, the first `used` of its wire arrays."""
    raws = [getattr(msg, name)[:used] for name in row.wire]
    if row.bits is not None:
        bits, shift = row.bits, tablegen.shift_of(row.bits)
        raws = [[(v & bits) >> shift for v in raw] for raw in raws]
    items = list(zip(*raws, strict=True)) if len(raws) == 2 else raws[0]
    return row.kind.decode_many(items)


def to_wire(message: object) -> dict[str, Any]:
    """The wire fields of a private message: keyword arguments of pymavlink's message class."""
    return table_of(message).encode(message)


def from_wire(table: Table, msg: Any) -> Any:
    """The typed message of a parsed pymavlink message of ``table`` (ValueError on bad values)."""
    return table.decode(msg)


def reference_to_wire(message: object) -> dict[str, Any]:
    """`to_wire` by reading the table row by row (the definition of each table's
    `Table.encode`)."""
    table = table_of(message)
    out: dict[str, Any] = {}
    used = 0
    for row in table.rows:
        value = getattr(message, row.name)
        if row.per_uav:
            used = _put_row(out, row, value, table.length)
        else:
            encoded = row.kind.encode(value)
            parts = encoded if len(row.wire) == 2 else (encoded,)
            for name, part in zip(row.wire, parts, strict=True):
                _put(out, name, part, row.bits)
    if table.count is not None:
        out[table.count] = used
    return out


def reference_from_wire(table: Table, msg: Any) -> Any:
    """`from_wire` by reading the table row by row (the definition of `Table.decode`)."""
    used = 0
    if table.count is not None:
        used = getattr(msg, table.count)
        if not 1 <= used <= table.length:
            raise ValueError(f"{table.name}.{table.count}: 1..{table.length}, got {used}")
    values: dict[str, Any] = {}
    for row in table.rows:
        if row.per_uav:
            values[row.name] = _get_row(row, msg, used)
            continue
        raws = [getattr(msg, name) for name in row.wire]
        if row.bits is not None:
            bits, shift = row.bits, tablegen.shift_of(row.bits)
            raws = [(raw & bits) >> shift for raw in raws]
        values[row.name] = row.kind.decode(tuple(raws) if len(raws) == 2 else raws[0])
    return table.cls(**values)
