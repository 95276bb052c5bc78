"""What a scenario may ask for, how its file may be encoded, and what it is called.

The bounds keep one run within memory and the wire's integer fields; each is
one `ScenarioError` naming the YAML path (or the option) and the limit, found
before anything is built or allocated.
"""

from __future__ import annotations

import dataclasses
import time
from pathlib import Path

import pytest

from scenarios import ScenarioError, load_scenario, scenario_hash
from scenarios.errors import shown
from scenarios.schema import (
    MAX_CELLS_PER_AXIS,
    MAX_DEPTH,
    MAX_FILE_BYTES,
    MAX_PRIOR_TARGETS,
    MAX_STEPS,
    MAX_TARGETS,
    MAX_THREATS,
    MAX_TRACK_POSITIONS,
    check_rules,
    start_cells,
)
from scenarios.seeding import MAX_SEED, Stream, rng

TARGET = "{{id: {i}, start_km: [1, 1], speed_m_s: 0, heading_rad: 0, known: [{k}]}}"
THREAT = "{{id: {i}, centre_km: [50, 50], radius_km: 1}}"


def items(template: str, n: int, known: str = "") -> str:
    return "[" + ", ".join(template.format(i=i, k=known) for i in range(n)) + "]"


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"steps": MAX_STEPS + 1}, f"--steps: must be in [1, {MAX_STEPS}], got {MAX_STEPS + 1}"),
        ({"overrides": [f"steps={10**12}"]}, f"steps: must be in [1, {MAX_STEPS}], got 10000"),
        ({"uavs": 5001}, "--uavs: must be in [1, 5000], got 5001"),
        ({"overrides": ["uavs.count=5001"]}, "uavs.count: must be in [1, 5000], got 5001"),
        (
            {"steps": 50_000, "uavs": 250},
            f"--steps: 50000 steps x (250 UAVs + 20 targets) record 13,500,270 positions, "
            f"more than the {MAX_TRACK_POSITIONS:,} a run may keep",
        ),
        (
            {"overrides": [f"targets={items(TARGET, MAX_TARGETS + 1)}"]},
            f"targets: lists {MAX_TARGETS + 1}, more than the {MAX_TARGETS} allowed",
        ),
        (
            {"overrides": [f"targets={items(TARGET, MAX_PRIOR_TARGETS + 1, 'position')}"]},
            f"targets: 256 targets with a prior, more than the {MAX_PRIOR_TARGETS} allowed",
        ),
        (
            {"overrides": [f"threats={items(THREAT, MAX_THREATS + 1)}"]},
            f"threats: lists {MAX_THREATS + 1}, more than the {MAX_THREATS} allowed",
        ),
        (
            {"overrides": [f"area.cells_y={MAX_CELLS_PER_AXIS + 1}"]},
            f"area.cells_y: must be in [1, {MAX_CELLS_PER_AXIS}], got {MAX_CELLS_PER_AXIS + 1}",
        ),
        ({"overrides": ["area.size_km_x=5000"]}, "area.size_km_x: must be <= 1000, got 5000"),
        (
            {"overrides": ["aco.attraction_range_km=500"]},
            "aco.attraction_range_km: must be <= 100 (100 cells), got 500",
        ),
    ],
)
def test_a_bound_names_the_path_and_the_limit(kwargs: dict[str, object], message: str) -> None:
    t0 = time.perf_counter()
    with pytest.raises(ScenarioError) as info:
        load_scenario("paper", **kwargs)  # type: ignore[arg-type]
    assert message in str(info.value)
    assert time.perf_counter() - t0 < 5  # said before any long work


def test_the_paper_is_far_inside_every_bound() -> None:
    s = load_scenario("paper", steps=MAX_STEPS // 10, uavs=20)
    assert s.steps == 10_000 and s.uavs.count == 20


def test_a_file_too_large_is_refused_unread(tmp_path: Path) -> None:
    p = tmp_path / "big.yaml"
    p.write_bytes(b"extends: paper\n" + b"#" * MAX_FILE_BYTES)
    with pytest.raises(ScenarioError, match=rf"big\.yaml: {MAX_FILE_BYTES + 15:,} bytes, more "):
        load_scenario(str(p))


def test_nesting_is_bounded_in_files_and_overrides(tmp_path: Path) -> None:
    p = tmp_path / "deep.yaml"
    deep = "[" * (MAX_DEPTH + 1) + "]" * (MAX_DEPTH + 1)
    p.write_text(f"extends: paper\n\niapf: {deep}\n")
    with pytest.raises(ScenarioError, match=r"deep\.yaml:3: nested deeper than 16 levels"):
        load_scenario(str(p))
    with pytest.raises(ScenarioError, match=r"^--set cs\.tau: nested deeper than 16 levels$"):
        load_scenario("paper", overrides=[f"cs.tau={deep}"])
    # as deep as allowed: an ordinary type error, not a nesting error
    ok = "[" * (MAX_DEPTH - 1) + "]" * (MAX_DEPTH - 1)
    with pytest.raises(ScenarioError, match=r"cs\.tau: must be a number, got \[{4}\.{3}\]{4}"):
        load_scenario("paper", overrides=[f"cs.tau={ok}"])


@pytest.mark.parametrize("encoding", ["utf-8", "utf-8-sig", "utf-16", "utf-32"])
def test_utf8_and_yaml_encodings_with_a_byte_order_mark_load(tmp_path: Path, encoding: str) -> None:
    p = tmp_path / "mine.yaml"
    p.write_text("extends: paper\nname: caf\u00e9\ncs: {tau: 0.8}\n", encoding=encoding)
    s = load_scenario(str(p))
    assert s.name == "caf\u00e9" and s.cs.tau == 0.8


def test_bytes_that_are_no_text_are_named(tmp_path: Path) -> None:
    p = tmp_path / "bin.yaml"
    p.write_bytes(b"extends: paper\n\x00\x01")
    with pytest.raises(ScenarioError, match=r"bin\.yaml: character U\+0000 at offset 15"):
        load_scenario(str(p))


def test_an_extending_file_is_called_by_its_own_name(tmp_path: Path) -> None:
    (tmp_path / "base.yaml").write_text("extends: paper\ncs: {tau: 0.8}\n")
    (tmp_path / "mine.yaml").write_text("extends: base.yaml\n")
    (tmp_path / "named.yaml").write_text("extends: mine.yaml\nname: trial 3\n")
    assert load_scenario(str(tmp_path / "mine.yaml")).name == "mine"
    assert load_scenario(str(tmp_path / "named.yaml")).name == "trial 3"
    assert load_scenario("paper-20").name == "paper-20" and load_scenario("paper").name == "paper"
    # the name is part of the scenario, so the two ends of a mission agree on it
    assert scenario_hash(load_scenario(str(tmp_path / "mine.yaml"))) != scenario_hash(
        load_scenario(str(tmp_path / "base.yaml"))
    )


def test_extends_blames_the_file_that_says_it(tmp_path: Path) -> None:
    (tmp_path / "mine.yaml").write_text("extends: papr\n")
    with pytest.raises(ScenarioError) as info:
        load_scenario(str(tmp_path / "mine.yaml"))
    assert str(info.value).startswith(
        f"{tmp_path / 'mine.yaml'}: extends: no scenario named 'papr'"
    )
    with pytest.raises(ScenarioError, match=r"^--scenario: no scenario named 'papr'"):
        load_scenario("papr")
    (tmp_path / "loop.yaml").write_text("extends: loop.yaml\n")
    with pytest.raises(ScenarioError, match=r"loop\.yaml: extends: cycle: "):
        load_scenario(str(tmp_path / "loop.yaml"))


def test_bad_data_is_quoted_short() -> None:
    assert shown("x" * 1000).count("x") < 70
    assert shown(list(range(1000))).endswith("...]")
    with pytest.raises(ScenarioError) as info:
        load_scenario("paper", overrides=[f"steps={list(range(10_000))}"])
    assert len(str(info.value)) < 120


def test_seeds_are_uint64() -> None:
    assert rng(MAX_SEED, Stream.TARGET).integers(10) >= 0
    with pytest.raises(ValueError, match=r"seed must be in 0\.\.18446744073709551615"):
        rng(MAX_SEED + 1, Stream.TARGET)


def test_more_uavs_than_the_start_edge_holds_start_in_rows_as_far_as_the_grid_goes() -> None:
    paper = load_scenario("paper")
    s = load_scenario("paper", uavs=250)
    cells = start_cells(s)
    assert len(set(cells)) == 250 and {y for _, y in cells} == {0, 1, 2}
    assert cells[:100] == [(x, 0) for x in range(100)] and cells[200:] == [
        (int((i + 0.5) * 2), 2) for i in range(50)
    ]
    assert start_cells(paper) == start_cells(load_scenario("paper", uavs=10))
    target = dataclasses.replace(paper.targets[0], start_km=(5.0, 5.0))
    narrow = dataclasses.replace(
        paper,
        area=dataclasses.replace(paper.area, size_km_y=20.0, cells_y=20),
        targets=(target,),
        threats=(),
        uavs=dataclasses.replace(paper.uavs, count=2001),
    )
    with pytest.raises(ScenarioError) as caught:
        check_rules(narrow)
    assert str(caught.value) == (
        "uavs.count: 2001 UAVs need 21 rows of 100 cells at the south edge, the grid has 20"
    )
