"""The bench itself across processes on a real SocketCAN vcan0 (the vcan tier: `make test-vcan`).

`crawlerbench plant -i socketcan -c vcan0` runs the simulated drives (5, 6, 7) and IMU (120) in one
process; `crawlerbench probe` and `crawlerbench run --plant hw` talk to it from others, exactly as they
would talk to the robot. The plant's `--status-file` is the drives' own view (CiA 402 state, applied
torque, error code, when each left OPERATION ENABLED), so safety is asserted from the drives' side.

Order matters and is kept by pytest (file order): the "nothing on the bus" test runs first, before the
module's one plant process is started; then probe, a short trial, and the SIGKILL test, which leaves the
drives in a heartbeat-lost quick stop and so comes last. Inside the VM a `crawlerbench` process spends
40-110 s importing (hundreds of modules over the VM's shared filesystem, Python ~12x slower), so the
module's five processes are started together up front and wait, imported, for their command line (see
WARM_CODE); the plant is shared; waits are generous, and nothing is printed (pytest's capture files
cannot be truncated on that filesystem): step timings go to <run folder>/bench-timings.txt.

The last two tests are not marked `vcan`: they check `--status-file` and `--tick-ms` themselves on
python-can's in-process virtual bus, in the normal suite.

In scripts/vcan-vm's emulated VM the trials run at 10 Hz without SCHED_FIFO and with wider margins
(IN_VM below; docs/ci.md says why); on a real kernel's vcan0 at the profile's 50 Hz with SCHED_FIFO.
"""

from __future__ import annotations

import contextlib
import itertools
import json
import os
import signal
import subprocess
import sys
import threading
import time
from dataclasses import dataclass
from pathlib import Path

import can
import pytest

from crawlerbench.config import load_profile
from crawlerbench.protocol.trace_check import TracePlan, check_trace

IMPORT_TIMEOUT_S = 300.0  # five processes importing at once inside the VM, with other work on the host
START_TIMEOUT_S = 120.0  # a command inside the VM until its drives are up (bus, SDO bring-up)
NODES = (5, 6, 7)
IMU_NODE = 120
IMU_ID = 0x180 + IMU_NODE  # the profile's canopen-tpdo IMU frame, DLC 6
MASTER_HEARTBEAT_ID = 0x700 + 1  # the profile's master_node_id


def _in_emulated_vm() -> bool:
    """Inside scripts/vcan-vm's software-emulated VM (it writes guest-boot-s in the run folder there only)."""
    results = os.environ.get("CRAWLERBENCH_VCAN_RESULTS")
    return bool(results) and (Path(results) / "guest-boot-s").exists()


IN_VM = _in_emulated_vm()
# The trials' loop rate: the profile's 50 Hz on a real kernel's vcan0; 10 Hz in the emulated VM, where the
# plant process cannot keep up with more (measured: at 50 Hz it fell 1.8 s behind the master within 5 s; at
# 20 Hz it still answered ~0.3 s late, too late for the master's 1 s safe stop to confirm "disabled").
RATE_HZ = int(os.environ.get("CRAWLERBENCH_VCAN_RATE_HZ") or (10 if IN_VM else 50))
# In the VM the master runs without SCHED_FIFO / gc.freeze: apply_realtime's gc.collect() holds the GIL for
# ~0.3 s there, the notifier thread cannot record the drives' heartbeats meanwhile, and the loop's first
# cycle then sees them "lost" (none for 0.314 s, timeout 0.3 s) and stops the trial.
REALTIME_ARGS = ("--no-realtime",) if IN_VM else ()
# The drives' reaction after the consumer timeout: the plant's 10 ms ticker, its notifier's backlog and the
# status file's 50 ms sampling; in the emulated VM at 20 Hz 0.32-0.34 s were seen on top of the 0.3 s timeout.
MARGIN_S = 0.6 if IN_VM else 0.2
# The master stamps the frames it sends with time.time() as it sends them, the kernel stamps received ones, which
# its notifier hands to the trace later, after a backlog when the main thread starves it of the GIL during
# bring-up: in the VM 93 ms seen, and 676 ms with the host's other core busy; on a real kernel a few ms.
REORDER_TOLERANCE_S = 1.0 if IN_VM else 0.1
# In the VM the master's best-effort 0x1016:01 = 0 after the stop (one SDO, 0.1 s, no retry) may time out:
# the stop itself is confirmed by statusword; such a drive's consumer then trips once the master is gone.
NOT_CLEARED = "heartbeat consumer 0x1016:01 not cleared"
PERIOD_S = 1.0 / RATE_HZ
PLANT_TICK_MS = "10"  # the drives' wall-clock duties every 10 ms, not 2: CPU for the VM; ample for 100 ms heartbeats
CONSUMER_TIMEOUT_S = 0.3  # the profile's drive_consumer_timeout_ms
EMCY_HEARTBEAT_LOST = 0x8130

# A crawlerbench process started "warm": it imports its command's module (the expensive part inside the
# VM: hundreds of modules over the VM's shared filesystem, 40-110 s each), then waits for its arguments on
# stdin and runs the command through typer as `crawlerbench <command> ...` would. The module's processes
# are all started at once, so their imports overlap instead of adding up; each still runs in its own
# process, with its own bus, and the command starts only when the test says so.
WARM_CODE = r"""
import json, sys, time
from pathlib import Path
import typer
module = __import__("crawlerbench.cli." + sys.argv[1], fromlist=["register"])
app = typer.Typer(name="crawlerbench", no_args_is_help=True, add_completion=False, pretty_exceptions_enable=False)
@app.callback()
def _root() -> None:
    "crawlerbench, one command (the vcan tier's warm start)"
module.register(app)
Path(sys.argv[2]).write_text(repr(time.time()))
line = sys.stdin.readline()
if not line.strip():
    sys.exit(0)
args = json.loads(line)
sys.argv = ["crawlerbench", *args]
app(args=args, prog_name="crawlerbench")
"""


def _env() -> dict[str, str]:
    return dict(os.environ, PYTHONUNBUFFERED="1", MPLBACKEND="Agg", COLUMNS="200")


def _timing(name: str, seconds: float | None = None) -> None:
    """Wall times of the steps, appended where scripts/vcan-vm keeps the run's results (if set). Never
    printed: inside the VM, pytest's capture files cannot be truncated on the shared filesystem."""
    where = os.environ.get("CRAWLERBENCH_VCAN_RESULTS")
    if where:
        with open(Path(where) / "bench-timings.txt", "a") as f:
            f.write(name + ("" if seconds is None else f": {seconds:.1f} s") + "\n")


class Warm:
    """One warm ``crawlerbench <command>`` process (see WARM_CODE); output in files under ``folder``."""

    def __init__(self, name: str, command: str, folder: Path):
        self.name, self.command = name, command
        self.out, self.err, self.ready = (folder / f"{name}.{x}" for x in ("out", "err", "ready"))
        self.t_wall = time.time()
        self.t_go: float | None = None
        with open(self.out, "w") as out, open(self.err, "w") as err:
            self.proc = subprocess.Popen([sys.executable, "-c", WARM_CODE, command, str(self.ready)],
                                         stdin=subprocess.PIPE, stdout=out, stderr=err, env=_env(), text=True)

    def wait_imported(self, timeout_s: float = IMPORT_TIMEOUT_S) -> float:
        deadline = time.monotonic() + timeout_s
        while not self.ready.exists():
            if self.proc.poll() is not None:
                raise AssertionError(f"{self.name}: exited ({self.proc.returncode}) while importing: {self.stderr()}")
            if time.monotonic() > deadline:
                raise AssertionError(f"{self.name}: crawlerbench.cli.{self.command} not imported in {timeout_s:g} s")
            time.sleep(0.1)
        return float(self.ready.read_text()) - self.t_wall

    def go(self, *args: str) -> None:
        assert self.t_go is None, f"{self.name} already started"
        assert args[0] == self.command
        self.proc.stdin.write(json.dumps(list(args)) + "\n")  # type: ignore[union-attr]
        self.proc.stdin.flush()  # type: ignore[union-attr]
        self.t_go = time.monotonic()

    def wait(self, timeout_s: float) -> int:
        try:
            rc = self.proc.wait(timeout=timeout_s)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()
            raise AssertionError(f"{self.name}: still running after {timeout_s:g} s; stderr: {self.stderr()}") from None
        if self.t_go is not None:
            _timing(f"{self.name}: command (go to exit, rc {rc})", time.monotonic() - self.t_go)
        return rc

    def stdout(self) -> str:
        return self.out.read_text(errors="replace")

    def stderr(self) -> str:
        return self.err.read_text(errors="replace")

    def close(self) -> None:
        if self.proc.poll() is None:
            with contextlib.suppress(OSError):
                self.proc.stdin.close()  # type: ignore[union-attr]  # a process never started exits at EOF
            try:
                self.proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()


WARM_COMMANDS = {"run-empty": "run", "plant": "plant", "probe": "probe", "commission": "commission",
                 "run-trial": "run", "run-kill": "run"}


class Pool:
    """The module's warm processes by name, started on first use (or ahead, with ``start``)."""

    def __init__(self, folder: Path):
        self.folder = folder
        self.procs: dict[str, Warm] = {}
        self.t0 = time.monotonic()

    def start(self, *names: str) -> None:
        for name in names:
            if name not in self.procs:
                self.procs[name] = Warm(name, WARM_COMMANDS[name], self.folder)

    def __getitem__(self, name: str) -> Warm:
        self.start(name)
        w = self.procs[name]
        imported = w.wait_imported()
        if not hasattr(w, "_reported"):
            w._reported = True  # type: ignore[attr-defined]
            _timing(f"{name}: import of crawlerbench.cli.{w.command} (started to imported)", imported)
        return w

    def settle(self) -> None:
        """Wait until no process is still importing (before a real-time phase: no CPU contention)."""
        for name in list(self.procs):
            _ = self[name]

    def close(self) -> None:
        for w in self.procs.values():
            w.close()


@pytest.fixture(scope="module")
def pool(vcan_channel, tmp_path_factory):
    p = Pool(tmp_path_factory.mktemp("procs"))
    p.start(*WARM_COMMANDS)  # all at once: their imports overlap (the first test runs as soon as its is done)
    _timing(f"---- {time.strftime('%H:%M:%S')} vcan bench tests")
    try:
        yield p
    finally:
        p.close()
        _timing("bench module total (first process start to teardown)", time.monotonic() - p.t0)


def _read_json(path: Path) -> dict | None:
    try:
        return json.loads(path.read_text())
    except (OSError, ValueError):
        return None


def _drain(bus: can.BusABC) -> list[can.Message]:
    out = []
    while (m := bus.recv(timeout=0.0)) is not None:
        out.append(m)
    return out


@dataclass
class Plant:
    warm: Warm
    status_path: Path

    @property
    def proc(self) -> subprocess.Popen:
        return self.warm.proc

    def status(self) -> dict | None:
        return _read_json(self.status_path)

    def log(self) -> str:
        return self.warm.stdout() + self.warm.stderr()

    def wait_status(self, ok, timeout_s: float, what: str, poll_s: float = 0.05, master: Warm | None = None) -> dict:
        deadline = time.monotonic() + timeout_s
        doc = None
        while time.monotonic() < deadline:
            doc = self.status()
            if doc is not None and ok(doc):
                return doc
            if self.proc.poll() is not None:
                raise AssertionError(f"the plant exited ({self.proc.returncode}) waiting for {what}:\n{self.log()}")
            if master is not None and master.proc.poll() is not None:
                raise AssertionError(f"the master exited ({master.proc.returncode}) waiting for {what}: "
                                     f"{master.stdout()} {master.stderr()}")
            time.sleep(poll_s)
        raise AssertionError(f"plant status: no {what} within {timeout_s:g} s; last status {doc}")


def _drives(doc: dict) -> dict[int, dict]:
    return {d["node_id"]: d for d in doc["drives"]}


FONT_CACHE_NOTE = "Matplotlib is building the font cache"  # once per VM run (a fresh MPLCONFIGDIR)


def _errors(text: str) -> list[str]:
    return [ln for ln in text.strip().splitlines() if not ln.startswith(FONT_CACHE_NOTE)]


# ---- 1. --plant hw with nothing on the bus (first: before the module's plant exists) ---------------


@pytest.mark.vcan
@pytest.mark.timeout(450)
def test_run_plant_hw_with_nothing_on_the_bus_fails_without_falling_back(pool, vcan_channel, tmp_path):
    out = tmp_path / "run"
    w = pool["run-empty"]  # the others may still be importing: no timing matters in this test
    with can.Bus(interface="socketcan", channel=vcan_channel) as tap:
        w.go("run", "--plant", "hw", "-i", "socketcan", "-c", vcan_channel, "--yes", "--no-input",
             "--setup", "3wd", "--ctrl", "pid", "--duration", "1", "--out", str(out))
        rc = w.wait(120)
        time.sleep(0.2)
        frames = _drain(tap)
    assert rc == 3, (rc, w.stdout(), w.stderr())
    err = _errors(w.stderr())
    assert len(err) == 1, w.stderr()
    assert err[0].startswith("error: --plant hw: node(s) 5, 6, 7 do not answer on socketcan:vcan0"), err[0]
    assert "SIMULATED" not in w.stdout() + w.stderr()
    assert not out.exists(), "no run folder (record, trace) for a trial that never started"
    # on the wire: only the master's three SDO requests (one per drive); no simulated plant came up
    assert sorted({m.arbitration_id for m in frames}) == [0x600 + n for n in NODES], frames


# ---- the plant process, shared by the tests below ------------------------------------------------


@pytest.fixture(scope="module")
def plant(pool, vcan_channel, tmp_path_factory):
    status_path = tmp_path_factory.mktemp("plant") / "status.json"
    w = pool["plant"]
    # lock-step (--fast): the plant's clock advances one period per SYNC of the (real-time) master, and its
    # wall-clock duties (heartbeats, the heartbeat consumer) run as always. A free-running real-time plant
    # needs more CPU than the emulated VM has (it ran at ~45 % of real time there, too late to answer SDO).
    w.go("plant", "-i", "socketcan", "-c", vcan_channel, "--setup", "3wd", "--scenario", "nom", "--fast",
         "--tick-ms", PLANT_TICK_MS, "--status-file", str(status_path))
    p = Plant(w, status_path)
    t0 = time.monotonic()
    try:
        p.wait_status(lambda doc: set(_drives(doc)) == set(NODES)
                      and all(x["nmt_state"] == "PRE-OPERATIONAL" for x in doc["drives"]),
                      START_TIMEOUT_S, "drives booted")
        _timing("plant: go until its drives are on the bus", time.monotonic() - t0)
        yield p
    finally:
        if w.proc.poll() is None:
            w.proc.send_signal(signal.SIGINT)  # Ctrl-C: the plant stops and writes its final status
            w.wait(30)
    doc = p.status()
    assert doc is not None and doc["final"], f"the plant wrote no final status:\n{p.log()}"


# ---- 2. probe ------------------------------------------------------------------------------------


@pytest.mark.vcan
@pytest.mark.timeout(450)
def test_probe_finds_the_plant_processes_drives_and_imu(pool, plant, vcan_channel):
    pool.settle()  # no process importing on the VM's two CPUs: the probe's identity reads wait 0.2 s at most
    w = pool["probe"]
    w.go("probe", "-i", "socketcan", "-c", vcan_channel, "--all", "--json", "--timeout", "2")  # paced 1..127
    rc = w.wait(120)
    assert rc == 0, (w.stdout(), w.stderr(), plant.log())
    doc = json.loads(w.stdout())
    kinds = {n["node_id"]: n["kind"] for n in doc["nodes"]}
    assert {n: kinds.get(n) for n in (*NODES, IMU_NODE)} == {5: "EPOS4", 6: "EPOS4", 7: "EPOS4", 120: "IMU"}, doc
    assert doc["complete"] and doc["missing"] == []
    assert all(n["matches"] for n in doc["nodes"] if n["node_id"] in (*NODES, IMU_NODE))
    assert (doc["bus"]["interface"], doc["bus"]["channel"]) == ("socketcan", vcan_channel)


@pytest.mark.vcan
@pytest.mark.timeout(450)
def test_commission_reads_the_plant_processes_drives(pool, plant, vcan_channel, tmp_path):
    pool.settle()
    out = tmp_path / "commissioned.yaml"
    w = pool["commission"]
    w.go("commission", "-i", "socketcan", "-c", vcan_channel, "--json", "--out", str(out), "--timeout", "2")
    rc = w.wait(180)
    assert rc == 0, (w.stdout(), w.stderr(), plant.log())
    doc = json.loads(w.stdout())
    assert doc["ok"] and doc["written"] == str(out) and [n["node_id"] for n in doc["nodes"]] == list(NODES)
    written, builtin = load_profile(out).doc.can.drive, load_profile().doc.can.drive
    assert written.motor_rated_torque_unm.value == builtin.motor_rated_torque_unm.value
    assert written.revision.value == doc["nodes"][0]["values"]["revision"]  # the drives' firmware, now pinned


# ---- 3. a short real-time trial against the plant process ----------------------------------------


@pytest.mark.vcan
@pytest.mark.timeout(450)
def test_run_plant_hw_against_the_plant_process(pool, plant, vcan_channel, tmp_path):
    out = tmp_path / "run"
    pool.settle()  # nothing importing on the VM's two CPUs during the real-time trial
    w = pool["run-trial"]
    w.go("run", "--plant", "hw", "-i", "socketcan", "-c", vcan_channel, "--yes", "--no-input",
         "--setup", "3wd", "--ctrl", "pid", "--rate", str(RATE_HZ), *REALTIME_ARGS, "--duration", "2",
         "--out", str(out))
    rc = w.wait(240)
    assert rc == 0, (w.stdout(), w.stderr(), plant.log())
    rec = json.loads((out / "record.json").read_text())
    assert rec["stop_reason"] == "completed", rec
    assert (rec["bus"]["interface"], rec["bus"]["channel"]) == ("socketcan", vcan_channel)
    # the master believed it was hardware (--plant hw, no fallback) and still recorded the truth
    assert rec["plant"] == "sim"
    assert "report themselves as SIMULATED" in w.stdout()
    assert "sim_final" not in rec, "no in-process plant: the drives were in the other process"
    # the master's safe stop: every drive confirmed disabled by its statusword
    stop = rec["safe_stop"]
    assert [x for x in stop["problems"] if not (IN_VM and x.endswith(NOT_CLEARED))] == [], stop
    not_cleared = {int(x.split()[1].rstrip(":")) for x in stop["problems"] if x.endswith(NOT_CLEARED)}
    _timing(f"  safe stop: {stop}")
    assert set(stop["confirmed"].values()) == {True} and len(stop["confirmed"]) == 3, stop
    assert set(stop["final_state"].values()) == {"switch on disabled"}, stop
    assert rec["rate_hz"] == RATE_HZ and rec["cycles"] >= 0.75 * 2 * RATE_HZ, (rec["rate_hz"], rec["cycles"])
    loop = rec["loop"]
    _timing(f"  loop at {RATE_HZ} Hz: {rec['cycles']} cycles, lateness p50 {loop.get('lateness_p50_ms')} ms p99 "
            f"{loop.get('lateness_p99_ms')} ms max {loop.get('lateness_max_ms')} ms, overruns "
            f"{loop.get('overruns')}, scheduler {loop.get('scheduler')}")
    # ... and the drives' own view agrees: disabled, no torque, NMT pre-operational
    doc = plant.wait_status(lambda doc: all(x["state"] == "SWITCH_ON_DISABLED" and x["nmt_state"] == "PRE-OPERATIONAL"
                                            for x in doc["drives"]), 10.0, "drives disabled after the trial")
    for x in doc["drives"]:
        assert x["applied_torque_nm"] == 0.0 and x["enabled_at"] is not None, x
        assert x["left_enabled_at"] is not None, x
        assert x["error_code"] in ((0, EMCY_HEARTBEAT_LOST) if x["node_id"] in not_cleared else (0,)), x

    # the trace: candump text that can.LogReader reads, conforming frame by frame
    trace = out / "trace.log"
    with can.LogReader(str(trace)) as reader:
        frames = list(reader)
    lines = trace.read_text().splitlines()
    assert len(frames) == len(lines) > 0
    assert all(m.channel == vcan_channel for m in frames)
    # direction: the master's frames T, the drives' and IMU's R (python-can calls every vcan0 frame local)
    sent_ids = (0x080, MASTER_HEARTBEAT_ID, *(0x200 + n for n in NODES))
    assert all(not m.is_rx for m in frames if m.arbitration_id in sent_ids)
    assert all(m.is_rx for m in frames if m.arbitration_id in (IMU_ID, *(0x180 + n for n in NODES)))
    plan = TracePlan(
        node_ids=NODES, sync_period_s=PERIOD_S, imu_id=IMU_ID, imu_dlc=6,
        # the mean over bring-up (paced cycles), the trial and the safe stop; in the VM the master runs the
        # controller kernels as plain Python (no numba under software emulation) 12x slower: 116 ms seen
        sync_tolerance=0.25 if IN_VM else 0.15,
        reorder_tolerance_s=REORDER_TOLERANCE_S,
        extra_ids=frozenset({MASTER_HEARTBEAT_ID, *(cob + IMU_NODE for cob in (0x080, 0x580, 0x600, 0x700))}),
    )
    violations = check_trace(frames, plan)
    assert violations == [], violations
    syncs = [m.timestamp for m in frames if m.arbitration_id == 0x080]
    mean_ms = 1e3 * (syncs[-1] - syncs[0]) / (len(syncs) - 1)
    gaps = [b - a for a, b in itertools.pairwise(sorted(syncs))]
    _timing(f"  trace: {len(frames)} frames, {len(syncs)} SYNC, mean SYNC period {mean_ms:.2f} ms "
            f"(min {1e3 * min(gaps):.2f}, max {1e3 * max(gaps):.2f})")
    counts = {cob: sum(1 for m in frames if m.arbitration_id == cob)
              for n in NODES for cob in (0x180 + n, 0x280 + n, 0x200 + n)}
    for n in NODES:  # every SYNC answered by both TPDOs of each drive (a few lost at the edges at most)
        assert abs(counts[0x180 + n] - counts[0x280 + n]) <= 1, (n, counts)
        assert min(counts[0x180 + n], counts[0x280 + n], counts[0x200 + n]) >= 0.8 * len(syncs), (n, counts, len(syncs))


# ---- 4. SIGKILL the master mid-trial: the drives stop on their own -------------------------------


@pytest.mark.vcan
@pytest.mark.timeout(450)
def test_sigkill_master_drives_quick_stop_by_their_heartbeat_consumer(pool, plant, vcan_channel, tmp_path):
    out = tmp_path / "run"
    pool.settle()
    w = pool["run-kill"]
    watch = [{"can_id": MASTER_HEARTBEAT_ID, "can_mask": 0x7FF, "extended": False}] + [
        {"can_id": 0x080 + n, "can_mask": 0x7FF, "extended": False} for n in NODES
    ]
    with can.Bus(interface="socketcan", channel=vcan_channel, can_filters=watch) as tap:
        t0 = time.monotonic()
        w.go("run", "--plant", "hw", "-i", "socketcan", "-c", vcan_channel, "--yes", "--no-input",
             "--setup", "3wd", "--ctrl", "pid", "--rate", str(RATE_HZ), *REALTIME_ARGS, "--duration", "60",
             "--out", str(out))
        plant.wait_status(
            lambda doc: all(x["state"] == "OPERATION_ENABLED" for x in doc["drives"])
            and any(abs(x["applied_torque_nm"]) > 0.1 for x in doc["drives"]),
            START_TIMEOUT_S, "drives enabled with torque", poll_s=0.1, master=w)
        _timing("run-kill: go until torque flows", time.monotonic() - t0)
        assert w.proc.poll() is None, f"the master ended before the kill: {w.stderr()}"
        time.sleep(1.5)  # mid-trial, and signals.csv has been flushed once
        assert w.proc.poll() is None, f"the master ended before the kill: {w.stderr()}"
        before = plant.status() or {}
        assert all(x["state"] == "OPERATION_ENABLED" for x in before.get("drives", [])), (
            f"the drives left OPERATION ENABLED before the kill (the master stopped the trial?): {before}")
        t_kill = time.time()
        w.proc.send_signal(signal.SIGKILL)
        rc = w.wait(30)
        assert rc == -signal.SIGKILL
        doc = plant.wait_status(
            lambda doc: all(x["state"] != "OPERATION_ENABLED" and x["applied_torque_nm"] == 0.0
                            for x in doc["drives"]),
            5.0, "drives stopped after the kill")
        time.sleep(0.2)
        frames = _drain(tap)

    # the drives' own state: quick stop (0x6007 = 3) for a lost heartbeat, no torque, in time
    for x in doc["drives"]:
        assert x["state"] in ("QUICK_STOP_ACTIVE", "SWITCH_ON_DISABLED"), x
        assert x["error_code"] == EMCY_HEARTBEAT_LOST, x
        assert x["applied_torque_nm"] == 0.0 and x["nmt_state"] == "PRE-OPERATIONAL", x  # 0x1029:01 = 0 (maxon DCF)
        after_kill = x["left_enabled_at"] - t_kill
        _timing(f"  node {x['node_id']}: left OPERATION ENABLED {after_kill * 1e3:.0f} ms after SIGKILL "
                f"(status file), now {x['state']}")
        # not before the kill, and within the timeout (+ margin) of it: the master's last heartbeat preceded it
        assert 0.0 < after_kill <= CONSUMER_TIMEOUT_S + MARGIN_S, x

    # on the wire (kernel timestamps): the master's heartbeat stopped at the kill, and each drive's EMCY
    # 0x8130 came one consumer timeout after the last heartbeat it saw
    beats = [m.timestamp for m in frames if m.arbitration_id == MASTER_HEARTBEAT_ID]
    assert beats and beats[-1] <= t_kill + 0.02, (beats[-3:], t_kill)
    gaps = [b - a for a, b in itertools.pairwise(beats)]
    assert max(gaps) < CONSUMER_TIMEOUT_S, "the master's heartbeat lapsed before the kill"
    _timing(f"  master heartbeat: last {1e3 * (t_kill - beats[-1]):.0f} ms before SIGKILL, "
            f"max gap {1e3 * max(gaps):.0f} ms")
    for n in NODES:
        emcy = [m for m in frames if m.arbitration_id == 0x080 + n and m.timestamp > t_kill]
        assert len(emcy) == 1 and int.from_bytes(emcy[0].data[:2], "little") == EMCY_HEARTBEAT_LOST, emcy
        delay = emcy[0].timestamp - beats[-1]
        _timing(f"  node {n}: EMCY 0x8130 {delay * 1e3:.0f} ms after the master's last heartbeat")
        assert CONSUMER_TIMEOUT_S <= delay <= CONSUMER_TIMEOUT_S + MARGIN_S, (n, delay)

    # a killed run keeps its signals up to its last flush
    rows = (out / "signals.csv").read_text().splitlines()
    assert len(rows) >= 2, rows[:3]


# ---- --status-file itself, in the normal suite (python-can's in-process virtual bus) -------------


@pytest.mark.timeout(60)
def test_plant_status_file_reports_the_drives_own_heartbeat_stop(cli, profile, tmp_path):
    """A master brings the drives up, streams torque, then falls silent: the status file shows each drive
    enabled, then leaving OPERATION ENABLED one consumer timeout later with EMCY code 0x8130 and no torque."""
    import uuid

    from crawlerbench.bus.network import BenchNetwork
    from crawlerbench.devices.bench import Bench

    ch = f"cb-status-{uuid.uuid4().hex[:10]}"
    status_path = tmp_path / "status.json"
    result: dict = {}
    thread = threading.Thread(target=lambda: result.update(out=cli(
        "plant", "-i", "virtual", "-c", ch, "--setup", "3wd", "--scenario", "nom", "--duration", "4", "--tick-ms", "5",
        "--status-file", str(status_path))))
    thread.start()
    try:
        deadline = time.monotonic() + 10
        while _read_json(status_path) is None and time.monotonic() < deadline:
            time.sleep(0.02)
        net = BenchNetwork(can.Bus(interface="virtual", channel=ch, receive_own_messages=False))
        net.NOTIFIER_CYCLE = 0.1
        net.connect()
        try:
            bench = Bench(net, profile, "3wd")
            bench.bring_up(timeout_s=3.0)
            for _ in range(10):
                bench._paced_cycle([10.0, 10.0, 10.0])
            t_silent = time.time()
            time.sleep(CONSUMER_TIMEOUT_S + 0.3)
            bench.close()
        finally:
            net.disconnect()
    finally:
        thread.join(timeout=20)
    code, _out, err = result["out"]
    assert code == 0, err
    doc = _read_json(status_path)
    assert doc is not None and doc["final"] and doc["pid"] == os.getpid()
    assert doc["syncs"] >= 10
    for x in doc["drives"]:
        assert x["state"] in ("QUICK_STOP_ACTIVE", "SWITCH_ON_DISABLED") and x["applied_torque_nm"] == 0.0, x
        assert x["error_code"] == EMCY_HEARTBEAT_LOST, x
        assert x["enabled_at"] < t_silent < x["left_enabled_at"] <= t_silent + CONSUMER_TIMEOUT_S + 0.2, x


def test_plant_tick_ms_is_validated(cli):
    code, _out, err = cli("plant", "-i", "virtual", "-c", "cb-tick-check", "--tick-ms", "0")
    assert code == 2 and err.strip() == "error: --tick-ms: expected milliseconds in 0.5..20, found 0"
