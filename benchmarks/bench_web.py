"""Benchmark: 10 browsers on the live map do not change the mission or slow its steps.

    python benchmarks/bench_web.py [--seed 3] [--runs 3] [--browsers 10] [--steps N]
                                   [--no-same-priority]

Flies the paper's mission (10 vehicles, 250 steps) with `gcs serve` over
loopback UDP, one run of each configuration after the other, `--runs` times:

- `no_web`: without `--web` (the reference);
- `no_page`: with `--web` and no page open (the observer's cost: a `StepView`
  per step);
- `pages_nice`: with `--browsers` headless Chromium browsers (Debian's, one
  process each, driven by playwright) showing the live map, at nice 19 (and the
  autogroup of their sessions too);
- `pages`: the same browsers at the ground station's own priority.

The vehicles are started only once every page is open and has the mission, so
the set-up is not measured: the figure is the wall time of the steps as
`gcs serve` reports it, the median over the runs; `gcs_cpu_s` is the ground
station process's own CPU time (user + system, the whole command), which
tells its work for the pages from the machine's contention. Printed: one JSON object
with the medians, `slowdown_percent` of each configuration against `no_web`,
`equal_json` (every run printed the JSON `gcs simulate --json` prints), and
for each configuration with pages, per page of its last run, the steps it had
received when the mission closed and the updates that carried them (frames are
dropped, steps never; a niced page still behind at the close has fewer).

Target (issue 17): with 10 browsers the mission unchanged and its steps at
most 10 % slower. On the 2-core reference machine the browsers share the two
cores with the ground station and the 10 vehicle processes, and a lockstep run
uses all the CPU it gets, so every cycle a browser spends drawing is a cycle
the mission waits for: `pages_nice` is the browsers where an operator's would
be (on another machine, or at least below the mission in the scheduler), the
measure of what the page costs the ground station itself; `pages` adds the
browsers' own drawing to the mission's CPU.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import re
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

CHROMIUM = "/usr/bin/chromium"
_WALL = re.compile(r"wall time ([\d.]+) s \(set-up ([\d.]+) s, steps ([\d.]+) s\)")


def _bin(name: str) -> list[str]:
    beside = Path(sys.executable).with_name(name)
    return [str(beside)] if beside.exists() else [sys.executable, "-m", name]


async def _line(stream: asyncio.StreamReader, pattern: str, seen: list[str]) -> re.Match[str]:
    rx = re.compile(pattern)
    while True:
        raw = await asyncio.wait_for(stream.readline(), 60)
        if not raw:
            raise SystemExit(f"gcs serve exited before {pattern!r}:\n{''.join(seen)}")
        line = raw.decode()
        seen.append(line)
        if m := rx.search(line):
            return m


async def fly(
    seed: int, steps: int | None, *, web: bool, browsers_n: int, chromium: str, pw: Any
) -> dict[str, Any]:
    """One served mission with `browsers_n` pages open; its steps time and JSON."""
    scenario = ["--scenario", "paper", *([] if steps is None else ["--steps", str(steps)])]
    with tempfile.TemporaryDirectory(prefix="bench-web-") as out:
        gcs = await asyncio.create_subprocess_exec(
            *_bin("gcs"), "serve", *scenario, "--seed", str(seed), "--json", "--out", out,
            "--listen", "udpin:127.0.0.1:0", "--expect", "10", "--takeoff", "command",
            "--discovery-timeout", "600",  # the vehicles start once the pages are open
            *(["--web", "127.0.0.1:0"] if web else []),
            stdout=asyncio.subprocess.PIPE,
            stderr=asyncio.subprocess.PIPE,
        )  # fmt: skip
        assert gcs.stdout is not None and gcs.stderr is not None
        seen: list[str] = []
        url = (await _line(gcs.stderr, r"web page on (http://\S+)", seen)).group(1) if web else ""
        port = (await _line(gcs.stderr, r"listening on 127\.0\.0\.1:(\d+)", seen)).group(1)
        browsers = await asyncio.gather(
            *(pw.chromium.launch(executable_path=chromium) for _ in range(browsers_n))
        )
        pages = [await b.new_page(viewport={"width": 1500, "height": 1000}) for b in browsers]
        await asyncio.gather(*(p.goto(url) for p in pages))
        await asyncio.gather(
            *(p.wait_for_function("() => window.hlapf && window.hlapf.shown().kind") for p in pages)
        )
        vehicles = await asyncio.create_subprocess_exec(
            *_bin("vehicles"), "spawn", "-n", "10", *scenario,
            "--gcs", f"udpout:127.0.0.1:{port}", "--takeoff-command",
            stdout=asyncio.subprocess.DEVNULL,
            stderr=asyncio.subprocess.DEVNULL,
        )  # fmt: skip
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        stdout, stderr = await gcs.communicate()
        after = resource.getrusage(resource.RUSAGE_CHILDREN)  # gcs reaped, the vehicles not yet
        vehicles.terminate()  # as gcs serve --spawn stops its own at the end
        await vehicles.wait()
        shown = [await p.evaluate("window.hlapf.shown()") for p in pages]
        for b in browsers:
            await b.close()
    err = "".join(seen) + stderr.decode()
    m = _WALL.search(err)
    if gcs.returncode != 0 or m is None:
        raise SystemExit(f"gcs serve failed ({gcs.returncode}):\n{err}")
    return {
        "steps_s": float(m.group(3)),
        "gcs_cpu_s": after.ru_utime + after.ru_stime - before.ru_utime - before.ru_stime,
        "json": stdout.decode(),
        "pages": [{"steps": s["steps_received"], "updates": s["updates"]} for s in shown],
    }


def simulated(seed: int, steps: int | None) -> str:
    """`gcs simulate --json` of the same mission."""
    extra = [] if steps is None else ["--steps", str(steps)]
    out = subprocess.run(
        [*_bin("gcs"), "simulate", "--seed", str(seed), *extra, "--json"],
        capture_output=True,
        text=True,
        check=True,
        timeout=300,
    )
    return out.stdout


async def main_async(args: argparse.Namespace) -> dict[str, Any]:
    from playwright.async_api import async_playwright

    reference = simulated(args.seed, args.steps)
    with tempfile.TemporaryDirectory(prefix="bench-web-nice-") as tmp:
        niced = Path(tmp) / "chromium"
        # Playwright starts each browser in a session of its own, and with the kernel's
        # autogroup scheduling (sched_autogroup_enabled) a session's processes share one
        # group's CPU whatever their nice value: the group's own nice is what ranks it.
        niced.write_text(
            "#!/bin/sh\n"
            "echo 19 > /proc/self/autogroup 2>/dev/null\n"
            f'exec nice -n 19 {CHROMIUM} "$@"\n'
        )
        niced.chmod(0o755)
        configs = {
            "no_web": {"web": False, "browsers_n": 0, "chromium": CHROMIUM},
            "no_page": {"web": True, "browsers_n": 0, "chromium": CHROMIUM},
            "pages_nice": {"web": True, "browsers_n": args.browsers, "chromium": str(niced)},
        }
        if args.same_priority:
            configs["pages"] = {"web": True, "browsers_n": args.browsers, "chromium": CHROMIUM}
        times: dict[str, list[float]] = {name: [] for name in configs}
        cpu: dict[str, list[float]] = {name: [] for name in configs}
        last: dict[str, Any] = {}
        equal = True
        t0 = time.perf_counter()
        async with async_playwright() as pw:
            for _ in range(args.runs):  # in turn, so that the machine's drift hits all alike
                for name, config in configs.items():
                    run = await fly(args.seed, args.steps, pw=pw, **config)
                    times[name].append(run["steps_s"])
                    cpu[name].append(run["gcs_cpu_s"])
                    equal = equal and run["json"] == reference
                    if run["pages"]:
                        last[name] = run["pages"]
    medians = {name: statistics.median(t) for name, t in times.items()}
    return {
        "seed": args.seed,
        "runs": args.runs,
        "browsers": args.browsers,
        "steps_s": {name: round(m, 3) for name, m in medians.items()},
        "steps_s_each": times,
        "gcs_cpu_s": {name: round(statistics.median(c), 2) for name, c in cpu.items()},
        "slowdown_percent": {
            name: round(100.0 * (m / medians["no_web"] - 1.0), 1) for name, m in medians.items()
        },
        "equal_json": equal,
        "pages_last_run": last,
        "bench_s": round(time.perf_counter() - t0, 1),
    }


def main() -> None:
    """Run the benchmark and print one JSON object."""
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--seed", type=int, default=3)
    ap.add_argument("--runs", type=int, default=3, help="repetitions; the medians are reported")
    ap.add_argument("--browsers", type=int, default=10)
    ap.add_argument("--steps", type=int, help="override the scenario's 250 steps")
    ap.add_argument(
        "--no-same-priority",
        dest="same_priority",
        action="store_false",
        help="leave out the browsers at the mission's own priority (the slowest runs)",
    )
    out = asyncio.run(main_async(ap.parse_args()))
    print(json.dumps(out, indent=2))
    if not out["equal_json"]:
        raise SystemExit("a run's JSON differs from gcs simulate's")


if __name__ == "__main__":
    main()
