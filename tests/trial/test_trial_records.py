"""Records never lost, never mixed: atomic writes, no overwrite of a run folder, one run per folder,
full disk and file-size limits named in the record (verdict aborted), a lost record said in one line."""

from __future__ import annotations

import json
import os
import resource
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from crawlerbench.runtime.signals import COL, SignalRecorder
from crawlerbench.trial.record import (
    LOCK_NAME,
    RecordWriteError,
    RunDirError,
    check_file,
    claim_run_dir,
    write_atomic,
)

pytestmark = pytest.mark.timeout(180)

CLI = [sys.executable, "-m", "crawlerbench.cli.app"]
RUN = ["run", "--plant", "sim", "--fast", "--setup", "3wd", "--ctrl", "pid", "--no-input", "--no-realtime"]


def cli(*args: str, fsize: int | None = None, timeout: float = 120) -> subprocess.CompletedProcess:
    """The CLI in a subprocess; ``fsize``: a file-size limit (RLIMIT_FSIZE) with SIGXFSZ ignored, so a write
    past it fails with EFBIG as on a quota'd or size-limited file system."""

    def limit() -> None:
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
        resource.setrlimit(resource.RLIMIT_FSIZE, (fsize, fsize))

    env = {**os.environ, "MPLCONFIGDIR": os.environ.get("MPLCONFIGDIR", "/tmp/crawlerbench-mpl")}
    return subprocess.run([*CLI, *args], capture_output=True, text=True, timeout=timeout, stdin=subprocess.DEVNULL,
                          preexec_fn=limit if fsize else None, env=env)


def snapshot(folder: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir()) if p.is_file()}


# --- atomic writes -------------------------------------------------------------------------------


def test_atomic_write_replaces_a_file_whole_and_leaves_no_temporary(tmp_path):
    target = tmp_path / "record.json"
    target.write_text("old")
    assert write_atomic(target, "new content") == len("new content")
    assert target.read_text() == "new content"
    assert [p.name for p in tmp_path.iterdir()] == ["record.json"]
    assert oct(target.stat().st_mode & 0o777) == oct(0o666 & ~_umask())


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def test_atomic_write_refuses_a_symlink_and_never_writes_through_it(tmp_path):
    victim = tmp_path / "elsewhere.txt"
    victim.write_text("keep me")
    link = tmp_path / "record.json"
    link.symlink_to(victim)
    with pytest.raises(RecordWriteError, match="symlink"):
        write_atomic(link, "x")
    assert victim.read_text() == "keep me" and link.is_symlink()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["elsewhere.txt", "record.json"]


def test_atomic_write_refuses_a_folder_at_the_target(tmp_path):
    (tmp_path / "record.json").mkdir()
    (tmp_path / "record.json" / "inside").write_text("data")
    with pytest.raises(RecordWriteError, match="folder"):
        write_atomic(tmp_path / "record.json", "x")
    assert (tmp_path / "record.json" / "inside").read_text() == "data"


# --- the run folder: refused when it holds a run, locked while a run writes -------------------------


def test_out_on_an_existing_run_folder_is_refused_and_nothing_is_touched(tmp_path):
    out = tmp_path / "run"
    first = cli(*RUN, "--duration", "1", "--out", str(out))
    assert first.returncode == 0, first.stderr
    before = snapshot(out)
    again = cli(*RUN, "--duration", "1", "--out", str(out))
    assert again.returncode == 2
    lines = again.stderr.strip().splitlines()
    assert len(lines) == 1 and "holds files of another run" in lines[0] and "--out-new" in lines[0]
    assert "Traceback" not in again.stderr
    assert snapshot(out) == before  # no new signals.csv beside the old record.json


def test_out_new_writes_a_new_folder_beside_the_existing_one(tmp_path):
    out = tmp_path / "run"
    out.mkdir()
    (out / "notes.txt").write_text("someone's data")
    done = cli(*RUN, "--duration", "1", "--out", str(out), "--out-new")
    assert done.returncode == 0, done.stderr
    assert snapshot(out) == {"notes.txt": b"someone's data"}
    second = tmp_path / "run-2"
    rec = json.loads((second / "record.json").read_text())
    assert rec["verdict"] == "pass" and str(second) in done.stdout
    assert not (second / LOCK_NAME).exists()  # the lock goes with the run


def test_a_second_run_on_the_same_folder_is_refused_while_the_first_runs(tmp_path):
    out = tmp_path / "run"
    first = subprocess.Popen([*CLI, *RUN[:3], "--setup", "3wd", "--ctrl", "pid", "--no-input", "--no-realtime",
                              "--duration", "30", "--out", str(out)],
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, stdin=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 60
        while not (out / "signals.csv").exists() and time.monotonic() < deadline:
            time.sleep(0.05)
        assert (out / "signals.csv").exists(), "the first run did not start"
        rows = len((out / "signals.csv").read_text().splitlines())
        second = cli(*RUN, "--duration", "1", "--out", str(out))
        assert second.returncode == 2 and len(second.stderr.strip().splitlines()) == 1, second.stderr
        assert "--out" in second.stderr and "Traceback" not in second.stderr
    finally:
        first.send_signal(signal.SIGINT)
        first.communicate(timeout=60)
    sig = (out / "signals.csv").read_text().splitlines()
    assert sig[0].startswith("cycle,") and sig.count(sig[0]) == 1  # one header: nothing interleaved
    cycles = [int(line.split(",")[0]) for line in sig[1:]]
    assert cycles == list(range(cycles[0], cycles[0] + len(cycles))) and len(cycles) >= rows - 1


def test_the_lock_refuses_a_second_claim_of_a_folder(tmp_path):
    claim = claim_run_dir(tmp_path / "run")
    with pytest.raises(RunDirError, match="another run is writing"):
        claim_run_dir(tmp_path / "run")
    claim.release()
    claim_run_dir(tmp_path / "run").release()


# --- signals and files: errors named, never raised ---------------------------------------------------


def test_signals_default_flush_is_at_least_once_a_second(tmp_path):
    rec = SignalRecorder(tmp_path / "signals.csv")
    try:
        assert rec.flush_s <= 1.0
    finally:
        rec.close()


def test_signals_writer_keeps_the_loop_going_on_a_write_error(tmp_path):
    path = tmp_path / "signals.csv"
    rec = SignalRecorder(path, capacity=64, flush_s=0.01)
    os.close(rec._file.fileno())  # the file goes away under the writer (as a dead disk would)
    for k in range(100):
        rec.row()[COL["cycle"]] = k
        rec.commit()
        time.sleep(0.001)
    rec.close()  # never raises
    assert rec.error and "Errno" in rec.error
    assert rec.rows == 100


def test_a_trace_cut_mid_line_is_found(tmp_path):
    path = tmp_path / "trace.log"
    path.write_text("(1.0) can0 080# T\n(1.1) can0 1")
    assert check_file(path, text_lines=True)["error"].startswith("cut mid-line")
    path.write_text("(1.0) can0 080# T\n")
    assert check_file(path, text_lines=True) == {"name": "trace.log", "size_bytes": 18, "error": None}
    assert "short write" in check_file(path, expected_bytes=40)["error"]


def test_file_size_limit_names_every_cut_file_and_aborts_with_a_record(tmp_path):
    """EFBIG at 8000 bytes: signals.csv and trace.log are cut; record.json (smaller) is written,
    names each file with its size and error, and the verdict is aborted with exit 1, not PASS / 0."""
    out = tmp_path / "run"
    done = cli(*RUN, "--duration", "2", "--out", str(out), fsize=8000)
    assert done.returncode == 1, done.stdout + done.stderr
    assert "Traceback" not in done.stderr and "PASS" not in done.stdout
    rec = json.loads((out / "record.json").read_text())
    assert rec["verdict"] == "aborted"
    written = {f["name"]: f for f in rec["files"]["written"]}
    for name in ("signals.csv", "trace.log"):
        assert written[name]["error"], written[name]
        assert written[name]["size_bytes"] == (out / name).stat().st_size <= 8000
    assert "File too large" in written["signals.csv"]["error"]
    assert rec["metrics"] is None  # a signals.csv cut mid-row is no measurement
    assert "signals.csv" in rec["verdict_detail"]["reason"] and "trace.log" in rec["verdict_detail"]["reason"]


def test_a_plot_that_cannot_be_written_is_named_and_the_record_stays(tmp_path):
    """EFBIG at 30000 bytes: signals (~9 kB) and the record fit, the trace (~70 kB) and the PNGs do not."""
    out = tmp_path / "run"
    done = cli(*RUN, "--duration", "1", "--out", str(out), fsize=30000)
    assert done.returncode == 1 and "Traceback" not in done.stderr, done.stderr
    rec = json.loads((out / "record.json").read_text())
    written = {f["name"]: f for f in rec["files"]["written"]}
    assert written["signals.csv"]["error"] is None
    assert rec["metrics"]["distance_rad"] > 0  # the record keeps what was measured
    assert written["velocity.png"]["error"] and rec["verdict"] == "aborted"
    assert written["trace.log"]["error"]
    assert not (out / "velocity.png").exists()  # no half PNG: all or nothing


@pytest.fixture()
def small_disk(tmp_path):
    """A 200 kB tmpfs (a real full disk, ENOSPC) where mounting is allowed; else a file-size limit."""
    mnt = tmp_path / "disk"
    mnt.mkdir()
    made = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=200k", "tmpfs", str(mnt)], capture_output=True)
    if made.returncode != 0:
        yield mnt, 3000
        return
    try:
        yield mnt, None
    finally:
        subprocess.run(["umount", "-l", str(mnt)], capture_output=True)


def test_a_full_disk_loses_the_record_in_one_line_and_exits_non_zero(small_disk):
    mnt, fsize = small_disk
    out = mnt / "run"
    done = cli(*RUN, "--duration", "4", "--out", str(out), fsize=fsize)
    assert done.returncode != 0
    assert "Traceback" not in done.stderr and "PASS" not in done.stdout
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and "record.json: not written" in lines[0], done.stderr
    assert ("No space left" if fsize is None else "File too large") in lines[0]
    assert not (out / "record.json").exists()
    assert not [p for p in out.iterdir() if p.name.endswith(".tmp")]  # no half record left behind
