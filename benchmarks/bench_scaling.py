"""How one in-process run's cost grows with the swarm and the area (issue 13's scaling table).

    python benchmarks/bench_scaling.py [--uavs 10 20 50 100 160 200 500] [--grids 100 400]
                                       [--planner hl-apf] [--runs 3] [--steps 250]

For each grid of G x G cells of 1 km (the paper's cell; G = 100 is the paper's
area, G = 400 sixteen times it) and each swarm size N, it runs `gcs.sim.simulate`
of the paper's scenario with `--set area...` and `--uavs N`, `--runs` seeds
(0, 1, ...), in this process after one warm-up run, and prints one JSON line
per cell of the table and, at the end, the table as Markdown:

- `cpu_ms_per_run`: the median CPU time of a run (`time.process_time`);
- `us_per_uav_step`: that over N x (steps + 1);
- `density`: N per 1,000 cells (the paper's mission is 1.0).

Per-run time linear in N at fixed density means `us_per_uav_step` flat along a
column at the same density: compare N on the 100 grid with 16 N on the 400 grid.
"""

from __future__ import annotations

import argparse
import json
import statistics
import time

from gcs.sim import simulate
from protocol.states import Planner
from scenarios import Scenario, load_scenario


def scenario_of(grid_cells: int, uavs: int, steps: int) -> Scenario:
    """The paper's scenario on `grid_cells`^2 cells of 1 km with `uavs` UAVs."""
    area = [f"area.{k}={grid_cells}" for k in ("size_km_x", "size_km_y", "cells_x", "cells_y")]
    return load_scenario("paper", overrides=area, uavs=uavs, steps=steps)


def cpu_per_run_s(scenario: Scenario, planner: Planner, runs: int) -> float:
    """Median CPU seconds of `runs` simulations (seeds 0..runs-1)."""
    times = []
    for seed in range(runs):
        t0 = time.process_time()
        simulate(scenario, planner, seed)
        times.append(time.process_time() - t0)
    return statistics.median(times)


def main() -> None:
    """Run the table and print JSON lines, then Markdown."""
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--uavs", type=int, nargs="+", default=[10, 20, 50, 100, 160, 200, 500])
    ap.add_argument("--grids", type=int, nargs="+", default=[100, 400])
    ap.add_argument("--planner", type=Planner.parse, default=Planner.HL_APF)
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--steps", type=int, default=250)
    args = ap.parse_args()
    warm = scenario_of(100, 10, 10)
    simulate(warm, args.planner, 0)  # imports, kernels, caches
    rows: dict[tuple[int, int], dict[str, float]] = {}
    for grid in args.grids:
        for n in args.uavs:
            s = cpu_per_run_s(scenario_of(grid, n, args.steps), args.planner, args.runs)
            row = {
                "grid": grid,
                "uavs": n,
                "density": round(n / (grid * grid) * 1000, 3),
                "cpu_ms_per_run": round(s * 1000, 1),
                "us_per_uav_step": round(s / (n * (args.steps + 1)) * 1e6, 1),
            }
            rows[(grid, n)] = row
            print(json.dumps({"planner": args.planner.label, **row}), flush=True)
    head = " | ".join(f"{g} x {g}: ms/run (us/UAV-step)" for g in args.grids)
    print(f"\n| UAVs | {head} |\n|---|" + "---|" * len(args.grids))
    for n in args.uavs:
        cells = [
            f"{rows[(g, n)]['cpu_ms_per_run']:g} ({rows[(g, n)]['us_per_uav_step']:g})"
            for g in args.grids
        ]
        print(f"| {n} | " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main()
