#!/usr/bin/env python3
"""Run one MAVLink sequence against an autopilot and print a table of its answers.

    scripts/conformance.py ENDPOINT [--sysid N] [--json] [--timeout S]

ENDPOINT is a pymavlink connection string: ``udpin:127.0.0.1:14561`` (the
autopilot sends to us: SITL's ``--serial1 udpclient:...``, ``vehicles run
--gcs udpout:...``), ``udpout:HOST:PORT`` or ``tcp:HOST:PORT`` (SITL's
SERIAL0). The sequence is what a ground station, MAVProxy, MAVSDK or
DroneKit user meets first: the HEARTBEAT and AUTOPILOT_VERSION, a few
parameters, SYS_STATUS's sensor bits, TIMESYNC, message intervals, every
Plane mode number, NAV_TAKEOFF, DO_CHANGE_SPEED, DO_REPOSITION inside, far
outside and below home, a mission upload of float MISSION_ITEMs, a download
asked for with MISSION_REQUEST, and a MAVFTP request. Each row is one
question and the answer as text; the autopilot is left disarmed in MANUAL.

Run it against a freshly started vehicle on the ground, disarmed. The
answers of ArduPlane SITL are recorded in tests/data/arduplane-conformance.json
(`--json`); tests/vehicles/test_conformance.py runs the same sequence against
our simulated vehicle and compares (docs/vehicles.md lists the differences).
Exit codes: 0 done, 1 no HEARTBEAT, 2 usage.
"""

from __future__ import annotations

import argparse
import json
import struct
import sys
import time
from collections.abc import Callable
from typing import Any

from pymavlink import mavutil

GCS_SYSID, GCS_COMPID = 255, 190
PARAMS = (
    "MAV_SYSID",
    "SYSID_THISMAV",
    "MAV_GCS_SYSID",
    "SYSID_MYGCS",
    "ARMING_CHECK",
    "TKOFF_ALT",
    "AIRSPEED_CRUISE",
    "AIRSPEED_MIN",
    "AIRSPEED_MAX",
    "FENCE_ENABLE",
    "WP_LOITER_RAD",
)
SENSOR_BITS = ("SENSOR_GPS", "AHRS", "GEOFENCE", "PREARM_CHECK")
CAPABILITIES = (
    "MISSION_INT",
    "COMMAND_INT",
    "PARAM_FLOAT",
    "SET_POSITION_TARGET_GLOBAL_INT",
    "FLIGHT_TERMINATION",
    "MAVLINK2",
    "FTP",
)
PLANE_MODES = range(0, 28)
FTP_LIST_DIRECTORY = 3
FTP_ACK, FTP_NAK = 128, 129
FTP_ERRORS = {
    1: "Fail",
    2: "FailErrno",
    3: "InvalidDataSize",
    4: "InvalidSession",
    5: "NoSessionsAvailable",
    6: "EOF",
    7: "UnknownCommand",
    8: "FileExists",
    9: "FileProtected",
    10: "FileNotFound",
}
FAR_KM = 30.0
"""DO_REPOSITION this far west of the vehicle: outside a scenario whose south-west corner is
home (the paper's, at SITL's CMAC)."""


class Probe:
    """One connection to the autopilot under test, and the answers collected."""

    def __init__(self, endpoint: str, sysid: int | None, timeout_s: float) -> None:
        self.conn = mavutil.mavlink_connection(
            endpoint,
            dialect="ardupilotmega",
            source_system=GCS_SYSID,
            source_component=GCS_COMPID,
            autoreconnect=True,
        )
        self.timeout_s = timeout_s
        self.sysid = sysid
        self.compid = 1
        self.rows: list[tuple[str, str]] = []
        self.home: tuple[int, int] | None = None

    # --- plumbing -----------------------------------------------------------------

    def add(self, question: str, answer: str) -> None:
        self.rows.append((question, answer))

    def wait(
        self, kinds: tuple[str, ...], accept: Callable[[Any], bool], timeout_s: float | None = None
    ) -> Any:
        """The first message of ``kinds`` from the autopilot that ``accept`` takes, or None."""
        end = time.monotonic() + (self.timeout_s if timeout_s is None else timeout_s)
        while (left := end - time.monotonic()) > 0:
            msg = self.conn.recv_match(type=list(kinds), blocking=True, timeout=min(left, 0.5))
            if msg is None:
                continue
            if msg.get_srcSystem() != self.sysid or msg.get_srcComponent() != self.compid:
                continue
            if accept(msg):
                return msg
        return None

    def command(self, command: int, *params: float, frame: int | None = None) -> str:
        """COMMAND_LONG (or COMMAND_INT with a frame): the result's name, or 'no answer'."""
        mav = self.conn.mav
        p = [*params, *([0.0] * 7)][:7]
        for _ in range(3):
            if frame is None:
                mav.command_long_send(self.sysid, self.compid, command, 0, *p)
            else:
                x, y = int(p[4]), int(p[5])
                mav.command_int_send(
                    self.sysid, self.compid, frame, command, 0, 0, *p[:4], x, y, p[6]
                )
            ack = self.wait(("COMMAND_ACK",), lambda m: m.command == command, 1.0)
            if ack is not None:
                return result_name(ack.result)
        return "no answer"

    # --- the sequence -----------------------------------------------------------------

    def run(self) -> bool:
        beat = self.connect()
        if beat is None:
            return False
        self.add("HEARTBEAT type, autopilot", f"{beat.type}, {beat.autopilot}")
        self.stream_position()
        self.version()
        self.params()
        self.sys_status()
        self.timesync()
        self.message_interval()
        self.takeoff_command()
        self.modes()
        self.change_speed()
        self.reposition()
        self.mission_upload_float()
        self.mission_download_float()
        self.ftp()
        self.command(mavutil.mavlink.MAV_CMD_DO_SET_MODE, 1, 0)  # back to MANUAL
        return True

    def connect(self) -> Any:
        end = time.monotonic() + self.timeout_s * 10
        while time.monotonic() < end:
            self.conn.mav.heartbeat_send(6, 8, 0, 0, 4)  # GCS, invalid autopilot
            msg = self.conn.recv_match(type="HEARTBEAT", blocking=True, timeout=1.0)
            if msg is None or msg.autopilot == mavutil.mavlink.MAV_AUTOPILOT_INVALID:
                continue
            if self.sysid is None or msg.get_srcSystem() == self.sysid:
                self.sysid, self.compid = msg.get_srcSystem(), msg.get_srcComponent()
                return msg
        return None

    def stream_position(self) -> None:
        self.command(mavutil.mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, 33, 200_000)
        pos = self.wait(("GLOBAL_POSITION_INT",), lambda m: abs(m.lat) > 1000, 30.0)
        if pos is not None:
            self.home = (int(pos.lat), int(pos.lon))

    def version(self) -> None:
        answer = self.command(mavutil.mavlink.MAV_CMD_REQUEST_MESSAGE, 148)
        self.add("REQUEST_MESSAGE AUTOPILOT_VERSION", answer)
        msg = self.wait(("AUTOPILOT_VERSION",), lambda m: True, 2.0)
        for name in CAPABILITIES:
            bit = getattr(mavutil.mavlink, f"MAV_PROTOCOL_CAPABILITY_{name}")
            has = "-" if msg is None else ("yes" if msg.capabilities & bit else "no")
            self.add(f"AUTOPILOT_VERSION capability {name}", has)

    def params(self) -> None:
        for name in PARAMS:
            answer = "absent"
            for _ in range(2):
                self.conn.mav.param_request_read_send(
                    self.sysid, self.compid, name.encode("ascii"), -1
                )
                got = self.wait(("PARAM_VALUE",), lambda m, n=name: _param_id(m) == n, 1.0)
                if got is not None:
                    answer = "present"
                    break
            self.add(f"PARAM {name}", answer)

    def sys_status(self) -> None:
        self.command(mavutil.mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, 1, 200_000)
        msg = self.wait(("SYS_STATUS",), lambda m: True, 3.0)
        for name in SENSOR_BITS:
            bit = getattr(mavutil.mavlink, f"MAV_SYS_STATUS_{name}")
            has = (
                "-"
                if msg is None
                else ("yes" if msg.onboard_control_sensors_present & bit else "no")
            )
            self.add(f"SYS_STATUS present {name}", has)

    def timesync(self) -> None:
        ts1 = 1_234_567_890_123
        msg = None
        for _ in range(3):
            self.conn.mav.timesync_send(0, ts1)
            msg = self.wait(("TIMESYNC",), lambda m: m.ts1 == ts1 and m.tc1 != 0, 1.0)
            if msg is not None:
                break
        self.add("TIMESYNC request", "answered" if msg is not None else "no answer")

    def message_interval(self) -> None:
        answer = self.command(mavutil.mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, 24, 500_000)
        self.add("SET_MESSAGE_INTERVAL GPS_RAW_INT", answer)
        answer = self.command(mavutil.mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, 9999, 500_000)
        self.add("SET_MESSAGE_INTERVAL unknown message 9999", answer)

    def takeoff_command(self) -> None:
        answer = self.command(mavutil.mavlink.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 100)
        self.add("NAV_TAKEOFF (COMMAND_LONG, disarmed)", answer)

    def modes(self) -> None:
        for number in PLANE_MODES:
            answer = self.command(mavutil.mavlink.MAV_CMD_DO_SET_MODE, 1, number)
            self.add(f"DO_SET_MODE {number}", answer)
            self.command(mavutil.mavlink.MAV_CMD_DO_SET_MODE, 1, 0)

    def change_speed(self) -> None:
        cmd = mavutil.mavlink.MAV_CMD_DO_CHANGE_SPEED
        self.add("DO_CHANGE_SPEED airspeed 20 m/s in MANUAL", self.command(cmd, 0, 20, -1))
        self.command(mavutil.mavlink.MAV_CMD_DO_SET_MODE, 1, 15)
        self.add("DO_CHANGE_SPEED airspeed 20 m/s in GUIDED", self.command(cmd, 0, 20, -1))
        self.add("DO_CHANGE_SPEED airspeed 200 m/s in GUIDED", self.command(cmd, 0, 200, -1))
        self.command(mavutil.mavlink.MAV_CMD_DO_SET_MODE, 1, 0)

    def reposition(self) -> None:
        if self.home is None:
            for what in ("near home", f"{FAR_KM:g} km west", "100 m below home"):
                self.add(f"DO_REPOSITION {what}", "-")
            return
        lat, lon = self.home
        frame = mavutil.mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT
        cmd = mavutil.mavlink.MAV_CMD_DO_REPOSITION
        change_mode = mavutil.mavlink.MAV_DO_REPOSITION_FLAGS_CHANGE_MODE
        far_e7 = round(FAR_KM / 111.32 / max(0.2, _cos_deg(lat / 1e7)) * 1e7)
        for what, x, y, alt in (
            ("near home", lat + 5000, lon + 5000, 100.0),
            (f"{FAR_KM:g} km west", lat, lon - far_e7, 100.0),
            ("100 m below home", lat + 5000, lon, -100.0),
        ):
            answer = self.command(cmd, -1, change_mode, 0, 0, x, y, alt, frame=frame)
            self.add(f"DO_REPOSITION {what}", answer)
        self.command(mavutil.mavlink.MAV_CMD_DO_SET_MODE, 1, 0)

    def mission_upload_float(self) -> None:
        """MISSION_COUNT 3, each item answered as a float MISSION_ITEM (DroneKit's way)."""
        if self.home is None:
            self.add("mission upload, float MISSION_ITEM", "-")
            return
        mav = self.conn.mav
        lat, lon = self.home[0] / 1e7, self.home[1] / 1e7
        items = [(lat, lon, 0.0), (lat + 0.001, lon, 100.0), (lat, lon + 0.001, 100.0)]
        mav.mission_count_send(self.sysid, self.compid, len(items), 0)
        asked: list[int] = []
        answer = "no answer"
        end = time.monotonic() + self.timeout_s * 3
        while time.monotonic() < end:
            msg = self.wait(("MISSION_REQUEST", "MISSION_REQUEST_INT", "MISSION_ACK"), _any, 1.0)
            if msg is None:
                continue
            if msg.get_type() == "MISSION_ACK":
                answer = f"MISSION_ACK {mission_result(msg.type)}"
                break
            asked.append(msg.seq)
            if asked.count(msg.seq) > 3:
                answer = f"stalled: item {msg.seq} asked for again and again"
                break
            x, y, z = items[msg.seq]
            mav.mission_item_send(
                self.sysid, self.compid, msg.seq, 3, 16, 0, 1, 0, 0, 0, 0, x, y, z, 0
            )
        self.add("mission upload, float MISSION_ITEM", answer)

    def mission_download_float(self) -> None:
        """MISSION_REQUEST_LIST, then MISSION_REQUEST (not _INT) for item 0."""
        mav = self.conn.mav
        count = None
        for _ in range(3):
            mav.mission_request_list_send(self.sysid, self.compid, 0)
            count = self.wait(("MISSION_COUNT",), _any, 1.0)
            if count is not None:
                break
        self.add("MISSION_REQUEST_LIST", "no answer" if count is None else "MISSION_COUNT")
        reply = None
        for _ in range(3):
            mav.mission_request_send(self.sysid, self.compid, 0, 0)
            reply = self.wait(("MISSION_ITEM", "MISSION_ITEM_INT"), lambda m: m.seq == 0, 1.0)
            if reply is not None:
                break
        self.add(
            "MISSION_REQUEST item 0 answered with",
            "no answer" if reply is None else reply.get_type(),
        )
        mav.mission_ack_send(self.sysid, self.compid, 0, 0)

    def ftp(self) -> None:
        path = b"/hlapf-conformance-no-such-dir"
        payload = struct.pack("<HBBBBBBI", 1, 0, FTP_LIST_DIRECTORY, len(path), 0, 0, 0, 0)
        payload = (payload + path).ljust(251, b"\0")
        reply = None
        for _ in range(3):
            self.conn.mav.file_transfer_protocol_send(0, self.sysid, self.compid, list(payload))
            reply = self.wait(("FILE_TRANSFER_PROTOCOL",), _any, 1.0)
            if reply is not None:
                break
        self.add("MAVFTP ListDirectory of a missing directory", ftp_answer(reply))


def ftp_answer(reply: Any) -> str:
    if reply is None:
        return "no answer"
    data = bytes(reply.payload)
    opcode, size = data[3], data[4]
    if opcode == FTP_ACK:
        return "ACK"
    if opcode == FTP_NAK:
        error = data[12] if size else 0
        return f"NAK {FTP_ERRORS.get(error, error)}"
    return f"opcode {opcode}"


def result_name(result: int) -> str:
    entry = mavutil.mavlink.enums["MAV_RESULT"].get(result)
    return entry.name.removeprefix("MAV_RESULT_") if entry is not None else str(result)


def mission_result(result: int) -> str:
    entry = mavutil.mavlink.enums["MAV_MISSION_RESULT"].get(result)
    return entry.name.removeprefix("MAV_MISSION_") if entry is not None else str(result)


def _param_id(msg: Any) -> str:
    raw = msg.param_id
    if isinstance(raw, bytes | bytearray):
        raw = bytes(raw).decode("ascii", "replace")
    return str(raw).rstrip("\0")


def _cos_deg(deg: float) -> float:
    import math

    return math.cos(math.radians(deg))


def _any(msg: Any) -> bool:
    return True


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("endpoint", help="pymavlink connection string, e.g. udpin:127.0.0.1:14561")
    parser.add_argument("--sysid", type=int, help="the autopilot's system id (default: the first)")
    parser.add_argument("--timeout", type=float, default=3.0, metavar="S", help="per answer")
    parser.add_argument("--json", action="store_true", help="print the answers as JSON")
    parser.add_argument("--source", default="", help="with --json: say what answered")
    args = parser.parse_args(argv)
    try:
        probe = Probe(args.endpoint, args.sysid, args.timeout)
    except Exception as exc:  # pymavlink raises plain Exception for a bad string
        print(f"conformance.py: error: {args.endpoint}: {exc}", file=sys.stderr)
        return 2
    if not probe.run():
        print(f"conformance.py: error: no HEARTBEAT from {args.endpoint}", file=sys.stderr)
        return 1
    if args.json:
        print(json.dumps({"source": args.source, "answers": dict(probe.rows)}, indent=1))
        return 0
    width = max(len(q) for q, _ in probe.rows)
    for question, answer in probe.rows:
        print(f"{question:<{width}}  {answer}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
