"""The CiA 402 power state machine of a simulated drive: controlword in, statusword and torque gate out.

Pure logic, no bus and no clock: the drive feeds it controlwords, faults and elapsed time, and asks it
whether torque may flow. Quick stop starts the drive's own ramp (``ramping``; the drive brakes its motor
along the quick-stop deceleration and calls ``end_ramp`` at standstill); 0x605A decides whether the
drive then stays in QUICK STOP ACTIVE (5, 6) or drops to SWITCH ON DISABLED (1, 2); 0 cuts at once.
"""

from __future__ import annotations

from enum import StrEnum

from ..protocol.cia402 import (
    CW_FAULT_RESET,
    CYCLIC_SYNC_MODES,
    STATE_MASKS,
    SW_REMOTE,
    SW_TARGET_FOLLOWED,
    SW_TARGET_REACHED,
    SW_VOLTAGE_ENABLED,
)

NOT_READY = "NOT READY TO SWITCH ON"
SWITCH_ON_DISABLED = "SWITCH ON DISABLED"
READY_TO_SWITCH_ON = "READY TO SWITCH ON"
SWITCHED_ON = "SWITCHED ON"
OPERATION_ENABLED = "OPERATION ENABLED"
QUICK_STOP_ACTIVE = "QUICK STOP ACTIVE"
FAULT_REACTION_ACTIVE = "FAULT REACTION ACTIVE"
FAULT = "FAULT"


class State(StrEnum):
    """The eight CiA 402 states, named as canopen.BaseNode402 names them."""

    NOT_READY = NOT_READY
    SWITCH_ON_DISABLED = SWITCH_ON_DISABLED
    READY_TO_SWITCH_ON = READY_TO_SWITCH_ON
    SWITCHED_ON = SWITCHED_ON
    OPERATION_ENABLED = OPERATION_ENABLED
    QUICK_STOP_ACTIVE = QUICK_STOP_ACTIVE
    FAULT_REACTION_ACTIVE = FAULT_REACTION_ACTIVE
    FAULT = FAULT


_POWERED = {State.READY_TO_SWITCH_ON, State.SWITCHED_ON, State.OPERATION_ENABLED, State.QUICK_STOP_ACTIVE,
            State.FAULT_REACTION_ACTIVE}
# each state's statusword: the shared decode table's value, plus bit 4 (voltage enabled) where powered
# (bit 5, quick stop inactive, is part of the table's value for the states that have it)
_STATUS_BITS = {
    state: STATE_MASKS[state.value][1] | (SW_VOLTAGE_ENABLED if state in _POWERED else 0) for state in State
}


class Cia402:
    """One drive's power state; ``torque_gate`` is the factor (0..1) applied to the commanded torque."""

    def __init__(self) -> None:
        self.state = State.NOT_READY
        self.quick_stop_option = 6
        self.torque_gate = 0.0
        self.ramping = False  # in QUICK STOP ACTIVE, the drive's own braking ramp is still running
        self._last_cw = 0
        self._qs_stay = True

    def power_on(self) -> None:
        """Self-test passed: the drive waits in SWITCH ON DISABLED (transitions 0 and 1)."""
        self.state = State.SWITCH_ON_DISABLED
        self.torque_gate = 0.0
        self.ramping = False
        self._last_cw = 0

    def controlword(self, cw: int) -> None:
        """Apply a controlword (CiA 402 Table 'device control commands'); bit 7 acts on its rising edge."""
        rising_reset = bool(cw & CW_FAULT_RESET) and not (self._last_cw & CW_FAULT_RESET)
        self._last_cw = cw
        s = self.state
        if s in (State.FAULT, State.FAULT_REACTION_ACTIVE):
            if s == State.FAULT and rising_reset:
                self.state = State.SWITCH_ON_DISABLED
            return
        if s == State.NOT_READY:
            return
        disable_voltage = not cw & 0x02
        quick_stop = (cw & 0x06) == 0x02
        shutdown = (cw & 0x87) == 0x06
        switch_on = (cw & 0x8F) == 0x07
        enable = (cw & 0x8F) == 0x0F
        if s == State.SWITCH_ON_DISABLED:
            if shutdown:
                self.state = State.READY_TO_SWITCH_ON
        elif s in (State.READY_TO_SWITCH_ON, State.SWITCHED_ON):
            if disable_voltage or quick_stop:
                self.state = State.SWITCH_ON_DISABLED
            elif shutdown:
                self.state = State.READY_TO_SWITCH_ON
            elif switch_on:
                self.state = State.SWITCHED_ON
            elif enable:
                self._enable()
        elif s == State.OPERATION_ENABLED:
            if disable_voltage:
                self._off(State.SWITCH_ON_DISABLED)
            elif quick_stop:
                self.start_quick_stop()
            elif shutdown:
                self._off(State.READY_TO_SWITCH_ON)
            elif switch_on:
                self._off(State.SWITCHED_ON)
        elif s == State.QUICK_STOP_ACTIVE:
            if disable_voltage:
                self._off(State.SWITCH_ON_DISABLED)
            elif enable and self._qs_stay and not self.ramping:
                self._enable()

    def _enable(self) -> None:
        self.state = State.OPERATION_ENABLED
        self.torque_gate = 1.0

    def _off(self, state: State) -> None:
        self.state = state
        self.torque_gate = 0.0
        self.ramping = False

    def start_quick_stop(self) -> None:
        """Quick stop per 0x605A: 0 = torque off at once; 1/2 ramp then disable; 5/6 ramp and stay."""
        if self.state != State.OPERATION_ENABLED:
            if self.state in (State.READY_TO_SWITCH_ON, State.SWITCHED_ON):
                self.state = State.SWITCH_ON_DISABLED
            return
        option = self.quick_stop_option
        if option == 0:
            self._off(State.SWITCH_ON_DISABLED)
            return
        self._qs_stay = option >= 5
        self.state = State.QUICK_STOP_ACTIVE
        self.torque_gate = 0.0  # the command no longer acts: the drive brakes on its own ramp
        self.ramping = True

    def disable_voltage(self) -> None:
        """Communication-loss action 2 (0x6007): power stage off, torque gone at once."""
        if self.state not in (State.FAULT, State.FAULT_REACTION_ACTIVE, State.NOT_READY):
            self._off(State.SWITCH_ON_DISABLED)

    def fault(self) -> None:
        """A drive fault: torque off at once, FAULT until a fault reset (bit 7 rising edge)."""
        self.state = State.FAULT
        self.torque_gate = 0.0
        self.ramping = False

    def end_ramp(self) -> None:
        """The drive reached standstill on its quick-stop ramp: stay (5, 6) or drop to SWITCH ON DISABLED."""
        if self.state != State.QUICK_STOP_ACTIVE or not self.ramping:
            return
        self.ramping = False
        if not self._qs_stay:
            self.state = State.SWITCH_ON_DISABLED

    def statusword(self, mode_display: int) -> int:
        sw = _STATUS_BITS[self.state] | SW_REMOTE
        if self.state == State.OPERATION_ENABLED and mode_display in CYCLIC_SYNC_MODES:
            sw |= SW_TARGET_FOLLOWED | SW_TARGET_REACHED
        if self.state == State.QUICK_STOP_ACTIVE and not self.ramping:
            sw |= SW_TARGET_REACHED
        return sw
