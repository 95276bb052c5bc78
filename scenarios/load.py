"""Load a scenario by name (shipped YAML) or by path, with overrides.

A file may say `extends: NAME_OR_PATH`: the named scenario is loaded first and
this file's mappings are merged over it key by key (lists are replaced whole).
Overrides (`--set iapf.k_att=8`, `--uavs 15`) are applied to the merged data
before validation, so they are checked by the same rules as the file.
"""

from __future__ import annotations

import codecs
import dataclasses
import functools
import hashlib
import json
import pickle
import re
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

from scenarios.errors import ScenarioError, shown
from scenarios.model import Scenario
from scenarios.schema import MAX_DEPTH, MAX_FILE_BYTES, to_scenario

DATA_DIR = Path(__file__).resolve().parent / "data"
"""The shipped scenarios (package data, installed as files)."""

_PATH_PART = re.compile(r"([A-Za-z_][A-Za-z0-9_]*)|\[(\d+)\]")


def available_scenarios() -> list[str]:
    """Names of the scenarios shipped with the package."""
    return sorted(p.name[: -len(".yaml")] for p in DATA_DIR.iterdir() if p.name.endswith(".yaml"))


@functools.cache
def _depth_limited_loader() -> Any:
    """PyYAML's safe loader, refusing collections nested deeper than MAX_DEPTH.

    The composer recurses per level, so a file of `[[[[...` would otherwise end
    in a RecursionError instead of a message. Made (and PyYAML imported) on the
    first YAML parsed: a vehicle process loads the resolved scenario.json only,
    and importing PyYAML was 10 ms of its start.
    """
    import yaml

    class DepthLimitedLoader(yaml.SafeLoader):
        def __init__(self, stream: str) -> None:
            super().__init__(stream)
            self.depth = 0

        def compose_node(self, parent: Any, index: Any) -> Any:
            if not self.check_event(yaml.MappingStartEvent, yaml.SequenceStartEvent):
                return super().compose_node(parent, index)
            self.depth += 1
            if self.depth > MAX_DEPTH:
                mark = self.current_event.start_mark  # the event check_event peeked at
                raise _TooDeepError(0 if mark is None else mark.line + 1)
            try:
                return super().compose_node(parent, index)
            finally:
                self.depth -= 1

    return DepthLimitedLoader


class _TooDeepError(Exception):
    def __init__(self, line: int) -> None:
        self.line = line


def parse_yaml(text: str, where: str, *, lines: bool = True) -> Any:
    """YAML text -> data; a syntax error or too deep a nesting names `where` (and the line)."""
    import yaml

    try:
        return yaml.load(text, Loader=_depth_limited_loader())  # a SafeLoader subclass
    except _TooDeepError as exc:
        at = f"{where}:{exc.line}" if lines else where
        raise ScenarioError(at, f"nested deeper than {MAX_DEPTH} levels") from None
    except yaml.reader.ReaderError as exc:
        char = exc.character if isinstance(exc.character, int) else ord(exc.character)
        raise ScenarioError(
            where,
            f"character U+{char:04X} at offset {exc.position} is not allowed in YAML "
            "(a binary file, or UTF-16 without a byte-order mark?)",
        ) from None
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        at = f"{where}:{mark.line + 1}" if mark is not None and lines else where
        raise ScenarioError(at, f"not valid YAML: {getattr(exc, 'problem', exc)}") from None


def parse_json(text: str, where: str) -> Any:
    """JSON text -> data (a resolved scenario, `scenario_to_dict`'s: `gcs serve`'s scenario.json);
    a syntax error names `where` and the line."""
    try:
        return json.loads(text)
    except json.JSONDecodeError as exc:
        raise ScenarioError(f"{where}:{exc.lineno}", f"not valid JSON: {exc.msg}") from None


_BOMS = (
    (codecs.BOM_UTF32_LE, "utf-32"),
    (codecs.BOM_UTF32_BE, "utf-32"),
    (codecs.BOM_UTF8, "utf-8-sig"),
    (codecs.BOM_UTF16_LE, "utf-16"),
    (codecs.BOM_UTF16_BE, "utf-16"),
)


def read_scenario_file(path: Path) -> str:
    """The text of a scenario file: UTF-8, or UTF-16/32 with a byte-order mark (as YAML allows).

    Its size is checked before it is read (MAX_FILE_BYTES), so a huge file
    costs nothing.
    """
    try:
        size = path.stat().st_size
        if size > MAX_FILE_BYTES:
            raise ScenarioError(
                str(path),
                f"{size:,} bytes, more than the {MAX_FILE_BYTES:,} a scenario file may have",
            )
        raw = path.read_bytes()
    except OSError as exc:
        raise ScenarioError(str(path), f"cannot read it: {exc.strerror or exc}") from None
    encoding = next((enc for bom, enc in _BOMS if raw.startswith(bom)), "utf-8")
    try:
        return raw.decode(encoding)
    except UnicodeDecodeError as exc:
        raise ScenarioError(
            str(path),
            f"not {exc.encoding.upper()} text (byte 0x{raw[exc.start]:02x} at offset "
            f"{exc.start}); save it as UTF-8",
        ) from None


def _read_yaml(name_or_path: str, chain: tuple[str, ...], via: str | None = None) -> dict[str, Any]:
    """Return the raw mapping of a scenario file, merged over what it `extends`.

    `via` is the file whose `extends` names this one (None: the command line's
    --scenario), so that an error blames where the name was written. The
    result's `name` is this file's own, or its stem: a file that extends
    `paper` is not called `paper`.
    """
    blame = "--scenario" if via is None else f"{via}: extends"
    if name_or_path in chain:
        raise ScenarioError(blame, f"cycle: {' -> '.join((*chain, name_or_path))}")
    path = Path(name_or_path)
    if path.suffix in (".yaml", ".yml", ".json") or path.exists():
        if not path.is_file():
            if via is None:
                raise ScenarioError(str(path), "no such scenario file")
            raise ScenarioError(blame, f"no such scenario file {str(path)!r}")
        text = read_scenario_file(path)
        source = str(path)
        base_dir: Path | None = path.parent
    else:
        shipped = DATA_DIR / f"{name_or_path}.yaml"
        if not shipped.is_file():
            names = ", ".join(available_scenarios())
            raise ScenarioError(
                blame, f"no scenario named {name_or_path!r} (shipped: {names}; or a path)"
            )
        text = shipped.read_text(encoding="utf-8")
        source = f"{name_or_path}.yaml"
        base_dir = None
    data = _parsed(text, source, json_text=path.suffix == ".json")
    if not isinstance(data, dict):
        raise ScenarioError(source, "must be a YAML mapping at the top level")
    data.setdefault("name", path.stem)
    parent = data.pop("extends", None)
    if parent is None:
        return data
    if not isinstance(parent, str):
        raise ScenarioError(
            f"{source}: extends", f"must be a scenario name or path, got {shown(parent)}"
        )
    if base_dir is not None and (base_dir / parent).exists():
        parent = str(base_dir / parent)
    base = _read_yaml(parent, (*chain, name_or_path), via=source)
    return _merge(base, data)


_PARSED: dict[tuple[str, str, bool], bytes] = {}
"""(text, source, JSON?) -> the pickle of what it parsed to: a grid or `gcs reproduce`
loads the same files again and again, and PyYAML's pure-Python parse costs far more
than loading its pickle. Only a successful parse is kept."""
_SCENARIOS: dict[bytes, Scenario] = {}
"""The pickle of a scenario's merged, overridden data -> the Scenario validated from it
(frozen dataclasses of tuples: one object can be handed out many times)."""
_KEPT = 64
"""Entries each memo keeps (it starts afresh when full)."""
_KEPT_TEXT_CHARS = 256 * 1024
"""Longer texts are parsed every time, so that the memo stays small (paper.yaml: 11 KB)."""


def _remember(memo: dict[Any, Any], key: Any, value: Any) -> None:
    if len(memo) >= _KEPT:
        memo.clear()
    memo[key] = value


def _parsed(text: str, source: str, *, json_text: bool) -> Any:
    """`parse_json` or `parse_yaml` of `text`, a fresh copy of it if parsed before."""
    key = (text, source, json_text)
    known = _PARSED.get(key)
    if known is not None:
        return pickle.loads(known)
    data = parse_json(text, source) if json_text else parse_yaml(text, source)
    if len(text) <= _KEPT_TEXT_CHARS:
        _remember(_PARSED, key, pickle.dumps(data, protocol=pickle.HIGHEST_PROTOCOL))
    return data


def _merge(base: dict[str, Any], top: Mapping[str, Any]) -> dict[str, Any]:
    out = dict(base)
    for key, value in top.items():
        if isinstance(value, Mapping) and isinstance(out.get(key), dict):
            out[key] = _merge(out[key], value)
        else:
            out[key] = value
    return out


def parse_override(text: str) -> tuple[str, Any]:
    """Split `path.to.key=VALUE` and parse VALUE as YAML (`8`, `true`, `[1, 2]`)."""
    if "=" not in text:
        raise ScenarioError("--set", f"expected PATH=VALUE, got {text!r}")
    path, raw = text.split("=", 1)
    path = path.strip()
    if not path:
        raise ScenarioError("--set", f"expected PATH=VALUE, got {text!r}")
    value = parse_yaml(raw, f"--set {path}", lines=False) if raw.strip() else None
    return path, value


def apply_override(data: dict[str, Any], path: str, value: Any) -> None:
    """Set `value` at a dotted path such as `targets[3].speed_m_s`; the parents must exist."""
    parts: list[str | int] = []
    pos = 0
    for match in _PATH_PART.finditer(path):
        if match.start() != pos and path[pos : match.start()] != ".":
            break
        parts.append(match.group(1) if match.group(1) else int(match.group(2)))
        pos = match.end()
    if pos != len(path) or not parts:
        raise ScenarioError(
            f"--set {path}", "not a valid path (e.g. iapf.k_att or targets[3].value)"
        )
    node: Any = data
    walked = ""
    for i, part in enumerate(parts):
        last = i == len(parts) - 1
        if isinstance(part, int):
            if not isinstance(node, list) or not 0 <= part < len(node):
                raise ScenarioError(f"--set {path}", f"{walked or 'scenario'} has no item [{part}]")
            walked = f"{walked}[{part}]"
        else:
            # the last key may be new (a field with a default); build() rejects unknown ones
            if not isinstance(node, dict) or (part not in node and not last):
                raise ScenarioError(f"--set {path}", f"{walked or 'scenario'} has no key {part!r}")
            walked = f"{walked}.{part}" if walked else part
        if last:
            node[part] = value
        else:
            node = node[part]


def load_scenario(
    name_or_path: str,
    *,
    overrides: Iterable[str] = (),
    uavs: int | None = None,
    steps: int | None = None,
    failures: Iterable[tuple[int, int]] = (),
    outages: Iterable[tuple[int, int, int]] = (),
) -> Scenario:
    """Load, merge, override and validate a scenario. Raises ScenarioError.

    `failures` are extra (count, step) UAV failures (`--fail 4@100`), `outages`
    extra (uav, step, back) outages (`--outage 2@40:55`). A rule broken by
    `uavs` or `steps` names the option (`--steps: must be in ...`).
    """
    data = _read_yaml(name_or_path, ())
    for text in overrides:
        apply_override(data, *parse_override(text))
    if uavs is not None:
        uav_section = data.get("uavs")
        if isinstance(uav_section, dict):
            uav_section["count"] = uavs
            if uav_section.get("start_cells") is not None:
                raise ScenarioError("--uavs", "the scenario lists explicit uavs.start_cells")
    if steps is not None:
        data["steps"] = steps
    extra = [{"count": c, "step": k} for c, k in failures]
    if extra:
        listed = data.get("failures") or []
        if not isinstance(listed, list):
            raise ScenarioError("failures", f"must be a list, got {shown(listed)}")
        data["failures"] = [*listed, *extra]
    more = [{"uav": u, "step": k, "back": b} for u, k, b in outages]
    if more:
        listed = data.get("outages") or []
        if not isinstance(listed, list):
            raise ScenarioError("outages", f"must be a list, got {shown(listed)}")
        data["outages"] = [*listed, *more]
    key = pickle.dumps(data, protocol=pickle.HIGHEST_PROTOCOL)
    known = _SCENARIOS.get(key)
    if known is not None:
        return known
    flags = {"steps": "--steps" if steps is not None else None}
    flags["uavs.count"] = "--uavs" if uavs is not None else None
    try:
        scenario = to_scenario(data)
    except ScenarioError as exc:
        flag = flags.get(exc.path)
        if flag is None:
            raise
        raise ScenarioError(flag, exc.rule) from None
    _remember(_SCENARIOS, key, scenario)
    return scenario


def scenario_to_dict(scenario: Scenario) -> dict[str, Any]:
    """The scenario as JSON-ready data (sets as sorted lists)."""

    def plain(value: Any) -> Any:
        if isinstance(value, frozenset | set):
            return sorted(value)
        if isinstance(value, tuple | list):
            return [plain(v) for v in value]
        if isinstance(value, dict):
            return {k: plain(v) for k, v in value.items()}
        return value

    data = {k: plain(v) for k, v in dataclasses.asdict(scenario).items()}
    if not data["outages"]:
        del data["outages"]  # added after release 0.2: scenarios without one keep their hash
    return data


_HASHES: dict[bytes, str] = {}
"""Pickled scenario -> its `scenario_hash`: a run's worker and its summary ask for the
hash of the same scenario, and the JSON text takes 0.6 ms to build, the pickle 0.04 ms.
Equal pickles are equal scenarios down to the types (1 against 1.0, -0.0 against 0.0),
so a hit is never another scenario's hash; an equal scenario that pickles otherwise
only misses."""
_HASHES_KEPT = 64


_LAST_HASHED: list[tuple[Scenario, str]] = []
"""The last scenario hashed, itself, and its hash (a frozen dataclass: the same object
has the same hash; the pickle is skipped)."""


def scenario_hash(scenario: Scenario) -> str:
    """SHA-256 of the resolved scenario: two ends agree on a mission by it."""
    if _LAST_HASHED and _LAST_HASHED[0][0] is scenario:
        return _LAST_HASHED[0][1]
    key = pickle.dumps(scenario, protocol=pickle.HIGHEST_PROTOCOL)
    known = _HASHES.get(key)
    if known is not None:
        _LAST_HASHED[:] = [(scenario, known)]
        return known
    text = json.dumps(scenario_to_dict(scenario), sort_keys=True, separators=(",", ":"))
    digest = hashlib.sha256(text.encode("utf-8")).hexdigest()
    if len(_HASHES) >= _HASHES_KEPT:
        _HASHES.pop(next(iter(_HASHES)))  # the oldest
    _HASHES[key] = digest
    _LAST_HASHED[:] = [(scenario, digest)]
    return digest
