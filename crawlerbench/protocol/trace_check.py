"""Frame-by-frame check of a CAN trace against the bench's expected wire plan (pure: no bus, no clock).

The plan is what the master and the plant must put on the wire in a trial:

- SYNC at COB-ID 0x080 with DLC 0, every ``sync_period_s`` (mean within ``sync_tolerance``, and, if
  ``sync_jitter`` is given, every single interval within it);
- per drive node n: RPDO1 at 0x200+n DLC 5 (master → drive), TPDO1 at 0x180+n DLC 5 and TPDO2 at
  0x280+n DLC 8 (drive → master);
- the IMU frame at ``imu_id`` (DLC ``imu_dlc`` when given);
- the CANopen service frames of the plan's nodes (NMT 0x000 DLC 2, EMCY 0x080+n DLC 8, SDO 0x580+n /
  0x600+n DLC 8, heartbeat 0x700+n DLC 1) are allowed, as is anything in ``extra_ids``.

Frames are analysed in timestamp order (the kernel stamps a frame when it enters the bus; under load
a recording socket may receive frames a few ms out of that order); a step back in time larger than
``reorder_tolerance_s`` is itself a violation.

``check_trace(messages, plan)`` returns human-readable violations (an empty list means the trace
conforms). Anything with ``arbitration_id``, ``dlc``, ``timestamp``, ``is_extended_id``,
``is_remote_frame`` and ``is_error_frame`` works (``can.Message`` does); ``check_trace_file`` reads a
candump / any python-can log with ``can.LogReader`` first.

Run on a file: ``python -m crawlerbench.protocol.trace_check TRACE.log --nodes 5,6,7 --imu 0x1F8 --sync-period 0.02``
(exit 0 conforming, 1 violations, 2 unreadable file).
"""

from __future__ import annotations

import argparse
import itertools
import statistics
import sys
from collections import Counter
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from .cobid import COB_EMCY, COB_HEARTBEAT, COB_NMT, COB_RPDO, COB_SDO_RX, COB_SDO_TX, COB_SYNC, COB_TPDO
from .pdo import RPDO1, TPDO1, TPDO2, pdo_bytes

COB_TPDO1, COB_TPDO2 = COB_TPDO[0], COB_TPDO[1]
COB_RPDO1 = COB_RPDO[0]

SYNC_DLC = 0  # the EPOS4 consumes a SYNC without counter
RPDO1_DLC = pdo_bytes(RPDO1)
TPDO1_DLC = pdo_bytes(TPDO1)
TPDO2_DLC = pdo_bytes(TPDO2)

#: at most this many violations of one kind are listed one by one; the rest are counted
MAX_LISTED = 5


@dataclass(frozen=True)
class TracePlan:
    """What a conforming trace contains (see the module docstring)."""

    node_ids: tuple[int, ...]
    sync_period_s: float
    imu_id: int | None = None
    imu_dlc: int | None = None
    sync_tolerance: float = 0.05  # relative, on the mean SYNC interval
    sync_jitter: float | None = None  # relative, on every SYNC interval; None: not checked
    min_syncs: int = 2
    # frames may reach the recording socket out of timestamp order by this much (seen: 3 ms on vcan0 in a
    # 2-CPU emulated VM, where each CPU's backlog delivers on its own); they are analysed in timestamp
    # order, and a larger step back in time is a violation (an untrustworthy trace, e.g. merged files)
    reorder_tolerance_s: float = 0.01
    require_all: bool = True  # every planned PDO / the IMU must appear at least once
    pdo_per_sync: bool = False  # each TPDO of each node exactly once, RPDO1 at most once per SYNC cycle
    extra_ids: frozenset[int] = field(default_factory=frozenset)  # more allowed COB-IDs, any DLC

    def __post_init__(self) -> None:
        if not self.node_ids:
            raise ValueError("TracePlan needs at least one node id")
        for n in self.node_ids:
            if not 1 <= n <= 127:
                raise ValueError(f"node id {n} outside 1..127")
        if self.sync_period_s <= 0:
            raise ValueError(f"sync_period_s must be > 0, got {self.sync_period_s}")
        if self.reorder_tolerance_s < 0:
            raise ValueError(f"reorder_tolerance_s must be >= 0, got {self.reorder_tolerance_s}")

    def expected(self) -> dict[int, tuple[str, int | None]]:
        """COB-ID → (name, DLC or None for any) of every frame the plan allows."""
        exp: dict[int, tuple[str, int | None]] = {COB_NMT: ("NMT", 2)}
        for n in self.node_ids:
            exp[COB_EMCY + n] = (f"EMCY of node {n}", 8)
            exp[COB_SDO_TX + n] = (f"SDO response of node {n}", 8)
            exp[COB_SDO_RX + n] = (f"SDO request to node {n}", 8)
            exp[COB_HEARTBEAT + n] = (f"heartbeat of node {n}", 1)
        for i in sorted(self.extra_ids):
            exp[i] = (f"extra frame 0x{i:03X}", None)
        # the plan's own frames win over service frames that share an id
        exp.update(self.planned())
        return exp

    def planned(self) -> dict[int, tuple[str, int | None]]:
        """COB-ID → (name, DLC) of the frames a trial must carry (SYNC, PDOs, IMU)."""
        p: dict[int, tuple[str, int | None]] = {COB_SYNC: ("SYNC", SYNC_DLC)}
        for n in self.node_ids:
            p[COB_RPDO1 + n] = (f"RPDO1 of node {n}", RPDO1_DLC)
            p[COB_TPDO1 + n] = (f"TPDO1 of node {n}", TPDO1_DLC)
            p[COB_TPDO2 + n] = (f"TPDO2 of node {n}", TPDO2_DLC)
        if self.imu_id is not None:
            p[self.imu_id] = ("IMU", self.imu_dlc)
        return p


class _Listing:
    """Collects violations of one kind, listing the first few and counting the rest."""

    def __init__(self, out: list[str]) -> None:
        self.out = out
        self.counts: Counter[str] = Counter()

    def add(self, kind: str, text: str, *, capped: bool = True) -> None:
        self.counts[kind] += 1
        if not capped or self.counts[kind] <= MAX_LISTED:
            self.out.append(text)

    def close(self) -> None:
        for kind, n in self.counts.items():
            if n > MAX_LISTED and kind != "missing":
                self.out.append(f"... and {n - MAX_LISTED} more {kind} violations ({n} in all)")


def _where(index: int, msg: Any) -> str:
    return f"frame #{index} (t={float(msg.timestamp):.6f} s)"


def _check_order(frames: list[tuple[int, Any]], plan: TracePlan, listing: _Listing) -> None:
    """Frames recorded out of timestamp order by more than the plan's reorder tolerance."""
    latest: float | None = None
    for i, msg in frames:
        t = float(msg.timestamp)
        if latest is not None and t < latest - plan.reorder_tolerance_s:
            listing.add(
                "ordering",
                f"{_where(i, msg)}: timestamp {(latest - t) * 1e3:.3f} ms before a frame recorded earlier "
                f"(tolerance {plan.reorder_tolerance_s * 1e3:.3f} ms)",
            )
        latest = t if latest is None else max(latest, t)


def _close_cycle(plan: TracePlan, cycle: Counter[int], cycle_start: float, end_index: int,
                 listing: _Listing) -> None:
    """One SYNC cycle's PDO counts: each TPDO exactly once, RPDO1 at most once."""
    for n in plan.node_ids:
        for base, name in ((COB_TPDO1, "TPDO1"), (COB_TPDO2, "TPDO2")):
            k = cycle[base + n]
            if k != 1:
                listing.add(
                    "per-cycle",
                    f"SYNC cycle starting t={cycle_start:.6f} s (ending before frame #{end_index}): "
                    f"{name} of node {n} (0x{base + n:03X}) seen {k} times, expected exactly once",
                )
        k = cycle[COB_RPDO1 + n]
        if k > 1:
            listing.add(
                "per-cycle",
                f"SYNC cycle starting t={cycle_start:.6f} s: RPDO1 of node {n} (0x{COB_RPDO1 + n:03X}) "
                f"seen {k} times, expected at most once",
            )


def _frame_problem(i: int, msg: Any, expected: dict[int, tuple[str, int | None]]) -> tuple[str, str] | None:
    """(kind, sentence) when a frame is not one the plan allows at all."""
    cob = int(msg.arbitration_id)
    if getattr(msg, "is_error_frame", False):
        return "error-frame", f"{_where(i, msg)}: error frame on the bus"
    if msg.is_extended_id:
        return "id", f"{_where(i, msg)}: extended (29-bit) id 0x{cob:08X}; CANopen uses 11-bit COB-IDs"
    if getattr(msg, "is_remote_frame", False):
        return "rtr", f"{_where(i, msg)}: remote frame at 0x{cob:03X}; the plan has none"
    if cob not in expected:
        return "id", f"{_where(i, msg)}: unexpected COB-ID 0x{cob:03X} (DLC {msg.dlc}); not in the plan"
    return None


def _check_frames(frames: list[tuple[int, Any]], plan: TracePlan, listing: _Listing
                  ) -> tuple[Counter[int], list[float]]:
    """Ids, DLCs and per-SYNC-cycle PDO counts in wire order; returns (frames seen per id, SYNC times)."""
    expected = plan.expected()
    seen: Counter[int] = Counter()
    sync_times: list[float] = []
    cycle: Counter[int] = Counter()  # planned PDO ids seen since the last SYNC
    cycle_start: float | None = None
    for i, msg in frames:
        problem = _frame_problem(i, msg, expected)
        if problem is not None:
            listing.add(*problem)
            continue
        cob = int(msg.arbitration_id)
        name, dlc = expected[cob]
        if dlc is not None and msg.dlc != dlc:
            listing.add("dlc", f"{_where(i, msg)}: {name} (0x{cob:03X}) has DLC {msg.dlc}, expected {dlc}")
        seen[cob] += 1
        if cob == COB_SYNC:
            if plan.pdo_per_sync and cycle_start is not None:
                _close_cycle(plan, cycle, cycle_start, i, listing)
            cycle.clear()
            cycle_start = float(msg.timestamp)
            sync_times.append(cycle_start)
        elif cycle_start is not None:
            cycle[cob] += 1
    return seen, sync_times


def _check_sync(sync_times: list[float], plan: TracePlan, listing: _Listing) -> None:
    """Enough SYNCs, their mean period within tolerance, and (when asked) every interval within the jitter."""
    if len(sync_times) < plan.min_syncs:
        listing.add("sync", f"only {len(sync_times)} SYNC frame(s) in the trace, expected at least {plan.min_syncs}")
    if len(sync_times) < 2:
        return
    intervals = [b - a for a, b in itertools.pairwise(sync_times)]
    mean = statistics.fmean(intervals)
    T = plan.sync_period_s
    if abs(mean - T) > plan.sync_tolerance * T:
        listing.add(
            "sync",
            f"mean SYNC period {mean * 1e3:.3f} ms over {len(intervals)} intervals, expected "
            f"{T * 1e3:.3f} ms ± {plan.sync_tolerance:.0%}",
        )
    if plan.sync_jitter is not None:
        lo, hi = T * (1 - plan.sync_jitter), T * (1 + plan.sync_jitter)
        bad = [(k, d) for k, d in enumerate(intervals) if not lo <= d <= hi]
        if bad:
            k, d = max(bad, key=lambda kd: abs(kd[1] - T))
            listing.add(
                "sync",
                f"{len(bad)} of {len(intervals)} SYNC intervals outside {lo * 1e3:.3f}..{hi * 1e3:.3f} ms; "
                f"worst {d * 1e3:.3f} ms after the SYNC at t={sync_times[k]:.6f} s",
            )


def check_trace(messages: Iterable[Any], plan: TracePlan) -> list[str]:
    """Every way ``messages`` departs from ``plan``, as readable sentences; [] when it conforms."""
    violations: list[str] = []
    listing = _Listing(violations)
    frames = list(enumerate(messages))
    if not frames:
        return ["the trace is empty"]
    _check_order(frames, plan, listing)
    # wire order: the kernel's timestamps (stable for equal times), "frame #i" keeps the recorded index
    frames.sort(key=lambda im: (float(im[1].timestamp), im[0]))
    seen, sync_times = _check_frames(frames, plan, listing)
    _check_sync(sync_times, plan, listing)
    if plan.require_all:
        for cob, (name, _dlc) in plan.planned().items():
            if cob != COB_SYNC and seen[cob] == 0:
                listing.add("missing", f"no {name} (0x{cob:03X}) in the trace", capped=False)
    listing.close()
    return violations


def read_trace(path: str | Path) -> list[Any]:
    """All messages of a python-can log file (candump ``.log``, ``.asc``, ``.blf``, ...)."""
    import can  # only here: the checker itself needs no python-can

    with can.LogReader(str(path)) as reader:
        return list(reader)


def check_trace_file(path: str | Path, plan: TracePlan) -> list[str]:
    """``check_trace`` on a log file read with ``can.LogReader``."""
    return check_trace(read_trace(path), plan)


def _int_list(text: str) -> tuple[int, ...]:
    return tuple(int(x, 0) for x in text.split(",") if x.strip())


def main(argv: Sequence[str] | None = None) -> int:
    prog = "python -m crawlerbench.protocol.trace_check"
    ap = argparse.ArgumentParser(prog=prog, description=__doc__.splitlines()[0])
    ap.add_argument("trace", help="candump .log (or any format can.LogReader reads)")
    ap.add_argument("--nodes", type=_int_list, required=True, help="drive node ids, e.g. 5,6,7")
    ap.add_argument("--sync-period", type=float, required=True, help="expected SYNC period in seconds")
    ap.add_argument("--sync-tolerance", type=float, default=0.05, help="relative tolerance on the mean period")
    ap.add_argument("--sync-jitter", type=float, default=None, help="relative tolerance on every interval")
    ap.add_argument("--reorder-tolerance", type=float, default=0.01, help="seconds a frame may be out of order")
    ap.add_argument("--imu", type=lambda s: int(s, 0), default=None, help="IMU COB-ID, e.g. 0x1F8")
    ap.add_argument("--imu-dlc", type=int, default=None)
    ap.add_argument("--extra", type=_int_list, default=(), help="more allowed COB-IDs, e.g. 0x701")
    ap.add_argument("--pdo-per-sync", action="store_true", help="each TPDO exactly once per SYNC cycle")
    a = ap.parse_args(argv)
    plan = TracePlan(
        node_ids=a.nodes,
        sync_period_s=a.sync_period,
        sync_tolerance=a.sync_tolerance,
        sync_jitter=a.sync_jitter,
        reorder_tolerance_s=a.reorder_tolerance,
        imu_id=a.imu,
        imu_dlc=a.imu_dlc,
        extra_ids=frozenset(a.extra),
        pdo_per_sync=a.pdo_per_sync,
    )
    try:
        msgs = read_trace(a.trace)
    except (OSError, ValueError) as e:
        print(f"{a.trace}: cannot read the trace: {e}", file=sys.stderr)
        return 2
    violations = check_trace(msgs, plan)
    for v in violations:
        print(f"{a.trace}: {v}")
    if not violations:
        print(f"{a.trace}: {len(msgs)} frames conform to the plan")
    return 1 if violations else 0


if __name__ == "__main__":
    raise SystemExit(main())
