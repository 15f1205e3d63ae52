"""The first day on a robot, as separate processes: plant → commission → jog → imu-sniff → run --plant hw.

Run by tests/commissioning/test_commissioning_netns.py *inside* a private loopback-only network
namespace (udp_multicast) and by tests/vcan/test_vcan_commissioning.py on vcan0. The simulated robot
differs from the built-in profile in its drive data (commission must read them), drivetrain 2 is
mounted mirrored and drive 7's polarity is inverted (jog must find both), and its IMU sends another
framing among decoy frames (imu-sniff must find it). Writes result.json into WORKDIR.

usage: python flow.py WORKDIR INTERFACE CHANNEL [--rate-hz HZ] [--plant-arg ARG]... [--run-arg ARG]...
                      [--step-timeout-s S]
(the vcan tier's emulated VM runs the robot at 10 Hz against a lock-step plant, as its other trials)
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import yaml

from crawlerbench.config.loader import builtin_dir

CB = [sys.executable, "-m", "crawlerbench.cli.app"]
ROBOT_IMU = {"kind": "raw", "can_id": 0x2A1, "byte_offset": 4, "dtype": "int32", "byte_order": "big",
             "scale": 2.0e-6, "unit": "rad_s", "sign": -1, "source": "guess: the simulated robot's own framing"}


def only_loopback() -> list[str]:
    """The namespace's interfaces: must be just lo, or nothing may be sent."""
    out = subprocess.run(["ip", "-o", "link"], capture_output=True, text=True, check=True).stdout
    return [line.split(":")[1].strip().split("@")[0] for line in out.splitlines() if line.strip()]


def with_rate(doc: dict, rate_hz: float | None) -> dict:
    """The profile's loop rate for this run of the flow (the emulated VM's 10 Hz), else the built-in 50 Hz."""
    if rate_hz is not None:
        doc["controllers"]["rate_hz"] = {"value": rate_hz, "source": "convention: the test machine's loop rate"}
    return doc


def robot_profile(path: Path, rate_hz: float | None) -> None:
    doc = with_rate(yaml.safe_load((builtin_dir("profiles") / "lab-crawler.yaml").read_text()), rate_hz)
    drive = doc["can"]["drive"]  # another motor: commission must read these from the drives
    drive["nominal_current_ma"] = {"value": 3000, "source": "guess: the simulated robot's motor"}
    drive["torque_constant_unm_per_a"] = {"value": 30000, "source": "guess: the simulated robot's motor"}
    drive["motor_rated_torque_unm"] = {"value": 90000, "source": "derived: 3000 mA x 30000 uNm/A / 1000"}
    for t in doc["drivetrains"]:
        if t["drivetrain"] == 2:
            t["direction"] = {"value": -1, "source": "guess: the simulated robot's mirrored drivetrain"}
        if t["drivetrain"] == 3:
            t["polarity"] = {"value": 1, "source": "guess: the simulated robot's drive 7 inverts its motor"}
    doc["can"]["imu"] = ROBOT_IMU
    doc["name"] = "simulated-robot"
    path.write_text(yaml.safe_dump(doc, sort_keys=False))


STARVED = ("no TPDO1 for", "heartbeat lost", "No SDO response")  # a loaded machine starved a process


def step(name: str, args: list[str], work: Path, log: dict, timeout_s: float) -> subprocess.CompletedProcess:
    """Run one command; once more (recorded in ``retried``) when it stopped safely because this shared
    machine starved a process (a watchdog fault), never for a verdict."""
    for attempt in range(2):
        t0 = time.monotonic()
        proc = subprocess.run([*CB, *args], cwd=work, capture_output=True, text=True, timeout=timeout_s,
                              stdin=subprocess.DEVNULL)
        log[name] = {"rc": proc.returncode, "stdout": proc.stdout[-6000:], "stderr": proc.stderr[-3000:],
                     "s": round(time.monotonic() - t0, 1), "retried": attempt}
        if not any(text in proc.stderr for text in STARVED):
            break
    return proc


def run_flow(work: Path, bus: list[str], log: dict, opts: argparse.Namespace) -> None:
    robot_profile(work / "robot.yaml", opts.rate_hz)
    plant = subprocess.Popen([*CB, "plant", *bus, "--profile", "robot.yaml", "--imu-decoys", "--status-file",
                              "status.json", *opts.plant_arg], cwd=work, stdin=subprocess.DEVNULL,
                             stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    t = opts.step_timeout_s
    try:
        deadline = time.monotonic() + t
        while not (work / "status.json").exists() and time.monotonic() < deadline and plant.poll() is None:
            time.sleep(0.1)
        base = yaml.safe_load((builtin_dir("profiles") / "lab-crawler.yaml").read_text())
        (work / "p0.yaml").write_text(yaml.safe_dump(with_rate(base, opts.rate_hz), sort_keys=False))
        step("commission", ["commission", *bus, "--profile", "p0.yaml", "--out", "p1.yaml"], work, log, t)
        step("jog", ["jog", *bus, "--profile", "p1.yaml", "--yes", "--json", "--out", "p2.yaml", "--force"],
             work, log, t)
        step("imu_sniff", ["imu-sniff", *bus, "--profile", "p2.yaml", "--jog", "--yes", "--no-input", "--json",
                           "--still-s", "2", "--motion-s", "4", "--out", "p3.yaml", "--force"], work, log, t)
        step("jog_again", ["jog", *bus, "--profile", "p3.yaml", "--yes", "--fraction", "0.1"], work, log, t)
        step("run", ["run", "--plant", "hw", *bus, "--profile", "p3.yaml", "--yes", "--no-input", "--setup", "3wd",
                     "--ctrl", "pid", "--scenario", "nom", "--duration", "4", "--out", "runs/first-trial",
                     "--json", *opts.run_arg], work, log, t)
    finally:
        plant.send_signal(signal.SIGTERM)
        try:
            out, _ = plant.communicate(timeout=30)
        except subprocess.TimeoutExpired:
            plant.kill()
            out, _ = plant.communicate()
        log["plant"] = {"rc": plant.returncode, "output": (out or "")[-3000:]}


def main() -> int:
    parser = argparse.ArgumentParser()
    parser.add_argument("work", type=Path)
    parser.add_argument("interface")
    parser.add_argument("channel")
    parser.add_argument("--rate-hz", type=float, default=None)
    parser.add_argument("--plant-arg", action="append", default=[])
    parser.add_argument("--run-arg", action="append", default=[])
    parser.add_argument("--step-timeout-s", type=float, default=240.0)
    opts = parser.parse_args()
    work, interface, channel = opts.work, opts.interface, opts.channel
    log: dict = {"pid": os.getpid()}
    if interface == "udp_multicast":
        log["interfaces"] = only_loopback()
        if log["interfaces"] != ["lo"]:  # never send a datagram that could leave the machine
            (work / "result.json").write_text(json.dumps(log))
            return 97
    try:
        run_flow(work, ["-i", interface, "-c", channel], log, opts)
    finally:
        (work / "result.json").write_text(json.dumps(log, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
