"""Straight-line code for a field table: its checks, encoding and decoding, generated once.

`protocol.table` states what a message's fields are (a `Row` per field) and
applies the rows with loops that read them (`reference_post_init`,
`reference_to_wire`, `reference_from_wire`). Those loops are the definition;
they ask each row's kind what to do, field by field, in every message, and a
lockstep step of ten vehicles makes and parses some thirty messages. So each
table also gets the same three functions written out for its rows, the way
`dataclasses` writes ``__init__`` and attrs its validators: one line or two
per field, the kind's test and conversion inlined (`Kind.fast_src`,
`Kind.encode_src`, `Kind.decode_src`), with no loop, lookup or call left but
the kinds' own; a per-UAV row (an array) gets the same inlined into one
comprehension over its entries.

What a generated check skips is only work whose result is known: a value that
passes its kind's `fast_src` test is the value the kind's ``check`` returns,
so nothing is stored; a common value it does not take (a plain int for an
enum) may be converted as ``check`` would (`Kind.convert_src`); any other
value goes to the row's ``check``, which normalises it or raises with its
message, rows in the same order. A test
(``tests/protocol/test_protocol_tablegen.py``) holds every generated function
to its reference on random values, the refused ones included.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any, Protocol


class _Row(Protocol):
    """What this module reads of a `protocol.table.Row`."""

    @property
    def name(self) -> str: ...
    @property
    def kind(self) -> Any: ...
    @property
    def wire(self) -> tuple[str, ...]: ...
    @property
    def bits(self) -> int | None: ...
    @property
    def per_uav(self) -> bool: ...
    @property
    def none_is_default(self) -> bool: ...
    def check(self, prefix: str, value: Any) -> Any: ...


def ref(ns: dict[str, Any], value: object, hint: str = "c") -> str:
    """A name under which generated code finds `value` (registered in `ns` once)."""
    for key, held in ns.items():
        if held is value:
            return key
    key = f"_{hint}{len(ns)}"
    ns[key] = value
    return key


def shift_of(bits: int) -> int:
    """Where a bitmask's lowest set bit is: how far its value is shifted into it."""
    return (bits & -bits).bit_length() - 1


def _function(name: str, args: str, body: Sequence[str], ns: dict[str, Any]) -> Callable[..., Any]:
    source = f"def {name}({args}):\n" + "".join(f"    {line}\n" for line in body)
    exec(compile(source, f"<protocol.tablegen {name}>", "exec"), ns)
    made: Callable[..., Any] = ns[name]
    made.__source__ = source  # type: ignore[attr-defined]  # for a reader and the tests
    return made


def post_init(
    cls_name: str, rows: Sequence[_Row], has_check: bool, ns: dict[str, Any]
) -> Callable[[Any], None]:
    """The ``__post_init__`` of a table's class: each row's test, its check when the test
    fails (the value normalised and stored, or the error), then the class's ``_check``."""
    ns.update(_set=object.__setattr__, _P=cls_name)
    body: list[str] = []
    for row in rows:
        check = ref(ns, row.check, "check")
        if row.per_uav:
            body.extend(_per_uav_post_init(row, check, ns))
            continue
        fast = row.kind.fast_src("v", ns)
        body.append(f"v = self.{row.name}")
        cond = "True" if fast is None else f"not {fast}"
        if row.none_is_default:
            cond = f"v is not None and {cond}"
        body.append(f"if {cond}:")
        convert = row.kind.convert_src("v", ns)
        if convert is None:
            body.append(f"    _set(self, {row.name!r}, {check}(_P, v))")
        else:
            body.append(f"    c = {convert}")
            body.append(f"    _set(self, {row.name!r}, {check}(_P, v) if c is None else c)")
    if has_check:
        body.append("self._check()")
    if not body:
        body.append("pass")
    return _function("__post_init__", "self", body, ns)


def _per_uav_post_init(row: _Row, check: str, ns: dict[str, Any]) -> list[str]:
    """A per-UAV row's part of ``__post_init__``: a tuple whose every entry passes the kind's
    test is kept; else a tuple whose every entry the kind converts becomes the converted
    tuple; anything else goes to the row's check."""
    lines = [f"v = self.{row.name}"]
    entry = row.kind.fast_src("x", ns)
    if entry is None:
        return [*lines, f"_set(self, {row.name!r}, {check}(_P, v))"]
    lines.append(f"if not (type(v) is tuple and all({entry} for x in v)):")
    convert = row.kind.convert_src("x", ns)
    if convert is None:
        return [*lines, f"    _set(self, {row.name!r}, {check}(_P, v))"]
    return [
        *lines,
        f"    c = [{convert} for x in v] if type(v) is tuple else None",
        f"    _set(self, {row.name!r}, {check}(_P, v) if c is None or None in c else tuple(c))",
    ]


def to_wire(
    rows: Sequence[_Row], count: str | None, length: int, ns: dict[str, Any]
) -> Callable[[Any], dict[str, Any]]:
    """A table's `reference_to_wire`, written out: the keyword arguments of pymavlink's
    class."""
    body = ["out = {}", "used = 0"]
    shared = {n for row in rows if row.bits is not None and not row.per_uav for n in row.wire}
    body.extend(f"out[{name!r}] = 0" for name in sorted(shared))
    arrays = {n for row in rows if row.bits is not None and row.per_uav for n in row.wire}
    body.extend(f"out[{name!r}] = [0] * {length}" for name in sorted(arrays))
    for row in rows:
        if row.per_uav:
            body.extend(_per_uav_to_wire(row, length, ns))
            continue
        body.append(f"v = m.{row.name}")
        encoded = row.kind.encode_src("v", ns)
        if len(row.wire) == 2:
            body.append(f"e = {encoded}")
            parts = ["e[0]", "e[1]"]
        else:
            parts = [encoded]
        for name, part in zip(row.wire, parts, strict=True):
            if row.bits is None:
                body.append(f"out[{name!r}] = {part}")
            else:
                bits = row.bits
                body.append(f"out[{name!r}] |= ({part} << {shift_of(bits)}) & {bits}")
    if count is not None:
        body.append(f"out[{count!r}] = used")
    body.append("return out")
    return _function("to_wire", "m", body, ns)


def _per_uav_to_wire(row: _Row, length: int, ns: dict[str, Any]) -> list[str]:
    """A per-UAV row's wire arrays, zero-padded to `length` (ORed into a shared bitmask's)."""
    encoded = row.kind.encode_src("x", ns)
    lines = [
        f"v = m.{row.name}",
        "used = len(v)",
        "e = list(v)" if encoded == "x" else f"e = [{encoded} for x in v]",
        f"pad = [0] * ({length} - used)",
    ]
    for j, name in enumerate(row.wire):
        column = "e" if len(row.wire) == 1 else f"[x[{j}] for x in e]"
        if row.bits is None:
            lines.append(f"out[{name!r}] = {column} + pad")
        else:
            ored = f"o | ((x << {shift_of(row.bits)}) & {row.bits})"
            lines.append(f"out[{name!r}] = [{ored} for o, x in zip(out[{name!r}], {column} + pad)]")
    return lines


def _per_uav_from_wire(row: _Row, var: str, ns: dict[str, Any]) -> list[str]:
    """A per-UAV row's entries into `var`: the first ``used`` of its wire arrays (the bits
    it takes of a shared bitmask's), each decoded as the kind decodes one value."""
    columns = [f"msg.{name}[:used]" for name in row.wire]
    if row.bits is not None:
        bits, shift = row.bits, shift_of(row.bits)
        columns = [f"[(y & {bits}) >> {shift} for y in {c}]" for c in columns]
    raws = columns[0] if len(columns) == 1 else f"zip({columns[0]}, {columns[1]})"
    decoded = row.kind.decode_src("x", ns)
    if decoded == "x":
        return [f"{var} = tuple({raws})"]
    return [f"{var} = tuple([{decoded} for x in {raws}])"]


def from_wire(
    table_name: str,
    cls: type,
    rows: Sequence[_Row],
    count: str | None,
    length: int,
    ns: dict[str, Any],
) -> Callable[[Any], Any]:
    """A table's `reference_from_wire`, written out: the typed message of a parsed one."""
    ns["_cls"] = cls
    body: list[str] = []
    if count is not None:
        body.append(f"used = msg.{count}")
        body.append(f"if not 1 <= used <= {length}:")
        message = f"{table_name}.{count}: 1..{length}, got "
        body.append(f"    raise ValueError({message!r} + str(used))")
    names: list[str] = []
    for i, row in enumerate(rows):
        var = f"v{i}"
        names.append(f"{row.name}={var}")
        if row.per_uav:
            body.extend(_per_uav_from_wire(row, var, ns))
            continue
        raws = [f"msg.{name}" for name in row.wire]
        if row.bits is not None:
            raws = [f"(({r} & {row.bits}) >> {shift_of(row.bits)})" for r in raws]
        body.append(f"r = {raws[0]}" if len(raws) == 1 else f"r = ({raws[0]}, {raws[1]})")
        body.append(f"{var} = {row.kind.decode_src('r', ns)}")
    body.append(f"return _cls({', '.join(names)})")
    return _function("from_wire", "msg", body, ns)
