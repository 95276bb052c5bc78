"""Benchmark of the networked ground station: the paper's mission, and swarms of hundreds.

    python benchmarks/bench_serve.py [--sizes 10 100 500 1000] [--steps 250] [--seed 3]
                                     [--runs 1] [--per-process auto] [--startup]
                                     [--stream-rate HZ] [--lockstep-cpu CPU]
                                     [--baseline TREE]

For each swarm size N it flies `gcs serve --spawn N --uavs N` in lockstep over
loopback UDP and `gcs simulate --uavs N` for the same seed, one after the other
in each of `--runs` rounds, checks that both print the same `--json` line, and
reports (the median of the rounds):

- `serve_s`, the whole `gcs serve` command (start-up, spawning, discovery,
  set-up, the steps, stopping the vehicles), its `setup_s` and `steps_s`, and
  `steps_per_s` = (steps + 1) / steps_s;
- `simulate_s`, `gcs simulate` as a command, and `serve_over_simulate`, the
  median of each round's ratio (`serve_over_simulate_rounds`: a shared
  machine's speed changes from minute to minute, and both sides of a ratio are
  measured together);
- `steps_pinned`, the share of rounds whose steps ran on one CPU beside the
  vehicles (`gcs serve --lockstep-cpu`, serve.json's `steps_cpus`);
- `gcs_cpu_s`, the ground station's CPU, and per vehicle `vehicle_cpu_s` and
  `vehicle_rss_mb` (the vehicle processes' CPU and peak resident memory, summed
  and divided by N), sampled from /proc every 0.2 s (the last sample before a
  process ends: a slight undercount);
- N = 10 is flown twice, one vehicle per process and all ten in one; larger
  swarms with `--per-process` (default `auto`, as `gcs serve --spawn` does:
  as few processes as cores), and `vehicle_processes` says how many there were
  (as `vehicles spawn` logs it).

`--baseline TREE` flies another version beside this one: TREE is a directory
its packages import from (a checkout with its extensions built in place, or a
site-packages), run as `python -m gcs` with TREE first on the path; in each
round the baseline goes first, then this version, and each row has a
`baseline` row of the same figures; `packages` and `baseline_packages` say
where each imported `gcs` and `vehicles` from.

A command's wall time ends when its process exits (its pidfd, not the 0.2 s
sampling: before 2026-12-17 `serve_s` came up to 0.2 s late, 0.1 s on average).

`--lockstep-cpu CPU` flies this version's missions with `gcs serve
--lockstep-cpu CPU` (the baseline keeps its default): `--baseline` a checkout
of the same commit and `--lockstep-cpu off` measure what keeping the lockstep
pair on one core gives (docs/lockstep.md, One core for the pair).

`--startup` also starts one `vehicles run` and reports its CPU time and
resident memory when its first HEARTBEAT arrives (issue 14's targets: under
0.3 s and 60 MB). Targets on the 2-core reference machine (docs/lockstep.md,
Scale): N = 10 serve/simulate <= 3x; N = 1000 >= 2 steps/s.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import re
import select
import socket
import statistics
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

_PROCESSES = re.compile(r"^vehicles spawn: \d+ vehicles .* in (\d+) process", re.MULTILINE)
_WALL = re.compile(r"wall time ([\d.]+) s \(set-up ([\d.]+) s, steps ([\d.]+) s\)")
_TICK_S = os.sysconf("SC_CLK_TCK")
_PAGE_MB = os.sysconf("SC_PAGE_SIZE") / 2**20


@dataclass(frozen=True)
class _Program:
    """How to run one of our programs: its command, environment and working directory."""

    cmd: list[str]
    env: dict[str, str] | None = None
    cwd: Path | None = None


def _tool(name: str, tree: Path | None = None) -> _Program:
    """Program `name`: the one installed beside this interpreter, or `tree`'s (``python -m``
    in `tree`, which is first on the path: the directory ``-m`` puts first is the current
    one, and what it forks or executes finds `tree` first on PYTHONPATH)."""
    if tree is not None:
        paths = [str(tree), *filter(None, [os.environ.get("PYTHONPATH")])]
        env = {**os.environ, "PYTHONPATH": os.pathsep.join(paths)}
        return _Program([sys.executable, "-m", name], env, tree)
    beside = Path(sys.executable).with_name(name)
    return _Program([str(beside)] if beside.exists() else [sys.executable, "-m", name])


@dataclass
class _Usage:
    """CPU seconds and peak RSS of each process seen, by pid."""

    cpu_s: dict[int, float] = field(default_factory=dict)
    rss_mb: dict[int, float] = field(default_factory=dict)
    vehicle: set[int] = field(default_factory=set)

    def sample(self, root: int) -> None:
        for pid in _descendants(root):
            try:
                stat = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
                cmdline = Path(f"/proc/{pid}/cmdline").read_bytes()
                comm = Path(f"/proc/{pid}/comm").read_bytes().strip()
            except OSError:
                continue
            self.cpu_s[pid] = (int(stat[11]) + int(stat[12])) / _TICK_S
            rss = int(stat[21]) * _PAGE_MB
            self.rss_mb[pid] = max(rss, self.rss_mb.get(pid, 0.0))
            # an executed vehicle process says so on its command line, a forked one (with
            # its parent's command line, protocol.forking) in its name
            if comm == b"vehicles run" or (b"vehicles" in cmdline and b"run" in cmdline):
                self.vehicle.add(pid)


def _descendants(root: int) -> list[int]:
    """`root` and its descendants: from each process's children list (Linux's
    /proc/PID/task/TID/children), else from a scan of every process's parent. The sampling
    shares the machine with what it measures: a scan of all of /proc five times a second
    was CPU taken from the process on the other core."""
    if Path(f"/proc/{root}/task/{root}/children").exists():
        out, todo = [], [root]
        while todo:
            pid = todo.pop()
            out.append(pid)
            with contextlib.suppress(OSError, ValueError):
                for task in Path(f"/proc/{pid}/task").iterdir():
                    todo.extend(int(c) for c in (task / "children").read_text().split())
        return out
    children: dict[int, list[int]] = {}
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                ppid = int((entry / "stat").read_text().rsplit(")", 1)[1].split()[1])
            except (OSError, IndexError, ValueError):
                continue
            children.setdefault(ppid, []).append(int(entry.name))
    out, todo = [], [root]
    while todo:
        pid = todo.pop()
        out.append(pid)
        todo.extend(children.get(pid, []))
    return out


def imported_from(tree: Path | None) -> list[str]:
    """Where the programs of `tree` (None: the installed ones) import `gcs` and `vehicles`
    from: that a baseline really is the other tree."""
    program = _tool("gcs", tree)
    with tempfile.TemporaryDirectory() as elsewhere:  # not the current directory's packages
        out = subprocess.run(
            [sys.executable, "-c", "import gcs, vehicles; print(gcs.__file__, vehicles.__file__)"],
            capture_output=True,
            text=True,
            env=program.env,
            cwd=program.cwd or elsewhere,
            check=True,
        )
    return [str(Path(f).parent) for f in out.stdout.split()]


def _watched(
    cmd: list[str], program: _Program, timeout_s: float = 3600.0
) -> tuple[float, str, str, _Usage]:
    """Run `cmd`, sampling its process tree every 0.2 s; (wall s to its exit, stdout, stderr,
    usage)."""
    usage = _Usage()
    with tempfile.TemporaryFile("w+") as out, tempfile.TemporaryFile("w+") as err:
        t0 = time.perf_counter()
        proc = subprocess.Popen(
            cmd, stdout=out, stderr=err, text=True, env=program.env, cwd=program.cwd
        )
        pidfd = os.pidfd_open(proc.pid) if hasattr(os, "pidfd_open") else None
        try:
            while proc.poll() is None:
                usage.sample(proc.pid)
                if time.perf_counter() - t0 > timeout_s:
                    proc.kill()
                if pidfd is not None:  # wakes when it exits
                    select.select([pidfd], [], [], 0.2)
                else:
                    with contextlib.suppress(subprocess.TimeoutExpired):
                        proc.wait(timeout=0.2)
            elapsed = time.perf_counter() - t0
        finally:
            if pidfd is not None:
                os.close(pidfd)
        out.seek(0)
        err.seek(0)
        stdout, stderr = out.read(), err.read()
    if proc.returncode != 0:
        raise SystemExit(f"{' '.join(cmd)} failed ({proc.returncode}):\n{stderr[-3000:]}")
    return elapsed, stdout, stderr, usage


def simulate_once(n: int, steps: int, seed: int, tree: Path | None = None) -> tuple[float, str]:
    """(command wall time, JSON) of `gcs simulate` (of `tree`)."""
    args = ["--uavs", str(n), "--steps", str(steps), "--seed", str(seed), "--json"]
    gcs = _tool("gcs", tree)
    t0 = time.perf_counter()
    out = subprocess.run(
        [*gcs.cmd, "simulate", *args], capture_output=True, text=True, env=gcs.env, cwd=gcs.cwd
    )
    if out.returncode != 0:
        raise SystemExit(f"gcs simulate failed:\n{out.stderr}")
    return time.perf_counter() - t0, out.stdout


def serve_once(
    n: int,
    steps: int,
    seed: int,
    per_process: int | str,
    stream_rate_hz: int | None = None,
    tree: Path | None = None,
    lockstep_cpu: str | None = None,
) -> dict[str, object]:
    """One `gcs serve --spawn N` run (with `--stream-rate`, `--lockstep-cpu`; of `tree`): times,
    CPU, memory and its JSON."""
    gcs = _tool("gcs", tree)
    with tempfile.TemporaryDirectory(prefix="bench-serve-") as out_dir:
        cmd = [
            *gcs.cmd,
            "serve",
            "--spawn",
            str(n),
            "--uavs",
            str(n),
            "--per-process",
            str(per_process),
            "--steps",
            str(steps),
            "--seed",
            str(seed),
            "--json",
            "--out",
            out_dir,
            *([] if stream_rate_hz is None else ["--stream-rate", str(stream_rate_hz)]),
            *([] if lockstep_cpu is None else ["--lockstep-cpu", lockstep_cpu]),
        ]
        elapsed, stdout, stderr, usage = _watched(cmd, gcs)
        log = Path(out_dir) / "vehicles.log"
        spawned = _PROCESSES.search(log.read_text()) if log.is_file() else None
        record = json.loads((Path(out_dir) / "serve.json").read_text())
    m = _WALL.search(stderr)
    if m is None:
        raise SystemExit(f"no wall time in gcs serve's stderr:\n{stderr[-3000:]}")
    steps_s = float(m.group(3))
    vehicles = usage.vehicle
    gcs_cpu = sum(c for p, c in usage.cpu_s.items() if p not in vehicles)
    return {
        "serve_s": elapsed,
        "setup_s": float(m.group(2)),
        "steps_s": steps_s,
        "steps_per_s": (steps + 1) / steps_s,
        "gcs_cpu_s": gcs_cpu,
        "vehicle_cpu_s": sum(usage.cpu_s[p] for p in vehicles) / n,
        "vehicle_rss_mb": sum(usage.rss_mb[p] for p in vehicles) / n,
        # as `vehicles spawn` says: a short run may end between two samples of /proc
        "vehicle_processes": len(vehicles) if spawned is None else int(spawned.group(1)),
        # 1: the steps ran on one CPU beside the vehicles (serve.json's steps_cpus; a version
        # before --lockstep-cpu has none)
        "steps_pinned": 1.0 if record.get("steps_cpus") else 0.0,
        "json": stdout,
    }


def startup() -> dict[str, float]:
    """CPU and RSS of one `vehicles run` when its first HEARTBEAT reaches us."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as gcs:
        gcs.bind(("127.0.0.1", 0))
        gcs.settimeout(30)
        port = gcs.getsockname()[1]
        t0 = time.perf_counter()
        proc = subprocess.Popen(
            [*_tool("vehicles").cmd, "run", "--sysid", "1", "--gcs", f"udpout:127.0.0.1:{port}"],
            stderr=subprocess.DEVNULL,
        )
        try:
            gcs.recv(300)
            wall = time.perf_counter() - t0
            stat = Path(f"/proc/{proc.pid}/stat").read_text().rsplit(")", 1)[1].split()
        finally:
            proc.kill()
            proc.wait()
    return {
        "first_heartbeat_s": round(wall, 3),
        "cpu_s": round((int(stat[11]) + int(stat[12])) / _TICK_S, 3),
        "rss_mb": round(int(stat[21]) * _PAGE_MB, 1),
    }


def _rounded(runs: list[dict[str, object]]) -> dict[str, object]:
    keys = [k for k in runs[0] if k != "json"]
    return {k: round(statistics.median(float(r[k]) for r in runs), 3) for k in keys}  # type: ignore[arg-type]


def _row(rounds: list[dict[str, object]], rate: int | None) -> dict[str, object]:
    """The medians of a version's rounds, each round's ratio beside them."""
    row = _rounded(rounds)
    row["serve_over_simulate"] = round(float(row["serve_over_simulate"]), 2)  # type: ignore[arg-type]
    row["serve_over_simulate_rounds"] = [round(float(r["serve_over_simulate"]), 2) for r in rounds]  # type: ignore[arg-type]
    row["equal_json"] = True
    row["stream_rate_hz"] = rate
    return row


def main() -> None:
    """Run the benchmark and print one JSON object."""
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--sizes", type=int, nargs="+", default=[10, 100, 500, 1000])
    ap.add_argument("--steps", type=int, default=250)
    ap.add_argument("--seed", type=int, default=3)
    ap.add_argument("--runs", type=int, default=1, help="repetitions; the median is reported")
    ap.add_argument(
        "--per-process", default="auto", help="vehicles per process for N > 10 (default auto)"
    )
    ap.add_argument("--startup", action="store_true", help="measure one vehicle's start-up")
    ap.add_argument(
        "--stream-rate",
        type=int,
        help="gcs serve --stream-rate HZ for N > 10 (default: the vehicles' own telemetry rates)",
    )
    ap.add_argument(
        "--lockstep-cpu",
        metavar="CPU",
        help="gcs serve --lockstep-cpu CPU|auto|off for this version (not the baseline's): with "
        "--baseline of the same commit, --lockstep-cpu off measures what the pinning gives",
    )
    ap.add_argument(
        "--baseline",
        type=Path,
        help="a tree of another version to fly beside this one, round by round (see above)",
    )
    args = ap.parse_args()
    if args.baseline is not None and not (args.baseline / "gcs" / "__init__.py").is_file():
        ap.error(f"--baseline {args.baseline}: no gcs package in it")
    out: dict[str, object] = {"seed": args.seed, "steps": args.steps, "runs": args.runs}
    out["lockstep_cpu"] = args.lockstep_cpu  # None: gcs serve's default (auto)
    out["packages"] = imported_from(None)
    if args.baseline is not None:
        out["baseline_packages"] = imported_from(args.baseline)
    if args.startup:
        out["vehicle_startup"] = startup()
    trees: list[Path | None] = [None] if args.baseline is None else [args.baseline, None]
    for tree in trees:  # warm the codec cache, the page cache and the bytecode caches
        simulate_once(10, 1, args.seed, tree)
        serve_once(2, 1, args.seed, 1, None, tree)
    for n in args.sizes:
        per: list[int | str] = [1, 10] if n == 10 else [args.per_process]
        for k in per:
            rate = None if n <= 10 else args.stream_rate
            rounds: dict[Path | None, list[dict[str, object]]] = {tree: [] for tree in trees}
            for _ in range(args.runs):
                for tree in trees:  # the baseline first, then this version, in every round
                    sim_s, sim_json = simulate_once(n, args.steps, args.seed, tree)
                    cpu = args.lockstep_cpu if tree is None else None
                    run = serve_once(n, args.steps, args.seed, k, rate, tree, cpu)
                    if run["json"] != sim_json:
                        raise SystemExit(f"N = {n}, {k} per process: gcs serve's JSON differs")
                    run["simulate_s"] = sim_s
                    run["serve_over_simulate"] = float(run["serve_s"]) / sim_s  # type: ignore[arg-type]
                    rounds[tree].append(run)
            row = _row(rounds[None], rate)
            if args.baseline is not None:
                row["baseline"] = _row(rounds[args.baseline], rate)
            out[f"n{n}_per_process_{k}"] = row
            print(json.dumps({f"n{n}_per_process_{k}": row}), file=sys.stderr, flush=True)
    print(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
