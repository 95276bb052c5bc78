"""Our own programs forked instead of executed: the same program, a process of its own."""

from __future__ import annotations

import asyncio
import json
import signal
import subprocess
import sys
import threading
from pathlib import Path

import pytest

from protocol.forking import (
    EntryPoint,
    _entry_point,
    can_fork,
    can_prefork,
    fork_program,
    script_entry,
)

pytestmark = [
    pytest.mark.integration,
    pytest.mark.timeout(60),
    pytest.mark.skipif(not sys.platform.startswith("linux"), reason="forks on Linux only"),
]


def test_a_forked_program_runs_its_console_script_with_its_arguments(tmp_path: Path) -> None:
    log = tmp_path / "out.log"

    async def scenario() -> tuple[int, int]:
        with log.open("wb") as out:
            ok = fork_program(
                "vehicles", ["run", "--help"], name="x", session=False, output_fd=out.fileno()
            )
            bad = fork_program(
                "vehicles", ["run", "--sysid", "0"], name="x", session=False, output_fd=out.fileno()
            )
        return await ok.wait(), await bad.wait()

    assert asyncio.run(scenario()) == (0, 2)  # --help, and a usage error's exit status
    text = log.read_text()
    assert "usage: vehicles run" in text and "--sysid" in text


FLY_ONE = """
import asyncio, json, os, socket, sys
from pathlib import Path
from protocol.forking import can_fork
from protocol.supervisor import Supervisor

log = Path(sys.argv[1])
with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as gcs:
    gcs.bind(("127.0.0.1", 0))
    gcs.settimeout(30)
    args = ["run", "--sysid", "7", "--gcs", f"udpout:127.0.0.1:{gcs.getsockname()[1]}"]
    forks = can_fork("vehicles")

    async def scenario():
        supervisor = Supervisor()
        child = await supervisor.start(
            [sys.executable, "-m", "vehicles", *args], name="vehicle", session=True,
            log_path=log, program=("vehicles", args),
        )
        data, _ = gcs.recvfrom(300)
        assert data[0] == 0xFD and data[5] == 7, data  # a MAVLink 2 packet of system id 7
        comm = Path(f"/proc/{child.pid}/comm").read_text().strip()
        sid = os.getsid(child.pid)
        await supervisor.stop()
        return {"forks": forks, "comm": comm, "sid": sid, "pid": child.pid,
                "code": child.returncode, "our_sid": os.getsid(0)}

    print(json.dumps(asyncio.run(scenario())))
"""


def test_the_supervisor_forks_a_vehicle_that_flies_in_its_own_session_and_stops(
    tmp_path: Path,
) -> None:
    # in a process of its own: this one may run other tests' threads, which rule a fork out
    out = subprocess.run(
        [sys.executable, "-c", FLY_ONE, str(tmp_path / "vehicle.log")],
        capture_output=True,
        text=True,
        timeout=50,
    )
    assert out.returncode == 0, out.stderr
    got = json.loads(out.stdout)
    assert got["forks"] and got["comm"] == "vehicles run"
    assert got["sid"] == got["pid"] != got["our_sid"]  # a session of its own, as if executed
    assert got["code"] in (0, -signal.SIGTERM)
    assert "vehicle 7 on udpout:127.0.0.1:" in (tmp_path / "vehicle.log").read_text()


def test_no_fork_or_prefork_while_another_thread_runs() -> None:
    release = threading.Event()
    thread = threading.Thread(target=release.wait)
    thread.start()
    try:
        assert not can_fork("vehicles")
        assert not can_prefork("vehicles")
    finally:
        release.set()
        thread.join()
    # nor of a program not installed (that they may, alone: the subprocess tests)
    assert not can_fork("no-such-program") and not can_prefork("no-such-program")


PRELOAD = """
import sys
from protocol.forking import preload
preload("no-such-program")  # nothing installed by that name: nothing to do
before = set(sys.modules)
preload("vehicles")
print(sorted(m for m in set(sys.modules) - before if m.startswith(("vehicles", "numpy.random"))))
"""


def test_preload_imports_what_a_forked_vehicle_runs_on() -> None:
    out = subprocess.run(
        [sys.executable, "-c", PRELOAD], capture_output=True, text=True, check=True, timeout=60
    ).stdout
    loaded = set(json.loads(out.replace("'", '"')))
    # the spawner, the CLI and the vehicle's runner: a forked child imports none of them again
    assert {"vehicles.entry", "vehicles.cli", "vehicles.spawn", "vehicles.mavlink.runner"} <= loaded
    assert "numpy.random" in loaded  # the truth a vehicle draws when it accepts a mission


FREEZE = """
import asyncio, gc, json, os
from protocol.forking import fork_program

shared = [object() for _ in range(1000)]  # tracked by the collector before the fork
tracked = len(gc.get_objects())
async def main():
    null = os.open(os.devnull, os.O_WRONLY)
    child = fork_program("vehicles", ["run", "--help"], name="x", session=False, output_fd=null)
    return await child.wait()
code = asyncio.run(main())
print(json.dumps({"code": code, "tracked": tracked, "frozen": gc.get_freeze_count(),
                  "shared_in_a_generation": any(o is shared for o in gc.get_objects())}))
"""


def test_what_parent_and_child_share_at_a_fork_is_frozen_for_the_collector() -> None:
    """`gc.freeze` before the fork: the objects tracked then are in the permanent generation,
    which no collection of either process walks (so none copies the pages they share)."""
    out = subprocess.run(
        [sys.executable, "-c", FREEZE], capture_output=True, text=True, check=True, timeout=60
    )
    got = json.loads(out.stdout)
    assert got["code"] == 0
    assert got["frozen"] >= got["tracked"]
    assert not got["shared_in_a_generation"]  # gc.get_objects() leaves the frozen out


def test_the_entry_point_is_read_from_the_script_an_installer_wrote(tmp_path: Path) -> None:
    pip = tmp_path / "pip-style"
    pip.write_text(
        "#!/venv/bin/python\nimport sys\nfrom vehicles.entry import run\n"
        "if __name__ == '__main__':\n    sys.argv[0] = sys.argv[0].removesuffix('.exe')\n"
        "    sys.exit(run())\n"
    )
    uv = tmp_path / "uv-style"
    uv.write_text(
        "#!/venv/bin/python3\n# -*- coding: utf-8 -*-\nimport sys\nfrom gcs.cli import entry\n"
        'if __name__ == "__main__":\n    if sys.argv[0].endswith("-script.pyw"):\n'
        "        sys.argv[0] = sys.argv[0][:-11]\n    sys.exit(entry())\n"
    )
    assert script_entry(pip) == EntryPoint("vehicles.entry", "run")
    assert script_entry(uv) == EntryPoint("gcs.cli", "entry")
    others = {
        "shell": '#!/bin/sh\nexec python -m vehicles "$@"\n',
        "two imports": "#!/p\nimport sys\nfrom a import b\nfrom c import d\nsys.exit(b())\n",
        "exits with another": "#!/p\nimport sys\nfrom a import b\nsys.exit(main())\n",
        "no shebang": "import sys\nfrom a import b\nsys.exit(b())\n",
    }
    for name, text in others.items():
        (tmp_path / name).write_text(text)
        assert script_entry(tmp_path / name) is None, name
    assert script_entry(tmp_path / "missing") is None
    (tmp_path / "binary").write_bytes(b"#!\xff\xfe\x00")
    assert script_entry(tmp_path / "binary") is None


def test_our_scripts_entry_points_are_those_of_the_installation() -> None:
    from importlib import metadata

    for script in ("gcs", "vehicles"):
        installed = next(iter(metadata.entry_points(group="console_scripts", name=script)))
        assert _entry_point(script) == EntryPoint(installed.module, installed.attr)


PREFORK = """
import asyncio, json, os, sys, time
from pathlib import Path
from protocol.forking import prefork

log = Path(sys.argv[1])
child = prefork("vehicles", name="vehicles spawn", session=True)
assert child is not None
ours = Path("/proc/self/comm").read_text().strip()
for _ in range(500):  # it names itself first thing (not yet, the instant it is forked)
    comm = Path(f"/proc/{child.pid}/comm").read_text().strip()
    if comm != ours:
        break
    time.sleep(0.01)
sid = os.getsid(child.pid)

async def main():
    with log.open("wb") as out:
        running = child.launch(["run", "--sysid", "0"], output_fd=out.fileno())
    return await running.wait()

code = asyncio.run(main())
child.abandon()  # launched: nothing to end
print(json.dumps({"pid": child.pid, "comm": comm, "sid": sid, "code": code,
                  "our_sid": os.getsid(0)}))
"""


def test_a_preforked_child_runs_the_program_once_launched(tmp_path: Path) -> None:
    log = tmp_path / "out.log"
    out = subprocess.run(
        [sys.executable, "-c", PREFORK, str(log)], capture_output=True, text=True, timeout=50
    )
    assert out.returncode == 0, out.stderr
    got = json.loads(out.stdout)
    assert got["comm"] == "vehicles spawn"  # named at the fork, before it runs anything
    assert got["sid"] == got["pid"] != got["our_sid"]
    assert got["code"] == 2  # the program's own usage error, in its own output
    assert "--sysid" in log.read_text() and "usage: vehicles run" in log.read_text()


ABANDON = """
import json, os, sys, time
from protocol.forking import prefork

abandoned = prefork("vehicles", name="x", session=True)
closed = prefork("vehicles", name="x", session=False)
abandoned.abandon()
gone = True
try:
    os.waitpid(abandoned.pid, os.WNOHANG)
    gone = False
except ChildProcessError:
    pass
closed._sock.close()  # as at our exit: the child sees the end of its socket
_, status = os.waitpid(closed.pid, 0)
print(json.dumps({"abandoned_collected": gone, "closed_code": os.waitstatus_to_exitcode(status)}))
"""


def test_a_preforked_child_never_launched_ends() -> None:
    out = subprocess.run(
        [sys.executable, "-c", ABANDON], capture_output=True, text=True, timeout=50
    )
    assert out.returncode == 0, out.stderr
    assert json.loads(out.stdout) == {"abandoned_collected": True, "closed_code": 0}


EXECUTED = """
import asyncio, os, sys
from pathlib import Path
from protocol import forking

fake = Path(sys.argv[1])
forking.script_beside = lambda script: fake  # a script beside us that is not a console script
child = forking.prefork("fake", name="fake", session=False)

async def main():
    return await child.launch(["one", "two"], output_fd=None).wait()

sys.exit(asyncio.run(main()))
"""


def test_a_preforked_child_of_a_script_with_no_entry_point_executes_it(tmp_path: Path) -> None:
    fake = tmp_path / "fake"
    fake.write_text('#!/bin/sh\necho "executed with $*"\nexit 3\n')
    fake.chmod(0o755)
    out = subprocess.run(
        [sys.executable, "-c", EXECUTED, str(fake)], capture_output=True, text=True, timeout=50
    )
    assert out.returncode == 3, out.stderr
    assert out.stdout == "executed with one two\n"


GONE = """
import asyncio, json, os, signal, sys, time
from pathlib import Path
from protocol.forking import prefork
from protocol.supervisor import Supervisor

log = Path(sys.argv[1])
child = prefork("vehicles", name="vehicles run", session=True)
os.kill(child.pid, signal.SIGKILL)  # as if its preload had crashed; not collected yet
time.sleep(0.2)

async def main():
    args = ["run", "--help"]
    started = await Supervisor().start(
        ["vehicles", *args], name="vehicle", log_path=log, program=("vehicles", args),
        preforked=child,
    )
    return started.pid, await started.wait()

pid, code = asyncio.run(main())
try:
    os.waitpid(child.pid, os.WNOHANG)
    collected = False
except ChildProcessError:
    collected = True
print(json.dumps({"fresh": pid != child.pid, "code": code, "collected": collected}))
"""


def test_a_preforked_child_gone_before_its_launch_is_collected_and_started_afresh(
    tmp_path: Path,
) -> None:
    log = tmp_path / "out.log"
    out = subprocess.run(
        [sys.executable, "-c", GONE, str(log)], capture_output=True, text=True, timeout=50
    )
    assert out.returncode == 0, out.stderr
    assert json.loads(out.stdout) == {"fresh": True, "code": 0, "collected": True}
    assert "usage: vehicles run" in log.read_text()
    assert "vehicle, forked ahead, is gone" in out.stderr
