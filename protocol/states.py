"""Enumerations both ends agree on, independent of the wire codec.

Kept apart from ``protocol.messages`` so that the pure planning code (vehicles'
IAPF, the cloud server) can use them without the codec. Values are the dialect's
(``HLAPF_ASSIGNMENT_STATE``, ``HLAPF_PLANNER``); a test checks they match the
generated module.
"""

from __future__ import annotations

from enum import IntEnum


class AssignmentState(IntEnum):
    """CS_flag of a UAV and why it was cleared (Sect. 2.4); HLAPF_ASSIGNMENT_STATE on the wire."""

    NONE = 0
    """No assignment: the IAPF decides."""
    ACTIVE = 1
    """CS_flag = 1: flying to the assigned centre by eq. (14)."""
    RELEASED_ARRIVED = 2
    """Released this step: arrived at the centre."""
    RELEASED_THREAT = 3
    """Released this step: the centre is inside a known threat."""


class Planner(IntEnum):
    """Which planner a mission runs; HLAPF_PLANNER on the wire.

    Its text (``str``, f-strings) is its command-line name, `label`; files and
    payloads carry that name, the wire its number.
    """

    IAPF = 0
    """Improved APF onboard only, no cloud server."""
    HL_APF = 1
    """IAPF plus the cloud server's sub-area assignments."""
    HAPF_ACO = 2
    """Baseline: APF with ant-colony pheromone."""
    HORIZON = 3
    """Ours: receding-horizon search onboard plus the ground's matching of idle UAVs."""

    @property
    def label(self) -> str:
        """The command-line name: ``hl-apf`` for HL_APF."""
        return self.name.lower().replace("_", "-")

    def __str__(self) -> str:
        return self.label

    def __format__(self, format_spec: str) -> str:
        return format(self.label, format_spec)

    @classmethod
    def parse(cls, name: str) -> Planner:
        """The planner called `name` on the command line; ValueError naming the choices."""
        found = PLANNER_NAMES.get(name)
        if found is None:
            raise ValueError(f"unknown planner {name!r} (choose from {', '.join(PLANNER_NAMES)})")
        return found


PLANNER_NAMES: dict[str, Planner] = {p.label: p for p in Planner}
"""Command-line name of each planner, in the order the CLIs list them."""
