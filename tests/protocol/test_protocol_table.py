"""The field tables of the private messages agree with the dialect XML, and derive the rest."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from protocol import codec, encoding
from protocol.messages import SwarmState, Tick
from protocol.table import (
    TABLES,
    Flag,
    IntRange,
    OrNone,
    Pair,
    UInt,
    from_wire,
    table_of,
    to_wire,
)


def _xml_fields(name: str) -> dict[str, tuple[str, str | None]]:
    cls = getattr(codec.mavlink_module(), f"MAVLink_{name.lower()}_message")
    lengths = dict(zip(cls.ordered_fieldnames, cls.array_lengths, strict=True))
    return {
        field: (
            f"{wire_type}[{lengths[field]}]" if lengths[field] else wire_type,
            cls.fieldunits_by_name.get(field),
        )
        for field, wire_type in zip(cls.fieldnames, cls.fieldtypes, strict=True)
    }


@pytest.mark.parametrize("name", sorted(TABLES))
def test_each_table_names_every_wire_field_with_its_type_and_unit(name: str) -> None:
    """A field renamed, retyped or added in hlapf.xml fails here, not on the wire."""
    assert TABLES[name].wire_fields == _xml_fields(name)


def test_the_tables_are_the_dialect_s_private_messages() -> None:
    module = codec.mavlink_module()
    ids = {getattr(module, f"MAVLINK_MSG_ID_{name}") for name in TABLES}
    assert ids == {table.msg_id for table in TABLES.values()} == encoding.PRIVATE_MESSAGE_IDS
    assert ids == {*range(60100, 60106), 60107, 60108, 60110}


def test_shared_bits_are_ored_into_one_wire_field_and_split_again() -> None:
    state = SwarmState(
        mission_id=1,
        step=2,
        first_uav=0,
        cells=((1, 2), (3, 4)),
        headings=(7, 2),
        alive=(True, False),
        goals=(None, (5, 6)),
    )
    wire = to_wire(state)
    assert wire["count"] == 2
    assert wire["state"] == [7 | encoding.ALIVE_BIT, 2] + [0] * 22
    assert wire["goal_x"][:3] == [encoding.NO_GOAL, 5, 0]
    assert wire["cell_y"][:2] == [2, 4] and len(wire["cell_y"]) == 24

    class Parsed:
        def __getattr__(self, name: str) -> Any:
            return wire[name]

    assert from_wire(table_of(state), Parsed()) == state


def test_a_pair_of_sentinels_means_none_when_either_is_one() -> None:
    goal = OrNone(Pair(IntRange(0, 65534)), (65535, 65535))
    assert goal.decode((65535, 3)) is None and goal.decode((3, 4)) == (3, 4)
    assert goal.encode(None) == (65535, 65535)
    with pytest.raises(ValueError, match=r"goal\[1\]: must be in 0\.\.65534"):
        goal.check("goal", (0, 65535))
    unknown = OrNone(IntRange(0, 9), math.nan)
    assert unknown.check("x", math.nan) is None and unknown.decode(math.nan) is None


def test_a_row_names_its_class_and_field_in_errors() -> None:
    with pytest.raises(ValueError, match=r"^Tick\.detection_count: must fit uint16"):
        Tick(step=1, mission_id=2, state_count=0, detection_count=1 << 16, threat_count=0)


def test_a_wire_count_out_of_range_is_refused_by_name() -> None:
    raw = codec.mavlink_module().MAVLink_hlapf_swarm_state_message(
        1, 2, 0, 25, [0] * 24, [0] * 24, [0] * 24, [0] * 24, [0] * 24
    )
    with pytest.raises(ValueError, match=r"HLAPF_SWARM_STATE\.count: 1\.\.24, got 25"):
        encoding.from_mavlink(raw)


_ENTRY = st.one_of(
    st.integers(-2, 70_000),
    st.sampled_from([0, 7, 8, 65534, 65535, True, False, 1.0, math.nan, None, "3"]),
    st.builds(np.int64, st.integers(0, 10)),
)
_PER_UAV_KINDS = {
    "uint16": UInt(16),
    "heading": IntRange(0, 7),
    "flag": Flag(),
    "cell": Pair(UInt(16)),
    "goal": OrNone(Pair(IntRange(0, 65534, mavlink_type="uint16_t")), (65535, 65535)),
}


def _entries(kind: str) -> st.SearchStrategy[list[Any]]:
    if kind in ("cell", "goal"):
        pair = st.one_of(st.tuples(_ENTRY, _ENTRY), _ENTRY)
        return st.lists(pair, max_size=24)
    return st.lists(_ENTRY, max_size=24)


def _one_by_one(kind: Any, name: str, values: list[Any]) -> tuple[Any, ...] | str:
    try:
        return tuple(kind.check(f"{name}[{i}]", v) for i, v in enumerate(values))
    except (ValueError, TypeError) as exc:
        return f"{type(exc).__name__}: {exc}"


@pytest.mark.parametrize("kind_name", sorted(_PER_UAV_KINDS))
@settings(max_examples=300, deadline=None)
@given(data=st.data())
def test_a_per_uav_row_is_checked_at_once_as_entry_by_entry(
    kind_name: str, data: st.DataObject
) -> None:
    """The fast path of `check_many` (plain ints in range, at C speed) returns what the
    per-entry checks return, and anything else gets the per-entry checks' error."""
    kind = _PER_UAV_KINDS[kind_name]
    values = data.draw(_entries(kind_name))
    want = _one_by_one(kind, "SwarmState.x", values)
    try:
        got: tuple[Any, ...] | str = kind.check_many("SwarmState.x", values)
    except (ValueError, TypeError) as exc:
        got = f"{type(exc).__name__}: {exc}"
    assert got == want
    if isinstance(want, tuple):
        raws = [kind.encode(v) for v in want]
        assert kind.decode_many(raws) == tuple(kind.decode(r) for r in raws)
