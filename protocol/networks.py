"""A swarm larger than one MAVLink network: which network and system id each UAV has.

MAVLink has 254 system ids for vehicles (255 is the ground station's). A
swarm of more UAVs flies in several MAVLink networks, each one ground-station
link (its own UDP port) with its own system-id space: network j holds UAVs
``j * size .. (j + 1) * size - 1`` with system ids ``first_sysid ..``, and
its link is the base port + j on both sides (docs/lockstep.md, Networks). A
ground station names each vehicle by one integer, its key (`vehicle_key`):
the system id in network 0, 256 j + the system id in network j.
Each network is plain MAVLink, so MAVProxy or mavlink-router routes it as
any other; what joins them travels in the dialect
(`HLAPF_MISSION_START.network_size`, `HLAPF_SWARM_STATE.first_uav`).
"""

from __future__ import annotations

import os
from dataclasses import dataclass

MAX_VEHICLE_SYSID = 254
"""The highest system id of a vehicle (255 is the ground station's)."""

NETWORK_KEY = 256
"""Key of system id s in network j: NETWORK_KEY * j + s."""

PER_PROCESS_AUTO = "auto"
"""`--per-process auto`: the spawner chooses (`auto_per_process`)."""

ONE_PROCESS_MAX_VEHICLES = 32
"""Under `--per-process auto`, a swarm of at most this many flies in one process (one per
MAVLink network)."""


def vehicle_key(network: int, sysid: int) -> int:
    """The key of system id `sysid` of `network`."""
    return NETWORK_KEY * network + sysid


def key_network(key: int) -> int:
    """The network of vehicle `key`."""
    return key // NETWORK_KEY


def key_sysid(key: int) -> int:
    """The system id on the wire of vehicle `key`."""
    return key % NETWORK_KEY


def key_name(key: int) -> str:
    """'system id 3', or 'system id 3 of network 1'."""
    network = key_network(key)
    suffix = f" of network {network}" if network else ""
    return f"system id {key_sysid(key)}{suffix}"


def keys_text(keys: list[int]) -> str:
    """Keys for a log line, runs joined: '1-20' or '1-20; network 1: 1-20, 23'."""
    by_network: dict[int, list[int]] = {}
    for key in sorted(keys):
        by_network.setdefault(key_network(key), []).append(key_sysid(key))
    parts = []
    for network, sysids in by_network.items():
        runs: list[list[int]] = []
        for sysid in sysids:
            if runs and runs[-1][-1] == sysid - 1:
                runs[-1].append(sysid)
            else:
                runs.append([sysid])
        text = ", ".join(str(r[0]) if len(r) == 1 else f"{r[0]}-{r[-1]}" for r in runs)
        parts.append(f"network {network}: {text}" if network else text)
    return "; ".join(parts)


@dataclass(frozen=True, kw_only=True, slots=True)
class SwarmLayout:
    """The networks of a swarm of `uav_count` UAVs, `network_size` per network."""

    uav_count: int
    first_sysid: int = 1
    """The first system id of every network."""
    network_size: int | None = None
    """UAVs per network (None: as many as the system ids from `first_sysid` allow)."""

    def __post_init__(self) -> None:
        if self.uav_count < 1:
            raise ValueError(f"a swarm of {self.uav_count} UAVs")
        if not 1 <= self.first_sysid <= MAX_VEHICLE_SYSID:
            raise ValueError(f"first system id {self.first_sysid}: not in 1..{MAX_VEHICLE_SYSID}")
        room = MAX_VEHICLE_SYSID - self.first_sysid + 1
        size = self.network_size
        if size is not None and not 1 <= size <= room:
            raise ValueError(
                f"network size {size}: must be in 1..{room} (system ids {self.first_sysid}.."
                f"{MAX_VEHICLE_SYSID})"
            )

    @property
    def size(self) -> int:
        """UAVs per network (the last may hold fewer)."""
        room = MAX_VEHICLE_SYSID - self.first_sysid + 1
        return min(self.uav_count, room if self.network_size is None else self.network_size)

    @property
    def networks(self) -> int:
        """How many networks the swarm needs."""
        return -(-self.uav_count // self.size)

    def uavs(self, network: int) -> range:
        """The swarm indices of the UAVs of `network`."""
        first = network * self.size
        return range(first, min(first + self.size, self.uav_count))

    def network_of(self, uav: int) -> int:
        """The network of UAV `uav`."""
        return uav // self.size

    def sysid_of(self, uav: int) -> int:
        """The system id of UAV `uav` in its network."""
        return self.first_sysid + uav % self.size

    def uav_of(self, network: int, sysid: int) -> int | None:
        """The swarm index of system id `sysid` of `network`, None if no UAV of the swarm."""
        uav = network * self.size + sysid - self.first_sysid
        if not 0 <= sysid - self.first_sysid < self.size or not 0 <= uav < self.uav_count:
            return None
        return uav

    def key_of(self, uav: int) -> int:
        """The key of UAV `uav` (`vehicle_key`: its system id in network 0)."""
        return vehicle_key(self.network_of(uav), self.sysid_of(uav))

    def uav_of_key(self, key: int) -> int | None:
        """The swarm index of vehicle `key`, None if no UAV of the swarm."""
        return self.uav_of(key_network(key), key_sysid(key))


def parse_per_process(text: str) -> int | None:
    """A `--per-process` value: a count >= 1, or None for 'auto' (ValueError names the flag)."""
    if text == PER_PROCESS_AUTO:
        return None
    try:
        count = int(text)
    except ValueError:
        count = 0
    if count < 1:
        raise ValueError(f"--per-process must be 'auto' or a count >= 1, got {text!r}")
    return count


def resolve_per_process(text: str, layout: SwarmLayout) -> int:
    """`--per-process` for `layout` on this machine: the count given, else `auto_per_process`'s
    for its cores (ValueError names the flag)."""
    count = parse_per_process(text)
    return auto_per_process(layout, os.cpu_count() or 1) if count is None else count


def process_count(layout: SwarmLayout, per_process: int) -> int:
    """How many vehicle processes `vehicles spawn` starts for `layout`, `per_process` vehicles
    to a process (each network's vehicles in processes of their own)."""
    return sum(-(-len(layout.uavs(n)) // per_process) for n in range(layout.networks))


def auto_per_process(layout: SwarmLayout, cpus: int) -> int:
    """Vehicles per process under `--per-process auto` on a machine of `cpus` cores.

    Up to `ONE_PROCESS_MAX_VEHICLES` vehicles, all in one process (one per
    network): in lockstep a step waits for the slowest process, and what a
    process does per step beyond its UAVs' share of the onboard step (a socket,
    one parse of every relay, the reports) is worth far more than the ranking of
    a few UAVs, so more processes than cores only queue for them, and each costs
    its own start (0.25 s of CPU, 50 MB). Measured at N = 10 on 2 cores
    (benchmarks/bench_serve.py): one process of ten flies the paper's mission in
    well under half the wall time of ten processes of one (docs/lockstep.md,
    Squadrons). `--per-process 1` still flies one vehicle per process, as
    autopilots are (a fault drill that kills one vehicle needs it).

    A larger swarm goes in as few processes as there are cores (at most a network
    each): every process ranks the whole conflict components of its UAVs
    (`vehicles.step.onboard_step`), and at high density those components span
    much of the swarm, so each extra process repeats that work (docs/lockstep.md,
    Scale: at N = 1,000 on 2 cores, 4 processes of 254 fly 3.9 steps/s, 23 of
    50 fly 1.2).
    """
    if layout.uav_count <= ONE_PROCESS_MAX_VEHICLES:
        return min(layout.size, layout.uav_count)
    return min(layout.size, -(-layout.uav_count // max(1, cpus)))
