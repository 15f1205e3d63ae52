"""Records never lost, never mixed: atomic writes, no overwrite of a run folder, one run per folder,
full disk and file-size limits named in the record (verdict aborted), a lost record said in one line."""

from __future__ import annotations

import json
import os
import resource
import shutil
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


def run_to_loop(out: Path, *args: str, fsize: int | None = None,
                tries: int = 3) -> tuple[subprocess.CompletedProcess, Path]:
    """``run --out out ARGS`` until its loop ran: a bring-up that lost the simulated drives' heartbeats on a
    starved machine (record stop_reason bring_up_failed) is tried again in a fresh folder beside it."""
    for k in range(tries):
        folder = out if k == 0 else out.with_name(f"{out.name}-try{k}")
        done = cli(*RUN, *args, "--out", str(folder), fsize=fsize)
        rec = folder / "record.json"
        if not (rec.is_file() and json.loads(rec.read_text()).get("stop_reason") == "bring_up_failed"):
            return done, folder
        shutil.rmtree(folder)  # frees the small disk for the next try
    raise AssertionError(f"bring-up failed {tries} times: {done.stdout}")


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
    out.mkdir()
    (out / "record.json").write_text('{"verdict": "pass"}\n')  # an earlier run's files
    (out / "signals.csv").write_text("cycle,t_s\r\n0,0\r\n")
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
    assert "Traceback" not in done.stderr, done.stderr
    assert snapshot(out) == {"notes.txt": b"someone's data"}
    second = tmp_path / "run-2"
    rec = json.loads((second / "record.json").read_text())
    assert rec["setup"] == "3wd" and str(second) in done.stdout
    assert not (second / LOCK_NAME).exists()  # the lock goes with the run


def test_a_second_run_on_the_same_folder_is_refused_while_the_first_holds_it(tmp_path):
    """The first run (here: this test process) holds the folder's lock from before bring-up to after its
    record; a second run on it is refused in one line and writes nothing (no interleaved signals.csv)."""
    out = tmp_path / "run"
    claim = claim_run_dir(out)
    try:
        (out / "signals.csv").write_bytes(b"cycle,t_s\r\n")  # the first run's file, just opened
        second = cli(*RUN, "--duration", "1", "--out", str(out))
        assert second.returncode == 2 and len(second.stderr.strip().splitlines()) == 1, second.stderr
        assert "--out" in second.stderr and "Traceback" not in second.stderr
        (out / "signals.csv").unlink()  # a folder holding only the lock: refused by the lock itself
        third = cli(*RUN, "--duration", "1", "--out", str(out))
        assert third.returncode == 2 and "another run is writing into this folder" in third.stderr, third.stderr
        assert sorted(p.name for p in out.iterdir()) == [LOCK_NAME]
    finally:
        claim.release()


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
    done, out = run_to_loop(tmp_path / "run", "--duration", "2", fsize=8000)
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
    done, out = run_to_loop(tmp_path / "run", "--duration", "1", fsize=30000)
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
    done, out = run_to_loop(mnt / "run", "--duration", "4", fsize=fsize)
    assert done.returncode != 0
    assert "Traceback" not in done.stderr and "PASS" not in done.stdout
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and "record.json: not written" in lines[0], done.stderr
    assert ("No space left" if fsize is None else "File too large") in lines[0]
    assert not (out / "record.json").exists()
    assert not [p for p in out.iterdir() if p.name.endswith(".tmp")]  # no half record left behind
