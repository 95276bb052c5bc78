"""Benchmark of the paper's mission through the experiment runner.

    python benchmarks/bench_sim.py [--runs 100] [--workers N] [--per-planner 10]
                                   [--repeats 3] [--dask ADDR]

Prints one JSON object:

- `runs_per_second_one_process`: runs per second of each planner, in process
  (`SerialExecutor`, so record building and the store's fsync are included),
  and `cpu_ms_per_run_one_process`, the CPU time of each of those runs (this
  process's, records and store included; the fsync's wait is not CPU). Each
  is the median of `--repeats` batches of `--per-planner` runs, the planners
  taking turns, so that a slow minute of a shared machine moves one batch
  rather than one planner; `cpu_ms_per_run_batches` lists every batch;
- `hl_apf_<runs>_runs_wall_s`: wall time of `--runs` HL-APF runs with 10 UAVs
  through `gcs.experiments.run_grid` on all cores (or `--dask`), into a fresh
  store: pool start-up, pickling, storing and fsync included, i.e. what
  `gcs experiment --planners hl-apf --runs 100` costs;
- `runner_overhead`: that wall time against the ideal (sum of the runs'
  simulation times / workers).

Targets on the 2-core reference machine (issue 13): 100 HL-APF runs in at most
2 s and 20 ms of CPU a run, IAPF and HAPF-ACO at least as fast.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import tempfile
import time

from gcs.experiments import GridSpec, RunStore, expand_grid, run_grid
from gcs.experiments.executors import Executor, ProcessExecutor, SerialExecutor, make_executor
from gcs.sim import simulate
from protocol.states import Planner
from scenarios import load_scenario


def timed_grid(spec: GridSpec, executor: Executor) -> tuple[float, float, int]:
    """(wall s, sum of simulation s, runs) of a grid run into a fresh temporary store."""
    grid = expand_grid(spec)
    with tempfile.TemporaryDirectory(prefix="bench-") as tmp, RunStore(tmp) as store:
        t0 = time.perf_counter()
        outcome = run_grid(grid.runs(), store, executor)
        wall = time.perf_counter() - t0
    if outcome.failures or not outcome.complete:
        raise SystemExit(f"benchmark runs failed: {outcome.failures[:1]}")
    return wall, outcome.compute_s, outcome.computed


def main() -> None:
    """Run the benchmark and print one JSON object."""
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--runs", type=int, default=100, help="HL-APF runs on all cores (100)")
    ap.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    ap.add_argument("--per-planner", type=int, default=10, help="runs per planner, one process")
    ap.add_argument(
        "--repeats", type=int, default=3, help="batches of --per-planner runs per planner (3)"
    )
    ap.add_argument("--dask", metavar="ADDR", help="run the HL-APF batch on a Dask scheduler")
    args = ap.parse_args()
    if args.repeats < 1 or args.per_planner < 1:
        raise SystemExit("bench_sim: --repeats and --per-planner must be at least 1")
    simulate(load_scenario("paper"), Planner.IAPF, 0)  # warm caches (viability kernels) and imports
    out: dict[str, object] = {"workers": args.workers, "cpu_count": os.cpu_count()}
    rates: dict[str, list[float]] = {p.label: [] for p in Planner}
    cpu_ms: dict[str, list[float]] = {p.label: [] for p in Planner}
    for _ in range(args.repeats):
        for planner in Planner:
            spec = GridSpec(planners=(planner,), uavs=(10,), runs=args.per_planner)
            cpu0 = time.process_time()
            wall, _, n = timed_grid(spec, SerialExecutor())
            cpu_ms[planner.label].append((time.process_time() - cpu0) / n * 1e3)
            rates[planner.label].append(n / wall)
    out["runs_per_second_one_process"] = {
        k: round(statistics.median(v), 2) for k, v in rates.items()
    }
    out["cpu_ms_per_run_one_process"] = {
        k: round(statistics.median(v), 2) for k, v in cpu_ms.items()
    }
    out["cpu_ms_per_run_batches"] = {k: [round(x, 2) for x in v] for k, v in cpu_ms.items()}
    executor = make_executor(dask=args.dask) if args.dask else ProcessExecutor(args.workers)
    spec = GridSpec(planners=(Planner.HL_APF,), uavs=(10,), runs=args.runs)
    wall, compute, n = timed_grid(spec, executor)
    out["executor"] = executor.description
    out[f"hl_apf_{args.runs}_runs_wall_s"] = round(wall, 2)
    ideal = compute / (1 if args.dask else args.workers)
    out["runner_overhead"] = {
        "simulation_s_sum": round(compute, 2),
        "ideal_wall_s": round(ideal, 2),
        "overhead_s": round(wall - ideal, 2),
    }
    print(json.dumps(out))


if __name__ == "__main__":
    main()
