"""The generated codec: built from our XML plus common.xml, cached, concurrency-safe."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from protocol import codec, encoding

REPO_ROOT = Path(__file__).resolve().parents[2]


def test_module_has_private_and_common_messages() -> None:
    m = codec.mavlink_module()
    assert m.WIRE_PROTOCOL_VERSION == "2.0"
    private = {
        "HLAPF_TARGET_DETECTION": 60100,
        "HLAPF_THREAT_DETECTION": 60101,
        "HLAPF_PLANNER_STATUS": 60102,
        "HLAPF_TICK": 60103,
        "HLAPF_MISSION_START": 60104,
        "HLAPF_TARGET_PRIOR": 60105,
        "HLAPF_SWARM_STATE": 60107,
        "HLAPF_SQUADRON_STATUS": 60108,
        "HLAPF_REJOIN": 60110,
    }
    assert set(private.values()) == encoding.PRIVATE_MESSAGE_IDS
    for name, msg_id in private.items():
        assert getattr(m, f"MAVLINK_MSG_ID_{name}") == msg_id
        cls = m.mavlink_map[msg_id]
        # broadcast style: routers forward messages without target fields
        assert "target_system" not in cls.fieldnames
        assert "target_component" not in cls.fieldnames
    for name in (
        "HEARTBEAT",
        "COMMAND_INT",
        "COMMAND_LONG",
        "COMMAND_ACK",
        "GLOBAL_POSITION_INT",
        "MISSION_COUNT",
        "MISSION_REQUEST_INT",
        "MISSION_ITEM_INT",
        "MISSION_ACK",
        "MISSION_REQUEST_LIST",
        "PARAM_VALUE",
        "PARAM_SET",
        "SET_POSITION_TARGET_GLOBAL_INT",
    ):
        assert hasattr(m, f"MAVLINK_MSG_ID_{name}"), name
    assert m.HLAPF_ASSIGNMENT_STATE_RELEASED_THREAT == 3
    assert m.HLAPF_PLANNER_HAPF_ACO == 2
    assert m.HLAPF_VEHICLE_FLAGS_ALIVE == 1


def test_pack_parse_round_trip_and_sequence() -> None:
    m = codec.mavlink_module()
    tx = codec.make_mavlink(255, 190)
    rx = codec.make_mavlink(1, 1)
    first = codec.pack(tx, m.MAVLink_heartbeat_message(6, 8, 0, 0, 4, 3))
    second = codec.pack(
        tx, m.MAVLink_hlapf_tick_message(step=7, mission_id=9, states=0, detections=0, threats=0)
    )
    assert first[0] == 0xFD  # MAVLink 2 magic
    msgs = rx.parse_buffer(first + second)
    assert [msg.get_type() for msg in msgs] == ["HEARTBEAT", "HLAPF_TICK"]
    assert [msg.get_seq() for msg in msgs] == [0, 1]
    assert msgs[1].get_srcSystem() == 255 and msgs[1].get_srcComponent() == 190
    assert (msgs[1].step, msgs[1].mission_id) == (7, 9)


def test_robust_codec_turns_garbage_into_bad_data() -> None:
    m = codec.mavlink_module()
    good = codec.pack(codec.make_mavlink(3, 1), m.MAVLink_hlapf_tick_message(1, 2, 0, 0, 0))
    corrupted = bytearray(good)
    corrupted[12] ^= 0xFF
    msgs = codec.make_mavlink(1, 1).parse_buffer(b"\x00junk" + bytes(corrupted) + good)
    types = [msg.get_type() for msg in msgs]
    assert types[-1] == "HLAPF_TICK"
    assert types[:-1] and all(t == "BAD_DATA" for t in types[:-1])


def test_a_reset_parser_parses_as_a_fresh_one() -> None:
    """After a packet cut short (or garbage), the next datagram parses alone, as with a new
    parser (`MavlinkLink` keeps one parser and resets it before each datagram)."""
    m = codec.mavlink_module()
    tx = codec.make_mavlink(3, 1)
    tick = codec.pack(tx, m.MAVLink_hlapf_tick_message(1, 2, 0, 0, 0))
    beat = codec.pack(tx, m.MAVLink_heartbeat_message(6, 8, 0, 0, 4, 3))
    parser = codec.make_mavlink(0, 0)
    for first in (tick[:-3], tick[:5], b"\x00junk\xfd", tick + beat[:9]):
        parser.parse_buffer(first)
        assert parser.buf_len() > 0  # a packet begun, waiting for the rest
        again = codec.reset_parser(parser).parse_buffer(beat + tick) or []
        fresh = codec.make_mavlink(0, 0).parse_buffer(beat + tick) or []
        assert [x.get_msgbuf() for x in again] == [x.get_msgbuf() for x in fresh]
        assert [x.get_type() for x in again] == ["HEARTBEAT", "HLAPF_TICK"]
        assert parser.buf_len() == 0


@pytest.mark.parametrize(("system", "component"), [(-1, 0), (256, 0), (1, 300)])
def test_make_mavlink_refuses_bad_ids(system: int, component: int) -> None:
    with pytest.raises(ValueError, match="src_"):
        codec.make_mavlink(system, component)


def test_cache_dir_honours_env(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    monkeypatch.setenv(codec.CACHE_ENV_VAR, str(tmp_path / "override"))
    assert codec.codec_cache_dir() == tmp_path / "override"
    monkeypatch.delenv(codec.CACHE_ENV_VAR)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert codec.codec_cache_dir() == tmp_path / "xdg" / "hlapf-gcs" / "mavlink"


def test_key_covers_every_xml_file() -> None:
    names = [p.name for p in codec.dialect_xml_files()]
    assert names[0] == "hlapf.xml"
    assert {"common.xml", "standard.xml", "minimal.xml"} <= set(names)
    key = codec.codec_key()
    assert len(key) == 20 and key == codec.codec_key()
    assert codec.codec_path().name == f"hlapf_mavlink_{key}.py"


def test_build_is_cached(tmp_path: Path) -> None:
    path = codec.build_codec(tmp_path)
    assert path.parent == tmp_path and path.is_file()
    mtime = path.stat().st_mtime_ns
    assert codec.build_codec(tmp_path) == path
    assert path.stat().st_mtime_ns == mtime
    assert not list(tmp_path.glob(".build-*"))
    assert codec.bytecode_path(path).is_file()


def test_the_bytecode_is_written_whatever_pythondontwritebytecode_says(tmp_path: Path) -> None:
    """A process loads the compiled codec (0.03 s) rather than compiling 1.8 MB (0.3 s)."""
    path = codec.build_codec(tmp_path)
    compiled = codec.bytecode_path(path)
    compiled.unlink()  # a cache written before the bytecode was
    script = (
        "from protocol import codec; import sys; m = codec.mavlink_module(); "
        "print(type(m.__loader__).__name__)"
    )
    env = {
        "HLAPF_MAVLINK_CACHE_DIR": str(tmp_path),
        "PYTHONPATH": str(REPO_ROOT),
        "PYTHONDONTWRITEBYTECODE": "1",
    }
    done = subprocess.run(
        [sys.executable, "-c", script], env=env, cwd=REPO_ROOT, capture_output=True, text=True
    )
    assert done.returncode == 0, done.stderr
    assert compiled.is_file()
    assert done.stdout.strip() == "SourcelessFileLoader"


def test_concurrent_builds_agree(tmp_path: Path) -> None:
    """Several processes building into one empty cache all succeed with one file."""
    script = "from protocol import codec; import sys; print(codec.build_codec())"
    env = {"HLAPF_MAVLINK_CACHE_DIR": str(tmp_path), "PYTHONPATH": str(REPO_ROOT)}
    procs = [
        subprocess.Popen(
            [sys.executable, "-c", script],
            env=env,
            cwd=REPO_ROOT,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        for _ in range(3)
    ]
    outputs = [proc.communicate(timeout=60) for proc in procs]
    assert all(proc.returncode == 0 for proc in procs), outputs
    paths = {out.strip() for out, _ in outputs}
    assert len(paths) == 1
    assert len(list(tmp_path.glob("hlapf_mavlink_*.py"))) == 1
    assert not list(tmp_path.glob(".build-*"))
    source = Path(paths.pop()).read_text(encoding="utf-8")
    assert "MAVLINK_MSG_ID_HLAPF_SWARM_STATE = 60107" in source


def test_python_enums_match_the_dialect() -> None:
    from protocol.heading import HeadingSector
    from protocol.states import AssignmentState, Planner

    m = codec.mavlink_module()
    for enum_type, prefix in (
        (AssignmentState, "HLAPF_ASSIGNMENT_STATE_"),
        (Planner, "HLAPF_PLANNER_"),
        (HeadingSector, "HLAPF_HEADING_SECTOR_"),
    ):
        for member in enum_type:
            assert getattr(m, prefix + member.name) == member.value, member
        assert getattr(m, prefix + "ENUM_END") == max(enum_type) + 1


def test_wire_format_is_pinned() -> None:
    """CRC_EXTRA and payload size change with any field edit: peers must then be rebuilt.

    If this fails on purpose, update the numbers here and in docs/protocol.md.
    """
    m = codec.mavlink_module()
    pinned = {
        60100: (13, 19),
        60101: (54, 35),
        60102: (242, 29),
        60103: (241, 14),
        60104: (49, 53),
        60105: (117, 48),
        60107: (231, 227),
        60108: (211, 249),
        60110: (231, 18),
    }
    actual = {
        msg_id: (m.mavlink_map[msg_id].crc_extra, m.mavlink_map[msg_id].unpacker.size)
        for msg_id in pinned
    }
    assert actual == pinned


def test_unwritable_cache_falls_back_to_tmp(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    blocker = tmp_path / "not-a-dir"
    blocker.write_text("a file where the cache directory should be")
    monkeypatch.setenv(codec.CACHE_ENV_VAR, str(blocker / "cache"))
    monkeypatch.setattr(codec.tempfile, "gettempdir", lambda: str(tmp_path / "tmp"))
    path = codec.ensure_codec()
    assert path.parent == tmp_path / "tmp" / f"hlapf-gcs-{os.getuid()}" / "mavlink"
    assert "MAVLINK_MSG_ID_HLAPF_TICK = 60103" in path.read_text(encoding="utf-8")
