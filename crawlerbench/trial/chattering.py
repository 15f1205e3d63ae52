"""Chattering measures for comparing the slip law's switching functions (sign vs boundary layer).

Total variation of the commanded torque, Σ_k Σ_i |τ_i,k+1 − τ_i,k| over driven wheels: a law that
alternates by ±ΔT every sample scores ΔT per sample even when its mean (MEACI) is unchanged. Two
views: over the whole run per second (Nm/s), and per sample while the slip law holds the wheel
(Nm), which isolates the sliding-mode part from the PID's own noise-driven variation.
"""

from __future__ import annotations

import numpy as np

from .simulate import SimResult


def torque_total_variation_nm_s(r: SimResult) -> np.ndarray:
    """Σ |Δτ| over driven wheels and samples, divided by the run duration: (B,) in Nm/s."""
    d = np.abs(np.diff(r.torque_cmd_nm[:, :, r.driven], axis=0)).sum(axis=(0, 2))
    return d / (r.t_s.size * r.dt_s)


def supervised_torque_step_nm(r: SimResult) -> np.ndarray:
    """Mean |τ_k+1 − τ_k| over driven wheel-samples held by the slip law at both k and k+1: (B,) in
    Nm, NaN for rows where the supervisor never held a wheel for two samples."""
    held = (r.supervisor_on[:-1] & r.supervisor_on[1:])[:, :, r.driven]
    steps = np.abs(np.diff(r.torque_cmd_nm, axis=0))[:, :, r.driven]
    count = held.sum(axis=(0, 2))
    total = np.where(held, steps, 0.0).sum(axis=(0, 2))
    return np.where(count > 0, total / np.maximum(count, 1), np.nan)
