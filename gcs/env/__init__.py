"""The mission as a PettingZoo parallel environment, and the classical planners as its policies.

`SearchEnv` (`gcs.env.search`): one agent per UAV around the simulator's world;
`PlannerPolicy` (`gcs.env.policies`): an onboard planner as a policy. Needs the
`env` extra (pettingzoo, gymnasium); docs/env.md describes both.
"""

from gcs.env.policies import PlannerPolicy, fly
from gcs.env.search import SearchEnv, parallel_env, snapshot_of

__all__ = ["PlannerPolicy", "SearchEnv", "fly", "parallel_env", "snapshot_of"]
