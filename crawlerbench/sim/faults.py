"""Fault injection for the simulated plant: which faults are active now, and what they do to frames.

``FaultSchedule`` turns the scenario's ``faults:`` (and ``--fault`` flags) into activations at a
scenario time or crawler angle, reverting at ``until``. ``FaultGate`` is consulted for every frame the
simulated devices send or receive: a dropped node neither answers nor heartbeats nor listens, frame
faults drop / delay / corrupt a seeded share of frames, bus-off silences everything. One-shot faults
(``emcy``, ``drive-fault``) call back into the plant once.
"""

from __future__ import annotations

import random
import threading
from collections.abc import Callable
from dataclasses import dataclass, field

from ..config.scenario import FAULT_KINDS, ONE_SHOT_FAULTS, Fault

DEFAULT_EMCY_CODE = 0x1000  # generic error
DEFAULT_DRIVE_FAULT_CODE = 0x2310  # continuous over-current (CiA 402 range 0x23xx)
FRAME_FAULTS = ("drop-frames", "delay-frames", "corrupt-frames")


@dataclass(frozen=True)
class Outgoing:
    """A frame leaving a simulated device after the gate: send it ``delay_s`` from now."""

    can_id: int
    data: bytes
    delay_s: float = 0.0


@dataclass
class _Active:
    fault: Fault
    fired: bool = False
    active: bool = False
    crossed_until: bool = False


@dataclass
class FaultGate:
    """The wire-level effect of the currently active faults (thread-safe; read on every frame)."""

    seed: int = 0
    dropped_nodes: set[int] = field(default_factory=set)
    frame_faults: list[Fault] = field(default_factory=list)
    bus_off: bool = False
    imu_silent: bool = False
    imu_stuck: bool = False

    def __post_init__(self) -> None:
        self._rngs: dict[int, random.Random] = {}
        self._lock = threading.Lock()

    def _rng(self, can_id: int) -> random.Random:
        """One seeded stream per CAN ID: a frame's fate depends on its own ID's history only, so lock-step
        runs stay deterministic even though heartbeats interleave on wall-clock time."""
        rng = self._rngs.get(can_id)
        if rng is None:
            rng = self._rngs[can_id] = random.Random(self.seed * 4096 + can_id)
        return rng

    def node_silent(self, node_id: int) -> bool:
        """True while a node neither transmits nor listens (dropped, or the whole bus is off)."""
        return self.bus_off or node_id in self.dropped_nodes

    def outgoing(self, can_id: int, data: bytes, node_id: int) -> Outgoing | None:
        """What becomes of one frame ``node_id`` sends: None when it is lost."""
        if self.node_silent(node_id):
            return None
        delay_s = 0.0
        out = bytes(data)
        with self._lock:
            rng = self._rng(can_id)
            for f in self.frame_faults:
                if f.node is not None and f.node != node_id:
                    continue
                if rng.random() >= f.share:
                    continue
                if f.kind == "drop-frames":
                    return None
                if f.kind == "delay-frames":
                    delay_s = max(delay_s, f.delay_ms / 1000.0)
                elif f.kind == "corrupt-frames" and out:
                    pos = rng.randrange(len(out))
                    flip = rng.randrange(1, 256)
                    out = out[:pos] + bytes([out[pos] ^ flip]) + out[pos + 1 :]
        return Outgoing(can_id, out, delay_s)

    def incoming_ok(self, can_id: int) -> bool:
        """Frames reach the simulated devices unless the bus is off (per-node silence is checked by the node)."""
        return not self.bus_off


def _crossed(value: float, start: float, target: float) -> bool:
    """Has ``value`` reached ``target`` coming from ``start`` (either direction)?"""
    return value >= target if target >= start else value <= target


class FaultSchedule:
    """Activates and reverts faults as scenario time and crawler angle progress.

    ``on_event(fault)`` is called once for each one-shot fault (EMCY, drive fault) when it fires.
    """

    def __init__(
        self,
        faults: list[Fault],
        gate: FaultGate,
        on_event: Callable[[Fault], None],
        on_change: Callable[[Fault, bool], None] | None = None,
    ):
        self.gate = gate
        self.on_event = on_event
        self.on_change = on_change
        self._entries = [_Active(f) for f in faults]
        self._start_angle: float | None = None
        self.log: list[tuple[float, str, bool]] = []  # (scenario time, description, now active)

    @property
    def faults(self) -> list[Fault]:
        return [e.fault for e in self._entries]

    def active(self) -> list[Fault]:
        return [e.fault for e in self._entries if e.active]

    def update(self, t_s: float, theta_rad: float) -> None:
        """Fire/revert every fault whose trigger has been reached at scenario time ``t_s`` / angle."""
        if self._start_angle is None:
            self._start_angle = theta_rad
        for e in self._entries:
            f = e.fault
            value, start = (t_s, 0.0) if f.by == "time" else (theta_rad, self._start_angle)
            if f.kind in ONE_SHOT_FAULTS:
                if not e.fired and _crossed(value, start, f.at):
                    e.fired = True
                    self.log.append((t_s, describe(f), True))
                    self.on_event(f)
                continue
            if not e.fired and _crossed(value, start, f.at):
                e.fired = True
                self._set(e, True, t_s)
            if e.active and f.until is not None and _crossed(value, f.at, f.until):
                self._set(e, False, t_s)

    def _set(self, e: _Active, on: bool, t_s: float) -> None:
        e.active = on
        self.log.append((t_s, describe(e.fault), on))
        self._apply()
        if self.on_change is not None:
            self.on_change(e.fault, on)

    def _apply(self) -> None:
        active = self.active()
        g = self.gate
        g.dropped_nodes = {f.node for f in active if f.kind == "drop-node" and f.node is not None}
        g.frame_faults = [f for f in active if f.kind in FRAME_FAULTS]
        g.bus_off = any(f.kind == "bus-off" for f in active)
        g.imu_silent = any(f.kind == "imu-silence" for f in active)
        g.imu_stuck = any(f.kind == "imu-stuck" for f in active)


def describe(f: Fault) -> str:
    """A short human label, e.g. 'drop-node 6 @2s..3s'."""
    unit = "s" if f.by == "time" else "rad"
    where = f"@{f.at:g}{unit}" + (f"..{f.until:g}{unit}" if f.until is not None else "")
    who = f" {f.node}" if f.node is not None else ""
    extra = ""
    if f.kind in FRAME_FAULTS and f.share < 1.0:
        extra += f" {f.share:.0%}"
    if f.kind == "delay-frames":
        extra += f" +{f.delay_ms:g}ms"
    if f.code is not None:
        extra += f" 0x{f.code:04X}"
    return f"{f.kind}{who}{extra} {where}"


def parse_fault_option(text: str) -> Fault:
    """Parse ``--fault KIND:key=value,...`` (keys as in the scenario's ``faults:``) into a Fault.

    Raises ValueError with a one-line message naming the option and what was expected.
    """
    from pydantic import ValidationError

    kind, _, rest = text.partition(":")
    kind = kind.strip()
    if kind not in FAULT_KINDS:
        raise ValueError(f"--fault {text!r}: expected KIND:key=value,... with KIND one of {', '.join(FAULT_KINDS)}")
    data: dict[str, object] = {"kind": kind}
    for item in filter(None, (p.strip() for p in rest.split(","))):
        key, eq, value = item.partition("=")
        if not eq:
            raise ValueError(f"--fault {text!r}: expected key=value, found {item!r}")
        key = key.strip()
        value = value.strip()
        if key in ("node", "code"):
            try:
                data[key] = int(value, 0)
            except ValueError:
                raise ValueError(f"--fault {text!r}: {key}: expected an integer, found {value!r}") from None
        elif key in ("at", "until", "share", "delay_ms"):  # the schema's numbers are strict: no "2" for 2.0
            try:
                data[key] = float(value)
            except ValueError:
                raise ValueError(f"--fault {text!r}: {key}: expected a number, found {value!r}") from None
        else:
            data[key] = value
    data.setdefault("at", 0.0)
    try:
        return Fault.model_validate(data)
    except ValidationError as exc:
        err = exc.errors()[0]
        loc = ".".join(str(x) for x in err["loc"]) or "(fault)"
        msg = err["msg"].removeprefix("Value error, ")
        if err["type"] == "extra_forbidden":
            keys = ", ".join(k for k in Fault.model_fields if k not in ("kind", "source"))
            msg = f"unknown key: expected one of {keys}"
        raise ValueError(f"--fault {text!r}: {loc}: {msg}") from None
