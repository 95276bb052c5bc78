"""Command with acknowledgement and retry (the MAVLink command protocol), sans I/O.

Charter: a ``CommandTransaction`` owns one COMMAND_LONG or COMMAND_INT sent to
one (target_system, target_component). It sends the command, resends it when no
COMMAND_ACK arrives in time (capped exponential back-off, ``RetryPolicy``),
and finishes on the first matching COMMAND_ACK: same command id, from the
target system (and component, unless we addressed component 0), and addressed
to us or to everyone. MAV_RESULT_IN_PROGRESS is not an answer: it stops the
resending and waits, up to ``in_progress_timeout_s`` after the latest progress
report, for the final one. After the last unanswered attempt the outcome is
TIMED_OUT.

States and transitions::

    NEW --start--> AWAITING_ACK --ack(final)-----------------> DONE
                   |   ^   |   \\--timeout, attempts left--> (resend) AWAITING_ACK
                   |   |   \\--timeout, none left---------------------> DONE(TIMED_OUT)
                   |   \\------ack(IN_PROGRESS)--> IN_PROGRESS --ack(final)--> DONE
                   |                                   \\--no progress in time--> DONE(TIMED_OUT)

``CommandManager`` runs many transactions at once, one per (target_system,
target_component, command); a new command with the same key supersedes the old
one, as the protocol allows only one of each in flight per target.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from enum import Enum

from protocol import checks, codec
from protocol.codec import MavlinkMessage
from protocol.sansio import RetryPolicy, Send, addressed_to


class CommandOutcome(Enum):
    """How a command ended: a MAV_RESULT, or ours (TIMED_OUT, SUPERSEDED)."""

    ACCEPTED = 0
    TEMPORARILY_REJECTED = 1
    DENIED = 2
    UNSUPPORTED = 3
    FAILED = 4
    CANCELLED = 6
    COMMAND_LONG_ONLY = 7
    COMMAND_INT_ONLY = 8
    UNSUPPORTED_MAV_FRAME = 9
    TIMED_OUT = -1
    """No final COMMAND_ACK after the last attempt."""
    SUPERSEDED = -2
    """Replaced by a newer command with the same id to the same target."""

    @classmethod
    def from_mav_result(cls, result: int) -> CommandOutcome:
        """The outcome for a final MAV_RESULT; unknown codes count as FAILED."""
        if result == MAV_RESULT_IN_PROGRESS or result < 0:
            raise ValueError(f"MAV_RESULT {result} is not a final result")
        try:
            return cls(result)
        except ValueError:
            return cls.FAILED

    @property
    def accepted(self) -> bool:
        """Whether the vehicle accepted the command."""
        return self is CommandOutcome.ACCEPTED


MAV_RESULT_IN_PROGRESS = 5
"""MAV_RESULT_IN_PROGRESS: the command runs; a final ack follows."""


def _check_target(name: str, target_system: int) -> None:
    # a key of a vehicle in network j >= 1 is 256 j + its system id; the ground
    # station's link puts the system id on the wire (gcs.server.station.send_to)
    checks.check_uint(name, target_system, 32)


def _params(prefix: str, *values: float) -> None:
    for i, value in enumerate(values, start=1):
        # NaN is meaningful in commands ("leave unchanged"), infinities are not.
        if math.isinf(value):
            raise ValueError(f"{prefix}.param{i}: must be finite or NaN, got {value}")


@dataclass(frozen=True, kw_only=True, slots=True)
class CommandLong:
    """A COMMAND_LONG: seven float parameters; resends count up ``confirmation``."""

    target_system: int
    """System id of the vehicle, or a ground station's vehicle key (`protocol.networks`)."""
    target_component: int
    """Component id (1: the autopilot, 0: all components)."""
    command: int
    """MAV_CMD id."""
    param1: float = 0.0
    param2: float = 0.0
    param3: float = 0.0
    param4: float = 0.0
    param5: float = 0.0
    param6: float = 0.0
    param7: float = 0.0

    def __post_init__(self) -> None:
        _check_target("CommandLong.target_system", self.target_system)
        checks.check_uint("CommandLong.target_component", self.target_component, 8)
        checks.check_uint("CommandLong.command", self.command, 16)
        _params(
            "CommandLong",
            self.param1,
            self.param2,
            self.param3,
            self.param4,
            self.param5,
            self.param6,
            self.param7,
        )

    def to_message(self, confirmation: int = 0) -> MavlinkMessage:
        """The COMMAND_LONG message; ``confirmation`` is 0 first, then 1, 2, ..."""
        return codec.message(
            "command_long",
            self.target_system,
            self.target_component,
            self.command,
            min(confirmation, 255),
            self.param1,
            self.param2,
            self.param3,
            self.param4,
            self.param5,
            self.param6,
            self.param7,
        )


@dataclass(frozen=True, kw_only=True, slots=True)
class CommandInt:
    """A COMMAND_INT: positional commands with a frame and degE7 x/y."""

    target_system: int
    """System id of the vehicle, or a ground station's vehicle key (`protocol.networks`)."""
    target_component: int
    """Component id (1: the autopilot, 0: all components)."""
    command: int
    """MAV_CMD id."""
    frame: int
    """MAV_FRAME of x, y, z (e.g. MAV_FRAME_GLOBAL_RELATIVE_ALT_INT = 6)."""
    param1: float = 0.0
    param2: float = 0.0
    param3: float = 0.0
    param4: float = 0.0
    x: int = 0
    """Latitude in degE7 for global frames."""
    y: int = 0
    """Longitude in degE7 for global frames."""
    z: float = 0.0
    """Altitude in metres in the frame's datum."""
    current: int = 0
    """Unused by COMMAND_INT (MAVLink says 0)."""
    autocontinue: int = 0
    """Unused by COMMAND_INT (MAVLink says 0)."""

    def __post_init__(self) -> None:
        _check_target("CommandInt.target_system", self.target_system)
        checks.check_uint("CommandInt.target_component", self.target_component, 8)
        checks.check_uint("CommandInt.command", self.command, 16)
        checks.check_uint("CommandInt.frame", self.frame, 8)
        checks.check_int("CommandInt.x", self.x, 32)
        checks.check_int("CommandInt.y", self.y, 32)
        _params("CommandInt", self.param1, self.param2, self.param3, self.param4, self.z)

    def to_message(self, confirmation: int = 0) -> MavlinkMessage:
        """The COMMAND_INT message (it has no confirmation field; resends are identical)."""
        return codec.message(
            "command_int",
            self.target_system,
            self.target_component,
            self.frame,
            self.command,
            self.current,
            self.autocontinue,
            self.param1,
            self.param2,
            self.param3,
            self.param4,
            self.x,
            self.y,
            self.z,
        )


CommandRequest = CommandLong | CommandInt
"""Either kind of command."""


@dataclass(frozen=True, slots=True)
class CommandDone:
    """Action: a transaction finished."""

    request: CommandRequest
    """The command that finished."""
    outcome: CommandOutcome
    """How it ended."""
    attempts: int
    """How many times it was sent."""
    ack: MavlinkMessage | None = None
    """The final COMMAND_ACK, if one came (carries ``result_param2`` etc.)."""


CommandAction = Send | CommandDone
"""What a command state machine asks its driver to do."""


class CommandState(Enum):
    """Where a transaction stands."""

    NEW = "new"
    AWAITING_ACK = "awaiting_ack"
    IN_PROGRESS = "in_progress"
    DONE = "done"


@dataclass
class CommandTransaction:
    """One command to one target, until a final ack or the last timeout."""

    request: CommandRequest
    """The command."""
    policy: RetryPolicy = field(default_factory=RetryPolicy)
    """Resend timing."""
    in_progress_timeout_s: float = 10.0
    """How long to wait for news after a MAV_RESULT_IN_PROGRESS ack."""
    source_system: int | None = None
    """Our system id: acks addressed to another system are ignored (None: no filter)."""
    source_component: int | None = None
    """Our component id, likewise."""

    state: CommandState = field(default=CommandState.NEW, init=False)
    """Current state."""
    attempts: int = field(default=0, init=False)
    """Sends so far."""
    deadline_s: float | None = field(default=None, init=False)
    """When ``poll`` next has something to do (None: never)."""
    outcome: CommandOutcome | None = field(default=None, init=False)
    """Set when done."""
    ack: MavlinkMessage | None = field(default=None, init=False)
    """The final ack, when done by one."""
    progress_percent: int | None = field(default=None, init=False)
    """Latest progress from an IN_PROGRESS ack (``progress``, 0..100, or None)."""

    @property
    def done(self) -> bool:
        """Whether the transaction has finished."""
        return self.state is CommandState.DONE

    @property
    def key(self) -> tuple[int, int, int]:
        """(target_system, target_component, command): at most one in flight per key."""
        return self.request.target_system, self.request.target_component, self.request.command

    def start(self, now_s: float) -> list[CommandAction]:
        """Send the first attempt."""
        if self.state is not CommandState.NEW:
            raise RuntimeError(f"transaction already started ({self.state.value})")
        self.state = CommandState.AWAITING_ACK
        return [self._send(now_s)]

    def matches(self, msg: MavlinkMessage, source: int | None = None) -> bool:
        """Whether ``msg`` is a COMMAND_ACK answering this command (from system `source`, by
        default the message's own source system)."""
        if msg.get_type() != "COMMAND_ACK" or msg.command != self.request.command:
            return False
        sender = msg.get_srcSystem() if source is None else source
        if sender != self.request.target_system:
            return False
        component = self.request.target_component
        if component != 0 and msg.get_srcComponent() != component:
            return False
        return addressed_to(msg, self.source_system, self.source_component)

    def receive(
        self, msg: MavlinkMessage, now_s: float, source: int | None = None
    ) -> list[CommandAction]:
        """Feed a received message; returns [CommandDone] when it is the final ack."""
        if self.state not in (CommandState.AWAITING_ACK, CommandState.IN_PROGRESS):
            return []
        if not self.matches(msg, source):
            return []
        if msg.result == MAV_RESULT_IN_PROGRESS:
            self.state = CommandState.IN_PROGRESS
            progress = msg.progress
            known = isinstance(progress, int) and progress <= 100
            self.progress_percent = progress if known else None
            self.deadline_s = now_s + self.in_progress_timeout_s
            return []
        self.ack = msg
        return [self._finish(CommandOutcome.from_mav_result(msg.result))]

    def poll(self, now_s: float) -> list[CommandAction]:
        """Let time pass: resend, or give up, when the deadline is reached."""
        if self.deadline_s is None or now_s < self.deadline_s or self.done:
            return []
        if self.state is CommandState.AWAITING_ACK and self.attempts < self.policy.max_attempts:
            return [self._send(now_s)]
        return [self._finish(CommandOutcome.TIMED_OUT)]

    def supersede(self) -> list[CommandAction]:
        """End the transaction because a newer command replaces it."""
        if self.done:
            return []
        return [self._finish(CommandOutcome.SUPERSEDED)]

    def _send(self, now_s: float) -> Send:
        self.attempts += 1
        self.deadline_s = now_s + self.policy.timeout_for(self.attempts)
        return Send(
            self.request.to_message(confirmation=self.attempts - 1),
            self.request.target_system,
            self.request.target_component,
        )

    def _finish(self, outcome: CommandOutcome) -> CommandDone:
        self.state = CommandState.DONE
        self.outcome = outcome
        self.deadline_s = None
        return CommandDone(self.request, outcome, self.attempts, self.ack)


class CommandManager:
    """Many command transactions at once, for a ground station with many vehicles."""

    def __init__(
        self,
        *,
        policy: RetryPolicy | None = None,
        in_progress_timeout_s: float = 10.0,
        source_system: int | None = None,
        source_component: int | None = None,
    ) -> None:
        self._policy = policy if policy is not None else RetryPolicy()
        self._in_progress_timeout_s = in_progress_timeout_s
        self._source_system = source_system
        self._source_component = source_component
        self._pending: dict[tuple[int, int, int], CommandTransaction] = {}

    @property
    def pending(self) -> Mapping[tuple[int, int, int], CommandTransaction]:
        """Unfinished transactions by (target_system, target_component, command)."""
        return dict(self._pending)

    @property
    def deadline_s(self) -> float | None:
        """The earliest time ``poll`` has something to do."""
        deadlines = [t.deadline_s for t in self._pending.values() if t.deadline_s is not None]
        return min(deadlines, default=None)

    def submit(
        self, request: CommandRequest, now_s: float, *, policy: RetryPolicy | None = None
    ) -> list[CommandAction]:
        """Start a command; an unfinished one with the same key is SUPERSEDED first."""
        transaction = CommandTransaction(
            request,
            policy=policy if policy is not None else self._policy,
            in_progress_timeout_s=self._in_progress_timeout_s,
            source_system=self._source_system,
            source_component=self._source_component,
        )
        actions: list[CommandAction] = []
        previous = self._pending.pop(transaction.key, None)
        if previous is not None:
            actions.extend(previous.supersede())
        self._pending[transaction.key] = transaction
        actions.extend(transaction.start(now_s))
        return actions

    def receive(
        self, msg: MavlinkMessage, now_s: float, source: int | None = None
    ) -> list[CommandAction]:
        """Feed a received message to the transactions it may answer.

        `source` names the sender when its system id alone does not (a ground station
        of several MAVLink networks names each vehicle by a key, `gcs.server.roster`).
        """
        if msg.get_type() != "COMMAND_ACK":
            return []
        sender = msg.get_srcSystem() if source is None else source
        actions: list[CommandAction] = []
        for key, transaction in list(self._pending.items()):
            if key[0] == sender and key[2] == msg.command:
                actions.extend(transaction.receive(msg, now_s, sender))
                if transaction.done:
                    del self._pending[key]
        return actions

    def poll(self, now_s: float) -> list[CommandAction]:
        """Let time pass for every transaction."""
        actions: list[CommandAction] = []
        for key, transaction in list(self._pending.items()):
            actions.extend(transaction.poll(now_s))
            if transaction.done:
                del self._pending[key]
        return actions
