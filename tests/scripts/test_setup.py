"""`scripts/setup`: one line per stage, a bounded wait for the apt lock, failures shown.

The real script runs in a scratch copy of the repository with fake `apt-get`,
`python3` (its venv's `pip`) and `systemctl` first on a PATH that has nothing
else but the shell tools it uses, so every branch runs in a second: apt busy
for a while, apt busy for good, apt failing otherwise, pip failing.
"""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
TOOLS = ("bash", "cat", "dirname", "grep", "mkdir", "mktemp", "rm", "sleep", "tail", "chmod")
LOCKED = (
    "E: Could not get lock /var/lib/dpkg/lock-frontend. It is held by process 4242 (apt-get)\n"
    "E: Unable to acquire the dpkg frontend lock (/var/lib/dpkg/lock-frontend), is another "
    "process using it?"
)
FAKE_APT = f"""#!/bin/bash
n=$(cat "$FAKE/apt.count" 2>/dev/null || echo 0); echo $((n + 1)) >"$FAKE/apt.count"
echo "$*" >>"$FAKE/apt.calls"
if [ "$n" -lt "${{FAKE_APT_LOCKED:-0}}" ]; then echo '{LOCKED}' >&2; exit 100; fi
if [ -n "${{FAKE_APT_ERROR:-}}" ]; then echo "$FAKE_APT_ERROR" >&2; exit 100; fi
echo "Reading package lists... Done"; echo "Setting up $* ..."
"""
FAKE_PYTHON3 = """#!/bin/bash
# python3 -m venv .venv: a venv whose python is a fake pip
mkdir -p .venv/bin
cat >.venv/bin/python <<'PY'
#!/bin/bash
echo "$*" >>"$FAKE/pip.calls"
echo "Collecting numpy"; echo "WARNING: Location 'file:///opt/x' is ignored" >&2
if [ -n "${FAKE_PIP_ERROR:-}" ]; then echo "ERROR: $FAKE_PIP_ERROR" >&2; exit 1; fi
echo "Successfully installed everything"
PY
chmod +x .venv/bin/python
"""


def fake_machine(tmp_path: Path) -> tuple[Path, dict[str, str]]:
    """A repository copy with only scripts/setup, and the environment to run it in."""
    repo = tmp_path / "repo"
    (repo / "scripts").mkdir(parents=True)
    shutil.copy(REPO / "scripts" / "setup", repo / "scripts" / "setup")
    fake = tmp_path / "fake"
    bin_ = fake / "bin"
    bin_.mkdir(parents=True)
    for tool in TOOLS:
        real = shutil.which(tool)
        assert real is not None, tool
        (bin_ / tool).symlink_to(real)
    for name, text in {
        "apt-get": FAKE_APT,
        "python3": FAKE_PYTHON3,
        "systemctl": "#!/bin/bash\nexit 0\n",
        "id": "#!/bin/bash\necho 0\n",  # as root, like CI
    }.items():
        (bin_ / name).write_text(text)
        (bin_ / name).chmod(0o755)
    env = {
        "PATH": str(bin_),
        "FAKE": str(fake),
        "TMPDIR": str(tmp_path),
        "SETUP_APT_WAIT_S": "0",
        "HOME": str(tmp_path),
    }
    return repo, env


def run_setup(repo: Path, env: dict[str, str], **extra: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [shutil.which("bash") or "bash", str(repo / "scripts" / "setup")],
        env={**env, **extra},
        capture_output=True,
        text=True,
        timeout=60,
        check=False,
    )


def calls(env: dict[str, str], tool: str) -> list[str]:
    path = Path(env["FAKE"]) / f"{tool}.calls"
    return path.read_text().splitlines() if path.exists() else []


def test_one_line_per_stage_and_a_wait_while_apt_is_busy(tmp_path: Path) -> None:
    repo, env = fake_machine(tmp_path)
    r = run_setup(repo, env, FAKE_APT_LOCKED="2")
    assert r.returncode == 0, r.stdout + r.stderr
    assert r.stdout.splitlines()[:-1] == [
        "setup: Debian packages: mosquitto mosquitto-clients chromium (apt-get)",
        "setup: virtualenv .venv",
        "setup: the project and its test tools into .venv (pip; a minute or two)",
        "setup: MAVProxy into .venv (for the interoperability tests)",
    ]
    assert r.stdout.splitlines()[-1].startswith("setup: done in ")
    assert r.stderr.splitlines() == [
        f"setup: apt is busy (another apt or dpkg holds its lock); retrying in 0 s ({k}/30)"
        for k in (1, 2)
    ]  # and none of apt's or pip's own output
    assert [c.split()[2] for c in calls(env, "apt")] == ["update"] * 3 + ["install"]
    assert calls(env, "pip")[-1] == "-m pip install --no-deps MAVProxy"
    assert not list(tmp_path.glob("hlapf-setup.*.log"))  # the log goes once all is well


def test_apt_busy_for_good_gives_up_after_the_bound(tmp_path: Path) -> None:
    repo, env = fake_machine(tmp_path)
    r = run_setup(repo, env, FAKE_APT_LOCKED="99", SETUP_APT_ATTEMPTS="3")
    assert r.returncode == 1
    assert r.stdout == "setup: Debian packages: mosquitto mosquitto-clients chromium (apt-get)\n"
    err = r.stderr.splitlines()
    assert err[:3] == [
        "setup: apt is busy (another apt or dpkg holds its lock); retrying in 0 s (1/3)",
        "setup: apt is busy (another apt or dpkg holds its lock); retrying in 0 s (2/3)",
        "setup: gave up: the apt lock was still held after 3 attempts",
    ]
    assert err[3].startswith("setup: failed: Debian packages: mosquitto mosquitto-clients chromium")
    assert "It is held by process 4242" in r.stderr  # the end of the log says why
    assert len(calls(env, "apt")) == 3 and not calls(env, "pip")


def test_another_apt_failure_is_not_retried(tmp_path: Path) -> None:
    repo, env = fake_machine(tmp_path)
    r = run_setup(repo, env, FAKE_APT_ERROR="E: Unable to locate package mosquitto")
    assert r.returncode == 100
    assert "busy" not in r.stderr and "E: Unable to locate package mosquitto" in r.stderr
    assert len(calls(env, "apt")) == 1


def test_a_pip_failure_shows_the_end_of_the_log(tmp_path: Path) -> None:
    repo, env = fake_machine(tmp_path)
    r = run_setup(repo, env, FAKE_PIP_ERROR="No matching distribution found for shapely")
    assert r.returncode == 1
    assert r.stdout.splitlines()[-1] == (
        "setup: the project and its test tools into .venv (pip; a minute or two)"
    )
    err = r.stderr.splitlines()
    assert err[0].startswith("setup: failed: the project and its test tools into .venv")
    assert err[0].endswith(".log:")
    assert "ERROR: No matching distribution found for shapely" in err
    log = Path(err[0].split(" the end of ")[1].rstrip(":"))
    assert log.is_file()  # kept for a look


def test_without_root_it_asks_for_the_packages(tmp_path: Path) -> None:
    repo, env = fake_machine(tmp_path)
    (Path(env["FAKE"]) / "bin" / "id").write_text("#!/bin/bash\necho 1000\n")
    r = run_setup(repo, env)
    assert r.returncode == 0
    assert "please install mosquitto mosquitto-clients chromium" in r.stderr
    assert not calls(env, "apt")
