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


@dataclass(frozen=True)
class SmoothSlip:
    """The smooth slip (Eqs. 15-16) in the driving frame and what the slip law needs from it, (B, 3).

    ``direction`` is d of Eq. 39: sign(v) once the crawler moves faster than the floor, else the
    wheel's own direction (a wheel spinning under a crawler at rest slips in the way it turns).
    ``moving`` is False where neither wheel nor crawler is faster than the floor: there the slip
    carries no information and is 0, as Eq. 12 is at steady state.
    """

    slip: np.ndarray  # λ̄ in the driving frame, clipped to [-1, 1]
    direction: np.ndarray
    x: np.ndarray  # R_w·ω_e / v_e
    sigma: np.ndarray
    wheel_speed_m_s: np.ndarray  # ω_e·R_w = d·R_w·ω
    contact_speed_m_s: np.ndarray  # v_e = max(d·v, floor)
    moving: np.ndarray


def smooth_slip_frame(
    wheel_speed_m_s: np.ndarray, contact_speed_m_s: np.ndarray, a: float, speed_floor_m_s: float
) -> SmoothSlip:
    """Eqs. 15-16 in the driving frame, guarded at standstill (model.md §4).

    σ = 1/(1 + exp(−a(x − 1))), x = R_w·ω_e/v_e, λ̄ = (R_w·ω_e − v_e)/(σ·R_w·ω_e + (1 − σ)·v_e). The
    guard keeps the sign of Eq. 12 near standstill: the driving frame follows the wheel while the
    crawler is at rest, and a wheel and crawler both slower than the floor read 0, not the −1 that
    substituting the floor for v alone would give.
    """
    w, v = np.broadcast_arrays(np.asarray(wheel_speed_m_s, dtype=float), np.asarray(contact_speed_m_s, dtype=float))
    crawler_moves = np.abs(v) >= speed_floor_m_s
    d = np.where(crawler_moves, np.where(v < 0, -1.0, 1.0), np.where(w < 0, -1.0, 1.0))
    v_e = np.maximum(d * v, speed_floor_m_s)
    w_e = d * w
    moving = crawler_moves | (np.abs(w) >= speed_floor_m_s)
    x = w_e / v_e
    sigma = 0.5 * (1.0 + np.tanh(0.5 * a * (x - 1.0)))  # the logistic function, overflow-free
    den = sigma * w_e + (1.0 - sigma) * v_e
    den = np.where(np.abs(den) < 1e-12, 1e-12, den)
    slip = np.where(moving, np.clip((w_e - v_e) / den, -SLIP_LIMIT, SLIP_LIMIT), 0.0)
    return SmoothSlip(slip=slip, direction=d, x=x, sigma=sigma, wheel_speed_m_s=w_e, contact_speed_m_s=v_e,
                      moving=moving)


def smooth_slip(
    wheel_speed_m_s: np.ndarray, contact_speed_m_s: np.ndarray, a: float, speed_floor_m_s: float
) -> np.ndarray:
    """The controller's smooth slip (Eqs. 15-16) signed like Eq. 12: d·λ̄, the traction's direction."""
    frame = smooth_slip_frame(wheel_speed_m_s, contact_speed_m_s, a, speed_floor_m_s)
    return frame.direction * frame.slip


def traction_force_n(mf: MagicFormula, slip: np.ndarray, normal_n: np.ndarray, xi: np.ndarray) -> np.ndarray:
    """F_t,i = ξ_i·N_i·μ_i(λ_i) (Eq. 13 scaled by the surface factor)."""
    return xi * normal_n * mf.mu(slip)
