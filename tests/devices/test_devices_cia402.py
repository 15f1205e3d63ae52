"""Statusword decoding and every transition of our CiA 402 machine, including fault reset and timeouts."""

from __future__ import annotations

import pytest

from crawlerbench.devices.cia402 import (
    CW_DISABLE_VOLTAGE,
    CW_ENABLE_OPERATION,
    CW_FAULT_RESET,
    CW_QUICK_STOP,
    CW_SHUTDOWN,
    CW_SWITCH_ON,
    Cia402Machine,
    Cia402Timeout,
    Goal,
    State,
    decode_state,
)

SW = {
    State.NOT_READY_TO_SWITCH_ON: 0x0000,
    State.SWITCH_ON_DISABLED: 0x0240,
    State.READY_TO_SWITCH_ON: 0x0231,
    State.SWITCHED_ON: 0x0233,
    State.OPERATION_ENABLED: 0x1237,
    State.QUICK_STOP_ACTIVE: 0x0217,
    State.FAULT_REACTION_ACTIVE: 0x021F,
    State.FAULT: 0x0208,
}


@pytest.mark.parametrize(("state", "sw"), list(SW.items()))
def test_decode_state(state: State, sw: int) -> None:
    assert decode_state(sw) is state


def test_decode_ignores_unrelated_bits_and_handles_none() -> None:
    assert decode_state(0x0027 | 0x1000 | 0x4000 | 0x0080) is State.OPERATION_ENABLED  # bit 12, 14, warning
    assert decode_state(0x0048) is State.UNKNOWN  # fault bit with bit 6 set: no CiA 402 state
    assert decode_state(None) is State.UNKNOWN


@pytest.mark.parametrize(
    ("state", "cw"),
    [
        (State.SWITCH_ON_DISABLED, CW_SHUTDOWN),
        (State.READY_TO_SWITCH_ON, CW_SWITCH_ON),
        (State.SWITCHED_ON, CW_ENABLE_OPERATION),
        (State.OPERATION_ENABLED, CW_ENABLE_OPERATION),
        (State.QUICK_STOP_ACTIVE, CW_DISABLE_VOLTAGE),
        (State.NOT_READY_TO_SWITCH_ON, CW_DISABLE_VOLTAGE),
        (State.FAULT_REACTION_ACTIVE, CW_DISABLE_VOLTAGE),
    ],
)
def test_enable_path_commands(state: State, cw: int) -> None:
    m = Cia402Machine(5, 1.0)
    m.set_goal(Goal.ENABLED, 0.0)
    assert m.step(SW[state], 0.01) == cw


def test_full_enable_sequence() -> None:
    m = Cia402Machine(5, 1.0)
    m.set_goal(Goal.ENABLED, 0.0)
    seq = [m.step(SW[s], 0.01 * i) for i, s in enumerate(
        [State.SWITCH_ON_DISABLED, State.READY_TO_SWITCH_ON, State.SWITCHED_ON, State.OPERATION_ENABLED])]
    assert seq == [0x06, 0x07, 0x0F, 0x0F] and m.reached


def test_fault_reset_is_a_rising_edge_of_bit7() -> None:
    m = Cia402Machine(5, 1.0)
    m.set_goal(Goal.ENABLED, 0.0)
    cws = [m.step(SW[State.FAULT], 0.01 * i) for i in range(5)]
    assert cws == [0x80, 0x00, 0x80, 0x00, 0x80]
    assert m.fault_resets == 3
    # after a previous controlword with bit 7 set, the next is low so the edge is real
    m2 = Cia402Machine(6, 1.0)
    m2.set_goal(Goal.ENABLED, 0.0)
    m2.controlword = CW_FAULT_RESET
    assert m2.step(SW[State.FAULT], 0.0) == CW_DISABLE_VOLTAGE


def test_quick_stop_then_disable() -> None:
    m = Cia402Machine(5, 1.0)
    m.set_goal(Goal.QUICK_STOP, 0.0)
    assert m.step(SW[State.OPERATION_ENABLED], 0.0) == CW_QUICK_STOP and not m.reached
    assert m.step(SW[State.QUICK_STOP_ACTIVE], 0.01) == CW_QUICK_STOP and m.reached
    m.set_goal(Goal.DISABLED, 0.02)
    assert m.step(SW[State.QUICK_STOP_ACTIVE], 0.02) == CW_DISABLE_VOLTAGE and not m.reached
    assert m.step(SW[State.SWITCH_ON_DISABLED], 0.03) == CW_DISABLE_VOLTAGE and m.reached


@pytest.mark.parametrize("state", [State.SWITCHED_ON, State.READY_TO_SWITCH_ON])
def test_quick_stop_from_not_enabled_disables(state: State) -> None:
    m = Cia402Machine(5, 1.0)
    m.set_goal(Goal.QUICK_STOP, 0.0)
    assert m.step(SW[state], 0.0) == CW_DISABLE_VOLTAGE


def test_disable_goal_always_sends_disable_voltage() -> None:
    for sw in SW.values():
        m = Cia402Machine(5, 1.0)
        m.set_goal(Goal.DISABLED, 0.0)
        assert m.step(sw, 0.0) == CW_DISABLE_VOLTAGE


@pytest.mark.parametrize("stuck", [State.SWITCH_ON_DISABLED, State.READY_TO_SWITCH_ON, State.SWITCHED_ON,
                                   State.FAULT, State.UNKNOWN])
def test_each_transition_times_out(stuck: State) -> None:
    m = Cia402Machine(7, transition_timeout_s=0.1)
    m.set_goal(Goal.ENABLED, 0.0)
    sw = SW.get(stuck)
    m.step(sw, 0.05)
    with pytest.raises(Cia402Timeout, match=r"node 7: still .* on the way to 'operation enabled'"):
        m.step(sw, 0.2)
    m.step(sw, 0.3)  # reported once; set_goal re-arms
    m.set_goal(Goal.ENABLED, 0.3)
    with pytest.raises(Cia402Timeout):
        m.step(sw, 0.45)


def test_timer_restarts_on_every_state_change() -> None:
    m = Cia402Machine(5, transition_timeout_s=0.1)
    m.set_goal(Goal.ENABLED, 0.0)
    m.step(SW[State.SWITCH_ON_DISABLED], 0.09)
    m.step(SW[State.READY_TO_SWITCH_ON], 0.18)  # 0.18 s since goal, but a new state: no timeout
    m.step(SW[State.SWITCHED_ON], 0.27)
    m.step(SW[State.OPERATION_ENABLED], 0.36)
    assert m.reached
    m.step(SW[State.OPERATION_ENABLED], 5.0)  # reached goals never time out


def test_quick_stop_timeout() -> None:
    m = Cia402Machine(5, transition_timeout_s=0.1)
    m.set_goal(Goal.QUICK_STOP, 0.0)
    m.step(SW[State.OPERATION_ENABLED], 0.0)
    with pytest.raises(Cia402Timeout, match="quick stop"):
        m.step(SW[State.OPERATION_ENABLED], 0.2)
