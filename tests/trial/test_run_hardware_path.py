"""The hardware path of `run`, exercised against a simulated plant that pretends to be hardware:
the operator's confirmation gates enabling, --plant hw never falls back, mixed buses are refused."""

from __future__ import annotations

import itertools
import os

import can
import pytest

from crawlerbench.bus import BusSettings
from crawlerbench.config import load_profile, load_scenario
from crawlerbench.sim.cia402 import State
from crawlerbench.sim.plant import SimulatedPlant
from crawlerbench.trial import runner
from crawlerbench.trial.runner import RunOptions, TrialError, run_trial

pytestmark = pytest.mark.timeout(120)
_counter = itertools.count()


@pytest.fixture()
def hardware(monkeypatch):
    """A simulated plant on its own virtual channel, whose drives the runner takes for real ones."""
    channel = f"hw-{os.getpid()}-{next(_counter)}"
    profile = load_profile().doc
    plant = SimulatedPlant(profile, "3wd", load_scenario("nom").doc,
                           can.Bus(interface="virtual", channel=channel), record=True).start()
    monkeypatch.setattr(runner, "_is_simulated_drive", lambda bench: False)
    yield plant, BusSettings(interface="virtual", channel=channel, bitrate=1_000_000)
    plant.stop()


def opts(bus, tmp_path, **kw) -> RunOptions:
    base = dict(setup="3wd", ctrl="open-loop", scenario="nom", plant="hw", bus=bus, duration_s=0.5,
                out=tmp_path / "run", realtime=False, plots=False, say=lambda _s: None)
    base.update(kw)
    return RunOptions(**base)


def ever_enabled(plant) -> bool:
    return any(s is State.OPERATION_ENABLED for r in plant.sync_log for s in r.states.values())


def test_operator_says_no_nothing_is_enabled_and_nothing_written(hardware, tmp_path):
    plant, bus = hardware
    asked = []
    with pytest.raises(TrialError, match="not confirmed"):
        run_trial(opts(bus, tmp_path, confirm=lambda q: asked.append(q) or False))
    assert asked and "Enable drives 5, 6, 7" in asked[0]
    assert not ever_enabled(plant)
    assert not (tmp_path / "run").exists()


def test_no_input_on_hardware_needs_yes(hardware, tmp_path):
    plant, bus = hardware
    with pytest.raises(TrialError, match="--yes"):
        run_trial(opts(bus, tmp_path, no_input=True))
    assert not ever_enabled(plant)


def test_confirmed_run_on_hardware(hardware, tmp_path):
    plant, bus = hardware
    result = run_trial(opts(bus, tmp_path, confirm=lambda q: True))
    assert result.record["plant"] == "hardware" and result.record["stop_reason"] == "completed"
    assert ever_enabled(plant)
    assert all(d.cia.state is State.SWITCH_ON_DISABLED for d in plant.drives.values())


def test_hw_never_falls_back_to_simulation(tmp_path):
    bus = BusSettings(interface="virtual", channel=f"nobody-{os.getpid()}", bitrate=1_000_000)
    with pytest.raises(TrialError, match="do not answer") as exc:
        run_trial(opts(bus, tmp_path, yes=True))
    assert exc.value.exit_code == 3
    assert not (tmp_path / "run").exists()


def test_auto_refuses_a_bus_with_only_some_drives(hardware, tmp_path):
    plant, bus = hardware
    plant.gate.dropped_nodes = {6}  # drivetrain 2 absent from the bus
    with pytest.raises(TrialError, match="Mixed hardware is never simulated around") as exc:
        run_trial(opts(bus, tmp_path, plant="auto", yes=True))
    assert exc.value.exit_code == 3
    assert not ever_enabled(plant)


def test_a_simulated_drive_is_never_recorded_as_hardware(tmp_path, monkeypatch):
    """Without the monkeypatch: the drives' own identity (0x5FFF) makes the record say sim."""
    channel = f"honest-{os.getpid()}"
    plant = SimulatedPlant(load_profile().doc, "3wd", load_scenario("nom").doc,
                           can.Bus(interface="virtual", channel=channel)).start()
    try:
        bus = BusSettings(interface="virtual", channel=channel, bitrate=1_000_000)
        result = run_trial(opts(bus, tmp_path, yes=True, no_input=True))
    finally:
        plant.stop()
    assert result.record["plant"] == "sim" and result.record["stop_reason"] == "completed"
