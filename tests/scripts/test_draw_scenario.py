"""scripts/draw_scenario.py: the shipped unseen layouts are what their seeds draw, and keep
the script's rules (the paper's mix of priors and threat radii, nothing inside a threat)."""

from __future__ import annotations

import importlib.util
import math
import re
import subprocess
import sys
from pathlib import Path
from types import ModuleType

import pytest

from scenarios import load_scenario
from scenarios.load import scenario_hash

REPO = Path(__file__).resolve().parents[2]
DATA = REPO / "scenarios" / "data"


def script() -> ModuleType:
    spec = importlib.util.spec_from_file_location(
        "draw_scenario", REPO / "scripts" / "draw_scenario.py"
    )
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.mark.parametrize("name", ["unseen-1", "unseen-2"])
def test_a_shipped_layout_is_what_its_seed_draws(name: str) -> None:
    text = (DATA / f"{name}.yaml").read_text()
    seed = int(re.search(r"--seed (\d+) --name", text).group(1))  # type: ignore[union-attr]
    assert script().draw(seed, name) == text


@pytest.mark.parametrize("name", ["unseen-1", "unseen-2"])
def test_a_layout_keeps_the_papers_mix_and_the_rules(name: str) -> None:
    s = load_scenario(name)
    paper = load_scenario("paper")
    assert s.name == name and scenario_hash(s) != scenario_hash(paper)
    assert (s.uavs, s.horizon, s.iapf, s.cs, s.target_motion) == (
        paper.uavs,
        paper.horizon,
        paper.iapf,
        paper.cs,
        paper.target_motion,
    )
    assert [sorted(t.known) for t in s.targets] == [sorted(t.known) for t in paper.targets]
    assert sorted(h.radius_km for h in s.threats) == sorted(h.radius_km for h in paper.threats)
    for t in s.targets:
        assert all(math.dist(t.start_km, h.centre_km) > h.radius_km for h in s.threats)
        if "heading" not in t.known and t.speed_m_s is not None and t.speed_m_s > 0:
            assert "speed" in t.known  # a known speed with a random heading: a random walk
    for a, b in ((a, b) for i, a in enumerate(s.threats) for b in s.threats[i + 1 :]):
        assert math.dist(a.centre_km, b.centre_km) >= a.radius_km + b.radius_km + 2.0
    assert min(h.centre_km[1] - h.radius_km for h in s.threats) >= 5.0  # clear of the start


def test_the_script_is_deterministic_and_checks_its_seed() -> None:
    run = [sys.executable, str(REPO / "scripts" / "draw_scenario.py")]
    a = subprocess.run([*run, "--seed", "9", "--name", "x"], capture_output=True, text=True)
    b = subprocess.run([*run, "--seed", "9", "--name", "x"], capture_output=True, text=True)
    assert a.returncode == 0 and a.stdout == b.stdout and "name: x" in a.stdout
    bad = subprocess.run([*run, "--seed", "-3", "--name", "x"], capture_output=True, text=True)
    assert bad.returncode == 2 and "--seed must be >= 0" in bad.stderr
