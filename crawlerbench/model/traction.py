"""Traction: slip (Eq. 12), the smooth slip (Eqs. 15-16) and the magic formula (Eq. 13).

All functions are pure numpy and broadcast over a batch: arrays of shape (B, 3), per-wheel
coefficients of shape (3,). Slip denominators are guarded by a speed floor because the crawler
starts at rest and reverses (model.md §4); the paper's car-style thresholds do not apply at 2.7 cm/s.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

SLIP_LIMIT = 1.0  # |λ| is clipped to 1: a wheel cannot slip more than spinning on a still body


@dataclass(frozen=True)
class MagicFormula:
    """Pacejka coefficients of the three wheels (Table 3), each of shape (3,)."""

    b: np.ndarray
    c: np.ndarray
    d: np.ndarray
    e: np.ndarray

    def mu(self, slip: np.ndarray) -> np.ndarray:
        """Friction coefficient μ(λ) = D·sin(C·atan(Bλ − E(Bλ − atan Bλ))), odd in λ."""
        bl = self.b * slip
        return self.d * np.sin(self.c * np.arctan(bl - self.e * (bl - np.arctan(bl))))

    def mu_and_slope(self, slip: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """μ(λ) and dμ/dλ, for the implicit integrator's Newton step."""
        bl = self.b * slip
        atan_bl = np.arctan(bl)
        inner = bl - self.e * (bl - atan_bl)
        outer = self.c * np.arctan(inner)
        d_inner = self.b * ((1.0 - self.e) + self.e / (1.0 + bl * bl))
        slope = self.d * np.cos(outer) * self.c * d_inner / (1.0 + inner * inner)
        return self.d * np.sin(outer), slope

    def peak(self, wheel: int, slip_max: float = 1.0, n: int = 20001) -> tuple[float, float]:
        """(slip at the maximum, maximum μ) of one wheel (0..2) on λ in [0, slip_max]."""
        lam = np.linspace(0.0, slip_max, n)
        one = MagicFormula(self.b[wheel : wheel + 1], self.c[wheel : wheel + 1],
                           self.d[wheel : wheel + 1], self.e[wheel : wheel + 1])
        mu = one.mu(lam[:, None])[:, 0]
        i = int(np.argmax(mu))
        return float(lam[i]), float(mu[i])


def slip_ratio(
    wheel_speed_m_s: np.ndarray, contact_speed_m_s: np.ndarray, speed_floor_m_s: float
) -> np.ndarray:
    """True slip (Eq. 12) from the wheel's rim speed R_w·ω and the contact speed v = L2·θ̇.

    λ = (R_w·ω − v) / max(|R_w·ω|, |v|, floor): the acceleration branch divides by the rim speed, the
    braking branch by the crawler speed, exactly as Eq. 12, and the sign follows the traction
    direction in both driving directions. The floor makes λ → 0 at standstill instead of 0/0.
    Clipped to [−1, 1].
    """
    w = np.asarray(wheel_speed_m_s, dtype=float)
    v = np.asarray(contact_speed_m_s, dtype=float)
    den = np.maximum(np.maximum(np.abs(w), np.abs(v)), speed_floor_m_s)
    return np.clip((w - v) / den, -SLIP_LIMIT, SLIP_LIMIT)


def smooth_slip(
    wheel_speed_m_s: np.ndarray, contact_speed_m_s: np.ndarray, a: float, speed_floor_m_s: float
) -> np.ndarray:
    """The controller's sigmoid slip (Eqs. 15-16) in the driving frame d = sign(v) (Eq. 39).

    σ = 1/(1 + exp(−a(x − 1))) with x = R_w·ω/v, λ̄ = (R_w·ω − v)/(σ·R_w·ω + (1 − σ)·v). Speeds are
    taken in the driving direction so v_e = |v| ≥ floor (the guard); the result carries the sign of
    the traction it implies, like Eq. 12, and is clipped to [−1, 1].
    """
    w = np.asarray(wheel_speed_m_s, dtype=float)
    v = np.asarray(contact_speed_m_s, dtype=float)
    d = np.where(v >= 0.0, 1.0, -1.0)
    v_e = np.maximum(np.abs(v), speed_floor_m_s)
    w_e = d * w
    x = w_e / v_e
    sigma = 0.5 * (1.0 + np.tanh(0.5 * a * (x - 1.0)))  # the logistic function, overflow-free
    den = sigma * w_e + (1.0 - sigma) * v_e
    den = np.where(np.abs(den) < speed_floor_m_s, np.copysign(speed_floor_m_s, den + 0.0), den)
    return d * np.clip((w_e - v_e) / den, -SLIP_LIMIT, SLIP_LIMIT)


def traction_force_n(mf: MagicFormula, slip: np.ndarray, normal_n: np.ndarray, xi: np.ndarray) -> np.ndarray:
    """F_t,i = ξ_i·N_i·μ_i(λ_i) (Eq. 13 scaled by the surface factor)."""
    return xi * normal_n * mf.mu(slip)
