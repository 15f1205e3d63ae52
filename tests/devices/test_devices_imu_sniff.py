"""imu-sniff's analysis against the simulated IMU in every supported framing, with decoys on the bus."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from crawlerbench.config.profile import ImuFraming
from crawlerbench.devices.imu_codec import ImuDecoder
from crawlerbench.devices.imu_sniff import candidates, periodic_ids, sampled_reference, step_reference, tracks
from crawlerbench.sim.imu import ImuDecoys, SimulatedImu


class _Gate:
    imu_silent = False
    imu_stuck = False

    def node_silent(self, node_id: int) -> bool:
        return False


class _Capture:
    """Stands in for the plant's network: keeps every frame the simulated devices send, with a time."""

    def __init__(self) -> None:
        self.gate = _Gate()
        self.now = 0.0
        self.frames: list[tuple[float, int, bytes]] = []

    def send_from(self, can_id: int, data: bytes, node_id: int) -> None:
        self.frames.append((self.now, can_id, bytes(data)))

    def subscribe(self, *args: object) -> None:
        pass


def _rate(t: float) -> float:
    """Still for 2 s, then a jog: up to 0.05 rad/s and back, then still again."""
    return 0.05 * math.sin(math.pi * (t - 2.0) / 3.0) if 2.0 <= t <= 5.0 else 0.0


def _capture(framing: ImuFraming, seed: int = 1) -> list[tuple[float, int, bytes]]:
    import threading

    net = _Capture()
    rng = np.random.default_rng(seed)
    imu = SimulatedImu(net, framing, 120, 43.0, lambda t: _rate(t) + rng.normal(0.0, math.sqrt(1.77e-6)),
                       threading.RLock())
    imu.nmt_state = 5  # OPERATIONAL: imu-sniff NMT-starts node 120
    decoys = ImuDecoys(net, 120, seed=seed)
    for k in range(int(7.0 / 0.005)):
        net.now = k * 0.005
        imu.poll(net.now)
        decoys.poll(net.now)
    return net.frames


FRAMINGS = [
    ImuFraming(kind="canopen-tpdo", can_id=0x1F8, byte_offset=4, dtype="int16", scale=1e-4),
    ImuFraming(kind="canopen-tpdo", can_id=0x1F8, byte_offset=2, dtype="int16", byte_order="big", scale=2e-4, sign=-1),
    ImuFraming(kind="raw", can_id=0x2A1, byte_offset=0, dtype="int32", scale=1e-6),
    ImuFraming(kind="raw", can_id=0x2A1, byte_offset=4, dtype="int32", byte_order="big", scale=1e-6, unit="deg_s"),
    ImuFraming(kind="raw", can_id=0x105, byte_offset=2, dtype="float32", scale=1.0),
    ImuFraming(kind="raw", can_id=0x105, byte_offset=0, dtype="float32", byte_order="big", scale=1.0, sign=-1),
    ImuFraming(kind="easyprofile", can_id=0x078, axis=1),
]


def test_the_scale_comes_from_the_levels_and_survives_a_late_reference() -> None:
    """A sensor with gain -5000 counts per rad/s, its frames 0.3 s behind the wheels' reference (a loaded
    machine): the least-squares slope is pulled towards zero, the levels' gain is not; its standard
    error is the hand computation sqrt(var_moving / n + var_still / n) / |level difference|."""
    from crawlerbench.devices.imu_sniff import _score

    rng = np.random.default_rng(7)
    t = np.arange(0.0, 8.0, 0.02)
    true_rate = np.where((t >= 2.0) & (t < 6.0), 0.02, 0.0)
    v = -5000.0 * true_rate + 40.0 + rng.normal(0.0, 5.0, len(t))
    late = sampled_reference(t + 0.3, true_rate)  # the reference leads the sensor by 0.3 s
    still, steady = (0.0, 1.9), (4.0, 6.0)
    level = _score(0x2A1, "raw", "int16", 0, "little", 2, t, v, still, late, steady)
    slope = _score(0x2A1, "raw", "int16", 0, "little", 2, t, v, still, late, None)
    assert level.gain == pytest.approx(-5000.0, rel=0.02)
    assert abs(slope.gain) < 0.95 * 5000.0  # what the old fit proposed: a scale 5 % too large or worse
    moving, quiet = (t >= 4.0) & (t <= 6.0), (t >= 0.0) & (t <= 1.9)
    d_v = np.mean(v[moving]) - np.mean(v[quiet])
    hand = np.sqrt(np.var(v[moving], ddof=1) / moving.sum() + np.var(v[quiet], ddof=1) / quiet.sum()) / abs(d_v)
    assert level.scale_rel_se == pytest.approx(hand, rel=1e-9)
    proposed = level.framing("raw", "measured: test")
    assert proposed.scale == pytest.approx(1 / 5000.0, rel=0.02) and proposed.sign == -1


@pytest.mark.parametrize("framing", FRAMINGS, ids=lambda f: f"{f.kind}-{f.dtype}-{f.byte_order}-{f.byte_offset}")
@pytest.mark.parametrize("reference", ["jog", "rate"])
def test_the_best_candidate_is_the_simulated_framing(framing: ImuFraming, reference: str) -> None:
    frames = _capture(framing)
    ids = periodic_ids(frames)
    assert {0x3A0, 0x3A1, 0x3A2, framing.can_id} <= {p.can_id for p in ids}  # decoys are periodic too
    counter = next(p for p in ids if p.can_id == 0x3A0)
    assert counter.rate_hz == pytest.approx(10.0, rel=0.05) and counter.dlcs == (2,)
    if reference == "jog":  # the crawler rate from the wheels, sampled at 50 Hz
        times = np.arange(0.0, 7.0, 0.02)
        ref = sampled_reference(times, np.array([_rate(t) for t in times]))
    else:  # the operator turned the sensor at about 0.03 rad/s from 2.5 s to 4.5 s
        ref = step_reference((2.5, 4.5), 0.03)
    ranked = candidates(frames, ids, (0.0, 1.9), ref)
    best = ranked[0]
    assert tracks(best), [c.describe() for c in ranked[:5]]
    assert best.can_id == framing.can_id
    if framing.kind == "easyprofile":
        assert best.kind == "easyprofile" and best.axis == framing.axis
    else:
        assert (best.dtype, best.byte_offset, best.byte_order) == (framing.dtype, framing.byte_offset,
                                                                   framing.byte_order)
    proposed = best.framing("raw" if framing.kind != "easyprofile" else "easyprofile", "measured: test")
    assert proposed.sign == framing.sign
    if reference == "jog":  # the fit recovers the scale: decoding with it gives the rate back
        dec = ImuDecoder(proposed.model_copy(update={"kind": "raw"}) if proposed.kind != "easyprofile" else proposed)
        got = [(t, r) for t, i, d in frames if (r := dec.feed(i, d, t)) is not None]
        err = [r - _rate(t) for t, r in got]
        assert np.sqrt(np.mean(np.square(err))) < 0.003  # the gyro's own noise is 0.0013 rad/s
    for decoy in (0x3A0, 0x3A1, 0x3A2):  # no decoy field tracks the motion
        assert not any(tracks(c) for c in ranked if c.can_id == decoy)


@pytest.mark.timeout(180)
def test_imu_sniff_jogs_the_simulated_crawler_and_writes_a_profile_that_reads_the_imu(profile, cli, tmp_path):
    import time
    import uuid

    import can
    import yaml

    from crawlerbench.bus import BusSettings
    from crawlerbench.config import load_profile, load_scenario
    from crawlerbench.devices.bench import Bench
    from crawlerbench.sim.plant import SimulatedPlant

    truth = ImuFraming(kind="raw", can_id=0x2A1, byte_offset=4, dtype="int32", byte_order="big", scale=2e-6, sign=-1)
    robot = profile.model_copy(update={"can": profile.can.model_copy(update={"imu": truth})})
    channel = f"cb-sniff-{uuid.uuid4().hex[:8]}"
    plant = SimulatedPlant(robot, "3wd", load_scenario("nom").doc, can.Bus(interface="virtual", channel=channel),
                           imu_decoys=True).start()
    out = tmp_path / "sniffed.yaml"
    bus = ["-i", "virtual", "-c", channel]
    try:
        assert cli("imu-sniff", *bus, "--jog", "--no-input")[0] == 2  # moving needs --yes
        code, stdout, stderr = cli("imu-sniff", *bus, "--jog", "--yes", "--no-input", "--still-s", "1.5",
                                   "--motion-s", "2", "--out", str(out), "--json")
        assert code == 0, stderr
        doc = json.loads(stdout)
        listed = {p["can_id"] for p in doc["periodic"]}
        assert {0x2A1, 0x3A0, 0x3A1, 0x3A2} <= listed and not listed & {0x185, 0x285, 0x705, 0x80}
        best_r = abs(doc["candidates"][0]["correlation"])
        decoy_r = [abs(c["correlation"]) for c in doc["candidates"] if c["can_id"] != 0x2A1]
        assert all(r < best_r - 0.2 for r in decoy_r)
        imu = yaml.safe_load(out.read_text())["can"]["imu"]
        assert {k: imu[k] for k in ("kind", "can_id", "byte_offset", "dtype", "byte_order", "sign")} == {
            "kind": "raw", "can_id": 0x2A1, "byte_offset": 4, "dtype": "int32", "byte_order": "big", "sign": -1}
        assert imu["scale"] == pytest.approx(2e-6, rel=0.1) and imu["source"].startswith("measured:")
        assert "can_id: 0x2A1" in out.read_text()  # written in hex, as users write COB-IDs
        assert all(d.status().state.name == "SWITCH_ON_DISABLED" for d in plant.drives.values())  # stopped
        # the written profile reads the IMU: the bench's bring-up waits for samples in that framing
        with Bench.open(BusSettings("virtual", channel, None), load_profile(out).doc, "3wd") as bench:
            bench.bring_up()
            time.sleep(0.1)
            assert not bench.read().imu_stale
    finally:
        plant.stop()


def test_imu_sniff_refuses_bad_options(cli, tmp_path):
    assert cli("imu-sniff", "--still-s", "0")[0] == 2
    assert cli("imu-sniff", "--jog", "--rate", "0.1", "--yes")[0] == 2
    assert cli("imu-sniff", "--rate", "0")[0] == 2
    existing = tmp_path / "p.yaml"
    existing.write_text("x")
    code, _, stderr = cli("imu-sniff", "--out", str(existing), "--no-input")
    assert code == 2 and "file exists" in stderr and existing.read_text() == "x"


@pytest.mark.timeout(120)
def test_a_signal_during_the_jog_of_imu_sniff_stops_the_drives_and_writes_nothing(profile, cli, tmp_path):
    """As in run: SIGTERM while imu-sniff jogs the crawler ends the motion in the safe stop, exit 130, and
    no profile is written from a capture that was cut short."""
    import signal
    import threading
    import time
    import uuid

    import can
    from plant_signals import signal_when

    from crawlerbench.config import load_scenario
    from crawlerbench.sim.plant import SimulatedPlant

    channel = f"cb-sniffsig-{uuid.uuid4().hex[:8]}"
    plant = SimulatedPlant(profile, "3wd", load_scenario("nom").doc, can.Bus(interface="virtual", channel=channel)
                           ).start()
    out = tmp_path / "sniffed.yaml"
    seen: list[str] = []
    sender = threading.Thread(target=signal_when, args=(plant, [(signal.SIGTERM, "torque")], seen), daemon=True)
    try:
        sender.start()
        code, stdout, stderr = cli("imu-sniff", "-i", "virtual", "-c", channel, "--jog", "--yes", "--no-input",
                                   "--still-s", "1", "--motion-s", "5", "--out", str(out))
        sender.join(10)
        assert seen == ["SIGTERM at torque"] and code == 130, stdout + stderr
        time.sleep(0.2)
        for node, d in plant.drives.items():
            status = d.status()
            assert status.state.name == "SWITCH_ON_DISABLED" and status.applied_torque_nm == 0.0, (node, status)
        assert not out.exists()
    finally:
        plant.stop()
