"""Running trials on the in-process simulated plant and checking the safe stop from the plant's side."""

from __future__ import annotations

from pathlib import Path

from crawlerbench.config.scenario import Fault
from crawlerbench.sim.cia402 import State
from crawlerbench.trial.runner import RunOptions, TrialResult, run_trial

OFF_STATES = {State.SWITCH_ON_DISABLED, State.READY_TO_SWITCH_ON, State.SWITCHED_ON, State.QUICK_STOP_ACTIVE,
              State.FAULT, State.NOT_READY}


def run_sim(tmp_path: Path, *, faults: tuple[Fault, ...] = (), ctrl: str = "open-loop", setup: str = "3wd",
            scenario: str = "nom", duration_s: float = 2.0, fast: bool = True, wrapper=None, on_plant=None,
            plots: bool = False, **kw) -> tuple[TrialResult, object]:
    plants: list = []

    def seen(plant: object) -> None:
        plants.append(plant)
        if on_plant is not None:
            on_plant(plant)
    opts = RunOptions(
        setup=setup, ctrl=ctrl, scenario=scenario, plant="sim", fast=fast, duration_s=duration_s,
        out=tmp_path / "run", no_input=True, realtime=False, plots=plots, faults=list(faults), sim_record=True,
        on_plant=seen, controller_wrapper=wrapper, say=lambda _s: None, **kw,
    )
    return run_trial(opts), plants[0]


def assert_stopped_safely(result: TrialResult, plant, *, silent_nodes: tuple[int, ...] = (),
                          faulted_nodes: tuple[int, ...] = ()) -> None:
    """From the simulated drives' own state: zero torque from the first stop SYNC on, every drive off.

    A node that fell silent cannot hear the master; its own heartbeat consumer must have stopped it.
    A drive in FAULT keeps the fault latched (its power stage is off) until an operator resets it.
    """
    rec = result.record
    k = rec["sync_at_stop"]
    rows = {r.sync_index: r for r in plant.sync_log}
    if set(silent_nodes) != set(plant.drives):  # with the whole bus down no SYNC can arrive
        assert k in rows and k + 1 in rows, "the stop began with a SYNC the plant saw"
        for node, torque in rows[k + 1].torque_nm.items():
            if node not in silent_nodes:
                assert torque == 0.0, f"node {node} still applied {torque} Nm one cycle after the stop began"
    for node, drive in plant.drives.items():
        assert drive.applied_torque_nm == 0.0, f"node {node} ended with torque applied"
        assert drive.cia.state in OFF_STATES, f"node {node} ended in {drive.cia.state}"
        if node in faulted_nodes:  # a drive fault stays latched for the operator to see; power stage off
            assert drive.cia.state is State.FAULT, f"node {node} ended in {drive.cia.state}"
        elif node not in silent_nodes:
            assert drive.cia.state is State.SWITCH_ON_DISABLED, f"node {node} ended in {drive.cia.state}"
    assert (result.out_dir / "record.json").is_file()
