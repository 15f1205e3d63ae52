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

from . import kernels
from .base import ControlOutput, Measurement, TorqueLimiter, as_rows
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
    """Eqs. 15-16 in the driving frame with κ = 1/(dλ̄/dx), from the compiled kernel.

    The same guard as model.traction.smooth_slip_frame (the driving frame follows the wheel while the
    crawler is at rest; both slower than the floor read 0); tests/model/test_model_traction.py holds
    the two to each other and to Eq. 12.
    """
    from . import kernels

    omega = np.ascontiguousarray(wheel_speed_rad_s, dtype=float).reshape(-1, 3)
    rate = np.ascontiguousarray(crawler_rate_rad_s, dtype=float).reshape(-1)
    q = np.empty((omega.shape[0], 6, 3))
    kernels.smooth_slip_batch(omega, rate, float(wheel_radius_m), float(contact_radius_m), float(a),
                              float(speed_floor_m_s), q)
    return slip_state(q)


def slip_state(q: np.ndarray) -> SlipState:
    """The kernels' smooth-slip scratch (B, 6, 3) as a SlipState."""
    return SlipState(slip=q[:, 0], kappa=q[:, 1], direction=q[:, 2], contact_speed_m_s=q[:, 3],
                     wheel_speed_m_s=q[:, 4], moving=q[:, 5] > 0.5)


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
        sl = np.ascontiguousarray(np.broadcast_to(np.asarray(slip, dtype=float), self.on.shape))
        kernels.supervisor_batch(self.on, sl, self.on_threshold, self.off_threshold, self.driven.astype(float))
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
    # (clamp vector, magic-formula rows, rest angle) when the callables are the plant's own clamping
    # model and ξ = 1 magic formula (control/nominal.py): the controller then runs as one kernel
    compiled: tuple[np.ndarray, np.ndarray, float] | None = None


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
        # last torque, hand-over offset, traction estimate, sliding torque (control/kernels.py W_*)
        self.state = np.zeros((4, batch, 3))
        self.rate_state = np.full((2, batch), np.nan)  # filtered crawler rate and its offset
        self._scratch = (np.empty((batch, 6, 3)), np.empty((batch, 3)), np.empty((batch, 3)), np.empty((batch, 3)))

    last_torque_nm = property(lambda self: self.state[0])
    offset_nm = property(lambda self: self.state[1])
    traction_estimate_n = property(lambda self: self.state[2])
    slip_torque_nm = property(lambda self: self.state[3])
    rate_filtered_rad_s = property(lambda self: self.rate_state[0])
    rate_offset_rad_s = property(lambda self: self.rate_state[1])

    def _vectors(self) -> np.ndarray:
        """``vector()``, rebuilt only when a parameter object or value it reads has changed."""
        p, nm, lim, pid = self.params, self.nominal, self.limiter, self.pid
        key = (p, nm, lim.limit_nm, self.reference_rad_s, self.speed_floor_m_s, pid.kp, pid.ki, pid.kd, pid.n_rad_s,
               pid.limit_nm, pid.tracking_time_s)
        cached = getattr(self, "_vector_cache", None)
        if cached is None or cached[0] != key:
            cached = self._vector_cache = (key, self.vector())
        return cached[1]

    def vector(self) -> np.ndarray:
        """Every number the law uses, in control/kernels.py's S_* order."""
        p, nm, lim = self.params, self.nominal, self.limiter
        rest = nm.compiled[2] if nm.compiled is not None else 0.0
        return np.array([
            *self.pid.vector(), lim.limit_nm, *lim.drive_vector, p.k_per_s, p.a, p.rho_nm, p.desired_slip,
            float(SWITCHING_NAMES.index(p.switching)), p.boundary_layer, p.transfer_time_s, p.rate_filter_time_s,
            p.supervisor_on, p.supervisor_off, nm.wheel_radius_m, nm.wheel_inertia_kgm2,
            nm.wheel_viscous_nms_per_rad, nm.contact_radius_m, p.observer_time_constant_s, self.speed_floor_m_s,
            self.reference_rad_s, rest,
        ])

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
        (kernels.filtered_rate_row.)
        """
        r = np.ascontiguousarray(rate, dtype=float).reshape(-1)
        ws = np.ascontiguousarray(wheel_speed_rad_s, dtype=float).reshape(-1, 3)
        out = np.empty_like(r)
        kernels.filtered_rate_batch(self.vector(), r, ws, float(dt_s), self.rate_state, out)
        return out

    def sliding_torque(self, m: Measurement, st: SlipState, traction_n: np.ndarray) -> np.ndarray:
        """The sliding-mode torque (B, 3) for every wheel (used where the supervisor is on)."""
        q = np.ascontiguousarray(np.stack([st.slip, st.kappa, st.direction, st.contact_speed_m_s,
                                           st.wheel_speed_m_s, st.moving.astype(float)], axis=1))
        omega = np.ascontiguousarray(m.wheel_speed_rad_s, dtype=float).reshape(-1, 3)
        out = np.empty_like(omega)
        kernels.sliding_batch(self.vector(), q, omega, np.ascontiguousarray(traction_n, dtype=float), out)
        return out

    def update(self, m: Measurement, dt_s: float) -> ControlOutput:
        """One sample for every row: one kernel with the compiled nominal model, else two around it."""
        rate = as_rows(m.crawler_rate_rad_s, (np.size(m.crawler_rate_rad_s),))
        b = rate.shape[0]
        if b != self.batch:
            self.reset(b)
        if not dt_s > 0:
            raise ValueError(f"dt_s must be > 0, got {dt_s!r}")
        ws, tq = as_rows(m.wheel_speed_rad_s, (b, 3)), as_rows(m.torque_nm, (b, 3))
        angle = as_rows(m.crawler_angle_rad, (b,))
        sp, op, dt = self._vectors(), self.observer.vector(), float(dt_s)
        decay = float(np.exp(-dt_s / self.params.transfer_time_s))
        q, normal, fn, raw = self._scratch
        torque, slip, fault = np.empty((b, 3)), np.empty((b, 3)), np.empty(b, dtype=bool)
        ob, ob_started, on = self.observer.state, self.observer.started, self.supervisor.on
        if self.nominal.compiled is not None:
            cv, mf, _rest = self.nominal.compiled
            kernels.slip_fused_batch(sp, op, cv, mf, rate, angle, ws, tq, dt, decay, self.pid.state, self.rate_state,
                                     q, normal, fn, ob, ob_started, on, self.state, raw, torque, slip, fault)
        else:
            u = np.empty(b)
            kernels.slip_stage_a_batch(sp, rate, ws, dt, self.pid.state, self.rate_state, q, u)
            st = slip_state(q)
            normal_n = self.nominal.normal_force_n(angle)
            fn = np.ascontiguousarray(st.direction * self.nominal.traction_n(st.slip, normal_n))
            kernels.slip_stage_b_batch(sp, op, u, rate, ws, tq, dt, decay, q, fn, ob, ob_started, on, self.state, raw,
                                       torque, slip, fault)
        return ControlOutput(torque_nm=torque, slip=slip, supervisor_on=on.copy(), fault=fault)
