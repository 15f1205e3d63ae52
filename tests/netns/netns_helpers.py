"""Processes of the udp_multicast tier: the plant (with its status file) and a master (with its phase log)."""

from __future__ import annotations

import contextlib
import json
import os
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

CLI = [sys.executable, "-c", "from crawlerbench.cli.app import main; main()"]
REQUIRE_ENV = "CRAWLERBENCH_REQUIRE_NETNS"


def netns_problem() -> str | None:
    """Why udp_multicast frames must not be sent from this process (None: a private loopback-only namespace)."""
    try:
        names = sorted(name for _index, name in socket.if_nameindex())
    except OSError as exc:
        return f"cannot list the network interfaces ({exc})"
    if names != ["lo"]:
        return f"network interfaces {names}: udp_multicast frames could leave the machine (run scripts/netns-tier)"
    with contextlib.suppress(OSError):
        if os.stat("/proc/self/ns/net").st_ino == os.stat("/proc/1/ns/net").st_ino:
            return "this is the host's network namespace (run scripts/netns-tier)"
    try:
        routes = subprocess.run(["ip", "route", "show", "table", "all", "224.0.0.0/4"], capture_output=True,
                                text=True, timeout=10).stdout
    except (OSError, subprocess.SubprocessError) as exc:
        return f"cannot read the routes ({exc})"
    if "dev lo" not in routes:
        return "no 224.0.0.0/4 route on lo in this namespace (scripts/netns-tier adds it)"
    return None


def read_json(path: Path) -> dict | None:
    try:
        return json.loads(path.read_text())
    except (OSError, ValueError):
        return None


@dataclass
class Plant:
    """`crawlerbench plant` in its own process; ``status()`` is the drives' own view (--status-file)."""

    proc: subprocess.Popen
    status_path: Path
    log: Path

    def status(self) -> dict | None:
        return read_json(self.status_path)

    def wait_status(self, predicate: Callable[[dict], bool], timeout_s: float, what: str,
                    after: float | None = None) -> dict:
        """The first status (written after ``after``, wall time) for which ``predicate`` holds."""
        deadline = time.monotonic() + timeout_s
        doc: dict | None = None
        while time.monotonic() < deadline:
            assert self.proc.poll() is None, f"the plant process ended: {self.log.read_text()[-2000:]}"
            doc = self.status()
            if doc is not None and (after is None or doc["written_at"] >= after) and predicate(doc):
                return doc
            time.sleep(0.05)
        raise AssertionError(f"plant: {what} not seen within {timeout_s:g} s; last status: {doc}")


def start_plant(group: str, folder: Path, *args: str) -> Plant:
    folder.mkdir(parents=True, exist_ok=True)
    status, log = folder / "plant-status.json", folder / "plant.log"
    with log.open("w") as out:
        proc = subprocess.Popen([*CLI, "plant", "-i", "udp_multicast", "-c", group, "--tick-ms", "5",
                                 "--status-file", str(status), *args], stdin=subprocess.DEVNULL, stdout=out,
                                stderr=subprocess.STDOUT, cwd=folder)
    plant = Plant(proc, status, log)
    plant.wait_status(lambda doc: len(doc["drives"]) == 3, 120, "the plant's first status")
    return plant


def stop_plant(plant: Plant) -> None:
    if plant.proc.poll() is None:
        plant.proc.send_signal(signal.SIGTERM)
        try:
            plant.proc.wait(15)
        except subprocess.TimeoutExpired:
            plant.proc.kill()
            plant.proc.wait()


@dataclass
class Master:
    """A `crawlerbench` command (run or campaign) in its own process, with its phase log."""

    proc: subprocess.Popen
    folder: Path
    phases: Path
    stderr_path: Path
    started: float = field(default_factory=time.time)

    def phase_lines(self) -> list[tuple[str, float]]:
        try:
            text = self.phases.read_text()
        except OSError:
            return []
        out = []
        for line in text.splitlines():
            parts = line.rsplit(" ", 2)
            if len(parts) == 3:
                out.append((parts[0], float(parts[1])))
        return out

    def wait_phase(self, name: str, timeout_s: float = 120.0, nth: int = 1) -> float:
        """Wall time at which the master entered ``name`` (its nth time); fails if it ended first."""
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            seen = [t for p, t in self.phase_lines() if p == name]
            if len(seen) >= nth:
                return seen[nth - 1]
            assert self.proc.poll() is None, (f"the master ended (rc {self.proc.returncode}) before phase {name}: "
                                              f"{self.phase_lines()} {self.stderr()}")
            time.sleep(0.005)
        raise AssertionError(f"phase {name} not reached in {timeout_s:g} s: {self.phase_lines()}")

    def signal(self, signum: int) -> float:
        self.proc.send_signal(signum)
        return time.time()

    def wait(self, timeout_s: float = 120.0) -> int:
        try:
            return self.proc.wait(timeout_s)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()
            raise AssertionError(f"the master did not end within {timeout_s:g} s: {self.stderr()}") from None

    def tracebacks(self) -> list[str]:
        """Traceback lines on stderr, less Python's "Exception ignored in" reports: a signal that lands while
        a weakref callback runs has its exception printed and dropped by Python itself (the guard then acts
        on the signal at the next phase: the run still stops)."""
        found, skipping = [], False
        for line in self.stderr_path.read_text().splitlines():
            if line.startswith("Exception ignored in"):
                skipping = True
            elif skipping and line and not line[0].isspace() and not line.startswith("Traceback"):
                skipping = False  # the report's last line: the exception itself
            elif not skipping and "Traceback" in line:
                found.append(line)
        return found

    def stderr(self) -> str:
        try:
            return self.stderr_path.read_text()[-3000:]
        except OSError:
            return ""


def start_master(folder: Path, args: list[str], hold: str = "") -> Master:
    folder.mkdir(parents=True, exist_ok=True)
    phases, err = folder / "phases.txt", folder / "master.stderr"
    env = {**os.environ, "CRAWLERBENCH_PHASE_LOG": str(phases), "CRAWLERBENCH_PHASE_HOLD": hold}
    with err.open("w") as e, (folder / "master.stdout").open("w") as o:
        proc = subprocess.Popen([*CLI, *args], stdin=subprocess.DEVNULL, stdout=o, stderr=e, env=env, cwd=folder)
    return Master(proc, folder, phases, err)


def warm_up(plant: Plant, group: str, folder: Path, attempts: int = 3) -> None:
    """One short trial first: the plant process loads its compiled model kernels on its first SYNCs, and
    meanwhile answers late (a bring-up then fails on a loaded machine); the tests start against a warm plant."""
    for n in range(attempts):
        res = subprocess.run([*CLI, "run", "--plant", "hw", "-i", "udp_multicast", "-c", group,
                              "--yes", "--no-input", "--no-realtime", "--duration", "0.5", "--out",
                              str(folder / f"warm-up-{n}")], stdin=subprocess.DEVNULL, capture_output=True,
                             text=True, timeout=180)
        if res.returncode == 0:
            return
    raise AssertionError(f"the warm-up trial against the plant failed {attempts} times: {res.stderr[-2000:]}")
