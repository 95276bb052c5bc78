"""The in-process benchmarks still run: a tiny size of each, its JSON read back.

They are not timed here (their figures are in docs/experiments.md); this only
keeps them working as the code under them changes.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

BENCHMARKS = Path(__file__).resolve().parents[2] / "benchmarks"


def run(script: str, *args: str) -> list[str]:
    out = subprocess.run(
        [sys.executable, str(BENCHMARKS / script), *args],
        capture_output=True,
        text=True,
        timeout=240,
    )
    assert out.returncode == 0, out.stderr
    return out.stdout.splitlines()


@pytest.mark.timeout(300)
def test_bench_sim_reports_every_planner_and_the_batch() -> None:
    args = ["--runs", "2", "--per-planner", "1", "--workers", "1", "--repeats", "3"]
    (line,) = run("bench_sim.py", *args)
    out = json.loads(line)
    assert set(out["runs_per_second_one_process"]) == {"iapf", "hl-apf", "hapf-aco", "horizon"}
    cpu = out["cpu_ms_per_run_one_process"]
    assert set(cpu) == set(out["runs_per_second_one_process"]) and min(cpu.values()) > 0
    for planner, batches in out["cpu_ms_per_run_batches"].items():
        assert len(batches) == 3 and cpu[planner] == sorted(batches)[1]  # the median batch
    assert out["hl_apf_2_runs_wall_s"] > 0


@pytest.mark.timeout(300)
def test_bench_scaling_prints_its_rows_and_table() -> None:
    args = ["--uavs", "5", "10", "--grids", "100", "120", "--runs", "1", "--steps", "20"]
    lines = run("bench_scaling.py", *args)
    rows = [json.loads(x) for x in lines if x.startswith("{")]
    assert [(r["grid"], r["uavs"]) for r in rows] == [(100, 5), (100, 10), (120, 5), (120, 10)]
    assert all(r["cpu_ms_per_run"] > 0 for r in rows)
    assert "| UAVs | 100 x 100: ms/run (us/UAV-step) | 120 x 120: ms/run (us/UAV-step) |" in lines


@pytest.mark.timeout(300)
@pytest.mark.skipif(shutil.which("valgrind") is None, reason="bench_instructions needs valgrind")
def test_bench_instructions_counts_a_run() -> None:
    (line,) = run("bench_instructions.py", "--planners", "iapf", "--runs", "1", "--steps", "60")
    out = json.loads(line)
    # a mission of 60 steps is some 25 million instructions; worker threads spinning in valgrind
    # once made it anything from -2.5 to 35 M: a second try must now come within 2 M (the
    # interpreter's own noise, about 1 M in a count)
    (again,) = run("bench_instructions.py", "--planners", "iapf", "--runs", "1", "--steps", "60")
    first = out["million_instructions_per_run"]["iapf"]
    second = json.loads(again)["million_instructions_per_run"]["iapf"]
    assert out["steps"] == 60 and first > 5 and abs(second - first) < 2


@pytest.mark.timeout(400)
def test_bench_serve_flies_n10_beside_a_baseline_round_by_round() -> None:
    """Both N = 10 rows (one process per vehicle, and one for all), this tree flown against
    itself as the baseline: equal JSON everywhere, each round's ratio, and a whole command
    that lasts longer than the set-up and steps it contains."""
    root = Path(__file__).resolve().parents[2]
    args = ["--sizes", "10", "--steps", "20", "--runs", "2", "--baseline", str(root)]
    # this version with the pair left to the scheduler, the baseline with its default
    out = json.loads("\n".join(run("bench_serve.py", *args, "--lockstep-cpu", "off")))
    assert out["runs"] == 2 and out["lockstep_cpu"] == "off"
    pinned = out["n10_per_process_10"]
    assert pinned["steps_pinned"] == 0.0
    assert pinned["baseline"]["steps_pinned"] == (1.0 if len(os.sched_getaffinity(0)) > 1 else 0.0)
    assert out["n10_per_process_1"]["baseline"]["steps_pinned"] == 0.0  # ten processes
    assert out["baseline_packages"] == [str(root / "gcs"), str(root / "vehicles")]
    for key in ("n10_per_process_1", "n10_per_process_10"):
        for row in (out[key], out[key]["baseline"]):
            assert row["equal_json"] is True
            assert len(row["serve_over_simulate_rounds"]) == 2
            low, high = sorted(row["serve_over_simulate_rounds"])
            assert low <= row["serve_over_simulate"] <= high
            assert row["serve_s"] > row["setup_s"] + row["steps_s"] > 0
            assert row["steps_per_s"] > 0
    assert out["n10_per_process_1"]["vehicle_processes"] == 10
    assert out["n10_per_process_10"]["vehicle_processes"] == 1


def test_bench_serve_refuses_a_baseline_without_the_packages(tmp_path: Path) -> None:
    out = subprocess.run(
        [sys.executable, str(BENCHMARKS / "bench_serve.py"), "--baseline", str(tmp_path)],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert out.returncode == 2 and f"--baseline {tmp_path}: no gcs package in it" in out.stderr
