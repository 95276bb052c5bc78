"""`python -m vehicles` is the `vehicles` command (the spawner starts its children so)."""

from vehicles.entry import run

run()
