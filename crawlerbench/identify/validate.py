"""Model validation (paper Section 5.3, Fig. 10): replay the logged wheel torques into the model.

The plant starts from the logged state (angle, crawler rate, wheel speeds of the first sample) and
is stepped with the logged torques held over each sample interval; its crawler rate and angle are
compared with the log. Alignment: the drives report the torque that acted during the cycle that just
ended, so the torque over [t_k, t_{k+1}] is ``torque_meas[k+1]`` (``torque="cmd"`` uses the commanded
``torque_cmd[k]`` instead). Reported: RMS rate and angle errors, the final-position error in % of the
logged distance (the paper: 2.5 %), and the logged rate's own noise (RMS of its deviation from a
Savitzky-Golay smoothing) as the floor under which a rate error means nothing, and the rate error
against that smoothed log (the model's own share of the error).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

import numpy as np
from scipy.signal import savgol_filter

from ..config.profile import Profile
from ..config.scenario import held_value
from ..model.plant import CrawlerPlant
from ..model.surface import SurfaceSchedule
from .rundata import RunData


@dataclass
class ValidationResult:
    """Logged and model signals (n,) and the error figures."""

    t_s: np.ndarray
    rate_log_rad_s: np.ndarray
    rate_model_rad_s: np.ndarray
    angle_log_rad: np.ndarray
    angle_model_rad: np.ndarray
    rms_rate_error_rad_s: float
    rms_rate_error_smoothed_rad_s: float  # against the Savitzky-Golay smoothed log: the model's share
    rms_angle_error_rad: float
    final_position_error_pct: float
    distance_log_rad: float
    distance_model_rad: float
    rate_noise_floor_rad_s: float
    torque_source: str
    profile_name: str
    crawler_inertia_kgm2: float
    warnings: list[str] = field(default_factory=list)

    def as_dict(self) -> dict[str, object]:
        return {
            "rms_rate_error_rad_s": self.rms_rate_error_rad_s,
            "rms_rate_error_smoothed_rad_s": self.rms_rate_error_smoothed_rad_s,
            "rms_angle_error_rad": self.rms_angle_error_rad,
            "final_position_error_pct": self.final_position_error_pct,
            "distance_log_rad": self.distance_log_rad,
            "distance_model_rad": self.distance_model_rad,
            "rate_noise_floor_rad_s": self.rate_noise_floor_rad_s,
            "torque_source": self.torque_source,
            "profile": self.profile_name,
            "crawler_inertia_kgm2": self.crawler_inertia_kgm2,
            "samples": int(self.t_s.size),
            "warnings": list(self.warnings),
        }


def validate_run(run: RunData, profile: Profile | None = None,
                 torque: Literal["meas", "cmd"] = "meas") -> ValidationResult:
    """Replay the run's torques into the model built from ``profile`` (default: the run's)."""
    params = run.params(profile)
    sig = run.signals
    t = sig["t_s"]
    rate_log = sig["crawler_rate_rad_s"]
    angle_log = sig["crawler_angle_rad"]
    driven = np.array(run.driven, dtype=float)
    speeds = run.wheel("speed_rad_s")
    tq = run.wheel("torque_meas_nm" if torque == "meas" else "torque_cmd_nm") * driven
    warnings: list[str] = []
    plant = CrawlerPlant(params, batch=1, theta0_rad=float(angle_log[0]))
    plant.state.theta_dot_rad_s[:] = rate_log[0]
    omega0 = speeds[0].copy()
    rolling = rate_log[0] * params.contact_radius_m / params.wheel_radius_m
    omega0 = np.where(np.isfinite(omega0) & (driven > 0), omega0, rolling)  # undriven: no encoder, it rolls
    plant.state.omega_rad_s[0] = omega0
    schedule = SurfaceSchedule.from_surfaces([run.scenario.surface])
    ts = run.scenario.traction_schedule
    imposed = [(q.at_s, q.force_n) for q in ts] if ts else None
    n = t.size
    rate_m = np.empty(n)
    angle_m = np.empty(n)
    rate_m[0], angle_m[0] = rate_log[0], angle_log[0]
    for k in range(n - 1):
        applied = tq[k + 1] if torque == "meas" else tq[k]
        xi = schedule.evaluate(float(t[k]), plant.state.theta_rad)
        override = None
        if imposed is not None:  # the observer test imposes the traction (trial/simulate.py does the same)
            override = np.full((1, 3), held_value(imposed, float(t[k])))
        out = plant.step(applied[None, :], float(t[k + 1] - t[k]), xi, traction_override_n=override)
        rate_m[k + 1] = out.state.theta_dot_rad_s[0]
        angle_m[k + 1] = out.state.theta_rad[0]
    # the logged angle is integrated from the logged rate (runtime/loop.py): compare like with like
    err_rate = rate_m - rate_log
    rms_rate = float(np.sqrt(np.mean(err_rate**2)))
    rms_angle = float(np.sqrt(np.mean((angle_m - angle_log) ** 2)))
    dist_log = float(angle_log[-1] - angle_log[0])
    dist_model = float(angle_m[-1] - angle_m[0])
    if abs(dist_log) < 1e-6:
        final_pct = float("nan")
        warnings.append("the logged crawler did not move: no final-position error in %")
    else:
        final_pct = float(100.0 * (angle_m[-1] - angle_log[-1]) / abs(dist_log))
    window = min(11, n if n % 2 else n - 1)
    smooth = savgol_filter(rate_log, window, 2) if window > 2 else rate_log
    noise = float(np.sqrt(np.mean((rate_log - smooth) ** 2)))
    rms_smooth = float(np.sqrt(np.mean((rate_m - smooth) ** 2)))
    return ValidationResult(
        t_s=t, rate_log_rad_s=rate_log, rate_model_rad_s=rate_m, angle_log_rad=angle_log, angle_model_rad=angle_m,
        rms_rate_error_rad_s=rms_rate, rms_rate_error_smoothed_rad_s=rms_smooth, rms_angle_error_rad=rms_angle,
        final_position_error_pct=final_pct,
        distance_log_rad=dist_log, distance_model_rad=dist_model, rate_noise_floor_rad_s=noise,
        torque_source=torque, profile_name=(profile or run.profile).name,
        crawler_inertia_kgm2=params.crawler_inertia_kgm2, warnings=warnings,
    )


def plot_validation(v: ValidationResult, path: str, title: str = "") -> str:
    """Fig. 10: crawler rate and angle, log vs model."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (a1, a2) = plt.subplots(2, 1, figsize=(7.5, 5.2), sharex=True)
    a1.plot(v.t_s, v.rate_log_rad_s, color="tab:gray", lw=0.9, label="log")
    a1.plot(v.t_s, v.rate_model_rad_s, color="tab:blue", lw=1.4, label="model")
    a1.set_ylabel("crawler rate [rad/s]")
    a1.set_title(title or f"validation: RMS rate error {v.rms_rate_error_rad_s:.3g} rad/s, "
                 f"final position error {v.final_position_error_pct:.2f} %", fontsize=9)
    a1.legend(fontsize=8)
    a1.grid(alpha=0.3)
    a2.plot(v.t_s, v.angle_log_rad, color="tab:gray", lw=0.9, label="log")
    a2.plot(v.t_s, v.angle_model_rad, color="tab:blue", lw=1.4, label="model")
    a2.set_ylabel("crawler angle [rad]")
    a2.set_xlabel("t [s]")
    a2.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
