"""Trial metrics (paper Section 8, model.md §8) from per-cycle signal arrays: pure numpy.

Inputs are time-first arrays (n, ...) for crawler signals and (n, ..., 3) per wheel, so a single
recorded signals.csv (n,) / (n, 3) and a batched simulation (n, B) / (n, B, 3) go through the same
code. Sample k holds for Δt_k = t_{k+1} − t_k (the last sample for the median period), as a
sampled loop does.

Formulas (sums over samples k, wheels i in the setup's driven set D, |D| wheels, duration T = ΣΔt_k):
    distance_rad   = θ_end − θ_0                       (θ_end: the angle after the last cycle if given)
    mean_abs_slip  = (1 / (n·|D|)) Σ_k Σ_{i∈D} |λ_i,k|    (per wheel: (1/n) Σ_k |λ_i,k|)
    iae            = (1 / T) Σ_k |ω_ref,k − θ̇_k|·Δt_k      (rad/s: the mean rate error)
    iae_paper      = (1 / T) Σ_k |ω_ref,k − θ̇_k|           (rad/s per s: Eq. 42 as printed, see below)
    meaci          = (1 / n) Σ_k Σ_{i∈D} |τ_i,k|           (Nm)
    meaci_nominal  = (1 / n) Σ_k Σ_{i∈D} |τ_i,k| / τ_nom   (-: Eq. 41, torque in units of the nominal torque)
    energy_j       = Σ_k Σ_{i∈D} |τ_i,k·ω_i,k|·Δt_k        (mechanical energy at the wheel shafts)
    energy_per_rad = energy_j / |distance_rad|          (J/rad; NaN when the crawler did not move)

Table 7's units (the paper's numbers are comparable with these two, not with iae / meaci):
- Eq. 41 sums τ_c,nom,i, the control torque *normalised*: we divide by the nominal (continuous) torque
  at the wheel shaft, τ_nom = 42 Nm (the motor's nominal torque through G1·G2, ``drive.
  torque_continuous_nm``), because that is the torque a drive's "nominal" refers to (EPOS4 torque
  set-points are per mille of the rated torque) and it puts the paper's 3wd PID NOM value (3.38)
  next to ours (3.45 = 145 Nm / 42 Nm); NaN when the nominal torque is not given.
- Eq. 42 is printed as IAE = Σ_0^n |e_ω(n)|, "normalised according to the time duration": a sum over
  the samples without Δt, divided by the duration T. That is rate_hz × the mean error (50 × at 50 Hz),
  numerically close to the mean error in deg/s (57.3 ×); the paper's values (0.24-0.44 for 3wd closed
  loop, up to 3.38 where the crawler stalls: a stalled crawler's error is the whole 0.05 rad/s, i.e.
  2.5 here) fit this reading and cannot be a mean in rad/s (that would be 5-70 times the reference).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

MIN_DISTANCE_RAD = 1e-6


@dataclass
class Metrics:
    """Scalars (or arrays of the batch shape); *_per_wheel carry a trailing axis of 3 (NaN if undriven)."""

    distance_rad: np.ndarray | float
    mean_abs_slip: np.ndarray | float
    iae: np.ndarray | float
    meaci: np.ndarray | float
    iae_paper: np.ndarray | float
    meaci_nominal: np.ndarray | float
    energy_j: np.ndarray | float
    energy_per_rad: np.ndarray | float
    duration_s: float
    mean_abs_slip_per_wheel: np.ndarray
    mean_abs_torque_per_wheel_nm: np.ndarray

    def as_dict(self, row: int | None = None) -> dict[str, object]:
        """JSON-ready values (NaN → None) of a single run, or of row ``row`` of batched metrics."""
        def val(x: object) -> object:
            a = np.asarray(x, dtype=float)
            if row is not None:
                a = a[row]
            if a.ndim == 0:
                f = float(a)
                return f if np.isfinite(f) else None
            return [float(v) if np.isfinite(v) else None for v in a.reshape(-1)]

        return {
            "distance_rad": val(self.distance_rad),
            "mean_abs_slip": val(self.mean_abs_slip),
            "iae": val(self.iae),
            "meaci": val(self.meaci),
            "iae_paper": val(self.iae_paper),
            "meaci_nominal": val(self.meaci_nominal),
            "energy_j": val(self.energy_j),
            "energy_per_rad": val(self.energy_per_rad),
            "duration_s": float(self.duration_s),
            "per_wheel": {
                "mean_abs_slip": val(self.mean_abs_slip_per_wheel),
                "mean_abs_torque_nm": val(self.mean_abs_torque_per_wheel_nm),
            },
        }


def sample_durations_s(t_s: np.ndarray) -> np.ndarray:
    """Δt_k per sample (n,): the gap to the next sample, the last one the median gap."""
    t = np.asarray(t_s, dtype=float)
    if t.ndim != 1 or t.size == 0:
        raise ValueError("t_s must be a non-empty 1-D array of sample times")
    if t.size == 1:
        raise ValueError("at least two samples are needed to know the sample period")
    gaps = np.diff(t)
    if np.any(gaps <= 0):
        raise ValueError("t_s must be strictly increasing")
    return np.append(gaps, np.median(gaps))


def _check_shapes(n: int, mask: np.ndarray, *arrays: np.ndarray) -> None:
    """ValueError naming the first signal whose sample count (or wheel axis) does not fit."""
    if not mask.any():
        raise ValueError("at least one driven wheel is needed")
    names = ("crawler_angle_rad", "crawler_rate_rad_s", "slip", "torque_nm", "wheel_speed_rad_s")
    for name, a, extra in zip(names, arrays, (0, 0, 1, 1, 1), strict=True):
        if a.shape[0] != n or (extra and a.shape[-1] != 3):
            raise ValueError(f"{name}: expected {n} samples{' x 3 wheels' if extra else ''}, found shape {a.shape}")


def compute_metrics(
    t_s: np.ndarray,
    reference_rad_s: np.ndarray | float,
    crawler_angle_rad: np.ndarray,
    crawler_rate_rad_s: np.ndarray,
    slip: np.ndarray,
    torque_nm: np.ndarray,
    wheel_speed_rad_s: np.ndarray,
    driven: np.ndarray | list[bool],
    theta_end_rad: np.ndarray | float | None = None,
    torque_nominal_nm: float | None = None,
) -> Metrics:
    """The Section 8 metrics; see the module docstring for every formula."""
    dt = sample_durations_s(t_s)
    n = dt.size
    ang = np.asarray(crawler_angle_rad, dtype=float)
    rate = np.asarray(crawler_rate_rad_s, dtype=float)
    lam = np.asarray(slip, dtype=float)
    tq = np.asarray(torque_nm, dtype=float)
    om = np.asarray(wheel_speed_rad_s, dtype=float)
    mask = np.asarray(driven, dtype=bool).reshape(3)
    _check_shapes(n, mask, ang, rate, lam, tq, om)
    ref = np.asarray(reference_rad_s, dtype=float)
    ref = np.broadcast_to(ref.reshape(ref.shape + (1,) * (rate.ndim - ref.ndim)) if ref.ndim else ref, rate.shape)
    w_dt = dt.reshape((n,) + (1,) * (rate.ndim - 1))
    duration = float(dt.sum())
    end = ang[-1] if theta_end_rad is None else np.asarray(theta_end_rad, dtype=float)
    distance = end - ang[0]
    abs_slip = np.abs(lam[..., mask])
    mean_abs_slip = abs_slip.mean(axis=(0, -1))
    iae = (np.abs(ref - rate) * w_dt).sum(axis=0) / duration
    iae_paper = np.abs(ref - rate).sum(axis=0) / duration
    abs_tq = np.abs(tq[..., mask])
    meaci = abs_tq.sum(axis=-1).mean(axis=0)
    meaci_nominal = meaci / torque_nominal_nm if torque_nominal_nm else np.full(np.shape(meaci), np.nan)
    power = np.abs(tq[..., mask] * om[..., mask]).sum(axis=-1)
    energy = (power * w_dt).sum(axis=0)
    moved = np.abs(distance) > MIN_DISTANCE_RAD
    energy_per_rad = np.where(moved, energy / np.where(moved, np.abs(distance), 1.0), np.nan)
    per_slip = np.where(mask, np.abs(lam).mean(axis=0), np.nan)
    per_tq = np.where(mask, np.abs(tq).mean(axis=0), np.nan)

    def scalar(x: np.ndarray) -> np.ndarray | float:
        return float(x) if np.ndim(x) == 0 else x

    return Metrics(
        distance_rad=scalar(distance),
        mean_abs_slip=scalar(mean_abs_slip),
        iae=scalar(iae),
        meaci=scalar(meaci),
        iae_paper=scalar(iae_paper),
        meaci_nominal=scalar(meaci_nominal),
        energy_j=scalar(energy),
        energy_per_rad=scalar(energy_per_rad),
        duration_s=duration,
        mean_abs_slip_per_wheel=per_slip,
        mean_abs_torque_per_wheel_nm=per_tq,
    )


def metrics_of(result: object, torque_nominal_nm: float | None = None) -> Metrics:
    """Metrics of a trial.simulate.SimResult (true rate and slip, commanded torque)."""
    r = result
    return compute_metrics(
        r.t_s, r.reference_rad_s, r.crawler_angle_rad, r.crawler_rate_rad_s, r.slip,  # type: ignore[attr-defined]
        r.torque_cmd_nm, r.wheel_speed_rad_s, r.driven, theta_end_rad=r.theta_end_rad,  # type: ignore[attr-defined]
        torque_nominal_nm=torque_nominal_nm,
    )
