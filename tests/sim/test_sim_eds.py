"""The simulated EPOS4's shipped EDS, and simulated drives built from an EDS the master's constants did not write."""

from __future__ import annotations

import configparser
import io
import uuid
from pathlib import Path

import can
import numpy as np
import pytest
from canopen.objectdictionary import ODVariable
from typer.testing import CliRunner

from crawlerbench.bus import BusSettings
from crawlerbench.cli.app import app
from crawlerbench.config import load_profile, load_scenario
from crawlerbench.sim.cia402 import State
from crawlerbench.sim.epos4_eds import shipped_eds_path, sim_eds_text
from crawlerbench.sim.epos4_od import build_object_dictionary, od_from_file
from crawlerbench.sim.plant import SimulatedPlant
from crawlerbench.trial.runner import RunOptions, run_trial

pytestmark = pytest.mark.timeout(120)
ATTRS = ("data_type", "access_type", "pdo_mappable", "min", "max", "default")


def _variables(od):
    for obj in od.values():
        yield from [obj] if isinstance(obj, ODVariable) else obj.values()


class _StillPhysics:
    """The crawler at rest (no model kernels to load while the master reads the drives)."""

    theta_rad = -1.1
    theta_dot_rad_s = 0.0
    omega_rad_s = np.zeros(3)
    wheel_angle_rad = np.zeros(3)

    def step(self, torque_nm: np.ndarray, dt_s: float, scenario_t_s: float) -> None:
        pass

    def imu_rate(self, t_s: float) -> float:
        return 0.0


def _plant(channel: str, od_file: Path, **kw) -> SimulatedPlant:
    bus = can.Bus(interface="virtual", channel=channel, receive_own_messages=False)
    return SimulatedPlant(load_profile().doc, "3wd", load_scenario("nom").doc, bus, od_file=str(od_file),
                          physics=_StillPhysics(), **kw)


def test_the_shipped_eds_is_what_the_generator_writes() -> None:
    assert shipped_eds_path().read_text(encoding="utf-8") == sim_eds_text(), "run scripts/gen-sim-eds"


def test_a_drive_built_from_the_shipped_eds_has_the_built_in_dictionary(profile) -> None:
    built, added = od_from_file(str(shipped_eds_path()), profile, 6)
    reference = build_object_dictionary(profile, 6)
    assert added == []
    assert {(v.index, v.subindex) for v in _variables(built)} == {(v.index, v.subindex) for v in _variables(reference)}
    for v in _variables(reference):
        got = built[v.index] if isinstance(built[v.index], ODVariable) else built[v.index][v.subindex]
        assert [getattr(got, a) for a in ATTRS] == [getattr(v, a) for a in ATTRS], (hex(v.index), v.subindex)


def test_the_master_runs_a_trial_on_drives_built_from_the_file(tmp_path: Path) -> None:
    channel = f"cb-eds-{uuid.uuid4().hex[:8]}"
    eds = shipped_eds_path()
    with _plant(channel, eds, record=True) as plant:
        result = run_trial(RunOptions(
            setup="3wd", ctrl="open-loop", plant="hw", bus=BusSettings("virtual", channel, 1_000_000), yes=True,
            duration_s=0.5, out=tmp_path / "run", realtime=False, plots=False, od_file=str(eds), say=lambda _s: None))
        assert any(s is State.OPERATION_ENABLED for r in plant.sync_log for s in r.states.values())
    rec = result.record
    assert rec["stop_reason"] == "completed" and rec["plant"] == "sim"  # 0x5FFF says simulated, file or not


def _vendor_like_file(tmp_path: Path) -> Path:
    """The shipped EDS with another product, motor and encoder, as a vendor's file for another drive would be."""
    cp = configparser.RawConfigParser()
    cp.optionxform = str  # type: ignore[assignment]
    cp.read_string(shipped_eds_path().read_text())
    for section, value in (("1018sub2", "0x61500000"), ("3001sub1", "3500"), ("3001sub5", "30000"),
                           ("3000sub5", "2048"), ("6076", "105000")):
        cp.set(section, "DefaultValue", value)
    out = io.StringIO()
    cp.write(out)
    path = tmp_path / "epos4-50-5.eds"
    path.write_text(out.getvalue())
    return path


def test_commission_reads_what_the_file_says(tmp_path: Path) -> None:
    channel = f"cb-eds-{uuid.uuid4().hex[:8]}"
    eds = _vendor_like_file(tmp_path)
    written = tmp_path / "robot.yaml"
    with _plant(channel, eds):
        result = CliRunner().invoke(app, ["commission", "-i", "virtual", "-c", channel, "--od", str(eds),
                                          "--out", str(written)])
    assert result.exit_code == 0, result.output
    d = load_profile(written).doc.can.drive
    assert (d.product_code.value, d.nominal_current_ma.value, d.torque_constant_unm_per_a.value,
            d.motor_rated_torque_unm.value, d.encoder_increments_per_rev.value) == (0x61500000, 3500, 30000, 105000,
                                                                                    2048)


def test_plant_od_says_which_dictionary_it_serves(tmp_path: Path) -> None:
    eds = _vendor_like_file(tmp_path)
    result = CliRunner().invoke(app, ["plant", "-i", "virtual", "-c", f"cb-eds-{uuid.uuid4().hex[:8]}", "--od",
                                      str(eds), "--duration", "0.2"])
    assert result.exit_code == 0, result.output
    assert f"object dictionary: {eds}" in result.output
