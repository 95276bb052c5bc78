"""Instructions per in-process run of each planner, counted by valgrind (load does not move them).

    python benchmarks/bench_instructions.py [--planners iapf hl-apf hapf-aco] [--runs 2]
                                            [--steps 250]

A shared machine makes CPU times swing by 2x; an instruction count does not.
For each planner it runs `gcs.sim.simulate` of the paper's mission under
`valgrind --tool=callgrind` twice in a fresh interpreter, once for one run and
once for 1 + `--runs` runs (seeds 0, 1, ...), and prints one JSON object:
`million_instructions_per_run` of each planner is the difference over
`--runs`, so the interpreter's start, the imports and the first run's caches
cancel. Both interpreters hash with PYTHONHASHSEED=0 and run OpenBLAS and
OpenMP on one thread (`QUIET`), so two tries of the command agree within a
million or two instructions.
Needs valgrind (`apt-get install valgrind`); each planner takes about half a
minute.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import shutil
import subprocess
import sys

from protocol.states import Planner

CHILD = (
    "import sys\n"
    "from gcs.sim import simulate\n"
    "from protocol.states import Planner\n"
    "from scenarios import load_scenario\n"
    "scenario = load_scenario('paper', steps=int(sys.argv[3]))\n"
    "for seed in range(int(sys.argv[2])):\n"
    "    simulate(scenario, Planner.parse(sys.argv[1]), seed)\n"
)
"""One interpreter: `runs` simulations of the paper's mission with one planner."""


QUIET = {
    "PYTHONHASHSEED": "0",  # the same dict and set layouts each time
    # OpenBLAS's and OpenMP's worker threads spin while they wait, and callgrind counts the spin:
    # with them the same run came out anywhere between 14 and 35 M instructions at 60 steps
    "OPENBLAS_NUM_THREADS": "1",
    "OMP_NUM_THREADS": "1",
}
"""The child's environment on top of ours: what makes its count the same on every try."""


def instructions(planner: Planner, runs: int, steps: int) -> int:
    """Instructions of a fresh interpreter that flies `runs` missions (callgrind's Ir)."""
    out = subprocess.run(
        [
            "valgrind",
            "--tool=callgrind",
            "--callgrind-out-file=/dev/null",
            sys.executable,
            "-c",
            CHILD,
            planner.label,
            str(runs),
            str(steps),
        ],
        capture_output=True,
        text=True,
        check=True,
        env={**os.environ, **QUIET},
    )
    found = re.search(r"Collected : (\d+)", out.stderr)
    if found is None:
        raise SystemExit(f"valgrind printed no instruction count:\n{out.stderr[-2000:]}")
    return int(found.group(1))


def main() -> None:
    """Count and print one JSON object."""
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument(
        "--planners", nargs="+", type=Planner.parse, default=[Planner.IAPF, Planner.HL_APF]
    )
    ap.add_argument("--runs", type=int, default=2, help="runs counted after the first (2)")
    ap.add_argument("--steps", type=int, default=250, help="iterations of each mission (250)")
    args = ap.parse_args()
    if shutil.which("valgrind") is None:
        raise SystemExit("bench_instructions: needs valgrind on PATH (apt-get install valgrind)")
    if args.runs < 1:
        raise SystemExit("bench_instructions: --runs must be at least 1")
    per_run = {}
    for planner in args.planners:
        one = instructions(planner, 1, args.steps)
        more = instructions(planner, 1 + args.runs, args.steps)
        per_run[planner.label] = round((more - one) / args.runs / 1e6, 1)
    print(json.dumps({"steps": args.steps, "million_instructions_per_run": per_run}))


if __name__ == "__main__":
    main()
