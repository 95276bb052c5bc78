"""Small MAVLink services ArduPilot answers that a ground station probes on connecting.

Charter: TIMESYNC and MAVFTP, answered as ArduPilot answers them where a
ground station can tell. TIMESYNC: a request (tc1 = 0) is answered with our
time since boot in nanoseconds and the request's ts1 (MAVProxy and MAVSDK
estimate the link's latency from it). MAVFTP: this vehicle has no file
system, so every request that names a file or directory is NAKed with
FileNotFound, a session reset or termination is ACKed, and anything else is
NAKed with UnknownCommand, so that a client falls back at once instead of
waiting for its timeouts (MAVProxy's parameter download tries
``@PARAM/param.pck`` first). Sans I/O: a message in, its reply out.
"""

from __future__ import annotations

import struct

from protocol import codec
from protocol.codec import MavlinkMessage

FTP_HEADER = struct.Struct("<HBBBBBBI")
"""seq, session, opcode, size, req_opcode, burst_complete, padding, offset."""
FTP_PAYLOAD_BYTES = 251
FTP_ACK = 128
FTP_NAK = 129
FTP_TERMINATE_SESSION = 1
FTP_RESET_SESSIONS = 2
FTP_PATH_OPCODES = frozenset({3, 4, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15})
"""ListDirectory, OpenFileRO, CreateFile, OpenFileWO, ... CalcFileCRC32, BurstReadFile."""
FTP_ERROR_UNKNOWN_COMMAND = 7
FTP_ERROR_FILE_NOT_FOUND = 10


def timesync_reply(msg: MavlinkMessage, boot_ns: int) -> MavlinkMessage | None:
    """The answer to a TIMESYNC request (tc1 = 0); None for someone else's answer."""
    if int(msg.tc1) != 0:
        return None
    return codec.message("timesync", max(1, boot_ns), int(msg.ts1))


def ftp_reply(msg: MavlinkMessage) -> MavlinkMessage | None:
    """The answer to a FILE_TRANSFER_PROTOCOL request; None for one too short to be one."""
    data = bytes(msg.payload)
    if len(data) < FTP_HEADER.size:
        return None
    seq, session, opcode, _, _, _, _, offset = FTP_HEADER.unpack_from(data)
    if opcode in (FTP_TERMINATE_SESSION, FTP_RESET_SESSIONS):
        reply, body = FTP_ACK, b""
    elif opcode in FTP_PATH_OPCODES:
        reply, body = FTP_NAK, bytes([FTP_ERROR_FILE_NOT_FOUND])
    else:
        reply, body = FTP_NAK, bytes([FTP_ERROR_UNKNOWN_COMMAND])
    header = FTP_HEADER.pack((seq + 1) & 0xFFFF, session, reply, len(body), opcode, 0, 0, offset)
    payload = (header + body).ljust(FTP_PAYLOAD_BYTES, b"\0")
    return codec.message(
        "file_transfer_protocol", 0, msg.get_srcSystem(), msg.get_srcComponent(), list(payload)
    )
