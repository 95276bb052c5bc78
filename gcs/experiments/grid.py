"""Grid expansion: planners x UAV counts x override sets x failure settings x seeds -> runs.

Like Mesa's batch runner, a grid is expanded once into plain runs, each with a
run id and a seed, and every executor runs the same list. Two choices make the
results comparable and resumable:

- seeds are `base_seed + i` for i in range(runs), the same for every setting,
  so that planners are compared on the same missions (paired comparison);
- a run id is a hash of what determines the run's outcome: the planner, the
  resolved scenario (its hash, so two spellings of one setting share runs, e.g.
  the default HL-APF and Table 4 set 1), the seed and the package version.
  Re-running a grid finds its runs in the store by these ids.

Every scenario of the grid is loaded here, before anything runs, so a bad
override or UAV count fails at once with the name of the option.
"""

from __future__ import annotations

import hashlib
import importlib.util
import json
import re
from collections.abc import Sequence
from dataclasses import dataclass, field
from functools import cache
from importlib.metadata import PackageNotFoundError, version

from gcs.sim import PLANNERS
from protocol.states import PLANNER_NAMES, Planner
from scenarios import Scenario, ScenarioError, load_scenario, scenario_hash
from scenarios.seeding import MAX_SEED

FailureSetting = tuple[tuple[int, int], ...]
"""Extra UAV failures of one setting: (count, step) pairs, `()` for none."""

_SET_NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]*$")
RUN_ID_CHARS = 16
"""Hex digits of a run id (64 bits: collisions are negligible for any grid)."""
MAX_RUNS = 100_000
"""Seeds per setting (the paper: 100); a grid lists all its runs before the first starts."""


class GridError(ValueError):
    """A grid that cannot be expanded; `field` names the grid's axis (`planners`, ...)."""

    def __init__(self, field: str, rule: str) -> None:
        self.field = field
        self.rule = rule
        super().__init__(f"{field}: {rule}")


@cache
def package_version() -> str:
    """Version of the installed distribution (part of every run id)."""
    try:
        return version("hlapf-gcs")
    except PackageNotFoundError:  # running from a source tree that is not installed
        return "0+unknown"


def failure_label(failures: FailureSetting) -> str:
    """`none`, `4@100` or `4@50+2@100`."""
    return "+".join(f"{c}@{k}" for c, k in failures) if failures else "none"


@dataclass(frozen=True, kw_only=True)
class OverrideSet:
    """A named list of scenario overrides, e.g. Table 4 set 2 `cs.use_activation=false`."""

    name: str
    """Label in outputs; letters, digits, `_`, `.`, `-`."""
    overrides: tuple[str, ...] = ()
    """`PATH=VALUE` overrides, applied after the grid's common overrides."""


@dataclass(frozen=True, kw_only=True)
class GridSpec:
    """What to run, before expansion."""

    scenario: str = "paper"
    """Scenario name or YAML path."""
    planners: tuple[Planner, ...] = tuple(Planner)
    """The planners (`parse_planners` reads their names)."""
    uavs: tuple[int | None, ...] = (None,)
    """UAV counts; None keeps the scenario's own."""
    sets: tuple[OverrideSet, ...] = (OverrideSet(name="default"),)
    """Named override sets."""
    failures: tuple[FailureSetting, ...] = ((),)
    """Failure settings, e.g. `((), ((4, 50),))` for none and 4 UAVs at 50."""
    overrides: tuple[str, ...] = ()
    """`PATH=VALUE` overrides applied to every setting."""
    steps: int | None = None
    """Iterations per run; None keeps the scenario's own."""
    runs: int = 100
    """Seeds per setting."""
    base_seed: int = 0
    """First seed; seeds are base_seed + i, i < runs."""

    @property
    def seeds(self) -> tuple[int, ...]:
        """The seeds every setting runs."""
        return tuple(range(self.base_seed, self.base_seed + self.runs))


@dataclass(frozen=True, kw_only=True)
class Setting:
    """One point of a grid, everything but the seed, with its resolved scenario."""

    key: str
    """Readable key, unique in its grid: `hl-apf-u10-default-none`."""
    planner: Planner
    """The planner flown."""
    uavs: int
    """Number of UAVs."""
    set_name: str
    """Name of the override set."""
    overrides: tuple[str, ...]
    """All overrides applied (common, then the set's)."""
    failures: FailureSetting
    """Extra failures of this setting."""
    scenario_source: str
    """Scenario name or path as given."""
    scenario: Scenario = field(repr=False, compare=False)
    """The resolved scenario."""
    scenario_hash: str
    """SHA-256 of the resolved scenario."""

    @property
    def failure_label(self) -> str:
        """`none` or `4@100`."""
        return failure_label(self.failures)

    @property
    def steps(self) -> int:
        """Iterations per run."""
        return self.scenario.steps

    def run_id(self, seed: int) -> str:
        """Stable id of this setting's run with `seed`."""
        return run_id(self.planner, self.scenario_hash, seed)

    def describe(self) -> dict[str, object]:
        """JSON-ready description (no scenario object)."""
        return {
            "key": self.key,
            "planner": self.planner.label,
            "uavs": self.uavs,
            "set": self.set_name,
            "overrides": list(self.overrides),
            "failures": [list(f) for f in self.failures],
            "scenario": self.scenario_source,
            "scenario_name": self.scenario.name,
            "scenario_hash": self.scenario_hash,
            "steps": self.steps,
        }


def run_id(planner: Planner, scenario_sha: str, seed: int) -> str:
    """Hash of (planner, resolved scenario, seed, package version): equal ids, equal runs."""
    canon = json.dumps(
        {
            "planner": planner.label,
            "scenario_hash": scenario_sha,
            "seed": seed,
            "version": package_version(),
        },
        sort_keys=True,
        separators=(",", ":"),
    )
    return hashlib.sha256(canon.encode("utf-8")).hexdigest()[:RUN_ID_CHARS]


@dataclass(frozen=True, kw_only=True)
class RunSpec:
    """One run: a setting and a seed."""

    setting: Setting
    """What to run."""
    seed: int
    """The run's seed (every random stream derives from it)."""
    run_id: str
    """Stable id, the key in the store."""


@dataclass(frozen=True, kw_only=True)
class Grid:
    """An expanded grid: settings in grid order and the seeds they all share."""

    spec: GridSpec
    """What was asked for."""
    settings: tuple[Setting, ...]
    """Planners outermost, then UAV counts, sets and failure settings."""
    seeds: tuple[int, ...]
    """Seeds of every setting."""

    def runs(self) -> list[RunSpec]:
        """Every run in grid order (setting, then seed); shared runs appear once per setting."""
        return [
            RunSpec(setting=s, seed=seed, run_id=s.run_id(seed))
            for s in self.settings
            for seed in self.seeds
        ]

    def setting(self, key: str) -> Setting:
        """The setting with `key`."""
        for s in self.settings:
            if s.key == key:
                return s
        raise KeyError(key)


def unique_runs(runs: list[RunSpec]) -> list[RunSpec]:
    """First occurrence of every run id, in order: a run shared by settings is computed once."""
    seen: set[str] = set()
    out = []
    for r in runs:
        if r.run_id not in seen:
            seen.add(r.run_id)
            out.append(r)
    return out


def _check_spec(spec: GridSpec) -> None:
    """Raise GridError naming the first bad axis of `spec`."""
    _check_planners(spec.planners)
    _check_axis("uavs", spec.uavs, "UAV count")
    for n in spec.uavs:
        if n is not None and n < 1:
            raise GridError("uavs", f"must be >= 1, got {n}")
    names = [s.name for s in spec.sets]
    _check_axis("sets", names, "set name", shown_as=names, twice="used twice")
    for name in names:
        if not _SET_NAME.match(name):
            raise GridError("sets", f"bad set name {name!r} (letters, digits, '_', '.', '-')")
    labels = [failure_label(f) for f in spec.failures]
    _check_axis("failures", labels, "failure setting", shown_as=labels, none=" (() for none)")
    for fs in spec.failures:
        for c, k in fs:
            if c < 0 or k < 0:
                raise GridError("failures", f"count and step must be >= 0, got {c}@{k}")
    _check_runs_and_seeds(spec)


def _check_axis(
    name: str,
    values: Sequence[object],
    what: str,
    *,
    shown_as: Sequence[str] = (),
    none: str = "",
    twice: str = "listed twice",
) -> None:
    """Axis `name` lists at least one value, and none twice (the message lists `shown_as`)."""
    if not values:
        raise GridError(name, f"at least one {what} is needed{none}")
    if len(set(values)) != len(values):
        listed = f": {', '.join(shown_as)}" if shown_as else ""
        raise GridError(name, f"a {what} is {twice}{listed}")


def parse_planners(names: Sequence[str]) -> tuple[Planner, ...]:
    """The planners called `names` (`--planners`); GridError for an unknown name."""
    for name in names:
        if name not in PLANNER_NAMES:
            raise GridError(
                "planners", f"unknown planner {name!r} (choose from {', '.join(PLANNERS)})"
            )
    return tuple(PLANNER_NAMES[name] for name in names)


def _check_planners(planners: Sequence[Planner]) -> None:
    if not planners:
        raise GridError("planners", "at least one planner is needed")
    if Planner.HAPF_ACO in planners and importlib.util.find_spec("vehicles.aco") is None:
        raise GridError("planners", "hapf-aco: the baseline (vehicles/aco.py) is not installed")
    if len(set(planners)) != len(planners):
        listed = ", ".join(p.label for p in planners)
        raise GridError("planners", f"a planner is listed twice: {listed}")


def _check_runs_and_seeds(spec: GridSpec) -> None:
    if spec.runs < 1:
        raise GridError("runs", f"must be >= 1, got {spec.runs}")
    if spec.runs > MAX_RUNS:
        raise GridError("runs", f"must be <= {MAX_RUNS}, got {spec.runs}")
    if spec.base_seed < 0:
        raise GridError("seed", f"must be >= 0, got {spec.base_seed}")
    if spec.base_seed + spec.runs - 1 > MAX_SEED:
        raise GridError(
            "seed", f"the last seed {spec.base_seed + spec.runs - 1} exceeds {MAX_SEED} (a uint64)"
        )
    if spec.steps is not None and spec.steps < 1:
        raise GridError("steps", f"must be >= 1, got {spec.steps}")


def _load(
    spec: GridSpec, uavs: int | None, oset: OverrideSet, failures: FailureSetting
) -> Scenario:
    """Load one setting's scenario; an error names the option at fault."""
    try:
        return load_scenario(
            spec.scenario,
            overrides=(*spec.overrides, *oset.overrides),
            uavs=uavs,
            steps=spec.steps,
            failures=failures,
        )
    except ScenarioError as exc:
        error = exc
    # Find the culprit: the common options (their message names them), the failures, the set.
    load_scenario(spec.scenario, overrides=spec.overrides, uavs=uavs, steps=spec.steps)
    if failures:
        try:
            load_scenario(
                spec.scenario,
                overrides=spec.overrides,
                uavs=uavs,
                steps=spec.steps,
                failures=failures,
            )
        except ScenarioError as exc:
            raise GridError("failures", f"{failure_label(failures)}: {exc}") from None
    raise GridError("sets", f"{oset.name}: {error}") from None


def expand_grid(spec: GridSpec) -> Grid:
    """Validate `spec`, load every scenario of the grid and list its settings.

    Raises GridError for a bad axis and ScenarioError for a bad scenario or
    common override, before any run starts.
    """
    _check_spec(spec)
    settings: list[Setting] = []
    cache_: dict[tuple[int | None, str, FailureSetting], Scenario] = {}
    for planner in spec.planners:
        for uavs in spec.uavs:
            for oset in spec.sets:
                for fs in spec.failures:
                    ck = (uavs, oset.name, fs)
                    if ck not in cache_:
                        cache_[ck] = _load(spec, uavs, oset, fs)
                    scen = cache_[ck]
                    n = scen.uavs.count
                    settings.append(
                        Setting(
                            key=f"{planner}-u{n}-{oset.name}-{failure_label(fs)}",
                            planner=planner,
                            uavs=n,
                            set_name=oset.name,
                            overrides=(*spec.overrides, *oset.overrides),
                            failures=fs,
                            scenario_source=spec.scenario,
                            scenario=scen,
                            scenario_hash=scenario_hash(scen),
                        )
                    )
    keys = [s.key for s in settings]
    if len(set(keys)) != len(keys):
        raise GridError("uavs", "two UAV counts resolve to the same number of UAVs")
    return Grid(spec=spec, settings=tuple(settings), seeds=spec.seeds)
