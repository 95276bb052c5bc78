#!/usr/bin/env python3
"""Fly HL-APF's onboard IAPF decisions as a policy through the PettingZoo environment.

    python examples/iapf_env.py --seed 3 [--scenario paper] [--steps N] [--set PATH=VALUE]
                                [--planner iapf|hapf-aco] [--action-type ranking|move]

The policy (`gcs.env.PlannerPolicy`) keeps its own swarm knowledge from the
relays in each step's infos, as a vehicle does, and ranks every live UAV's
moves with the IAPF; the environment resolves them under the airframe's
constraints and flies the simulator's world. The summary printed is the JSON
of `gcs simulate --planner iapf --seed 3 --json`, byte for byte
(tests/examples/test_iapf_env.py checks it); the summed reward goes to stderr.

With `--action-type move` each UAV is given only its best move: where C_c
takes that move the environment falls back to the nearest turn, not the
IAPF's next choice, so the run may differ from the simulator's.
"""

from __future__ import annotations

import argparse
import json
import sys

from gcs.cli.common import UsageError, add_scenario_options, scenario_from_args
from gcs.env import PlannerPolicy, SearchEnv, fly
from protocol.states import Planner
from scenarios.errors import ScenarioError


def main(argv: list[str] | None = None) -> int:
    """Run one episode and print its summary (exit 2 for a bad option or scenario)."""
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    add_scenario_options(p)
    p.add_argument("--planner", choices=("iapf", "hapf-aco"), default="iapf")
    p.add_argument("--action-type", choices=("ranking", "move"), default="ranking")
    args = p.parse_args(argv)
    try:
        scenario = scenario_from_args(args)
    except (ScenarioError, UsageError) as exc:
        print(f"iapf_env: error: {exc}", file=sys.stderr)
        return 2
    env = SearchEnv(scenario, action_type=args.action_type)
    planner = Planner.parse(args.planner)  # argparse's choices: always a name
    policy = PlannerPolicy(env, planner, args.seed)
    reward = fly(env, policy, args.seed)
    print(json.dumps(env.result(planner).summary(), sort_keys=True), flush=True)
    print(f"summed reward {reward:.3f} over {len(env.possible_agents)} agents", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
