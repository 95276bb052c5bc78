"""Whom a vehicle obeys: its ground station, from the address it joined (ArduPilot's SYSID_MYGCS).

A vehicle acts on commands, parameters, missions and the HLAPF messages of a
lockstep mission only when they come from the ground station it joined: a
packet must carry system id SYSID_MYGCS (or this vehicle's own system id: a
companion computer on the aircraft is another component of it) and come from
that ground station's UDP address. Everything else is dropped before the
vehicle sees it, and counted.

The address: a vehicle that dials out (``--gcs udpout:HOST:PORT``) knows it,
and nobody else can send from it. One that listens (``udpin``) joins the
address of the first packet from SYSID_MYGCS (or its own system id); if that
address falls silent for `GCS_SILENCE_S`, another may take its place (a ground
station restarted on a new port), but never while a lockstep mission is being
flown. A rogue on the network could win that race or that takeover: MAVLink 2
signing (``--signing-key``) is what shuts it out.
"""

from __future__ import annotations

import logging
from collections.abc import Iterable
from dataclasses import dataclass, field
from enum import Enum

from protocol.codec import MavlinkMessage
from protocol.link import Address
from protocol.peerlog import PeerWarnings

_log = logging.getLogger("vehicles")

GCS_SILENCE_S = 5.0
"""A listening vehicle's ground station silent this long may be replaced (outside a mission)."""

_ACTED_ON = frozenset(
    {
        "COMMAND_LONG",
        "COMMAND_INT",
        "SET_MODE",
        "SET_POSITION_TARGET_GLOBAL_INT",
        "PARAM_SET",
        "REQUEST_DATA_STREAM",
        "MISSION_COUNT",
        "MISSION_ITEM",
        "MISSION_ITEM_INT",
        "MISSION_CLEAR_ALL",
        "MISSION_SET_CURRENT",
        "SETUP_SIGNING",
    }
)
"""Message types that change a vehicle (a refused one is worth a warning)."""


class Refusal(Enum):
    """Why a packet was not given to the vehicle."""

    FOREIGN_SYSTEM = "foreign_system"
    """Its system id is neither SYSID_MYGCS nor the vehicle's own."""
    FOREIGN_ADDRESS = "foreign_address"
    """The right system id from an address that is not the ground station's."""


@dataclass(slots=True)
class GateStats:
    """Packets refused, by reason."""

    foreign_system: int = 0
    foreign_address: int = 0
    joins: int = 0
    """Times a listening vehicle (re)joined a ground-station address."""

    @property
    def refused(self) -> int:
        """Every packet refused."""
        return self.foreign_system + self.foreign_address


@dataclass(slots=True)
class GcsGate:
    """The source check of the vehicles of one link (sans I/O: the runner passes packets and
    times in)."""

    sysids: frozenset[int]
    """The vehicles' own system ids (one, or the vehicles of one process)."""
    address: Address | None = None
    """The ground station's address; given for udpout, learnt for udpin."""
    fixed: bool = False
    """The address is the configured udpout remote and never changes."""
    silence_s: float = GCS_SILENCE_S
    """Outside a mission, a learnt address silent this long may be replaced."""
    stats: GateStats = field(default_factory=GateStats)
    _last_heard_s: float = float("-inf")
    _warnings: PeerWarnings = field(default_factory=lambda: PeerWarnings(_log), repr=False)

    @classmethod
    def dialling(cls, sysids: int | Iterable[int], remote: Address | None) -> GcsGate:
        """The gate of vehicles on a udpout link (`remote`) or a udpin one (None)."""
        ids = frozenset([sysids] if isinstance(sysids, int) else sysids)
        return cls(sysids=ids, address=remote, fixed=remote is not None)

    @property
    def name(self) -> str:
        """The vehicles, for the log (``3`` or ``1..10``)."""
        ids = sorted(self.sysids)
        return str(ids[0]) if len(ids) == 1 else f"{ids[0]}..{ids[-1]}"

    def admit(
        self,
        msg: MavlinkMessage,
        addr: Address,
        now_s: float,
        *,
        gcs_sysid: int,
        in_mission: bool = False,
    ) -> bool:
        """Whether the vehicle may act on `msg` from `addr` (refusals are counted)."""
        source = msg.get_srcSystem()
        if source != gcs_sysid and source not in self.sysids:
            self._refuse(Refusal.FOREIGN_SYSTEM, msg, addr, gcs_sysid)
            return False
        if addr != self.address and self._may_join(now_s, in_mission):
            if self.address is not None:
                _log.warning(
                    "vehicle %s: ground station %s:%d silent for %g s; now %s:%d",
                    self.name,
                    *self.address,
                    self.silence_s,
                    *addr,
                )
            else:
                _log.info("vehicle %s: ground station at %s:%d", self.name, *addr)
            self.address = addr
            self.stats.joins += 1
        if addr != self.address:
            self._refuse(Refusal.FOREIGN_ADDRESS, msg, addr, gcs_sysid)
            return False
        self._last_heard_s = now_s
        return True

    def _may_join(self, now_s: float, in_mission: bool) -> bool:
        if self.fixed:
            return False
        if self.address is None:
            return True
        return not in_mission and now_s - self._last_heard_s > self.silence_s

    def _refuse(self, why: Refusal, msg: MavlinkMessage, addr: Address, gcs_sysid: int) -> None:
        name = why.value
        setattr(self.stats, name, getattr(self.stats, name) + 1)
        kind = msg.get_type()
        if kind not in _ACTED_ON and not kind.startswith("HLAPF_"):
            return  # another vehicle's telemetry through a router: not worth a line
        target = getattr(msg, "target_system", 0)
        if target != 0 and target not in self.sysids:
            return  # addressed to someone else anyway
        where = "none yet" if self.address is None else f"{self.address[0]}:{self.address[1]}"
        self._warnings.warn(
            name,
            "vehicle %s: refused %s from system %d at %s:%d: only its ground station "
            "(SYSID_MYGCS %d at %s) commands it",
            self.name,
            kind,
            msg.get_srcSystem(),
            *addr,
            gcs_sysid,
            where,
        )
