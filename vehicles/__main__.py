"""`python -m vehicles` is the `vehicles` command (the spawner starts its children so)."""

import sys

from vehicles.entry import main

sys.exit(main())
