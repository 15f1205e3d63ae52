"""`commission`: read the drives of a simulated plant whose data differ from the profile, write a profile."""

from __future__ import annotations

import datetime
import json
from pathlib import Path

import can
import numpy as np
import pytest
from typer.testing import CliRunner

from crawlerbench.bus import BusSettings, connect_network
from crawlerbench.cli.app import app
from crawlerbench.config import load_profile, load_scenario
from crawlerbench.config.edit import set_sourced
from crawlerbench.config.loader import builtin_dir
from crawlerbench.devices.epos4 import DriveMismatchError, Epos4Drive
from crawlerbench.protocol import objects as od
from crawlerbench.sim.plant import SimulatedPlant

pytestmark = pytest.mark.timeout(60)

BUILTIN = builtin_dir("profiles") / "lab-crawler.yaml"
OTHER = {  # an EPOS4 50/5 with another motor and encoder than the built-in profile states
    "product_code": (0x61500000, "measured: test, EPOS4 50/5", True),
    "revision": (0x01700000, "measured: test", True),
    "motor_rated_torque_unm": (105000, "measured: test", False),
    "nominal_current_ma": (3500, "measured: test", False),
    "torque_constant_unm_per_a": (30000, "measured: test", False),
    "encoder_increments_per_rev": (2048, "measured: test", False),
}


class _StillPhysics:
    """The crawler at rest: commissioning reads objects, nothing moves."""

    theta_rad = -1.1
    theta_dot_rad_s = 0.0
    omega_rad_s = np.zeros(3)
    wheel_angle_rad = np.zeros(3)

    def step(self, torque_nm: np.ndarray, dt_s: float, scenario_t_s: float) -> None:
        pass

    def imu_rate(self, t_s: float) -> float:
        return 0.0


@pytest.fixture
def other_profile_path(tmp_path: Path) -> Path:
    path = tmp_path / "robot.yaml"
    path.write_text(set_sourced(BUILTIN.read_text(), ("can", "drive"), OTHER, str(BUILTIN)))
    return path


@pytest.fixture
def plant(channel: str, other_profile_path: Path):
    prof = load_profile(other_profile_path).doc
    bus = can.Bus(interface="virtual", channel=channel, receive_own_messages=False)
    p = SimulatedPlant(prof, "3wd", load_scenario("nom").doc, bus, physics=_StillPhysics())
    p.start()
    yield p
    p.stop()


def _commission(channel: str, *args: str):
    return CliRunner().invoke(app, ["commission", "-i", "virtual", "-c", channel, *args])


def test_commission_writes_a_profile_the_drives_accept(plant, channel: str, tmp_path: Path) -> None:
    out = tmp_path / "written.yaml"
    result = _commission(channel, "--out", str(out))
    assert result.exit_code == 0, result.output
    assert f"wrote {out}: " in result.stdout
    written = load_profile(out).doc
    d = written.can.drive
    for name, (value, _, _) in OTHER.items():
        assert getattr(d, name).value == value, name
    today = datetime.date.today().isoformat()
    assert d.torque_constant_unm_per_a.source == f"drive: read from node 5 on {today} (nodes 6, 7 agree)"
    assert d.comm_loss_action.value == 3 and d.comm_loss_action.source.startswith("datasheet")  # never from a drive
    text = out.read_text()
    assert "# " in text and text.count("\n") == BUILTIN.read_text().count("\n")  # comments and layout kept
    builtin = load_profile(BUILTIN).doc
    assert written.model_dump(exclude={"can"}) == builtin.model_dump(exclude={"can"})
    net = connect_network(BusSettings("virtual", channel, None))
    try:
        Epos4Drive(net, 6, written, "3wd").check_identity()  # the bench's own check accepts the drive
        with pytest.raises(DriveMismatchError):
            Epos4Drive(net, 7, builtin, "3wd").check_identity()
    finally:
        net.disconnect()


def test_commission_json_and_no_overwrite_without_force(plant, channel: str, tmp_path: Path) -> None:
    out = tmp_path / "exists.yaml"
    out.write_text("keep me\n")
    result = _commission(channel, "--out", str(out))
    assert result.exit_code == 2 and "--force" in result.output and out.read_text() == "keep me\n"
    result = _commission(channel, "--out", str(out), "--force", "--json")
    assert result.exit_code == 0, result.output
    doc = json.loads(result.stdout)
    assert doc["ok"] and doc["written"] == str(out) and not doc["problems"]
    assert doc["updates"]["nominal_current_ma"]["value"] == 3500
    assert [n["node_id"] for n in doc["nodes"]] == [5, 6, 7]
    assert doc["nodes"][0]["values"]["axis_config_misc"] == 0 and "max_torque_permille" in doc["nodes"][0]["absent"]
    assert any("can.drive.product_code" in c for c in doc["changes"])
    assert load_profile(out).doc.can.drive.product_code.value == 0x61500000


def test_a_drivetrain_with_other_motor_data_is_named_and_nothing_written(plant, channel: str, tmp_path: Path) -> None:
    plant.drives[7]._store(od.MOTOR_DATA, 5, 31000)  # drivetrain 3 has another motor (0x6076 follows)
    out = tmp_path / "no.yaml"
    result = _commission(channel, "--out", str(out))
    assert result.exit_code == 1, result.output
    assert "drives disagree on 0x3001:05 torque constant µNm/A: node 7 (drivetrain 3) reports 31000, the others " \
           "30000" in result.stdout
    assert "0x6076:00 motor rated torque µNm: node 7 (drivetrain 3) reports 108500" in result.stdout
    assert "not written" in result.stdout and not out.exists()


def test_a_missing_drive_is_exit_3(make_peers, channel: str) -> None:
    make_peers(node_ids=(5, 7), imu=False)
    result = _commission(channel, "--timeout", "0.2", "--json")
    assert result.exit_code == 3, result.output
    doc = json.loads(result.stdout)
    assert doc["missing"] == [doc["nodes"][1]["error"]] and "node 6 (drivetrain 2): no answer" in doc["missing"][0]


def test_a_drive_whose_motor_data_no_profile_can_hold_is_refused(make_peers, channel: str) -> None:
    make_peers(imu=False, rated_torque=85000, nominal_current=3000, torque_constant=28300)  # 84,900 != 85,000
    result = _commission(channel, "--timeout", "0.3")
    assert result.exit_code == 1, result.output
    assert "node 5 (drivetrain 1): 0x6076 motor rated torque 85000 µNm differs from 0x3001:01 x 0x3001:05 / 1000" \
           in result.stdout


def test_commission_on_a_bus_that_does_not_open_is_exit_3() -> None:
    result = CliRunner().invoke(app, ["commission", "-i", "socketcan", "-c", "nosuchcan9"])
    assert result.exit_code == 3 and "Traceback" not in result.output
