"""Find the IMU's crawler-rate field in captured CAN traffic (the sensor's framing is not documented).

Pure analysis over frames ``(t_s, can_id, data)``: which IDs are periodic (rate, DLC, which bytes
change); then every candidate field (int16 / int32 / float32 at each offset, both byte orders; and the
EasyProfile stream, per gyro axis) of every periodic ID, ranked by how well it tracks a reference rate
(the crawler rate from the drives' wheel speeds during a jog, or a rate the operator gave while turning
the sensor), with its stationary noise. The best candidate's least-squares fit raw = gain · rate +
offset gives the framing's ``scale``, ``sign`` and ``bias_rad_s``.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable
from dataclasses import dataclass

import numpy as np

from ..config.profile import ImuFraming
from .imu_codec import EP_SYNC, ImuDecoder, value_struct

Frame = tuple[float, int, bytes]
DTYPE_SIZE = {"int16": 2, "int32": 4, "float32": 4}
DTYPE_ORDER = ("int16", "int32", "float32")  # on a tie the narrower field wins
MIN_FRAMES = 5
TRACKS = 0.7  # |correlation| a field needs to count as tracking the motion (a jog with wheel slip: ~0.83)
TIE = 0.01  # fields within this of the best correlation track equally well


@dataclass(frozen=True)
class PeriodicId:
    """One CAN ID seen repeatedly: how often, how long, and which byte positions change."""

    can_id: int
    count: int
    rate_hz: float
    dlcs: tuple[int, ...]
    changing: tuple[int, ...]
    easyprofile: bool


@dataclass(frozen=True)
class Candidate:
    """One way to read a rate out of a periodic ID, and how it did."""

    can_id: int
    kind: str  # raw (one value per frame) or easyprofile
    dtype: str
    byte_offset: int
    byte_order: str
    axis: int
    correlation: float  # with the reference over the whole capture (nan without one)
    still_std: float  # raw units, while still
    gain: float  # raw units per rad/s of the reference (nan without one)
    offset: float  # raw units at zero rate
    samples: int
    scale_rel_se: float = math.nan  # the scale's relative standard error, from the levels' noise (nan: unknown)

    @property
    def noise_rad_s(self) -> float:
        return self.still_std / abs(self.gain) if self.gain and math.isfinite(self.gain) else math.nan

    def describe(self) -> str:
        where = f"0x{self.can_id:03X}"
        if self.kind == "easyprofile":
            return f"{where} EasyProfile gyro axis {self.axis}"
        return f"{where} {self.dtype} {self.byte_order}-endian at byte {self.byte_offset}"

    def framing(self, kind: str, source: str) -> ImuFraming:
        """The ``can.imu`` section this candidate proposes (``kind``: canopen-tpdo or raw for one-value frames)."""
        sign = 1 if self.gain >= 0 else -1
        if self.kind == "easyprofile":
            return ImuFraming(kind="easyprofile", can_id=self.can_id, axis=self.axis, sign=sign,  # type: ignore[arg-type]
                              scale=1.0, bias_rad_s=sign * self.offset, source=source)
        scale = 1.0 / abs(self.gain)
        return ImuFraming(kind=kind, can_id=self.can_id, byte_offset=self.byte_offset, dtype=self.dtype,  # type: ignore[arg-type]
                          byte_order=self.byte_order, scale=float(f"{scale:.6g}"), unit="rad_s",  # type: ignore[arg-type]
                          sign=sign, bias_rad_s=float(f"{sign * self.offset * scale:.6g}"), source=source)  # type: ignore[arg-type]


def periodic_ids(frames: Iterable[Frame], exclude: frozenset[int] | set[int] = frozenset(),
                 min_frames: int = MIN_FRAMES) -> list[PeriodicId]:
    """Every ID seen at least ``min_frames`` times (``exclude``: the drives' and master's own IDs)."""
    by_id: dict[int, list[Frame]] = {}
    for f in frames:
        if f[1] not in exclude:
            by_id.setdefault(f[1], []).append(f)
    out = []
    for can_id, fs in sorted(by_id.items()):
        if len(fs) < min_frames:
            continue
        span = fs[-1][0] - fs[0][0]
        width = max(len(f[2]) for f in fs)
        changing = tuple(i for i in range(width) if len({f[2][i] for f in fs if len(f[2]) > i}) > 1)
        stream = b"".join(f[2] for f in fs)
        out.append(PeriodicId(can_id, len(fs), (len(fs) - 1) / span if span > 0 else math.inf,
                              tuple(sorted({len(f[2]) for f in fs})), changing, stream.count(EP_SYNC) >= 2))
    return out


def _field_values(fs: list[Frame], dtype: str, offset: int, order: str) -> tuple[np.ndarray, np.ndarray] | None:
    st = value_struct(dtype, order)
    rows = [(t, st.unpack_from(d, offset)[0]) for t, _i, d in fs if len(d) >= offset + st.size]
    if len(rows) < MIN_FRAMES:
        return None
    t = np.array([r[0] for r in rows])
    v = np.array([r[1] for r in rows], dtype=float)
    if not np.all(np.isfinite(v)) or np.max(np.abs(v)) > 1e9:
        return None  # float32 garbage: NaN, inf or absurd magnitudes
    return t, v


def _easyprofile_values(fs: list[Frame], can_id: int, axis: int) -> tuple[np.ndarray, np.ndarray] | None:
    framing = ImuFraming(kind="easyprofile", can_id=can_id, axis=axis)  # type: ignore[arg-type]
    dec = ImuDecoder(framing)
    rows = [(t, r) for t, i, d in fs if (r := dec.feed(i, d, t)) is not None]
    if len(rows) < MIN_FRAMES:
        return None
    return np.array([r[0] for r in rows]), np.array([r[1] for r in rows], dtype=float)


def _level_gain(t: np.ndarray, v: np.ndarray, ref: np.ndarray, quiet: np.ndarray,
                steady: tuple[float, float] | None) -> tuple[float, float]:
    """Raw units per rad/s from the levels: (mean raw while steady − while still) / (the same of the
    reference), and its relative standard error from the sensor's scatter in both windows. Unlike a
    least-squares slope it is not pulled towards zero when the reference and the sensor's frames are
    misaligned in time (a loaded machine delays one or the other) or the crawler's start-up transient
    differs from the wheels'. (nan, nan) where a window has too few samples."""
    moving = (t >= steady[0]) & (t <= steady[1]) if steady is not None else np.zeros(len(t), dtype=bool)
    n_m, n_q = np.count_nonzero(moving), np.count_nonzero(quiet)
    if n_m < 3 or n_q < 3:
        return math.nan, math.nan
    d_ref = float(np.mean(ref[moving]) - np.mean(ref[quiet]))
    d_v = float(np.mean(v[moving]) - np.mean(v[quiet]))
    if d_ref == 0 or d_v == 0:
        return math.nan, math.nan
    se = math.sqrt(float(np.var(v[moving], ddof=1)) / n_m + float(np.var(v[quiet], ddof=1)) / n_q)
    return d_v / d_ref, se / abs(d_v)


def _score(can_id: int, kind: str, dtype: str, offset: int, order: str, axis: int, t: np.ndarray, v: np.ndarray,
           still: tuple[float, float], reference: Callable[[np.ndarray], np.ndarray] | None,
           steady: tuple[float, float] | None = None) -> Candidate:
    quiet = (t >= still[0]) & (t <= still[1])
    still_std = float(np.std(v[quiet])) if np.count_nonzero(quiet) >= 2 else math.nan
    corr = gain = rel_se = math.nan
    offset_raw = float(np.mean(v[quiet])) if np.any(quiet) else math.nan
    if reference is not None:
        ref = reference(t)
        if np.std(ref) > 0 and np.std(v) > 0:
            corr = float(np.corrcoef(ref, v)[0, 1])
            gain, offset_raw = (float(x) for x in np.polyfit(ref, v, 1))
            level, rel_se = _level_gain(t, v, ref, quiet, steady)
            if math.isfinite(level):  # the levels' gain, and the still level as the zero
                gain, offset_raw = level, float(np.mean(v[quiet])) - level * float(np.mean(ref[quiet]))
    return Candidate(can_id, kind, dtype, offset, order, axis, corr, still_std, gain, offset_raw, len(v), rel_se)


def candidates(frames: list[Frame], ids: list[PeriodicId], still: tuple[float, float],
               reference: Callable[[np.ndarray], np.ndarray] | None,
               steady: tuple[float, float] | None = None) -> list[Candidate]:
    """Every candidate field of every periodic ID, best first: |correlation| with the reference; among
    those within ``TIE`` of the best, an aligned field first (a value at a multiple of its size: the
    middle bytes of a wider value track the motion just as well), then the finest resolution (the upper
    bytes of a value track it too, coarsely), then the wider field (the lower half of a value that
    stays small tracks it exactly). Without a reference: aligned, narrow, quiet first."""
    out: list[Candidate] = []
    for pid in ids:
        fs = [f for f in frames if f[1] == pid.can_id]
        if pid.easyprofile:
            for axis in range(3):
                got = _easyprofile_values(fs, pid.can_id, axis)
                if got is not None:
                    out.append(_score(pid.can_id, "easyprofile", "float32", 0, "little", axis, *got, still, reference,
                                      steady))
            continue
        for dtype in DTYPE_ORDER:
            for offset in range(0, max(pid.dlcs) - DTYPE_SIZE[dtype] + 1):
                for order in ("little", "big"):
                    got = _field_values(fs, dtype, offset, order)
                    if got is not None and np.std(got[1]) > 0:
                        out.append(_score(pid.can_id, "raw", dtype, offset, order, 2, *got, still, reference,
                                          steady))
    if reference is None:
        return sorted(out, key=lambda c: (c.byte_offset % DTYPE_SIZE[c.dtype] != 0, DTYPE_ORDER.index(c.dtype),
                                          c.still_std))
    out.sort(key=lambda c: -_abs_r(c))
    if not out:
        return out
    top = _abs_r(out[0])
    close = [c for c in out if _abs_r(c) >= top - TIE]
    close.sort(key=lambda c: (c.byte_offset % DTYPE_SIZE[c.dtype] != 0, round(math.log10(_resolution(c)), 1),
                              -DTYPE_SIZE[c.dtype], -_abs_r(c)))
    return close + out[len(close):]


def _abs_r(c: Candidate) -> float:
    return abs(c.correlation) if math.isfinite(c.correlation) else 0.0


def _resolution(c: Candidate) -> float:
    """rad/s per count: of fields that track equally well, the finest is the whole value."""
    return 1.0 / abs(c.gain) if c.gain and math.isfinite(c.gain) else math.inf


def step_reference(motion: tuple[float, float], rate_rad_s: float) -> Callable[[np.ndarray], np.ndarray]:
    """A rate the operator gave: ``rate_rad_s`` during the motion window, zero otherwise."""
    return lambda t: np.where((t >= motion[0]) & (t <= motion[1]), rate_rad_s, 0.0)


def sampled_reference(times_s: np.ndarray, rates_rad_s: np.ndarray) -> Callable[[np.ndarray], np.ndarray]:
    """A measured reference (the crawler rate from the wheels during a jog), interpolated."""
    return lambda t: np.interp(t, times_s, rates_rad_s)


def tracks(c: Candidate) -> bool:
    return math.isfinite(c.correlation) and abs(c.correlation) >= TRACKS
