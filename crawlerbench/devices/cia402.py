"""A small CiA 402 state machine of our own, stepped once per cycle by the caller.

It never sends anything: ``step(statusword, now_s)`` returns the controlword for this cycle's RPDO.
Every transition has its own timeout (the timer restarts whenever the drive's state changes), so a
drive that does not follow is reported instead of waited for. Fault reset is a rising edge of bit 7:
a cycle with bit 7 clear, then one with it set.
"""

from __future__ import annotations

import enum

from ..errors import BusError
from ..protocol.cia402 import (
    CW_DISABLE_VOLTAGE,
    CW_ENABLE_OPERATION,
    CW_FAULT_RESET,
    CW_QUICK_STOP,
    CW_SHUTDOWN,
    CW_SWITCH_ON,
    SW_TARGET_FOLLOWED,
    state_name,
)

__all__ = ["SW_TARGET_FOLLOWED", "Cia402Machine", "Cia402Timeout", "Goal", "State", "decode_state"]


class State(enum.Enum):
    NOT_READY_TO_SWITCH_ON = "not ready to switch on"
    SWITCH_ON_DISABLED = "switch on disabled"
    READY_TO_SWITCH_ON = "ready to switch on"
    SWITCHED_ON = "switched on"
    OPERATION_ENABLED = "operation enabled"
    QUICK_STOP_ACTIVE = "quick stop active"
    FAULT_REACTION_ACTIVE = "fault reaction active"
    FAULT = "fault"
    UNKNOWN = "unknown (no or undefined statusword)"


_BY_NAME = {
    "NOT READY TO SWITCH ON": State.NOT_READY_TO_SWITCH_ON,
    "SWITCH ON DISABLED": State.SWITCH_ON_DISABLED,
    "READY TO SWITCH ON": State.READY_TO_SWITCH_ON,
    "SWITCHED ON": State.SWITCHED_ON,
    "OPERATION ENABLED": State.OPERATION_ENABLED,
    "QUICK STOP ACTIVE": State.QUICK_STOP_ACTIVE,
    "FAULT REACTION ACTIVE": State.FAULT_REACTION_ACTIVE,
    "FAULT": State.FAULT,
}


def decode_state(statusword: int | None) -> State:
    """The CiA 402 state a statusword reports (UNKNOWN for None or an undefined bit pattern)."""
    if statusword is None:
        return State.UNKNOWN
    return _BY_NAME.get(state_name(statusword) or "", State.UNKNOWN)


class Goal(enum.Enum):
    ENABLED = "operation enabled"
    DISABLED = "switch on disabled"
    QUICK_STOP = "quick stop"


_GOAL_REACHED = {
    Goal.ENABLED: {State.OPERATION_ENABLED},
    Goal.DISABLED: {State.SWITCH_ON_DISABLED, State.NOT_READY_TO_SWITCH_ON, State.FAULT},
    Goal.QUICK_STOP: {State.QUICK_STOP_ACTIVE, State.SWITCH_ON_DISABLED, State.FAULT},
}

_ENABLE_PATH = {
    State.SWITCH_ON_DISABLED: CW_SHUTDOWN,
    State.READY_TO_SWITCH_ON: CW_SWITCH_ON,
    State.SWITCHED_ON: CW_ENABLE_OPERATION,
    State.OPERATION_ENABLED: CW_ENABLE_OPERATION,
    State.QUICK_STOP_ACTIVE: CW_DISABLE_VOLTAGE,  # leave quick stop via switch on disabled
    State.NOT_READY_TO_SWITCH_ON: CW_DISABLE_VOLTAGE,  # the drive leaves this state by itself
    State.FAULT_REACTION_ACTIVE: CW_DISABLE_VOLTAGE,
    State.UNKNOWN: CW_DISABLE_VOLTAGE,
}


class Cia402Timeout(BusError):
    """A drive stayed in one state longer than the transition timeout while a goal was pending."""


class Cia402Machine:
    """Steps one drive towards a goal (enabled, disabled, quick stop) one controlword per cycle."""

    def __init__(self, node_id: int, transition_timeout_s: float = 0.5):
        self.node_id = node_id
        self.transition_timeout_s = transition_timeout_s
        self.goal = Goal.DISABLED
        self.state = State.UNKNOWN
        self.controlword = CW_DISABLE_VOLTAGE
        self.fault_resets = 0
        self._since_s: float | None = None
        self._timing = False

    def set_goal(self, goal: Goal, now_s: float) -> None:
        """Aim for ``goal``; the first transition's timeout starts now."""
        if goal is not self.goal or not self.reached:
            self.goal = goal
            self._since_s = now_s
            self._timing = True

    @property
    def reached(self) -> bool:
        return self.state in _GOAL_REACHED[self.goal]

    def step(self, statusword: int | None, now_s: float) -> int:
        """The controlword for this cycle given the latest statusword; raises Cia402Timeout."""
        state = decode_state(statusword)
        if state is not self.state or self._since_s is None:
            self.state = state
            self._since_s = now_s
        if self.reached:
            self._timing = False
        elif self._timing and now_s - self._since_s > self.transition_timeout_s:
            self._timing = False  # report once; set_goal re-arms
            raise Cia402Timeout(
                f"node {self.node_id}: still '{state.value}' after {now_s - self._since_s:.2f} s "
                f"(transition timeout {self.transition_timeout_s:g} s) on the way to '{self.goal.value}'"
            )
        self.controlword = self._command(state)
        return self.controlword

    def _command(self, state: State) -> int:
        if self.goal is Goal.DISABLED:
            return CW_DISABLE_VOLTAGE
        if self.goal is Goal.QUICK_STOP:
            if state in (State.QUICK_STOP_ACTIVE, State.OPERATION_ENABLED, State.UNKNOWN):
                return CW_QUICK_STOP
            return CW_DISABLE_VOLTAGE
        if state is State.FAULT:
            if self.controlword & CW_FAULT_RESET:
                return CW_DISABLE_VOLTAGE  # bit 7 low for a cycle so the next 0x80 is a rising edge
            self.fault_resets += 1
            return CW_FAULT_RESET
        return _ENABLE_PATH[state]
