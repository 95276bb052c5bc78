"""The live map: a web page that shows the search as it happens, and replays a finished one.

`gcs serve --web`, `gcs simulate --web` and `gcs replay RUN_DIR --web` serve
the same page (docs/ground-station.md, "The live map"):

- `frames`: what the page shows of one step, built from `MissionLog` (pure);
- `history`: every step recorded so far, encoded once, shared by the pages;
- `server`: aiohttp in the mission's asyncio loop, one sender per page that
  drops frames (never steps) for a slow page;
- `observer`: the `StepObserver` of `gcs serve`, with the operator's commands;
- `fleet`: the live vehicle list (link, heartbeat, mode, armed);
- `control`: the operator's commands (`--web-control`), parsed and applied as
  the MQTT bridge's are;
- `replay`: a finished mission, from a run folder's .tlog or the simulator;
- `address`, `options`, `standalone`, `errors`: the command line's side.

The page itself is `static/` (plain JavaScript, a canvas for the map and
the vendored uPlot for the curves).
"""
