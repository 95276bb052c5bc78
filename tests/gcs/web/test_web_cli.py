"""`--web` on the command line: one line and exit 2 for every mistake, before anything runs;
`gcs simulate --web` prints what it prints without, then serves the page until Ctrl-C."""

from __future__ import annotations

import json
import signal
import socket
import subprocess
import sys
import urllib.request
from collections.abc import Iterator
from pathlib import Path

import pytest

from gcs.cli.main import main

BIN = Path(sys.executable).parent


def gcs() -> list[str]:
    return [str(BIN / "gcs")] if (BIN / "gcs").exists() else [sys.executable, "-m", "gcs"]


@pytest.fixture
def taken_port() -> Iterator[int]:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen(1)
        yield int(s.getsockname()[1])


@pytest.mark.parametrize(
    ("argv", "said"),
    [
        (["simulate", "--web", "nonsense"], "--web 'nonsense': expected HOST:PORT"),
        (["simulate", "--web", "127.0.0.1:99999"], "not in 0..65535"),
        (["serve", "--web-control"], "--web-control: needs --web HOST:PORT"),
        (["serve", "--web-linger", "5"], "--web-linger: needs --web HOST:PORT"),
        (["serve", "--web", "127.0.0.1:0", "--web-linger", "-1"], "--web-linger must be >= 0"),
        (["replay", "/no/such/run", "--web", "127.0.0.1:0"], "/no/such/run: no such run folder"),
    ],
)
def test_a_bad_option_is_one_line_and_exit_2(
    argv: list[str], said: str, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and said in err and err.startswith("gcs: error: ")


def test_a_taken_port_is_said_before_the_run(
    taken_port: int, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    web = f"127.0.0.1:{taken_port}"
    assert main(["simulate", "--steps", "5", "--web", web]) == 2
    out = capsys.readouterr()
    assert out.out == ""  # nothing was simulated
    why = "the port is in use (another gcs serve --web, or another web server?)"
    assert out.err == f"gcs: error: --web {web}: {why}\n"
    folder = tmp_path / "run"
    assert main(["serve", "--spawn", "1", "--uavs", "1", "--out", str(folder), "--web", web]) == 2
    assert "the port is in use" in capsys.readouterr().err
    assert not folder.exists()


def test_replay_needs_web(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exit_:
        main(["replay", "somewhere"])
    assert exit_.value.code == 2
    assert "--web" in capsys.readouterr().err


def test_the_command_line_imports_no_web_server_until_it_serves() -> None:
    code = "import sys, gcs.cli.main; print('aiohttp' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


@pytest.mark.integration
@pytest.mark.timeout(120)
def test_simulate_web_prints_the_same_and_serves_until_ctrl_c() -> None:
    args = ["simulate", "--uavs", "3", "--steps", "20", "--seed", "6", "--json"]
    plain = subprocess.run([*gcs(), *args], capture_output=True, text=True, timeout=60, check=True)
    proc = subprocess.Popen(
        [*gcs(), *args, "--web", "127.0.0.1:0"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        assert proc.stdout is not None and proc.stderr is not None
        assert proc.stdout.readline() == plain.stdout  # the summary first, unchanged
        line = ""
        while "web page on" not in line:
            line = proc.stderr.readline()
            assert line, "gcs simulate --web exited without serving"
        url = line.split("web page on ")[1].split()[0]
        with urllib.request.urlopen(url, timeout=10) as r:
            assert "HL-APF live map" in r.read().decode()
        with urllib.request.urlopen(url + "api/step/20", timeout=10) as r:
            assert json.loads(r.read())["step"] == 20
        proc.send_signal(signal.SIGINT)
        assert proc.wait(timeout=20) == 0
        assert proc.stderr.read().strip() == "gcs simulate: stopped"
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
