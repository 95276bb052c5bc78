"""Derived outputs of a grid: `finals.csv`, `curves.npz`, `summary.json`, `summary.md`.

All four are rewritten from the store on every invocation (atomically), so
they always match the stored runs. `finals.csv` and `curves.npz` depend only
on the runs, never on timing or on the order they finished in: an interrupted
and resumed experiment writes the same bytes as an uninterrupted one.
The formats are documented in docs/experiments.md.
"""

from __future__ import annotations

import csv
import io
import json
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import numpy.typing as npt

from gcs.experiments.files import atomic_write_npz, atomic_write_text
from gcs.experiments.grid import GridSpec, failure_label
from gcs.experiments.record import CURVES, FINALS
from gcs.experiments.results import SUMMARY_METRICS, SettingResults
from gcs.experiments.stats import Describe

SUMMARY_FORMAT = 1
"""Version of the layout of `summary.json` and `curves.npz`."""

FINALS_COLUMNS = (
    "run_id",
    "setting",
    "scenario",
    "planner",
    "uavs",
    "set",
    "overrides",
    "failures",
    "steps",
    "seed",
    "scenario_hash",
    "targets_total",
    *FINALS,
    "missed_targets",
)


@dataclass(frozen=True)
class OutputPaths:
    """Where the derived outputs went."""

    finals_csv: Path
    curves_npz: Path
    summary_json: Path
    summary_md: Path


def _cell(value: object) -> str:
    if value is None:
        return ""
    if isinstance(value, float):
        return repr(value)  # shortest text that reads back as the same float
    return str(value)


def finals_csv(results: Sequence[SettingResults]) -> str:
    """One row per run (grid order); see docs/experiments.md for the columns."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(FINALS_COLUMNS)
    for res in results:
        s = res.setting
        for r in res.records:
            row: list[object] = [
                r.run_id,
                s.key,
                s.scenario_source,
                s.planner.label,
                s.uavs,
                s.set_name,
                ";".join(s.overrides),
                s.failure_label,
                r.steps,
                r.seed,
                r.scenario_hash,
                r.targets_total,
                *(r.finals[k] for k in FINALS),
                " ".join(str(t) for t in r.missed_targets),
            ]
            w.writerow([_cell(v) for v in row])
    return buf.getvalue()


def curves_arrays(results: Sequence[SettingResults]) -> dict[str, npt.NDArray[np.generic]]:
    """`<setting>/<curve>` (runs x steps+1), `<setting>/seeds`, `<setting>/run_ids`, `settings`."""
    arrays: dict[str, npt.NDArray[np.generic]] = {}
    index = []
    for res in results:
        k = res.key
        index.append({**res.setting.describe(), "n": res.n})
        arrays[f"{k}/seeds"] = np.array(res.seeds, dtype=np.int64)
        arrays[f"{k}/run_ids"] = np.array([r.run_id for r in res.records], dtype="<U16")
        for c in CURVES:
            dtype = np.float64 if c.startswith("coverage") else np.int32
            arrays[f"{k}/{c}"] = res.curve(c).astype(dtype)
    arrays["settings"] = np.array(json.dumps({"format": SUMMARY_FORMAT, "settings": index}))
    return arrays


def grid_json(spec: GridSpec) -> dict[str, object]:
    """The grid as asked for."""
    return {
        "scenario": spec.scenario,
        "planners": [p.label for p in spec.planners],
        "uavs": list(spec.uavs),
        "sets": {s.name: list(s.overrides) for s in spec.sets},
        "failures": [failure_label(f) for f in spec.failures],
        "overrides": list(spec.overrides),
        "steps": spec.steps,
        "runs": spec.runs,
        "base_seed": spec.base_seed,
        "seeds": list(spec.seeds),
    }


def setting_json(res: SettingResults) -> dict[str, object]:
    """One setting's entry of `summary.json`."""
    out: dict[str, object] = {**res.setting.describe(), "n": res.n, "expected": res.expected}
    for m in SUMMARY_METRICS:
        out[m] = res.describe(m).to_json()
    out["seeds"] = res.seeds
    out["compute_s"] = round(res.compute_s, 3)
    return out


def summary_json(
    results: Sequence[SettingResults], spec: GridSpec, provenance: dict[str, object]
) -> dict[str, object]:
    """The whole `summary.json`."""
    stored = sum(r.n for r in results)
    expected = sum(r.expected for r in results)
    return {
        "format": SUMMARY_FORMAT,
        "provenance": provenance,
        "grid": grid_json(spec),
        "scenario_hashes": sorted({r.setting.scenario_hash for r in results}),
        "complete": stored == expected,
        "runs_expected": expected,
        "runs_stored": stored,
        "compute_s": round(sum(r.compute_s for r in results), 3),
        "settings": [setting_json(r) for r in results],
    }


def fmt_ci(d: Describe, *, scale: float = 1.0, digits: int = 2) -> str:
    """`mean ± half-width` (or just the mean, or `-`)."""
    if d.mean is None:
        return "-"
    if d.half_width is None:
        return f"{scale * d.mean:.{digits}f}"
    return f"{scale * d.mean:.{digits}f} ± {scale * d.half_width:.{digits}f}"


def summary_table(results: Sequence[SettingResults]) -> str:
    """Markdown table: one row per setting, mean ± 95 % half-width."""
    lines = [
        "| setting | planner | UAVs | set | failures | runs | targets found "
        "| coverage, known threats counted (%) | coverage, sensed (%) | threat violations |",
        "|---|---|---:|---|---|---:|---:|---:|---:|---:|",
    ]
    for r in results:
        s = r.setting
        lines.append(
            f"| {s.key} | {s.planner.label} | {s.uavs} | {s.set_name} | {s.failure_label} "
            f"| {r.n}{'' if r.n == r.expected else f'/{r.expected}'} "
            f"| {fmt_ci(r.describe('targets_found'))} "
            f"| {fmt_ci(r.describe('coverage_with_threats'), scale=100.0)} "
            f"| {fmt_ci(r.describe('coverage'), scale=100.0)} "
            f"| {fmt_ci(r.describe('threat_violations'))} |"
        )
    return "\n".join(lines) + "\n"


def summary_md(
    results: Sequence[SettingResults], spec: GridSpec, provenance: dict[str, object]
) -> str:
    """The whole `summary.md`."""
    stored = sum(r.n for r in results)
    expected = sum(r.expected for r in results)
    hashes = sorted({r.setting.scenario_hash for r in results})
    versions = provenance.get("versions", {})
    vtext = ", ".join(f"{k} {v}" for k, v in versions.items()) if isinstance(versions, dict) else ""
    seeds = spec.seeds
    lines = [
        "# Experiment summary",
        "",
        f"- command: `{provenance.get('command')}`",
        f"- scenario: {spec.scenario}; scenario hashes: {', '.join(h[:12] for h in hashes)}",
        f"- seeds: {seeds[0]}..{seeds[-1]} ({len(seeds)} per setting, the same for every setting)",
        f"- versions: {vtext}; git {provenance.get('git_revision')}",
        f"- runs stored: {stored} of {expected}"
        + ("" if stored == expected else " (INCOMPLETE: re-run the command to finish)"),
        "",
        "Mean ± half-width of the t-based 95 % interval of the mean, final iteration.",
        "",
        summary_table(results),
    ]
    return "\n".join(lines)


def write_outputs(
    results: Sequence[SettingResults],
    out_dir: str | Path,
    spec: GridSpec,
    provenance: dict[str, object],
) -> OutputPaths:
    """Write the four derived files into `out_dir`."""
    d = Path(out_dir)
    return OutputPaths(
        finals_csv=atomic_write_text(d / "finals.csv", finals_csv(results)),
        curves_npz=atomic_write_npz(d / "curves.npz", curves_arrays(results)),
        summary_json=atomic_write_text(
            d / "summary.json",
            json.dumps(summary_json(results, spec, provenance), indent=2, sort_keys=False) + "\n",
        ),
        summary_md=atomic_write_text(d / "summary.md", summary_md(results, spec, provenance)),
    )
