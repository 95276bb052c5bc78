"""Command with ack and retry, driven through the in-memory network (real wire format)."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import pytest

from protocol import ardupilot, codec
from protocol.codec import MavlinkMessage
from protocol.command import (
    CommandDone,
    CommandInt,
    CommandLong,
    CommandManager,
    CommandOutcome,
    CommandState,
    CommandTransaction,
)
from protocol.loopback import MemoryNetwork, Packet
from protocol.sansio import RetryPolicy, Send

GCS = 255
POLICY = RetryPolicy(timeout_s=0.5, backoff=2.0, max_timeout_s=1.5, max_attempts=4)
MAV_CMD_DO_SET_MODE = 176
MAV_CMD_COMPONENT_ARM_DISARM = 400
MAV_CMD_DO_REPOSITION = 192


@dataclass
class MockAutopilot:
    """Answers every command with COMMAND_ACK; scripted results per command id."""

    system_id: int
    results: dict[int, list[int]] = field(default_factory=dict)
    received: list[MavlinkMessage] = field(default_factory=list)
    deadline_s: float | None = None

    def receive(self, msg: MavlinkMessage, now_s: float) -> Sequence[object]:
        if msg.get_type() not in ("COMMAND_LONG", "COMMAND_INT"):
            return []
        self.received.append(msg)
        script = self.results.get(msg.command, [0])
        results = [script.pop(0)] if len(script) > 1 else list(script)
        m = codec.mavlink_module()
        return [
            Send(
                m.MAVLink_command_ack_message(
                    command=msg.command,
                    result=result,
                    progress=50 if result == 5 else 0,
                    result_param2=0,
                    target_system=msg.get_srcSystem(),
                    target_component=msg.get_srcComponent(),
                ),
                msg.get_srcSystem(),
                msg.get_srcComponent(),
            )
            for result in results
        ]

    def poll(self, now_s: float) -> Sequence[object]:
        return []


@dataclass
class Driver:
    """Puts a command machine on the network as the ground station."""

    machine: CommandTransaction | CommandManager

    @property
    def deadline_s(self) -> float | None:
        return self.machine.deadline_s

    def receive(self, msg: MavlinkMessage, now_s: float) -> Sequence[object]:
        return self.machine.receive(msg, now_s)

    def poll(self, now_s: float) -> Sequence[object]:
        return self.machine.poll(now_s)


def network(
    *vehicles: MockAutopilot, drop: Callable[[Packet], bool] | None = None
) -> MemoryNetwork:
    net = MemoryNetwork(drop=drop)
    for vehicle in vehicles:
        net.add(vehicle.system_id, vehicle)
    return net


def run_one(
    net: MemoryNetwork, request: CommandLong | CommandInt, **kwargs: Any
) -> tuple[CommandTransaction, list[object]]:
    tx = CommandTransaction(
        request, policy=POLICY, source_system=GCS, source_component=190, **kwargs
    )
    net.add(GCS, Driver(tx), component_id=190)
    net.dispatch(GCS, tx.start(net.now_s))
    results = net.run(lambda: tx.done)
    return tx, results


def test_accepted_on_first_attempt() -> None:
    vehicle = MockAutopilot(1)
    net = network(vehicle)
    tx, results = run_one(net, ardupilot.set_mode(1, ardupilot.PlaneMode.GUIDED))
    assert results == [CommandDone(tx.request, CommandOutcome.ACCEPTED, 1, tx.ack)]
    assert tx.outcome is CommandOutcome.ACCEPTED and tx.outcome.accepted
    assert net.now_s == 0.0
    sent = vehicle.received[0]
    assert (sent.target_system, sent.target_component, sent.command) == (1, 1, 176)
    assert (sent.param1, sent.param2) == (1.0, 15.0)


def test_retry_after_lost_command_with_backoff_and_confirmation() -> None:
    vehicle = MockAutopilot(1)
    # the first two COMMAND_LONGs are lost
    net = network(vehicle, drop=lambda p: p.message_type == "COMMAND_LONG" and p.index < 2)
    tx, _ = run_one(net, ardupilot.arm(1))
    assert tx.outcome is CommandOutcome.ACCEPTED
    assert tx.attempts == 3
    assert net.now_s == pytest.approx(0.5 + 1.0)  # waited 0.5 s, then 1.0 s
    assert [msg.confirmation for msg in vehicle.received] == [2]


def test_retry_after_lost_ack() -> None:
    vehicle = MockAutopilot(1)
    net = network(vehicle, drop=lambda p: p.message_type == "COMMAND_ACK" and p.index == 0)
    tx, _ = run_one(net, ardupilot.arm(1))
    assert tx.outcome is CommandOutcome.ACCEPTED and tx.attempts == 2
    assert len(vehicle.received) == 2  # the vehicle saw the command twice


def test_gives_up_after_the_last_attempt() -> None:
    vehicle = MockAutopilot(1)
    net = network(vehicle, drop=lambda p: p.message_type == "COMMAND_LONG")
    tx, results = run_one(net, ardupilot.arm(1))
    assert tx.outcome is CommandOutcome.TIMED_OUT
    assert tx.attempts == POLICY.max_attempts == 4
    # waits 0.5, 1.0, 1.5 (capped), 1.5 (capped)
    assert net.now_s == pytest.approx(4.5)
    assert results == [CommandDone(tx.request, CommandOutcome.TIMED_OUT, 4, None)]
    assert tx.deadline_s is None


@pytest.mark.parametrize(
    ("result", "outcome"),
    [
        (1, CommandOutcome.TEMPORARILY_REJECTED),
        (2, CommandOutcome.DENIED),
        (3, CommandOutcome.UNSUPPORTED),
        (4, CommandOutcome.FAILED),
        (9, CommandOutcome.UNSUPPORTED_MAV_FRAME),
        (77, CommandOutcome.FAILED),
    ],
)
def test_final_results_are_reported(result: int, outcome: CommandOutcome) -> None:
    vehicle = MockAutopilot(1, results={MAV_CMD_COMPONENT_ARM_DISARM: [result]})
    tx, _ = run_one(network(vehicle), ardupilot.arm(1))
    assert tx.outcome is outcome
    assert tx.attempts == 1  # a refusal is an answer, not a reason to resend
    assert tx.ack is not None and tx.ack.result == result


def test_in_progress_waits_without_resending() -> None:
    vehicle = MockAutopilot(1, results={MAV_CMD_DO_REPOSITION: [5]})
    net = network(vehicle)
    request = ardupilot.do_reposition(1, lat_e7=320000000, lon_e7=1188000000, alt_m=120.0)
    tx = CommandTransaction(request, policy=POLICY, in_progress_timeout_s=3.0)
    net.add(GCS, Driver(tx))
    net.dispatch(GCS, tx.start(0.0))
    net.run(lambda: tx.state is CommandState.IN_PROGRESS)
    assert tx.progress_percent == 50
    assert tx.deadline_s == pytest.approx(3.0)
    # the final ack, later, completes it
    m = codec.mavlink_module()
    final = m.MAVLink_command_ack_message(command=MAV_CMD_DO_REPOSITION, result=0)
    net.send(1, Send(final, GCS, 0))
    net.run(lambda: tx.done)
    assert tx.outcome is CommandOutcome.ACCEPTED and tx.attempts == 1
    assert len(vehicle.received) == 1


def test_in_progress_then_silence_times_out() -> None:
    vehicle = MockAutopilot(1, results={MAV_CMD_DO_REPOSITION: [5]})
    request = ardupilot.do_reposition(1, lat_e7=0, lon_e7=0, alt_m=100.0)
    net = network(vehicle)
    tx, _ = run_one(net, request, in_progress_timeout_s=2.0)
    assert tx.outcome is CommandOutcome.TIMED_OUT
    assert tx.attempts == 1 and net.now_s == pytest.approx(2.0)


def test_do_reposition_goes_as_command_int() -> None:
    vehicle = MockAutopilot(3)
    request = ardupilot.do_reposition(
        3, lat_e7=320012345, lon_e7=1188054321, alt_m=150.0, yaw_deg=90.0
    )
    tx, _ = run_one(network(vehicle), request)
    assert tx.outcome is CommandOutcome.ACCEPTED
    sent = vehicle.received[0]
    assert sent.get_type() == "COMMAND_INT"
    assert (sent.x, sent.y, sent.z) == (320012345, 1188054321, 150.0)
    assert (sent.frame, sent.param1, sent.param2, sent.param4) == (6, -1.0, 1.0, 90.0)


def _ack(command: int, result: int, *, target_system: int = GCS) -> MavlinkMessage:
    m = codec.mavlink_module()
    return m.MAVLink_command_ack_message(
        command=command,
        result=result,
        progress=0,
        result_param2=0,
        target_system=target_system,
        target_component=0,
    )


def test_acks_that_do_not_match_are_ignored() -> None:
    """Wrong command, wrong vehicle, or addressed to another ground station."""
    fresh = CommandTransaction(ardupilot.arm(1), policy=POLICY, source_system=GCS)
    fresh.start(0.0)
    parser = codec.make_mavlink(0, 0)
    for sender, ack in (
        (1, _ack(MAV_CMD_DO_SET_MODE, 0)),  # another command
        (2, _ack(MAV_CMD_COMPONENT_ARM_DISARM, 0)),  # another vehicle
        (1, _ack(MAV_CMD_COMPONENT_ARM_DISARM, 0, target_system=254)),  # another GCS
    ):
        msg = parser.parse_buffer(codec.pack(codec.make_mavlink(sender, 1), ack))[0]
        assert fresh.receive(msg, 0.1) == []
    assert not fresh.done


def test_manager_runs_commands_for_several_vehicles() -> None:
    vehicles = [
        MockAutopilot(1),
        MockAutopilot(2, results={MAV_CMD_COMPONENT_ARM_DISARM: [2]}),
        MockAutopilot(3),
    ]
    # vehicle 3's first ack is lost
    drops = {(3, "COMMAND_ACK")}

    def drop(packet: Packet) -> bool:
        key = (packet.source_system, packet.message_type)
        if key in drops:
            drops.discard(key)
            return True
        return False

    net = network(*vehicles, drop=drop)
    manager = CommandManager(policy=POLICY, source_system=GCS, source_component=190)
    net.add(GCS, Driver(manager), component_id=190)
    for vehicle in vehicles:
        net.dispatch(GCS, manager.submit(ardupilot.arm(vehicle.system_id), net.now_s))
    assert len(manager.pending) == 3
    results = net.run(lambda: not manager.pending)
    outcomes = {
        r.request.target_system: (r.outcome, r.attempts)
        for r in results
        if isinstance(r, CommandDone)
    }
    assert outcomes == {
        1: (CommandOutcome.ACCEPTED, 1),
        2: (CommandOutcome.DENIED, 1),
        3: (CommandOutcome.ACCEPTED, 2),
    }
    assert manager.deadline_s is None


def test_manager_supersedes_same_command_to_same_target() -> None:
    manager = CommandManager(policy=POLICY)
    first = ardupilot.do_reposition(1, lat_e7=1, lon_e7=2, alt_m=100.0)
    second = ardupilot.do_reposition(1, lat_e7=3, lon_e7=4, alt_m=100.0)
    manager.submit(first, 0.0)
    actions = manager.submit(second, 0.2)
    assert isinstance(actions[0], CommandDone)
    assert actions[0].request == first and actions[0].outcome is CommandOutcome.SUPERSEDED
    assert isinstance(actions[1], Send) and actions[1].message.x == 3
    assert next(iter(manager.pending.values())).request == second


def test_request_validation() -> None:
    with pytest.raises(ValueError, match=r"CommandLong\.target_system: must fit uint32"):
        CommandLong(target_system=-1, target_component=1, command=400)
    # a ground station's key of system id 1 in network 1 (protocol.networks)
    assert CommandLong(target_system=257, target_component=1, command=400).target_system == 257
    with pytest.raises(ValueError, match=r"CommandInt\.x: must fit int32"):
        CommandInt(target_system=1, target_component=1, command=192, frame=6, x=2**31)
    with pytest.raises(ValueError, match=r"CommandLong\.param3: must be finite or NaN"):
        CommandLong(target_system=1, target_component=1, command=400, param3=float("inf"))
    with pytest.raises(ValueError, match="not a final result"):
        CommandOutcome.from_mav_result(5)
    with pytest.raises(ValueError, match=r"RetryPolicy\.max_attempts"):
        RetryPolicy(max_attempts=0)
    assert RetryPolicy().timeout_for(10) == RetryPolicy().max_timeout_s
