"""Targets from logged runs: the model's response to the logged torques (identify/validate.py).

Each run directory (record.json + signals.csv of `crawlerbench run`) is replayed into the model of
the candidate profile with the logged torques held over each sample (``validate_run``). Its residuals
are the model's crawler rate against the Savitzky-Golay smoothed logged rate in units of the log's
own rate noise floor, and the model's angle against the logged angle in units of ``ANGLE_SCALE_RAD``,
each divided by √n so that a run's cost does not grow with its length. It *holds* when the rate
error is within ``HOLD_FACTOR`` times the log's noise floor (the validate test's "near zero").
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from scipy.signal import savgol_filter

from ..config import Profile
from ..identify.rundata import RunData, load_run
from ..identify.validate import validate_run
from .evaluate import Evaluation, TargetResult

ANGLE_SCALE_RAD = 2e-3  # about the angle integrated from the IMU's noisy rate over a few seconds
RATE_FLOOR_RAD_S = 2e-4  # noise floor never below this: a noiseless log would weight its rate infinitely
HOLD_FACTOR = 1.6
SUBSAMPLE = 2  # every 2nd sample: neighbours of the 43 Hz held IMU rate carry the same information


class RunEvaluator:
    """Same interface as ``Evaluator``: ``evaluate(profile) -> Evaluation`` over logged runs."""

    def __init__(self, run_dirs: list[str | Path]):
        self.runs: list[RunData] = [load_run(d) for d in run_dirs]
        self.smoothed = [self._smooth(r) for r in self.runs]

    @staticmethod
    def _smooth(run: RunData) -> tuple[np.ndarray, float]:
        rate = run.signals["crawler_rate_rad_s"]
        n = rate.size
        window = min(11, n if n % 2 else n - 1)
        smooth = savgol_filter(rate, window, 2) if window > 2 else rate
        noise = float(np.sqrt(np.mean((rate - smooth) ** 2)))
        return smooth, max(noise, RATE_FLOOR_RAD_S)

    def evaluate(self, profile: Profile) -> Evaluation:
        results = []
        for run, (smooth, noise) in zip(self.runs, self.smoothed, strict=True):
            v = validate_run(run, profile)
            sel = slice(None, None, SUBSAMPLE)
            rate_r = (v.rate_model_rad_s - smooth)[sel] / noise
            angle_r = (v.angle_model_rad - v.angle_log_rad)[sel] / ANGLE_SCALE_RAD
            scale = 1.0 / np.sqrt(rate_r.size)
            rms = v.rms_rate_error_smoothed_rad_s
            results.append(TargetResult(
                name=f"replay {run.path.name}", kind="logged_run", value=rms,
                wanted=f"rate error <= {HOLD_FACTOR:g} x noise {noise:.2g} rad/s",
                residuals=list(np.concatenate([rate_r, angle_r]) * scale), holds=rms <= HOLD_FACTOR * noise,
                detail={"rms_rate_error_smoothed_rad_s": rms, "rate_noise_floor_rad_s": noise,
                        "rms_angle_error_rad": v.rms_angle_error_rad,
                        "final_position_error_pct": v.final_position_error_pct, "samples": int(v.t_s.size)},
            ))
        return Evaluation(results)
