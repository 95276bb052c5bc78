"""`EXPERIMENTS.md`: every Section 3 experiment, our numbers beside the paper's, and the gaps.

The report is generated, numbers and verdicts included, so it cannot drift
from the results; the one part a person writes, the discussion of the gaps,
is read from a separate file and included verbatim between marked lines.
"""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

from gcs.experiments.beyond import NEW_PLANNER, Comparison
from gcs.experiments.checks import ClaimCheck, NumberCheck
from gcs.experiments.figures import planner_label
from gcs.experiments.grid import Grid, Setting
from gcs.experiments.outputs import fmt_ci
from gcs.experiments.paper import (
    COVERAGE_TOLERANCE,
    EXPERIMENTS,
    OURS,
    PLANNERS_BEYOND,
    TABLE4_MECHANISMS,
    TARGETS_TOLERANCE,
    Published,
)
from gcs.experiments.record import PAPER_COVERAGE
from gcs.experiments.results import SettingResults
from gcs.experiments.stats import Describe
from protocol.states import Planner

DISCUSSION_BEGIN = "<!-- BEGIN HUMAN DISCUSSION: included verbatim from {path} -->"
DISCUSSION_END = "<!-- END HUMAN DISCUSSION -->"

FIGURES = {
    "sect3.2": (("fig4", "Fig. 4: one run per planner, 10 UAVs"), ("fig5", "Fig. 5")),
    "sect3.3": (
        ("fig6", "Fig. 6: one HL-APF run with 15 and 20 UAVs"),
        ("fig7", "Fig. 7"),
        ("fig8", "Fig. 8"),
    ),
    "sect3.4": (),
    "sect3.5": (("fig9", "Fig. 9"),),
    "beyond": (
        ("horizon-runs", "HL-APF and the horizon planner, one run each, 10 UAVs"),
        ("horizon-curves", "The four planners, 10 UAVs, the paper's mission"),
    ),
}


@dataclass(frozen=True, kw_only=True)
class ReportInputs:
    """Everything the report shows."""

    grids: Mapping[str, Grid]
    """Experiment key -> its grid."""
    results: Mapping[str, Sequence[SettingResults]]
    """Experiment key -> its settings' results."""
    numbers: Sequence[NumberCheck]
    """Published numbers checked."""
    claims: Sequence[ClaimCheck]
    """Published orderings checked."""
    figures: Mapping[str, Path]
    """Figure name (`fig5`) -> PNG path."""
    tables: Mapping[str, Path]
    """Table name (`table4`) -> markdown path."""
    provenance: Mapping[str, object]
    """From `gcs.experiments.provenance`."""
    out_dir: Path
    """The results directory."""
    executor: str
    """Where the runs ran."""
    elapsed_s: float
    """Wall time of the invocation that wrote the report."""
    computed: int
    """Runs computed by that invocation."""
    reused: int
    """Runs found in the store."""
    discussion: str | None
    """The human discussion (None: the file does not exist yet)."""
    discussion_path: Path
    """Where the discussion is read from."""
    comparisons: Sequence[Comparison] = ()
    """Beyond the paper: the horizon planner against the others (`beyond.comparisons`)."""


def setting_label(s: Setting) -> str:
    """`HL-APF, 10 UAVs, set2, 4@100`."""
    parts = [planner_label(s.planner), f"{s.uavs} UAVs"]
    if s.set_name != "default":
        parts.append(s.set_name)
    if s.failures:
        parts.append(" + ".join(f"{c} fail at {k}" for c, k in s.failures))
    return ", ".join(parts)


def _rel(path: Path, report_dir: Path) -> str:
    return Path(os.path.relpath(path.resolve(), report_dir.resolve())).as_posix()


def _pct(d: Describe) -> str:
    return fmt_ci(d, scale=100.0, digits=1)


def _published_for(setting: Setting, inputs: ReportInputs) -> tuple[Published, NumberCheck] | None:
    """A published number for `setting` (by planner and resolved scenario, so shared runs match)."""
    for n in inputs.numbers:
        p = n.published
        for r in inputs.results.get(p.experiment, ()):
            ps = r.setting
            if r.key == p.key and (ps.planner, ps.scenario_hash) == (
                setting.planner,
                setting.scenario_hash,
            ):
                return p, n
    return None


def experiment_table(exp: str, inputs: ReportInputs) -> str:
    """Our final values per setting, the paper's where it publishes one."""
    if exp in OURS:
        return our_table(inputs.results[exp])
    lines = [
        "| setting | runs | targets found | coverage (%) | coverage, sensed (%) "
        "| paper: targets | paper: coverage (%) |",
        "|---|---:|---:|---:|---:|---:|---:|",
    ]
    for r in inputs.results[exp]:
        pub = _published_for(r.setting, inputs)
        pt = pc = "figure only"
        if pub is not None:
            p, _ = pub
            where = "" if p.experiment == exp else f" ({p.source})"
            pt, pc = f"{p.targets_found:g}{where}", f"{100 * p.coverage:.1f}{where}"
        lines.append(
            f"| {setting_label(r.setting)} | {r.n} | {fmt_ci(r.describe('targets_found'))} "
            f"| {_pct(r.describe(PAPER_COVERAGE))} | {_pct(r.describe('coverage'))} "
            f"| {pt} | {pc} |"
        )
    return "\n".join(lines)


def our_table(results: Sequence[SettingResults]) -> str:
    """Final values per setting of an experiment of ours (no published numbers)."""
    lines = [
        "| setting | runs | targets found | coverage (%) | coverage, sensed (%) "
        "| coverage at step 100 (%) | runs missing a target |",
        "|---|---:|---:|---:|---:|---:|---:|",
    ]
    for r in results:
        total = len(r.setting.scenario.targets)
        missed = int((r.final("targets_found") < total).sum())
        curve = r.curve(PAPER_COVERAGE)
        early = f"{100.0 * curve[:, min(100, curve.shape[1] - 1)].mean():.1f}" if r.n else "-"
        lines.append(
            f"| {setting_label(r.setting)} | {r.n} | {fmt_ci(r.describe('targets_found'))} "
            f"| {_pct(r.describe(PAPER_COVERAGE))} | {_pct(r.describe('coverage'))} "
            f"| {early} | {missed} |"
        )
    return "\n".join(lines)


def _difference(d: Describe, metric: str, verdict: str) -> str:
    scale = 100.0 if metric == "coverage" else 1.0
    if d.mean is None:
        return "-"
    text = f"{scale * d.mean:+.2f}"
    if d.ci_low is not None and d.ci_high is not None:
        text += f" [{scale * d.ci_low:+.2f}, {scale * d.ci_high:+.2f}]"
    return f"**{text}**" if verdict == "wins" else f"*{text}*" if verdict == "loses" else text


def _mission(c: Comparison) -> str:
    s = c.left.setting
    where = "paper" if c.experiment == "beyond" else c.experiment
    fails = " + ".join(f"{n} fail at {k}" for n, k in s.failures) or "none"
    return f"| {where} | {s.uavs} | {fails} "


def comparison_table(comparisons: Sequence[Comparison]) -> str:
    """Horizon minus each other planner, per setting and metric, mean [95 % interval]."""
    others = PLANNERS_BEYOND[1:]
    head = "| mission | UAVs | failures "
    rule = "|---|---:|---"
    for p in others:
        head += f"| vs {planner_label(p)}: targets | vs {planner_label(p)}: coverage (points) "
        rule += "|---:|---:"
    rows: dict[str, dict[tuple[Planner, str], str]] = {}
    for c in comparisons:
        cells = rows.setdefault(_mission(c), {})
        cells[(c.right.setting.planner, c.metric)] = _difference(c.difference, c.metric, c.verdict)
    lines = [head + "|", rule + "|"]
    for mission, cells in rows.items():
        line = mission
        for p in others:
            line += "".join(f"| {cells.get((p, m), '-')} " for m in ("targets_found", "coverage"))
        lines.append(line + "|")
    return "\n".join(lines)


def comparison_text(c: Comparison) -> str:
    """One comparison in words, with its verdict."""
    s = c.left.setting
    where = "the paper's mission" if c.experiment == "beyond" else c.experiment
    fails = "".join(f", {n} failing at step {k}" for n, k in s.failures)
    metric, unit = (
        ("targets found", " targets")
        if c.metric == "targets_found"
        else (
            "coverage",
            " points",
        )
    )
    d = c.difference
    scale = 100.0 if c.metric == "coverage" else 1.0
    diff = "no paired runs" if d.mean is None else f"{scale * d.mean:+.2f}{unit}"
    if d.ci_low is not None and d.ci_high is not None:
        diff += f" [{scale * d.ci_low:+.2f}, {scale * d.ci_high:+.2f}] over {d.n} paired seeds"
    verdict = {"wins": "wins", "loses": "**loses**", "tie": "not distinguishable from zero"}
    return (
        f"{where}, {s.uavs} UAVs{fails}: {planner_label(NEW_PLANNER)} vs "
        f"{planner_label(c.right.setting.planner)} in {metric}: {diff}: {verdict[c.verdict]}"
    )


def beyond_section(inputs: ReportInputs, report_dir: Path) -> list[str]:
    """The experiments of ours: paired differences, where we do not win, tables, figures."""
    if not any(exp in inputs.results for exp in OURS):
        return []
    out = [
        "## Beyond the paper: the horizon planner",
        "",
        "Not in the paper. Our planner (docs/planners.md: a receding-horizon search onboard, "
        "a Hungarian matching of idle UAVs in the cloud server) against the paper's three, on "
        "the paper's mission and on two layouts drawn from a seed after every planner was "
        "tuned (`scripts/draw_scenario.py`; `scenarios/data/unseen-1.yaml`, `unseen-2.yaml`: "
        "Table 1's mix of priors, Table 2's threat radii, new positions). Every planner flies "
        "the same seeds; a difference is the horizon planner minus the other planner, run by "
        "run, with the t-based 95 % interval of its mean: **bold** when the interval is above "
        "zero (a win), *italic* when below (a loss).",
        "",
        comparison_table(inputs.comparisons),
        "",
    ]
    short = [c for c in inputs.comparisons if c.verdict != "wins"]
    out += ["Where the horizon planner does not win:", ""]
    if short:
        out += _bullets([comparison_text(c) for c in short])
    else:
        out.append("- nowhere: every interval above is above zero.")
    out.append("")
    for exp in OURS:
        if exp not in inputs.results:
            continue
        title = EXPERIMENTS[exp].split(": ", 1)[1]
        out += [f"### {title[0].upper()}{title[1:]}", "", our_table(inputs.results[exp]), ""]
        figs = [(name, cap) for name, cap in FIGURES.get(exp, ()) if name in inputs.figures]
        for name, cap in figs:
            out += [f"![{cap}]({_rel(inputs.figures[name], report_dir)})", ""]
        out += [f"Command for this experiment's grid: `{experiment_command(exp, inputs)}`", ""]
    return out


def _diff_text(c: ClaimCheck) -> str:
    d = c.difference
    scale, unit = (100.0, " points") if c.claim.metric == "coverage" else (1.0, " targets")
    if d.mean is None:
        return "no paired runs"
    text = f"{scale * d.mean:+.2f}{unit}"
    if d.ci_low is not None and d.ci_high is not None:
        text += f" [{scale * d.ci_low:+.2f}, {scale * d.ci_high:+.2f}]"
    return f"{text} over {d.n} paired seeds"


_RELATION = {"greater": ">", "similar": "≈", "not_worse": "≳"}


def claim_text(c: ClaimCheck, by_key: Mapping[str, SettingResults]) -> str:
    """One ordering with our verdict."""
    cl = c.claim
    left = setting_label(by_key[cl.left].setting)
    right = setting_label(by_key[cl.right].setting)
    metric = "targets found" if cl.metric == "targets_found" else "coverage"
    if c.holds is None:
        verdict = "cannot be judged"
    elif c.holds:
        verdict = "holds" if c.significant else "holds in the mean, not distinguishable from zero"
        if cl.relation != "greater":
            verdict = (
                "holds" if c.significant else "holds in the mean, interval wider than tolerance"
            )
    else:
        verdict = "**does not hold**"
    rel = _RELATION[cl.relation]
    return f"{cl.source}: {left} {rel} {right} in {metric}: {_diff_text(c)}: {verdict}"


def number_text(n: NumberCheck) -> str:
    """A published number against ours, with the gap."""
    p = n.published
    t, c = n.targets_gap, n.coverage_gap_points
    if t is None or c is None:
        return f"{p.label}: no runs"
    verdict = (
        "within tolerance"
        if n.within_tolerance
        else f"**outside tolerance** ({TARGETS_TOLERANCE:g} targets, "
        f"{100 * COVERAGE_TOLERANCE:g} points)"
    )
    return (
        f"{p.label}: ours {fmt_ci(n.targets)} targets vs {p.targets_found:g} ({t:+.2f}); "
        f"coverage {_pct(n.coverage)} % vs {100 * p.coverage:.1f} % ({c:+.1f} points): {verdict}"
    )


def headline_table(numbers: Sequence[NumberCheck]) -> str:
    """The published numbers next to ours."""
    lines = [
        "| setting | paper: targets | ours | Δ targets | paper: coverage (%) | ours "
        "| Δ points | ours, sensed (%) | within 0.3 / 2 pts |",
        "|---|---:|---:|---:|---:|---:|---:|---:|:---:|",
    ]
    for n in numbers:
        p = n.published
        t, c = n.targets_gap, n.coverage_gap_points
        lines.append(
            f"| {p.label} | {p.targets_found:g} | {fmt_ci(n.targets)} "
            f"| {'-' if t is None else f'{t:+.2f}'} | {100 * p.coverage:.1f} | {_pct(n.coverage)} "
            f"| {'-' if c is None else f'{c:+.1f}'} | {_pct(n.coverage_sensed)} "
            f"| {'yes' if n.within_tolerance else 'no'} |"
        )
    return "\n".join(lines)


def table4_markdown(numbers: Sequence[NumberCheck]) -> str:
    """Table 4: sets 1-3, ours beside the paper's."""
    rows = [n for n in numbers if n.published.experiment == "sect3.4"]
    lines = [
        "| set | mechanisms | paper: targets | ours: targets | paper: coverage (%) "
        "| ours: coverage (%) | ours: coverage, sensed (%) |",
        "|---|---|---:|---:|---:|---:|---:|",
    ]
    for n in rows:
        p = n.published
        number = p.source.rsplit(" ", 1)[-1]  # "Table 4 set 1"
        mechanisms = TABLE4_MECHANISMS.get(f"set{number}", p.description)
        lines.append(
            f"| {number} | {mechanisms} | {p.targets_found:g} | {fmt_ci(n.targets)} "
            f"| {100 * p.coverage:.1f} | {_pct(n.coverage)} | {_pct(n.coverage_sensed)} |"
        )
    return "\n".join(lines) + "\n"


def _bullets(items: Sequence[str]) -> list[str]:
    return [f"- {i}" for i in items]


def render(inputs: ReportInputs, report_path: Path) -> str:
    """The whole EXPERIMENTS.md."""
    rdir = report_path.parent
    prov = inputs.provenance
    versions = prov.get("versions", {})
    vtext = ", ".join(f"{k} {v}" for k, v in versions.items()) if isinstance(versions, dict) else ""
    runs_per = {exp: len(g.seeds) for exp, g in inputs.grids.items()}
    seeds = (
        inputs.grids["sect3.2"].seeds
        if "sect3.2" in inputs.grids
        else next(iter(inputs.grids.values())).seeds
    )
    more = sorted({(n, exp) for exp, n in runs_per.items() if n != len(seeds)})
    steps = {s.steps for g in inputs.grids.values() for s in g.settings}
    hashes = sorted({s.scenario_hash[:12] for g in inputs.grids.values() for s in g.settings})
    compute = sum(r.compute_s for r in _distinct(inputs.results))
    out: list[str] = [
        "# Experiments: Section 3 of the HL-APF paper, reproduced, and a planner beyond it",
        "",
        "Generated by `gcs reproduce paper` from the stored runs; do not edit by hand. "
        "The discussion at the end is included from "
        f"`{inputs.discussion_path.as_posix()}`; edit that file and run the command again "
        "(stored runs are reused, so only the figures are redrawn).",
        "",
        f"- command: `{prov.get('command')}`",
        f"- versions: {vtext}; git {prov.get('git_revision')}; {prov.get('platform')}",
        f"- runs per setting: {len(seeds)}, seeds {seeds[0]}..{seeds[-1]}"
        + "".join(f" ({EXPERIMENTS[e].split(' (')[0]}: {n})" for n, e in more)
        + ", the same seeds for every setting (paired comparisons); iterations per run: "
        + ", ".join(str(s) for s in sorted(steps)),
        f"- scenario hashes: {', '.join(hashes)}",
        f"- wall time: {inputs.elapsed_s:.1f} s for this invocation on {inputs.executor} "
        f"({inputs.computed} runs computed, {inputs.reused} reused from the store); "
        f"{compute:.0f} s of simulation in all stored runs of this report",
        f"- results: `{_rel(inputs.out_dir, rdir)}/` (runs.jsonl; per experiment finals.csv, "
        "curves.npz, summary.json, summary.md; formats in docs/experiments.md)",
        f"- started: {prov.get('created_utc')}",
        "",
        "Values are means over the runs with the half-width of the t-based 95 % interval of "
        "the mean; orderings are judged on paired differences (same seed), with their 95 % "
        "interval. Coverage is given two ways (docs/model.md, Coverage): the cells whose "
        "centre was inside a detection disc (*sensed*; about 99.7 % is reachable, threat 3's "
        "core cannot be sensed), and those cells plus the cells inside threats known to the "
        "swarm (*coverage*, the paper's likely reading: Algorithm 1 gives them a constant "
        "s_map = gamma, and the paper's 99.8 % with 20 UAVs is above the first reading's "
        "ceiling). The second is the one compared with the paper's numbers.",
        "",
        "## Published numbers",
        "",
        headline_table(inputs.numbers),
        "",
    ]
    for exp, title in EXPERIMENTS.items():
        if exp not in inputs.results or exp in OURS:
            continue
        by_key = {r.key: r for r in inputs.results[exp]}
        out += [f"## {title}", "", experiment_table(exp, inputs), ""]
        if exp == "sect3.4" and "table4" in inputs.tables:
            out += ["Table 4, ours beside the paper's:", "", table4_markdown(inputs.numbers)]
        figs = [(name, cap) for name, cap in FIGURES.get(exp, ()) if name in inputs.figures]
        for name, cap in figs:
            out += [f"![{cap}]({_rel(inputs.figures[name], rdir)})", ""]
        claims = [c for c in inputs.claims if c.claim.experiment == exp]
        if claims:
            out += ["Orderings the paper states:", ""]
            out += _bullets([claim_text(c, by_key) for c in claims])
            out.append("")
        out += [f"Command for this experiment's grid: `{experiment_command(exp, inputs)}`", ""]
    out += gaps(inputs)
    out += beyond_section(inputs, rdir)
    out += discussion(inputs)
    return "\n".join(out) + "\n"


def _distinct(results: Mapping[str, Sequence[SettingResults]]) -> list[SettingResults]:
    """Each setting once (shared settings appear in several experiments)."""
    seen: set[tuple[Planner, str]] = set()
    out = []
    for rs in results.values():
        for r in rs:
            k = (r.setting.planner, r.setting.scenario_hash)
            if k not in seen:
                seen.add(k)
                out.append(r)
    return out


def experiment_command(exp: str, inputs: ReportInputs) -> str:
    """The `gcs experiment` command that runs (or reuses) one experiment's grid alone."""
    spec = inputs.grids[exp].spec
    out = _rel(inputs.out_dir, Path.cwd())
    parts = [
        "gcs experiment",
        f"--scenario {spec.scenario}",
        f"--planners {','.join(p.label for p in spec.planners)}",
        f"--uavs {','.join(str(u) for u in spec.uavs)}",
        f"--runs {spec.runs}",
        f"--seed {spec.base_seed}",
    ]
    if spec.steps is not None:
        parts.append(f"--steps {spec.steps}")
    if any(s.overrides for s in spec.sets):
        parts.append("--sets " + " ".join(f"'{s.name}:{';'.join(s.overrides)}'" for s in spec.sets))
    if any(spec.failures):
        parts.append(
            "--failure-sets "
            + ",".join("+".join(f"{c}@{k}" for c, k in f) if f else "none" for f in spec.failures)
        )
    parts.append(f"--out {out}")
    return " ".join(parts)


def gaps(inputs: ReportInputs) -> list[str]:
    """The generated 'Gaps' section: every published number and ordering we miss."""
    by_exp = {exp: {r.key: r for r in rs} for exp, rs in inputs.results.items()}
    missed_numbers = [n for n in inputs.numbers if not n.within_tolerance]
    failed = [c for c in inputs.claims if c.holds is False]
    weak = [c for c in inputs.claims if c.holds and not c.significant]
    out = ["## Gaps", "", "Generated from the numbers above.", ""]
    out += ["### Published numbers", ""]
    out += _bullets([number_text(n) for n in inputs.numbers])
    out.append("")
    if not missed_numbers:
        out += ["Every published number is reproduced within the tolerance.", ""]
    out += ["### Published orderings", ""]
    total = len(inputs.claims)
    out.append(
        f"{total - len(failed)} of {total} orderings hold in the mean; "
        f"{len(weak)} of those are not distinguishable from zero with these runs."
    )
    out.append("")
    if failed:
        out += ["Orderings that do not hold:", ""]
        out += _bullets([claim_text(c, by_exp[c.claim.experiment]) for c in failed])
        out.append("")
    if weak:
        out += ["Orderings that hold only in the mean:", ""]
        out += _bullets([claim_text(c, by_exp[c.claim.experiment]) for c in weak])
        out.append("")
    return out


def discussion(inputs: ReportInputs) -> list[str]:
    """The human part, verbatim, between markers (or a marked empty place)."""
    path = inputs.discussion_path.as_posix()
    out = ["## Discussion", "", DISCUSSION_BEGIN.format(path=path), ""]
    if inputs.discussion is None:
        out += [
            f"_Not written yet: create `{path}` with the discussion of every gap above "
            "(what was tried, why we differ) and run `gcs reproduce paper` again._",
            "",
        ]
    else:
        out += [inputs.discussion.rstrip("\n"), ""]
    out.append(DISCUSSION_END)
    return out
