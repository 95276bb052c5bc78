"""The generated checks, encoding and decoding of every table do what the reference loops do.

`protocol.tablegen` writes each table's three functions out; `protocol.table`'s
`reference_*` functions are their definition. Here both run on the same values,
valid and refused (numpy scalars, bools for ints, NaN, infinities, wrong sizes,
strings), and must give equal values of the same types, or the same error.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from protocol.heading import HeadingSector
from protocol.messages import PlannerStatus
from protocol.states import AssignmentState, Planner
from protocol.table import (
    TABLES,
    Table,
    from_wire,
    reference_from_wire,
    reference_post_init,
    reference_to_wire,
    to_wire,
)
from tests.protocol.test_protocol_encoding import (
    mission_starts,
    planner_statuses,
    private_messages,
    rejoins,
    squadron_status_messages,
    swarm_states,
    target_detections,
    target_priors,
    threat_detections,
    ticks,
)

_OF_TABLE = {
    "HLAPF_MISSION_START": mission_starts,
    "HLAPF_PLANNER_STATUS": planner_statuses,
    "HLAPF_REJOIN": rejoins,
    "HLAPF_SQUADRON_STATUS": squadron_status_messages,
    "HLAPF_SWARM_STATE": swarm_states,
    "HLAPF_TARGET_DETECTION": target_detections,
    "HLAPF_TARGET_PRIOR": target_priors,
    "HLAPF_THREAT_DETECTION": threat_detections,
    "HLAPF_TICK": ticks,
}
"""Valid messages of each table."""

_EDGES = [
    *(
        n + d
        for n in (0, 7, 24, 254, 255, 32767, 65534, 65535, 2**31, 2**32, 2**63, 2**64)
        for d in (-1, 0, 1)
    ),
    *(
        x * s
        for x in (0.0, 5e-324, 1.5, 90.0, 90.000001, 180.0, 180.000001, 1e308, math.inf)
        for s in (1, -1)
    ),
    math.nan,
    True,
    False,
    None,
    "3",
    np.int64(3),
    np.float64(1.5),
    b"x" * 31,
    b"x" * 32,
    (1, 2),
    (1, 65535),
    (65535, 1),
    (1,),
    (1, 2, 3),
    *AssignmentState,
    *Planner,
    *HeadingSector,
]
"""Where a range or a type ends, each side of it."""
_SCALARS = st.one_of(
    st.sampled_from(_EDGES),
    st.integers(-(2**33), 2**65),
    st.integers(-2, 300),
    st.floats(),
    st.floats(-200, 200),
    st.booleans(),
    st.none(),
    st.sampled_from([*AssignmentState, *Planner, *HeadingSector]),
    st.builds(np.int64, st.integers(-5, 70_000)),
    st.builds(np.float64, st.floats(-100, 100)),
    st.binary(min_size=30, max_size=33),
    st.tuples(st.integers(-1, 70_000), st.integers(-1, 70_000)),
    st.just("3"),
)
_VALUES = st.one_of(_SCALARS, st.lists(_SCALARS, max_size=25).map(tuple))


def _outcome(call: Any, *args: Any) -> Any:
    """What `call(*args)` returns, or its error as (type, message)."""
    try:
        return ("ok", call(*args))
    except (ValueError, TypeError, OverflowError) as exc:
        return (type(exc).__name__, str(exc))


def _typed(value: Any) -> Any:
    """`value` with the type of every part beside it (equal values of other types differ)."""
    if isinstance(value, tuple | list):
        return (type(value), tuple(_typed(v) for v in value))
    if isinstance(value, float) and math.isnan(value):
        return (float, "nan")
    return (type(value), value)


def _fields(message: Any, table: Table) -> Any:
    return _typed([getattr(message, row.name) for row in table.rows])


def _generated_check(table: Table) -> Any:
    return table.cls.__post_init__  # type: ignore[attr-defined]


def _decoded(decode: Any, table: Table, parsed: Any) -> Any:
    return _fields(decode(table, parsed), table)


def _unchecked(table: Table, values: dict[str, Any]) -> Any:
    """An instance holding `values` as given (its checks not run yet)."""
    made: Any = object.__new__(table.cls)
    for name, value in values.items():
        object.__setattr__(made, name, value)
    return made


def _checked(table: Table, values: dict[str, Any], check: Any) -> Any:
    made = _unchecked(table, values)
    check(made)
    return _fields(made, table)


def test_every_table_has_valid_messages_here() -> None:
    assert sorted(_OF_TABLE) == sorted(TABLES)


@settings(max_examples=1500, deadline=None)
@given(message=private_messages, data=st.data())
def test_the_generated_check_normalises_and_refuses_as_the_reference(
    message: Any, data: st.DataObject
) -> None:
    """A valid message's fields, none, one or two of them replaced by anything."""
    table = _table(message)
    values = {row.name: getattr(message, row.name) for row in table.rows}
    for _ in range(data.draw(st.integers(0, 2), label="replaced")):
        name = data.draw(st.sampled_from([row.name for row in table.rows]), label="field")
        values[name] = data.draw(_VALUES, label=name)
    generated = _outcome(_checked, table, values, _generated_check(table))
    assert generated == _outcome(_checked, table, values, reference_post_init)


@pytest.mark.parametrize("name", sorted(TABLES))
@settings(max_examples=6, deadline=None)
@given(data=st.data())
def test_the_generated_check_takes_and_refuses_each_edge_as_the_reference(
    name: str, data: st.DataObject
) -> None:
    """Every field of a valid message replaced, one at a time, by each value where a range
    or a type ends."""
    table = TABLES[name]
    message = data.draw(_OF_TABLE[name])
    base = {row.name: getattr(message, row.name) for row in table.rows}
    for row in table.rows:
        for edge in _EDGES:
            values = {**base, row.name: edge}
            generated = _outcome(_checked, table, values, _generated_check(table))
            want = _outcome(_checked, table, values, reference_post_init)
            assert generated == want, (row.name, edge)


def _table(message: Any) -> Table:
    return next(t for t in TABLES.values() if t.cls is type(message))


@settings(max_examples=500, deadline=None)
@given(message=private_messages)
def test_the_generated_encoding_is_the_reference_s(message: Any) -> None:
    assert _typed(sorted(to_wire(message).items())) == _typed(
        sorted(reference_to_wire(message).items())
    )


class _Parsed:
    """A parsed message's wire fields, as pymavlink's objects hold them."""

    def __init__(self, fields: dict[str, Any]) -> None:
        self.__dict__.update(fields)


@settings(max_examples=1500, deadline=None)
@given(message=private_messages, data=st.data())
def test_the_generated_decoding_is_the_reference_s(message: Any, data: st.DataObject) -> None:
    """On the wire form of a valid message, and with one wire field replaced by a value that
    may be out of its type or range (a newer or hostile peer's)."""
    table = _table(message)
    fields = to_wire(message)
    if data.draw(st.booleans(), label="perturb"):
        name = data.draw(st.sampled_from(sorted(fields)), label="field")
        old = fields[name]
        if isinstance(old, list):
            fields[name] = [*old[:-1], data.draw(st.integers(-1, 70_000) | st.floats())]
        else:
            fields[name] = data.draw(_SCALARS, label="raw")
    parsed = _Parsed(fields)
    generated = _outcome(_decoded, from_wire, table, parsed)
    assert generated == _outcome(_decoded, reference_from_wire, table, parsed)


@pytest.mark.parametrize("name", sorted(TABLES))
@settings(max_examples=6, deadline=None)
@given(data=st.data())
def test_the_generated_decoding_takes_and_refuses_each_edge_as_the_reference(
    name: str, data: st.DataObject
) -> None:
    """Every wire field of a valid message's wire form replaced, one at a time, by each value
    where a range or a type ends (an array's last entry, for an array)."""
    table = TABLES[name]
    message = data.draw(_OF_TABLE[name])
    base = to_wire(message)
    for field, old in base.items():
        for edge in _EDGES:
            fields = {**base, field: [*old[:-1], edge] if isinstance(old, list) else edge}
            parsed = _Parsed(fields)
            generated = _outcome(_decoded, from_wire, table, parsed)
            want = _outcome(_decoded, reference_from_wire, table, parsed)
            assert generated == want, (field, edge)


def test_a_generated_function_reads_as_plain_python() -> None:
    """The generated check of HLAPF_PLANNER_STATUS: one test per row, nothing stored when it
    passes."""
    source: str = PlannerStatus.__post_init__.__source__  # type: ignore[attr-defined]
    assert "v = self.cell_x\n    if not (type(v) is int and 0 <= v <= 65535):" in source
    assert "for " not in source
    status = PlannerStatus(
        mission_id=1,
        step=2,
        vehicle_id=3,
        cell_x=np.int64(4),  # type: ignore[arg-type]  # normalised by the row's check
        cell_y=5,
        heading_sector=2,
        field_magnitude=0.5,
        assignment_state=0,  # type: ignore[arg-type]
        assignment_subarea=None,
        detection_count=0,
        threat_count=0,
        alive=True,
        move_tier=None,
    )
    assert type(status.cell_x) is int and status.heading_sector is HeadingSector(2)
    assert status.assignment_state is AssignmentState(0)
    with pytest.raises(ValueError, match=r"^PlannerStatus\.cell_y: must fit uint16"):
        PlannerStatus(**{**_status_fields(status), "cell_y": 70_000})


def _status_fields(status: PlannerStatus) -> dict[str, Any]:
    return {row.name: getattr(status, row.name) for row in TABLES["HLAPF_PLANNER_STATUS"].rows}
