"""The networked ground station (`gcs serve`): the cloud server flying real MAVLink systems.

Never imports `vehicles`: it must work with aircraft it did not write.

- `config`: `ServeConfig`, every run-time setting;
- `fleet`: registry of systems by id, link health, refused duplicates;
- `roster`: who flies the mission, who left it, when and why;
- `station`: the UDP link, the receive loop, heartbeats, link watch;
- `commands`: commands with ack and retry, awaited;
- `flight`: the mission in progress, its identity, the station's listener;
- `sequence`: discovery, announcement, priors, mode, arm, take-off;
- `collect`, `relay`: a step's reports in, its relays and tick out;
- `loop`: the steps, one loop for both clocks (lockstep, real time);
- `checkpoint`: lockstep's journal before every tick, and the state a resume replays;
- `serve`: all of it for one mission; `records`, `progress`, `spawn`, `summary`:
  what the command line adds.
"""

from typing import TYPE_CHECKING

from gcs.lazy import lazy_attributes

if TYPE_CHECKING:
    from gcs.server.config import ServeConfig
    from gcs.server.errors import DiscoveryTimeoutError, MissionError, NoVehicleLeftError
    from gcs.server.serve import ServeOutcome, serve

_HOME = {
    "DiscoveryTimeoutError": "gcs.server.errors",
    "MissionError": "gcs.server.errors",
    "NoVehicleLeftError": "gcs.server.errors",
    "ServeConfig": "gcs.server.config",
    "ServeOutcome": "gcs.server.serve",
    "serve": "gcs.server.serve",
}
"""Where each name lives: imported on first use (PEP 562), so that `gcs serve --spawn` can
bind its port and start the vehicles (`gcs.server.ports`, `gcs.server.spawn`) before it
imports the station, which the vehicles then start beside."""


__getattr__ = lazy_attributes(__name__, _HOME)


__all__ = [
    "DiscoveryTimeoutError",
    "MissionError",
    "NoVehicleLeftError",
    "ServeConfig",
    "ServeOutcome",
    "serve",
]
