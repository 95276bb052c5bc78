"""`gcs simulate --mqtt`: usage errors, the live mission a subscriber sees, the last will."""

from __future__ import annotations

import asyncio
import json
import signal
import subprocess
import sys
from typing import Any

import pytest

from gcs.cli.main import main


def gcs_args(*args: str) -> list[str]:
    return [sys.executable, "-m", "gcs", *args]


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--mqtt", "tcp://h"], "--mqtt 'tcp://h': expected mqtt://"),
        (["--mqtt", "mqtt://h:70000"], "the port must be a number"),
        (["--mqtt-prefix", "x"], "--mqtt-prefix: needs --mqtt URL"),
        (["--mqtt-step-s", "1"], "--mqtt-step-s: needs --mqtt URL"),
        (["--mqtt", "mqtt://h", "--mqtt-step-s", "-1"], "--mqtt-step-s: must be >= 0"),
        (["--mqtt", "mqtt://h", "--mqtt-cert", "c.pem"], "--mqtt-cert: needs an mqtts://"),
        (["--mqtt-control"], "--mqtt-control: needs --mqtt URL"),
        (["--mqtt", "mqtt://h", "--mqtt-control"], "--mqtt-control: needs broker credentials"),
    ],
)
def test_cli_usage_errors_exit_2(
    args: list[str], message: str, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["simulate", "--steps", "5", *args]) == 2
    err = capsys.readouterr().err
    assert message in err and err.startswith("gcs: error: ")


@pytest.mark.mqtt
@pytest.mark.integration
def test_a_subscriber_sees_every_step_detection_and_assignment(
    broker: Any, recorder: Any, arun: Any
) -> None:
    # the cloud server active from step 0, so that a short mission has assignments
    args = ["simulate", "--steps", "40", "--set", "cs.use_activation=false", "--fail", "2@10"]
    args += ["--seed", "0", "--json"]
    plain = subprocess.run(gcs_args(*args), capture_output=True, text=True, timeout=60, check=True)

    async def body() -> tuple[bytes, bytes, Any]:
        async with recorder(broker.port, "t/live/#") as rec:
            proc = await asyncio.create_subprocess_exec(
                *gcs_args(
                    *args, "--mqtt", broker.url, "--mqtt-prefix", "t/live", "--mqtt-step-s", "0"
                ),
                stdout=asyncio.subprocess.PIPE,
                stderr=asyncio.subprocess.PIPE,
            )
            out, err = await asyncio.wait_for(proc.communicate(), 60)
            await rec.wait_for(lambda m: m.topic == "t/live/status" and b"finished" in m.payload)
            return out, err, rec

    out, err, rec = arun(body(), 90)
    assert out.decode() == plain.stdout, "the summary must not depend on --mqtt"
    summary = json.loads(plain.stdout)
    assert "0 dropped, 0 undelivered" in err.decode()

    metrics = rec.on("t/live/metrics")
    assert [m["step"] for m in metrics] == list(range(41))
    assert [m["targets_found_count"] for m in metrics] == summary["curves"]["targets_found"]
    assert [m["coverage_fraction"] for m in metrics] == summary["curves"]["coverage"]
    assert [m["alive_count"] for m in metrics] == summary["curves"]["alive"]
    assert all(m["schema"] == 1 and m["steps_total"] == 40 for m in metrics)

    found = {int(t): k for t, k in summary["found_at_step"].items() if k is not None}
    detections = rec.on("t/live/detections")
    assert {d["target_id"]: d["step"] for d in detections} == found and len(detections) == len(
        found
    )

    assignments = rec.on("t/live/assignments")
    assert summary["assignments"], "the run must make assignments for this test to mean anything"
    assert [
        {
            "step": a["step"],
            "uav": a["uav"],
            "subarea": a["subarea"],
            "centre_cell": [a["centre_cell_x"], a["centre_cell_y"]],
        }
        for a in assignments
    ] == summary["assignments"]

    for sysid in range(1, 11):
        states = rec.on(f"t/live/vehicles/{sysid}/state")
        assert [s["step"] for s in states] == list(range(41))
    failed = {f["uav"] + 1 for f in summary["failures"]}
    links = {
        int(m.topic.split("/")[3]): m.json()["status"]
        for m in rec.messages
        if m.topic.endswith("/link")
    }
    assert links == {s: "failed" if s in failed else "up" for s in range(1, 11)}
    (published_summary,) = rec.on("t/live/summary")
    assert published_summary["summary"] == summary


@pytest.mark.mqtt
@pytest.mark.integration
def test_the_last_will_marks_a_killed_ground_station_offline(
    broker: Any, recorder: Any, arun: Any
) -> None:
    async def body() -> Any:
        async with recorder(broker.port, "t/will/status") as rec:
            proc = await asyncio.create_subprocess_exec(
                sys.executable,
                "-m",
                "gcs",
                "simulate",
                "--steps",
                "300",
                "--mqtt",
                broker.url,
                "--mqtt-prefix",
                "t/will",
                "--mqtt-step-s",
                "0.05",
                stdout=asyncio.subprocess.DEVNULL,
                stderr=asyncio.subprocess.DEVNULL,
            )
            try:
                await rec.wait_for(lambda m: b'"running"' in m.payload, timeout_s=20)
            finally:
                proc.send_signal(signal.SIGKILL)
                await proc.wait()
            offline = await rec.wait_for(lambda m: b'"offline"' in m.payload, timeout_s=10)
        async with recorder(broker.port, "t/will/status") as late:
            retained = await late.wait_for(lambda m: True, timeout_s=5)
        return offline, retained

    offline, retained = arun(body(), 40)
    assert offline.json()["reason"] == "connection to the ground station lost (last will)"
    assert retained.retain and retained.json()["status"] == "offline"
