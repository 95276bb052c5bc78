"""Validation in one place: raw YAML data -> a checked `Scenario`.

Two passes. `build` walks the dataclasses' type hints and turns plain YAML data
into frozen dataclasses, rejecting unknown keys, missing keys and wrong types.
`check_rules` then checks ranges and cross-field rules. Both name the YAML path
of the bad value and the rule: `targets[3].speed_m_s: must be >= 0, got -5`.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import types
import typing
from collections.abc import Callable, Iterator
from typing import Any, Literal, get_args, get_origin, get_type_hints

from scenarios.errors import ScenarioError, shown
from scenarios.model import Area, Scenario, TargetSpec, UavSpec

RANDOM = "random"
"""YAML spelling of a target speed or heading drawn per run (Table 1 'Random')."""

# Bounds: what one run may ask for, so that a typo (`steps: 10000000000`) is one
# line before anything is allocated instead of a MemoryError or an hour's wait.
# Each message says the limit. The wire's integer fields set some of them.
MAX_FILE_BYTES = 512 * 1024
"""Largest scenario file (the paper's is 7 KB; 1000 targets take about 100 KB)."""
MAX_DEPTH = 16
"""Deepest nesting of YAML collections (targets[0].start_km, the schema's deepest, is at 4)."""
MAX_STEPS = 100_000
"""Iterations of a run: 400 times the paper's 250."""
MAX_UAVS = 5000
"""UAVs of a swarm (the dialect counts them in a uint16; past 254 they fly in several MAVLink
networks, docs/lockstep.md). More UAVs than cells along the start edge start in rows."""
MAX_TARGETS = 1000
"""Targets of a scenario (the paper has 20)."""
MAX_PRIOR_TARGETS = 255
"""Targets with a prior: HLAPF_PRIOR counts the set in a uint8."""
MAX_THREATS = 1000
"""Threats of a scenario (the paper has 5)."""
MAX_FAILURES = 1000
"""Entries of `failures`."""
MAX_OUTAGES = 1000
"""Entries of `outages`."""
MAX_CELLS_PER_AXIS = 2000
"""Grid columns or rows (the paper: 100); a grid of the search map is 32 MB at 2000 x 2000."""
MAX_AREA_KM = 1000.0
"""Extent of the area along x or y: a search area, not a continent, for the WGS84 mapping."""
MAX_RADIUS_CELLS = 100
"""Sensor and ACO attraction radii in cells: each UAV stamps a disc of them every step."""
MAX_TRACK_POSITIONS = 10_000_000
"""(steps + 1) x (UAVs + targets): the positions one run records (160 MB of them)."""
MAX_HORIZON_DEPTH = 12
"""Moves the horizon planner may look ahead (3^12 = 531,441 paths per UAV and step)."""
_LISTS = {
    "targets": MAX_TARGETS,
    "threats": MAX_THREATS,
    "failures": MAX_FAILURES,
    "outages": MAX_OUTAGES,
}


def _join(path: str, key: str | int) -> str:
    if isinstance(key, int):
        return f"{path}[{key}]"
    return f"{path}.{key}" if path else key


def _type_name(tp: Any) -> str:
    origin = get_origin(tp)
    if origin is Literal:
        return " or ".join(repr(a) for a in get_args(tp))
    if origin in (typing.Union, types.UnionType):
        return " or ".join(_type_name(a) for a in get_args(tp))
    if tp is type(None):
        return "null"
    if origin is tuple:
        return "a list"
    if origin is frozenset:
        return "a list"
    if dataclasses.is_dataclass(tp):
        return "a mapping"
    return getattr(tp, "__name__", str(tp))


def _coerce(value: Any, tp: Any, path: str) -> Any:
    """Turn YAML data into a value of type `tp`, or raise naming `path`."""
    origin = get_origin(tp)
    if origin in (typing.Union, types.UnionType):
        return _coerce_union(value, tp, path)
    if origin is Literal:
        if value not in get_args(tp):
            raise ScenarioError(path, f"must be {_type_name(tp)}, got {shown(value)}")
        return value
    if origin is tuple:
        return _coerce_tuple(value, get_args(tp), path)
    if origin is frozenset:
        return _coerce_set(value, get_args(tp)[0], path)
    if dataclasses.is_dataclass(tp):
        return build(typing.cast(type, tp), value, path)
    check = _SCALARS.get(tp)
    if check is None:
        raise TypeError(f"unsupported field type {tp!r} at {path}")  # a bug in the model
    return check(value, path)


def _coerce_union(value: Any, tp: Any, path: str) -> Any:
    """The first member of union `tp` that `value` is; None for an optional's null."""
    args = get_args(tp)
    if value is None and type(None) in args:
        return None
    errors = []
    for arg in args:
        if arg is type(None):
            continue
        try:
            return _coerce(value, arg, path)
        except ScenarioError as exc:
            errors.append(exc)
    if len(errors) == 1:
        raise errors[0]
    raise ScenarioError(path, f"must be {_type_name(tp)}, got {shown(value)}")


def _coerce_tuple(value: Any, args: tuple[Any, ...], path: str) -> tuple[Any, ...]:
    """A `tuple[X, ...]` or a fixed-length `tuple[X, Y]` from a YAML list."""
    if not isinstance(value, list | tuple):
        raise ScenarioError(path, f"must be a list, got {shown(value)}")
    if len(args) == 2 and args[1] is Ellipsis:
        return tuple(_coerce(v, args[0], _join(path, i)) for i, v in enumerate(value))
    if len(value) != len(args):
        raise ScenarioError(path, f"must be a list of {len(args)} values, got {shown(value)}")
    return tuple(
        _coerce(v, a, _join(path, i)) for i, (v, a) in enumerate(zip(value, args, strict=True))
    )


def _coerce_set(value: Any, item: Any, path: str) -> frozenset[Any]:
    """A `frozenset[item]` from a YAML list without repeats."""
    if not isinstance(value, list | tuple):
        raise ScenarioError(path, f"must be a list, got {shown(value)}")
    items = [_coerce(v, item, _join(path, i)) for i, v in enumerate(value)]
    if len(set(items)) != len(items):
        raise ScenarioError(path, f"must not repeat a value, got {shown(value)}")
    return frozenset(items)


def _bool(value: Any, path: str) -> bool:
    if not isinstance(value, bool):
        raise ScenarioError(path, f"must be true or false, got {shown(value)}")
    return value


def _int(value: Any, path: str) -> int:
    if isinstance(value, bool) or not isinstance(value, int):
        raise ScenarioError(path, f"must be an integer, got {shown(value)}")
    return value


def _float(value: Any, path: str) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ScenarioError(path, f"must be a number, got {shown(value)}")
    if not math.isfinite(value):
        raise ScenarioError(path, f"must be a finite number, got {shown(value)}")
    return float(value)


def _str(value: Any, path: str) -> str:
    if not isinstance(value, str):
        raise ScenarioError(path, f"must be a string, got {shown(value)}")
    return value


_SCALARS: dict[Any, Callable[[Any, str], Any]] = {bool: _bool, int: _int, float: _float, str: _str}
"""The checker of each scalar field type (YAML's bool is not an int here)."""


def build(cls: type, data: Any, path: str = "") -> Any:
    """Build dataclass `cls` from a YAML mapping; unknown keys are errors."""
    where = path or "scenario"
    if not isinstance(data, dict):
        raise ScenarioError(where, f"must be a mapping, got {shown(data)}")
    hints = get_type_hints(cls)
    fields = {f.name: f for f in dataclasses.fields(cls)}
    unknown = sorted(str(k) for k in data if k not in fields)
    if unknown:
        raise ScenarioError(
            _join(path, unknown[0]), f"unknown key (allowed: {', '.join(sorted(fields))})"
        )
    kwargs: dict[str, Any] = {}
    for name, f in fields.items():
        sub = _join(path, name)
        if name not in data:
            has_default = (
                f.default is not dataclasses.MISSING or f.default_factory is not dataclasses.MISSING
            )
            if has_default:
                continue
            raise ScenarioError(sub, "is required")
        value = data[name]
        if cls is TargetSpec and name in ("speed_m_s", "heading_rad") and value == RANDOM:
            value = None
        kwargs[name] = _coerce(value, hints[name], sub)
    return cls(**kwargs)


Rule = tuple[str, bool, str]


def _num(value: float) -> str:
    """An integer in full (`1000000000000`), a float as `%g`."""
    return str(value) if isinstance(value, int) else f"{value:g}"


def at_least(path: str, value: float, low: float, strict: bool = False) -> Rule:
    """`value` >= `low` (> with `strict`)."""
    ok = value > low if strict else value >= low
    return (path, ok, f"must be {'>' if strict else '>='} {_num(low)}, got {_num(value)}")


def between(path: str, value: float, low: float, high: float) -> Rule:
    """`low` <= `value` <= `high`."""
    return (
        path,
        low <= value <= high,
        f"must be in [{_num(low)}, {_num(high)}], got {_num(value)}",
    )


def at_most(path: str, value: float, high: float) -> Rule:
    """`value` <= `high`."""
    return (path, value <= high, f"must be <= {_num(high)}, got {_num(value)}")


def _rules(s: Scenario) -> Iterator[Rule]:
    """Yield (path, ok, message) for every rule; the first failing one is reported."""
    a = s.area
    yield at_least("area.size_km_x", a.size_km_x, 0, strict=True)
    yield at_least("area.size_km_y", a.size_km_y, 0, strict=True)
    yield at_most("area.size_km_x", a.size_km_x, MAX_AREA_KM)
    yield at_most("area.size_km_y", a.size_km_y, MAX_AREA_KM)
    yield between("area.cells_x", a.cells_x, 1, MAX_CELLS_PER_AXIS)
    yield between("area.cells_y", a.cells_y, 1, MAX_CELLS_PER_AXIS)
    yield at_least("dt_s", s.dt_s, 0, strict=True)
    yield between("steps", s.steps, 1, MAX_STEPS)
    yield between("origin.lat_deg", s.origin.lat_deg, -90, 90)
    yield between("origin.lon_deg", s.origin.lon_deg, -180, 180)

    yield from _target_rules(s)
    yield from _threat_rules(s)
    yield from _uav_rules(s, s.uavs)
    positions = (s.steps + 1) * (s.uavs.count + len(s.targets))
    yield (
        "steps",
        positions <= MAX_TRACK_POSITIONS,
        f"{s.steps} steps x ({s.uavs.count} UAVs + {len(s.targets)} targets) record "
        f"{positions:,} positions, more than the {MAX_TRACK_POSITIONS:,} a run may keep",
    )

    yield from _iapf_rules(s)

    cs = s.cs
    yield between("cs.partitions", cs.partitions, 1, min(a.cells_x, a.cells_y))
    yield between("cs.s_map_infimum", cs.s_map_infimum, 0, 1)
    yield between("cs.tau", cs.tau, 0, 1)
    yield between("cs.gamma", cs.gamma, 0, 1)
    for name in ("w_p0", "w_p1", "w_p2"):
        yield at_least(f"cs.{name}", getattr(cs, name), 0)
    yield at_least("cs.n_cool", cs.n_cool, 0)
    yield at_least("cs.activation_remaining_targets", cs.activation_remaining_targets, 0)
    yield at_least("cs.max_assignments_per_step", cs.max_assignments_per_step, 1)
    if cs.arrival_radius_km is not None:
        yield at_least("cs.arrival_radius_km", cs.arrival_radius_km, 0, strict=True)

    ac = s.aco
    for name in ("p_detect", "p_false", "diffusion", "prior_mass", "background", "rho", "xi"):
        yield between(f"aco.{name}", getattr(ac, name), 0, 1)
    yield between("aco.q0", ac.q0, 0, 1)
    yield ("aco.p_detect", ac.p_detect > ac.p_false, "must be > aco.p_false")
    yield at_least("aco.tau0", ac.tau0, 0, strict=True)
    yield between("aco.tau_min", ac.tau_min, 0, ac.tau0)
    for name in ("alpha", "beta", "k_att", "attraction_threshold", "attraction_range_km"):
        yield at_least(f"aco.{name}", getattr(ac, name), 0)
    yield at_least("aco.epsilon", ac.epsilon, 0, strict=True)
    yield _radius_rule("aco.attraction_range_km", ac.attraction_range_km, a)

    hz = s.horizon
    yield between("horizon.depth", hz.depth, 1, MAX_HORIZON_DEPTH)
    yield between("horizon.discount", hz.discount, 0, 1)
    for name in ("cell_value", "target_value", "goal_value_per_km", "idle_value"):
        yield at_least(f"horizon.{name}", getattr(hz, name), 0)
    yield at_least("horizon.prior_spread_km", hz.prior_spread_km, 0, strict=True)
    yield between("horizon.claim_steps", hz.claim_steps, 0, MAX_HORIZON_DEPTH)
    yield between("horizon.claim_factor", hz.claim_factor, 0, 1)
    yield _radius_rule("horizon.block_km", hz.block_km, a)
    yield at_least("horizon.block_km", hz.block_km, min(a.cell_km_x, a.cell_km_y))
    yield at_least("horizon.min_block_cells", hz.min_block_cells, 1)
    yield at_least("horizon.distance_offset_km", hz.distance_offset_km, 0, strict=True)

    for i, f in enumerate(s.failures):
        yield between(f"failures[{i}].count", f.count, 0, s.uavs.count)
        yield between(f"failures[{i}].step", f.step, 0, s.steps)
    total = sum(f.count for f in s.failures)
    yield ("failures", total <= s.uavs.count, f"disable {total} UAVs of {s.uavs.count}")
    yield from _outage_rules(s)


def _iapf_rules(s: Scenario) -> Iterator[Rule]:
    ip = s.iapf
    for name in ("k_att", "k_srp", "beta", "k_trp", "d0_km", "urp_b"):
        yield at_least(f"iapf.{name}", getattr(ip, name), 0)
    for name in ("l_srp1_km", "d_max_km", "threat_distance_floor_km", "urp_c_km"):
        yield at_least(f"iapf.{name}", getattr(ip, name), 0, strict=True)
    yield at_least("iapf.l_srp2_km", ip.l_srp2_km, ip.l_srp1_km)
    yield at_least("iapf.urp_distance_margin_km", ip.urp_distance_margin_km, 0, strict=True)
    yield at_least("iapf.urp_range_km", ip.urp_range_km, 0)
    yield ("iapf.d0_km", ip.d0_km < ip.d_max_km, f"must be < d_max_km, got {ip.d0_km:g}")
    if ip.l_uc_km is not None:
        yield at_least("iapf.l_uc_km", ip.l_uc_km, 0, strict=True)
    if ip.l_max_km is not None:
        yield at_least("iapf.l_max_km", ip.l_max_km, s.l_uc_km)
    if ip.n_srp is not None:
        yield at_least("iapf.n_srp", ip.n_srp, 1)
    if ip.decision_std_limit_deg is not None:
        yield between("iapf.decision_std_limit_deg", ip.decision_std_limit_deg, 0, 360)


def _target_rules(s: Scenario) -> Iterator[Rule]:
    a = s.area
    yield ("targets", len(s.targets) > 0, "must list at least one target")
    n_prior = len(s.prior_targets)
    yield (
        "targets",
        n_prior <= MAX_PRIOR_TARGETS,
        f"{n_prior} targets with a prior, more than the {MAX_PRIOR_TARGETS} allowed",
    )
    seen: set[int] = set()
    for i, t in enumerate(s.targets):
        p = f"targets[{i}]"
        yield (f"{p}.id", t.id not in seen, f"repeats target id {t.id}")
        seen.add(t.id)
        yield between(f"{p}.id", t.id, 0, 65535)
        yield between(f"{p}.start_km[0]", t.start_km[0], 0, a.size_km_x)
        yield between(f"{p}.start_km[1]", t.start_km[1], 0, a.size_km_y)
        if t.speed_m_s is not None:
            yield at_least(f"{p}.speed_m_s", t.speed_m_s, 0)
        yield at_least(f"{p}.value", t.value, 0, strict=True)
        for attr in ("speed", "heading"):
            if attr in t.known:
                yield (f"{p}.known", t.has_prior, f"lists {attr} but not position")
                is_random = getattr(t, f"{attr}_m_s" if attr == "speed" else "heading_rad") is None
                yield (f"{p}.known", not is_random, f"lists {attr}, which is random, so unknown")
    m = s.target_motion
    yield at_least("target_motion.random_speed_min_m_s", m.random_speed_min_m_s, 0)
    yield at_least(
        "target_motion.random_speed_max_m_s", m.random_speed_max_m_s, m.random_speed_min_m_s
    )
    yield between("target_motion.heading_redraw_probability", m.heading_redraw_probability, 0, 1)


def _threat_rules(s: Scenario) -> Iterator[Rule]:
    a = s.area
    seen: set[int] = set()
    for i, h in enumerate(s.threats):
        p = f"threats[{i}]"
        yield (f"{p}.id", h.id not in seen, f"repeats threat id {h.id}")
        seen.add(h.id)
        yield between(f"{p}.id", h.id, 0, 65535)
        yield at_least(f"{p}.radius_km", h.radius_km, 0, strict=True)
        yield between(f"{p}.centre_km[0]", h.centre_km[0], 0, a.size_km_x)
        yield between(f"{p}.centre_km[1]", h.centre_km[1], 0, a.size_km_y)


def _outage_rules(s: Scenario) -> Iterator[Rule]:
    """Each outage inside the mission, after step 0; one UAV's outages do not overlap."""
    n, k = s.uavs.count, s.steps
    for i, o in enumerate(s.outages):
        yield (f"outages[{i}].uav", 0 <= o.uav < n, f"must be in [0, {n - 1}], got {o.uav}")
        yield (f"outages[{i}].step", 1 <= o.step <= k, f"must be in [1, {k}], got {o.step}")
        yield (
            f"outages[{i}].back",
            o.step < o.back <= k,
            f"must be in [{o.step + 1}, {k}] (after its step), got {o.back}",
        )
    back: dict[int, tuple[int, int]] = {}
    for i, o in sorted(enumerate(s.outages), key=lambda e: (e[1].uav, e[1].step)):
        before = back.get(o.uav)
        if before is not None:
            yield (
                f"outages[{i}].step",
                o.step >= before[1],
                f"UAV {o.uav} is out until step {before[1]} (outages[{before[0]}]), got {o.step}",
            )
        back[o.uav] = (i, o.back)


def _uav_rules(s: Scenario, u: UavSpec) -> Iterator[Rule]:
    a = s.area
    yield ("uavs.count", 1 <= u.count <= MAX_UAVS, f"must be in [1, {MAX_UAVS}], got {u.count}")
    yield ("uavs.speed_m_s", u.speed_m_s > 0, f"must be > 0, got {u.speed_m_s:g}")
    step_km = u.speed_m_s * s.dt_s / 1000.0
    one_cell = (
        abs(step_km - a.cell_km_x) <= 0.01 * a.cell_km_x and abs(a.cell_km_x - a.cell_km_y) < 1e-9
    )
    yield (
        "uavs.speed_m_s",
        one_cell,
        f"speed_m_s * dt_s must be one square cell per iteration ({a.cell_km_x:g} km), "
        f"got {step_km:g} km",
    )
    turn_ok = u.max_turn_deg in (45.0, 90.0, 135.0)
    yield ("uavs.max_turn_deg", turn_ok, f"must be 45, 90 or 135, got {u.max_turn_deg:g}")
    yield ("uavs.sensor_radius_km", u.sensor_radius_km > 0, "must be > 0")
    yield _radius_rule("uavs.sensor_radius_km", u.sensor_radius_km, a)
    yield ("uavs.min_separation_km", u.min_separation_km >= 0, "must be >= 0")
    if u.start_cells is not None:
        yield (
            "uavs.start_cells",
            len(u.start_cells) == u.count,
            f"must list {u.count} cells (uavs.count), got {len(u.start_cells)}",
        )
        yield (
            "uavs.start_cells",
            len(set(u.start_cells)) == len(u.start_cells),
            "must not repeat a cell",
        )
        for i, (ix, iy) in enumerate(u.start_cells):
            inside = 0 <= ix < a.cells_x and 0 <= iy < a.cells_y
            yield (f"uavs.start_cells[{i}]", inside, f"cell ({ix}, {iy}) is outside the grid")
    else:
        across = u.start_edge in ("west", "east")
        along, depth = (a.cells_y, a.cells_x) if across else (a.cells_x, a.cells_y)
        rows = -(-u.count // along)
        yield (
            "uavs.count",
            rows <= depth,
            f"{u.count} UAVs need {rows} rows of {along} cells at the {u.start_edge} edge, "
            f"the grid has {depth}",
        )
    for i, (ix, iy) in enumerate(start_cells(s)):
        x = (ix + 0.5) * a.cell_km_x
        y = (iy + 0.5) * a.cell_km_y
        for h in s.threats:
            d = math.hypot(x - h.centre_km[0], y - h.centre_km[1])
            yield (
                f"uavs.start_cells[{i}]" if u.start_cells else "uavs.start_edge",
                d > h.radius_km,
                f"UAV {i} would start inside threat {h.id}",
            )


def _radius_rule(path: str, radius_km: float, a: Area) -> Rule:
    limit_km = MAX_RADIUS_CELLS * min(a.cell_km_x, a.cell_km_y)
    return (
        path,
        radius_km <= limit_km,
        f"must be <= {limit_km:g} ({MAX_RADIUS_CELLS} cells), got {radius_km:g}",
    )


def start_cells(s: Scenario) -> list[tuple[int, int]]:
    """Start cell of each UAV: explicit, or evenly spaced along the start edge."""
    u = s.uavs
    if u.start_cells is not None:
        return list(u.start_cells)
    a = s.area
    along = a.cells_y if u.start_edge in ("west", "east") else a.cells_x
    place: dict[str, Callable[[int, int], tuple[int, int]]] = {
        "south": lambda k, row: (k, row),
        "north": lambda k, row: (k, a.cells_y - 1 - row),
        "west": lambda k, row: (row, k),
        "east": lambda k, row: (a.cells_x - 1 - row, k),
    }
    out: list[tuple[int, int]] = []
    for row, first in enumerate(range(0, u.count, along)):  # more UAVs than cells: rows inwards
        n = min(along, u.count - first)
        spots = [min(along - 1, int((i + 0.5) * along / n)) for i in range(n)]
        out.extend(place[u.start_edge](k, row) for k in spots)
    return out


@functools.lru_cache(maxsize=8)
def start_cell_table(s: Scenario) -> tuple[tuple[int, int], ...]:
    """`start_cells`, worked out once per scenario: a process of K vehicles builds K of them,
    each asking for its own (K x N work)."""
    return tuple(start_cells(s))


START_HEADING = {"south": 2, "north": 6, "west": 0, "east": 4}
"""Heading index (45-degree sectors counter-clockwise from east) into the area."""


def check_rules(s: Scenario) -> Scenario:
    """Raise ScenarioError for the first rule `s` breaks; return `s` otherwise."""
    for path, ok, message in _rules(s):
        if not ok:
            raise ScenarioError(path, message)
    return s


def check_sizes(data: Any) -> None:
    """Raise ScenarioError for a list longer than its bound, before anything is built."""
    if not isinstance(data, dict):
        return
    for key, limit in _LISTS.items():
        value = data.get(key)
        if isinstance(value, list) and len(value) > limit:
            raise ScenarioError(key, f"lists {len(value)}, more than the {limit} allowed")


def to_scenario(data: Any) -> Scenario:
    """Build and check a Scenario from merged YAML data."""
    check_sizes(data)
    scenario = build(Scenario, data)
    return check_rules(typing.cast(Scenario, scenario))
