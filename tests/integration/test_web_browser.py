"""The live map in a real headless Chromium (Debian's, driven by playwright).

- `gcs serve --spawn 2 --expect 3 --steps 30 --web` (the third vehicle started by the
  test once the page is live): the page, opened while the vehicles
  come up, follows the mission to step 30 and then shows 3 UAVs, the targets
  found and the coverage of summary.json; its screenshot is the figure of
  docs/ground-station.md (HLAPF_WRITE_FIGURES=1 writes it to docs/figures/).
- `--web-control`: the page's Pause, a vehicle's disable and Resume act on the
  mission at step boundaries.
- `gcs replay RUN_DIR --web`: the page shows step 0, the middle and the end of
  a stored run as the simulator computes them, and plays and pauses.

scripts/setup installs chromium (apt) and playwright (pip); scripts/test sets
HLAPF_REQUIRE_TOOLS to include chromium, so there a missing browser fails
instead of skipping.
"""

from __future__ import annotations

import base64
import csv
import json
import os
import shutil
import signal
import subprocess
import urllib.request
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from served import GcsProcess, ServedProcess
from tools import find_tool, required_tools, skip_without, start_vehicles, stop_vehicles

from gcs.check import load_run_scenario
from gcs.sim import simulate
from gcs.web.replay import Recorder
from protocol.states import Planner

pytestmark = [pytest.mark.integration, pytest.mark.slow, pytest.mark.timeout(240)]

REPO = Path(__file__).resolve().parents[2]
FIGURE = REPO / "docs" / "figures" / "live-map.png"
CHROMIUM = find_tool("chromium")
MISSION = ["--spawn", "3", "--uavs", "3", "--steps", "30", "--set", "cs.use_activation=false"]
"""The cloud server active from step 0, so that 30 steps show assignments and cool-downs."""
VIEWPORT = {"width": 1500, "height": 1000}


@pytest.fixture(scope="module")
def browser() -> Iterator[Any]:
    """Debian's chromium under playwright (which cannot download a browser of its own here)."""
    if CHROMIUM is None:
        if skip_without(CHROMIUM, "chromium"):
            pytest.skip("no chromium (apt-get install chromium; scripts/setup does)")
        pytest.fail("chromium is required (HLAPF_REQUIRE_TOOLS) but not installed")
    try:
        from playwright.sync_api import sync_playwright
    except ImportError:
        if "chromium" in required_tools():
            raise
        pytest.skip("no playwright (pip install playwright; scripts/setup does)")
    with sync_playwright() as p:
        b = p.chromium.launch(executable_path=CHROMIUM, headless=True)
        try:
            yield b
        finally:
            b.close()


@pytest.fixture
def page(browser: Any) -> Iterator[Any]:
    """A page that records console errors and uncaught exceptions in `page.problems`."""
    pg = browser.new_page(viewport=VIEWPORT)
    problems: list[str] = []
    pg.on("console", lambda m: problems.append(m.text) if m.type == "error" else None)
    pg.on("pageerror", lambda e: problems.append(str(e)))
    pg.problems = problems
    try:
        yield pg
    finally:
        pg.close()


def shown(pg: Any) -> dict[str, Any]:
    return dict(pg.evaluate("window.hlapf.shown()"))


def value(pg: Any, selector: str) -> str:
    return str(pg.get_attribute(selector, "data-value"))


def url_of(served: GcsProcess) -> str:
    (m,) = served.wait_for(r"web page on (http://\S+)", timeout_s=60)
    return m.group(1)


def finish(served: ServedProcess) -> tuple[int, str]:
    """End the --web-linger with SIGTERM: the mission was flown, so exit 0."""
    served.proc.send_signal(signal.SIGTERM)
    return served.finish(timeout_s=30)


def start_third(served: ServedProcess, folder: Path, tmp_path: Path) -> subprocess.Popen[bytes]:
    """System id 3 of `SWARM`, started by the test when it is ready for the mission to go."""
    (port,) = served.wait_for(r"listening on 127\.0\.0\.1:(\d+)")
    scenario = ["--scenario", str(folder / "scenario.json"), "--takeoff-command"]
    return start_vehicles(
        tmp_path,
        "vehicle-3",
        ["run", "--sysid", "3", *scenario],
        gcs=f"udpout:127.0.0.1:{port.group(1)}",
    )


SWARM = ["--spawn", "2", "--expect", "3", *MISSION[2:]]
"""Two vehicles spawned, the third started by the test (`start_third`): the mission waits for
it in discovery however fast the spawned ones come up."""


def test_the_live_page_follows_the_mission_to_its_summary(page: Any, tmp_path: Path) -> None:
    folder = tmp_path / "run"
    served = ServedProcess(
        [*SWARM, "--seed", "5", "--web", "127.0.0.1:0", "--web-linger", "60"], folder
    )
    third = None
    try:
        page.goto(url_of(served))  # while the vehicles come up
        page.wait_for_function("() => window.hlapf && window.hlapf.shown().kind === 'live'")
        third = start_third(served, folder, tmp_path)  # a 30-step mission is over in a second
        page.wait_for_function(
            "() => window.hlapf && window.hlapf.shown().status === 'finished'", timeout=90_000
        )
        served.wait_for("stays on the web page")  # records written
        summary = json.loads((folder / "summary.json").read_text())
        s = shown(page)
        assert s["statuses"][0] in ("waiting", "running"), s["statuses"]  # it watched it happen
        assert s["step"] == 30 and s["steps_received"] == 31 and s["kind"] == "live"
        assert s["drawn"] == {"step": 30, "heavyStep": 30, "uavs": 3, "alive": 3, "tracks": 3}
        assert page.get_attribute("#step", "data-step") == "30"
        assert page.locator("#vehicles tr.uav-row").count() == 3
        assert value(page, "#uav-count") == "3"
        assert value(page, "#targets-found") == str(summary["targets_found"])
        assert page.locator("#detections tr.detection-row").count() == summary["targets_found"]
        coverage = float(value(page, "#coverage"))
        assert coverage == summary["curves"]["coverage"][-1]
        assert coverage == pytest.approx(summary["coverage"], abs=1e-6)
        assert page.inner_text("#coverage") == f"{100 * summary['coverage']:.2f} %"
        assert value(page, "#assignments") == str(len(summary["assignments"]))
        links = page.locator("#vehicles tr.uav-row td:nth-child(3)").all_inner_texts()
        assert links == ["connected"] * 3
        page.screenshot(path=str(tmp_path / "live-map.png"), full_page=True)
        if os.environ.get("HLAPF_WRITE_FIGURES"):
            shutil.copy(tmp_path / "live-map.png", FIGURE)
        assert page.problems == []
        code, _ = finish(served)
        assert code == 0, served.stderr
    finally:
        if served.running:
            served.finish(timeout_s=1)
        if third is not None:
            stop_vehicles([third])


def test_pause_disable_and_resume_from_the_page(page: Any, tmp_path: Path) -> None:
    folder = tmp_path / "run"
    # the third vehicle started once the pause is asked for: the click comes during discovery
    served = ServedProcess(
        [*SWARM, "--seed", "2", "--web", "127.0.0.1:0", "--web-control", "--web-linger", "60"],
        folder,
    )
    third = None
    try:
        url = url_of(served)
        assert "#token=" in url
        page.goto(url)
        page.wait_for_function("() => window.hlapf && window.hlapf.shown().kind === 'live'")
        page.click("#pause")  # during discovery: applied after step 0
        third = start_third(served, folder, tmp_path)
        page.wait_for_function(
            "() => document.querySelector('#status').dataset.status === 'paused'",
            timeout=90_000,
        )
        page.wait_for_timeout(500)
        assert shown(page)["step"] == 0  # held at the boundary
        page.click("#vehicles tr.uav-row[data-uav='1'] td.ctl button")  # system id 2
        page.wait_for_function(
            "() => document.querySelector('#control-said').textContent.startsWith("
            "'disable_vehicle: applied')"
        )
        page.click("#resume")
        page.wait_for_function("() => window.hlapf.shown().status === 'finished'", timeout=90_000)
        assert shown(page)["uav_states"][1] == "disabled"
        assert page.get_attribute("#vehicles tr.uav-row[data-uav='1']", "data-state") == "disabled"
        served.wait_for("stays on the web page")
        summary = json.loads((folder / "summary.json").read_text())
        assert summary["failures"] == [{"uav": 1, "step": 1}]
        (out,) = json.loads((folder / "serve.json").read_text())["dropouts"]
        assert out["reason"] == "failure" and out["detail"] == "disabled from the web page"
        read_only = urllib.request.Request(
            url.split("#")[0] + "api/command/pause", data=b"{}", method="POST"
        )
        with pytest.raises(urllib.error.HTTPError) as refused:
            urllib.request.urlopen(read_only, timeout=5)
        assert refused.value.code == 401  # no token, no command
        assert page.problems == []
        assert finish(served)[0] == 0
    finally:
        if served.running:
            served.finish(timeout_s=1)
        if third is not None:
            stop_vehicles([third])


@pytest.fixture(scope="module")
def stored_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A served mission's folder (a UAV drawn from the seed fails at step 12), as `gcs serve`
    leaves it."""
    folder = tmp_path_factory.mktemp("stored") / "run"
    served = ServedProcess([*MISSION, "--seed", "8", "--fail", "1@12"], folder)
    code, _ = served.finish(timeout_s=120)
    assert code == 0, served.stderr
    return folder


def test_a_replay_shows_the_start_the_middle_and_the_end(
    page: Any, stored_run: Path, tmp_path: Path
) -> None:
    scenario = load_run_scenario(stored_run)
    summary = json.loads((stored_run / "summary.json").read_text())
    recorder = Recorder()
    planner = Planner.parse(summary["planner"])
    simulated = simulate(scenario, planner, summary["seed"], on_step=recorder.on_step)
    ((failed, at),) = [(f["uav"], f["step"]) for f in summary["failures"]]
    assert at == 12
    with (stored_run / "curves.csv").open() as f:
        curves = list(csv.DictReader(f))
    replay = GcsProcess(["replay", str(stored_run), "--web", "127.0.0.1:0"])
    try:
        url = url_of(replay)
        page.goto(url)
        page.wait_for_function(
            "() => window.hlapf && window.hlapf.shown().steps_received === 31", timeout=60_000
        )
        assert shown(page)["status"] == "replay"
        for k in (0, 15, 30):
            if k == 0:  # through the slider, as a person would
                page.eval_on_selector(
                    "#slider", "(el) => { el.value = '0'; el.dispatchEvent(new Event('input')); }"
                )
            else:
                page.evaluate(f"window.hlapf.seek({k})")
            page.wait_for_function(
                f"() => window.hlapf.shown().drawn.step === {k} && "
                f"window.hlapf.shown().drawn.heavyStep === {k}"
            )
            s = shown(page)
            assert page.get_attribute("#step", "data-step") == str(k)
            assert value(page, "#targets-found") == curves[k]["targets_found"]
            assert float(value(page, "#coverage")) == pytest.approx(
                float(curves[k]["coverage"]), abs=1e-6
            )
            assert s["uav_cells"] == simulated.uav_cells[k].tolist()
            assert (s["uav_states"][failed] == "failed") == (k >= 12)
            assert s["drawn"]["alive"] == (3 if k < 12 else 2)
            with urllib.request.urlopen(f"{url}api/step/{k}", timeout=10) as r:
                layer = base64.b64decode(json.loads(r.read())["layer"])
            assert layer == recorder.views[k].layer  # the heat layer is the simulator's s_map
        page.evaluate("window.hlapf.seek(0)")
        page.click("#play")
        page.wait_for_function("() => window.hlapf.shown().step >= 5")
        page.click("#play")  # pause
        held = shown(page)["step"]
        page.wait_for_timeout(500)
        assert shown(page)["step"] == held < 30
        page.screenshot(path=str(tmp_path / "replay.png"), full_page=True)
        assert page.problems == []
        replay.proc.send_signal(signal.SIGINT)
        code, _ = replay.finish(timeout_s=20)
        assert code == 0 and "gcs replay: stopped" in replay.stderr
    finally:
        if replay.running:
            replay.finish(timeout_s=1)
