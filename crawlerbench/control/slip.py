"""The supervised sliding-mode slip controller in parallel with the PID (paper Sections 6.2-6.3).

Per wheel: a supervisor with hysteresis (Eq. 14) hands the wheel to a sliding-mode law that holds
the smooth slip (Eqs. 15-16) at ±c_d (Eq. 28), with a disturbance observer (observer.py) supplying
the actual traction. The law is derived in docs/slip-controller.md; in the driving frame
(d = sign(v), Eq. 39; every speed, force and torque multiplied by d, so v_e = |v| > 0):

    x = R_w·ω_e / v_e,   e = λ̄(x) − λ_d,   κ = 1 / (dλ̄/dx)
    τ_e = R_w·F̂_t,e + b·ω_e − (J_w / R_w)·v_e·κ·k·e − ρ_r·s(e)
    τ   = d·τ_e

which makes ė = −k·e − (R_w / (κ·J_w·v_e))·(ρ_r·s(e) + J_w·x·v̇_e/R_w) when the observer is exact.
The crawler-acceleration feedforward (J_w/R_w)·x·v̇_e of the full derivation is left to the
switching term: computed from the model it multiplies the observer's traction error by
J_w·x·L2²/(R_w·J_c) (1.6·x Nm per N with the lab profile) and drove the wheels the wrong way in
the table6 run; see docs/slip-controller.md §4. ρ_r is a torque (Nm), as in the paper's Eqs. 25
and 35 where it must dominate the observer's torque error. s(e) is sign(e) (the paper's) or the
boundary-layer saturation clip(e/φ, −1, 1).

Bumpless transfer: when a wheel changes hands (PID -> slip or back), the difference between the
torque the wheel had and the new source's torque is kept as an offset that decays with time
constant ``transfer_time_s``, so the torque does not jump at the switch.

The reported ``slip`` is d·λ̄: its sign is the direction the traction pushes the crawler, the same
convention as the model's true slip (model.traction.slip_ratio).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from scipy.special import expit

from .base import ControlOutput, Measurement, TorqueLimiter
from .observer import DisturbanceObserver
from .pid import Pid

SWITCHING_NAMES: tuple[str, ...] = ("sign", "boundary")


@dataclass
class SlipState:
    """Smooth slip and the quantities the law needs, all (B, 3) except direction (B,).

    ``moving`` is False where neither the wheel nor the crawler moves faster than the speed floor:
    there the slip carries no information and is reported as 0.
    """

    slip: np.ndarray
    kappa: np.ndarray
    direction: np.ndarray
    contact_speed_m_s: np.ndarray
    wheel_speed_m_s: np.ndarray
    moving: np.ndarray


def smooth_slip(
    wheel_speed_rad_s: np.ndarray,
    crawler_rate_rad_s: np.ndarray,
    wheel_radius_m: float,
    contact_radius_m: float,
    a: float,
    speed_floor_m_s: float,
) -> SlipState:
    """Eqs. 15-16 in the driving frame, guarded at standstill, with κ = 1/(dλ̄/dx).

    d = sign(v) once the crawler moves (|v| >= floor), else the wheel's direction: a wheel spinning
    under a crawler at rest reads slip → 1, not a division by zero. λ̄ is clipped to [−1, 1]
    (Eq. 12's range for wheels that do not turn backwards under the crawler).
    """
    omega = np.asarray(wheel_speed_rad_s, dtype=float)
    rate = np.asarray(crawler_rate_rad_s, dtype=float)
    v = contact_radius_m * rate[:, None] * np.ones_like(omega)
    w = wheel_radius_m * omega
    crawler_moves = np.abs(v) >= speed_floor_m_s
    d = np.where(crawler_moves, np.sign(v), np.where(w < 0, -1.0, 1.0))
    d = np.where(d == 0, 1.0, d)
    ve = np.maximum(d * v, speed_floor_m_s)
    we = d * w
    moving = (np.abs(v) >= speed_floor_m_s) | (np.abs(w) >= speed_floor_m_s)
    x = we / ve
    sigma = expit(a * (x - 1.0))
    den = sigma * we + (1.0 - sigma) * ve
    den = np.where(np.abs(den) < 1e-12, 1e-12, den)
    slip = np.clip((we - ve) / den, -1.0, 1.0)
    # dλ̄/dx = (1 − a·σ(1−σ)(x−1)²) / (σx + 1 − σ)²  (positive for a <= ~90: see the docs)
    dslip_dx = (1.0 - a * sigma * (1.0 - sigma) * (x - 1.0) ** 2) / (sigma * x + 1.0 - sigma) ** 2
    kappa = 1.0 / np.maximum(dslip_dx, 1e-6)
    slip = np.where(moving, slip, 0.0)
    return SlipState(
        slip=slip, kappa=kappa, direction=d, contact_speed_m_s=ve, wheel_speed_m_s=we, moving=moving
    )


def desired_slip(slip: np.ndarray, c_d: float) -> np.ndarray:
    """Eq. 28: +c_d while the wheel drives (λ >= 0), −c_d while it brakes."""
    return np.where(np.asarray(slip) >= 0.0, c_d, -c_d)


def switching(error: np.ndarray, kind: str, boundary_layer: float) -> np.ndarray:
    """sign(e) (the paper's, chatters at a finite sample rate) or clip(e/φ, −1, 1)."""
    if kind == "sign":
        return np.sign(error)
    if kind == "boundary":
        return np.clip(error / boundary_layer, -1.0, 1.0)
    raise ValueError(f"unknown switching {kind!r}: expected one of {', '.join(SWITCHING_NAMES)}")


class Supervisor:
    """Eq. 14 per wheel: on when |λ̄| > on_threshold, off when |λ̄| < off_threshold, else unchanged.

    |λ̄| rather than λ̄ so braking slip is supervised too (the bidirectional controller).
    """

    def __init__(self, on_threshold: float, off_threshold: float, driven: np.ndarray):
        if not 0 < off_threshold < on_threshold:
            raise ValueError("supervisor thresholds: 0 < off < on (hysteresis)")
        self.on_threshold = float(on_threshold)
        self.off_threshold = float(off_threshold)
        self.driven = np.asarray(driven, dtype=bool).reshape(3)
        self.reset(1)

    def reset(self, batch: int = 1) -> None:
        self.on = np.zeros((batch, 3), dtype=bool)

    def update(self, slip: np.ndarray) -> np.ndarray:
        mag = np.abs(np.asarray(slip, dtype=float))
        known = np.isfinite(mag)
        on = np.where(known & (mag > self.on_threshold), True, self.on)
        on = np.where(known & (mag < self.off_threshold), False, on)
        self.on = on & self.driven
        return self.on.copy()


@dataclass
class NominalModel:
    """What the slip law knows about the machine (the profile's nominal model, at ξ = 1).

    normal_force_n(theta_rad (B,)) -> (B, 3) estimated normal forces; traction_n(slip (B, 3),
    normal_n (B, 3)) -> (B, 3) magic-formula traction, odd in slip.
    """

    wheel_radius_m: float
    wheel_inertia_kgm2: float
    wheel_viscous_nms_per_rad: float
    contact_radius_m: float
    normal_force_n: Callable[[np.ndarray], np.ndarray]
    traction_n: Callable[[np.ndarray, np.ndarray], np.ndarray]


@dataclass(frozen=True)
class SlipLawParams:
    """Table 5 / Eq. 14 values (k, a, ρ_r in Nm, c_d, T, thresholds) plus what the paper leaves open:
    switching and boundary_layer (docs/slip-controller.md §7), the hand-over time constant, and the
    time constant of the complementary crawler-speed filter used for the slip estimate (§6)."""

    k_per_s: float = 6.0
    a: float = 40.0
    rho_nm: float = 20.0
    desired_slip: float = 0.07
    observer_time_constant_s: float = 0.03
    supervisor_on: float = 0.10
    supervisor_off: float = 0.05
    switching: str = "sign"
    boundary_layer: float = 0.05
    transfer_time_s: float = 0.04
    rate_filter_time_s: float = 0.05

    def __post_init__(self) -> None:
        if self.switching not in SWITCHING_NAMES:
            raise ValueError(f"switching: expected one of {', '.join(SWITCHING_NAMES)}, found {self.switching!r}")


class SlipController:
    """PID on the crawler rate for every wheel, overridden per wheel by the sliding-mode slip law.

    ``speed_floor_m_s`` is the contact speed below which slip is not estimated (standstill guard).
    """

    name = "slip"

    def __init__(
        self,
        pid: Pid,
        limiter: TorqueLimiter,
        nominal: NominalModel,
        params: SlipLawParams,
        reference_rad_s: float,
        speed_floor_m_s: float,
    ):
        if not speed_floor_m_s > 0:
            raise ValueError(f"speed floor must be > 0 m/s, got {speed_floor_m_s!r}")
        self.pid = pid
        self.limiter = limiter
        self.nominal = nominal
        self.params = params
        self.reference_rad_s = float(reference_rad_s)
        self.speed_floor_m_s = float(speed_floor_m_s)
        self.observer = DisturbanceObserver(
            params.observer_time_constant_s,
            nominal.wheel_inertia_kgm2,
            nominal.wheel_radius_m,
            nominal.wheel_viscous_nms_per_rad,
        )
        self.supervisor = Supervisor(params.supervisor_on, params.supervisor_off, limiter.driven)
        self.reset(1)

    def reset(self, batch: int = 1) -> None:
        self.batch = batch
        self.pid.reset(batch)
        self.observer.reset(batch)
        self.supervisor.reset(batch)
        self.last_torque_nm = np.zeros((batch, 3))
        self.offset_nm = np.zeros((batch, 3))
        self.traction_estimate_n = np.zeros((batch, 3))
        self.slip_torque_nm = np.zeros((batch, 3))
        self.rate_filtered_rad_s = np.full(batch, np.nan)
        self.rate_offset_rad_s = np.full(batch, np.nan)

    def _filtered_rate(self, rate: np.ndarray, wheel_speed_rad_s: np.ndarray, dt_s: float) -> np.ndarray:
        """Crawler rate for the slip estimate: the closest wheel's rim speed plus the low-passed
        difference between the IMU and that wheel (a complementary filter, ``rate_filter_time_s``).

        The raw gyro's Table 1 noise (σ = 1.3e-3 rad/s) is 2.7 % of the 0.05 rad/s reference, i.e.
        2.7 % of slip, and the 43 Hz sample-and-hold lags by up to 23 ms while the crawler
        accelerates; both trip the supervisor's 0.10 threshold on a wheel that does not slip. A
        plain low-pass removes the noise but adds lag. The encoders are noise-free and lag-free, and
        the slowest wheel in the driving direction (an undriven or least-loaded wheel) is the classic
        ABS reference speed; the IMU corrects its slow offset, so a slip of all wheels at once is
        still seen, about one filter time constant later. The PID keeps the raw IMU rate.
        """
        tf = self.params.rate_filter_time_s
        w = np.asarray(wheel_speed_rad_s, dtype=float) * self.nominal.wheel_radius_m / self.nominal.contact_radius_m
        if tf <= 0:
            return rate
        prev_est = np.where(np.isfinite(self.rate_filtered_rad_s), self.rate_filtered_rad_s, rate)
        d = np.where(np.nan_to_num(prev_est) < 0, -1.0, 1.0)
        # the slowest wheel in the driving direction: continuous in time as wheels overtake each other
        ref = d * np.min(d[:, None] * w, axis=1)
        diff = rate - ref
        prev_diff = np.where(np.isfinite(self.rate_offset_rad_s), self.rate_offset_rad_s, diff)
        out_diff = prev_diff + (dt_s / (tf + dt_s)) * (diff - prev_diff)
        ok = np.isfinite(out_diff)
        self.rate_offset_rad_s = np.where(ok, out_diff, self.rate_offset_rad_s)
        est = ref + out_diff
        self.rate_filtered_rad_s = np.where(ok, est, self.rate_filtered_rad_s)
        return np.where(ok, est, np.nan)

    def sliding_torque(self, m: Measurement, st: SlipState, traction_n: np.ndarray) -> np.ndarray:
        """The sliding-mode torque (B, 3) for every wheel (used where the supervisor is on)."""
        p, nm = self.params, self.nominal
        d = st.direction
        e = st.slip - desired_slip(st.slip, p.desired_slip)
        switch_nm = p.rho_nm * switching(e, p.switching, p.boundary_layer)
        omega_e = d * np.asarray(m.wheel_speed_rad_s, dtype=float)
        tau_e = (
            nm.wheel_radius_m * d * traction_n
            + nm.wheel_viscous_nms_per_rad * omega_e
            - (nm.wheel_inertia_kgm2 / nm.wheel_radius_m) * st.contact_speed_m_s * st.kappa * p.k_per_s * e
            - switch_nm
        )
        return d * tau_e

    def update(self, m: Measurement, dt_s: float) -> ControlOutput:
        rate = np.asarray(m.crawler_rate_rad_s, dtype=float)
        b = rate.shape[0]
        if b != self.batch:
            self.reset(b)
        nm = self.nominal
        u_pid = self.pid.update(self.reference_rad_s - rate, dt_s)
        pid_torque = np.repeat(u_pid[:, None], 3, axis=1)

        rate_f = self._filtered_rate(rate, m.wheel_speed_rad_s, dt_s)
        st = smooth_slip(
            m.wheel_speed_rad_s, rate_f, nm.wheel_radius_m, nm.contact_radius_m, self.params.a, self.speed_floor_m_s
        )
        normal = nm.normal_force_n(np.asarray(m.crawler_angle_rad, dtype=float))
        nominal_force = st.direction * nm.traction_n(st.slip, normal)
        measured = np.asarray(m.torque_nm, dtype=float)
        applied = np.where(np.isfinite(measured), measured, self.last_torque_nm)
        traction = self.observer.update(applied, m.wheel_speed_rad_s, nominal_force, dt_s)
        self.traction_estimate_n = traction

        was_on = self.supervisor.on.copy()
        on = self.supervisor.update(np.where(st.moving, st.slip, 0.0))
        slip_torque = self.sliding_torque(m, st, traction)
        self.slip_torque_nm = slip_torque
        source = np.where(on, slip_torque, pid_torque)

        # Bumpless transfer: on a hand-over, start from the torque the wheel had.
        decay = np.exp(-dt_s / self.params.transfer_time_s)
        switched = on != was_on
        offset = np.where(switched, self.last_torque_nm - source, self.offset_nm * decay)
        self.offset_nm = np.where(np.isfinite(offset), offset, 0.0)
        torque, fault = self.limiter.apply(source + self.offset_nm)
        self.last_torque_nm = torque
        return ControlOutput(
            torque_nm=torque,
            slip=np.where(np.isfinite(rate)[:, None], st.direction * st.slip, np.nan),
            supervisor_on=on,
            fault=fault,
        )
