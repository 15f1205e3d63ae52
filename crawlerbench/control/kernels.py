"""The controllers' compiled kernels: PID, limiter, smooth slip, observer, supervisor, sliding law.

One definition for a batch of one (the bench) and a batch of thousands (sweeps): loops over rows on
float scalars, compiled by numba (model/jit.py), each row independent. The classes in pid.py,
observer.py and slip.py own the state arrays and call these; the formulas and their reasons are
documented there.

Parameter vector of the slip controller (``S_*``, built by ``SlipController._vector``) and state
layouts are listed below.
"""

from __future__ import annotations

import math

from ..model.jit import kernel
from ..model.kernels import clamp_normals, magic_mu

# PID vector: kp, ki, kd, N, limit, tracking time; PID state (B, 4): integral, derivative, prev error, started
S_KP, S_KI, S_KD, S_N, S_PLIM, S_TT = range(6)
# slip controller vector (continues the PID's)
S_LIM, S_DRV0 = 6, 7  # limiter limit, driven mask (3 entries, 1.0/0.0)
S_K, S_A, S_RHO, S_CD, S_SWITCH, S_PHI, S_TRANSFER, S_RATE_TF, S_ON, S_OFF = range(10, 20)
S_RW, S_JW, S_BW, S_L2, S_OBS_T, S_FLOOR, S_REF, S_REST = range(20, 28)
S_SIZE = 28
# smooth-slip scratch (B, 6, 3): slip, kappa, direction, v_e, w_e, moving
Q_SLIP, Q_KAPPA, Q_DIR, Q_VE, Q_WE, Q_MOVING = range(6)
# slip controller state (4, B, 3): last torque, offset, traction estimate, slip torque; (2, B): rate filter
W_LAST, W_OFFSET, W_TRACTION, W_SLIP_TQ = range(4)


@kernel
def _sign(x: float) -> float:
    if x != x:
        return x
    return 1.0 if x > 0.0 else (-1.0 if x < 0.0 else 0.0)


@kernel
def _clip(x: float, lo: float, hi: float) -> float:
    """numpy's clip: NaN stays NaN."""
    if x != x:
        return x
    return lo if x < lo else (hi if x > hi else x)


@kernel
def _max(a: float, b: float) -> float:
    """numpy's maximum: NaN wins."""
    if a != a or b != b:
        return math.nan
    return a if a > b else b


@kernel
def pid_row(pv, st, i, e, dt):  # type: ignore[no-untyped-def]
    """One PID sample of row i (pid.py): unsaturated torque, NaN (state untouched) for a non-finite error."""
    kp, ki, kd, n, lim = pv[S_KP], pv[S_KI], pv[S_KD], pv[S_N], pv[S_PLIM]
    ok = math.isfinite(e)
    e0 = e if ok else 0.0
    prev = st[i, 2] if st[i, 3] > 0.5 else e0
    derivative = (st[i, 1] + kd * n * (e0 - prev)) / (1.0 + n * dt)
    integral = st[i, 0] + ki * dt * e0
    u = kp * e0 + integral + derivative
    u_sat = _clip(u, -lim, lim)
    beta = dt / (pv[S_TT] + dt)
    integral = integral + beta * (u_sat - u)
    u = kp * e0 + integral + derivative
    if not ok:
        return math.nan
    st[i, 0], st[i, 1], st[i, 2], st[i, 3] = integral, derivative, e0, 1.0
    return u


@kernel
def pid_batch(pv, st, err, dt, out):  # type: ignore[no-untyped-def]
    for i in range(err.shape[0]):
        out[i] = pid_row(pv, st, i, err[i], dt)


@kernel
def limit_row(lim, drv, i, raw, out):  # type: ignore[no-untyped-def]
    """TorqueLimiter on row i: clamp, zero undriven, non-finite -> 0; returns the fault flag."""
    fault = False
    for j in range(3):
        t = raw[i, j]
        finite = math.isfinite(t)
        if not finite and drv[j] > 0.5:
            fault = True
        v = _clip(t, -lim, lim) if finite else 0.0
        out[i, j] = v if drv[j] > 0.5 else 0.0
    return fault


@kernel
def limit_batch(lim, drv, raw, out, fault):  # type: ignore[no-untyped-def]
    for i in range(raw.shape[0]):
        fault[i] = limit_row(lim, drv, i, raw, out)


@kernel
def pid_controller_batch(pv, lim, drv, st, rate, ref, dt, raw, out, fault):  # type: ignore[no-untyped-def]
    """PidController.update: the PID torque on every wheel, through the limiter."""
    for i in range(rate.shape[0]):
        u = pid_row(pv, st, i, ref - rate[i], dt)
        for j in range(3):
            raw[i, j] = u
        fault[i] = limit_row(lim, drv, i, raw, out)


@kernel
def expit(z: float) -> float:
    """The logistic function, as scipy.special.expit computes it."""
    return 1.0 / (1.0 + math.exp(-z))


@kernel
def smooth_slip_elem(omega, rate, rw, l2, a, floor, q, i, j):  # type: ignore[no-untyped-def]
    """Eqs. 15-16 for wheel j of row i into q[i, :, j] (slip.py's smooth_slip)."""
    v = l2 * rate * 1.0
    w = rw * omega
    d = _sign(v) if abs(v) >= floor else -1.0 if w < 0 else 1.0
    if d == 0:
        d = 1.0
    ve = _max(d * v, floor)
    we = d * w
    moving = abs(v) >= floor or abs(w) >= floor
    x = we / ve
    sigma = expit(a * (x - 1.0))
    den = sigma * we + (1.0 - sigma) * ve
    if abs(den) < 1e-12:
        den = 1e-12
    slip = _clip((we - ve) / den, -1.0, 1.0)
    xm = x - 1.0
    dd = sigma * x + 1.0 - sigma
    dslip_dx = (1.0 - a * sigma * (1.0 - sigma) * (xm * xm)) / (dd * dd)
    q[i, Q_SLIP, j] = slip if moving else 0.0
    q[i, Q_KAPPA, j] = 1.0 / _max(dslip_dx, 1e-6)
    q[i, Q_DIR, j], q[i, Q_VE, j], q[i, Q_WE, j] = d, ve, we
    q[i, Q_MOVING, j] = 1.0 if moving else 0.0


@kernel
def smooth_slip_batch(omega, rate, rw, l2, a, floor, q):  # type: ignore[no-untyped-def]
    for i in range(omega.shape[0]):
        for j in range(3):
            smooth_slip_elem(omega[i, j], rate[i], rw, l2, a, floor, q, i, j)


@kernel
def filtered_rate_row(sp, i, rate, ws, dt, rf):  # type: ignore[no-untyped-def]
    """The complementary crawler-rate filter of row i (SlipController._filtered_rate); rf (2, B) its state."""
    tf = sp[S_RATE_TF]
    if tf <= 0:
        return rate
    prev_est = rf[0, i] if math.isfinite(rf[0, i]) else rate
    d = -1.0 if (0.0 if prev_est != prev_est else prev_est) < 0 else 1.0
    ref = math.inf
    for j in range(3):
        x = d * (ws[i, j] * sp[S_RW] / sp[S_L2])
        if x != x:
            ref = x
        elif ref == ref:
            ref = min(ref, x)
    ref = d * ref
    diff = rate - ref
    prev_diff = rf[1, i] if math.isfinite(rf[1, i]) else diff
    out_diff = prev_diff + (dt / (tf + dt)) * (diff - prev_diff)
    if not math.isfinite(out_diff):
        return math.nan
    rf[1, i] = out_diff
    rf[0, i] = ref + out_diff
    return ref + out_diff


@kernel
def filtered_rate_batch(sp, rate, ws, dt, rf, out):  # type: ignore[no-untyped-def]
    for i in range(rate.shape[0]):
        out[i] = filtered_rate_row(sp, i, rate[i], ws, dt, rf)


@kernel
def observer_elem(op, ob, started, i, j, tau, w, fn, dt):  # type: ignore[no-untyped-def]
    """One disturbance-observer sample of wheel j, row i (observer.py); op = (T, J_w, R_w, b).

    ob (4, B, 3): filtered torque, filtered nominal force, disturbance, traction estimate.
    """
    t_c, jw, rw, bw = op[0], op[1], op[2], op[3]
    ok = math.isfinite(tau) and math.isfinite(w) and math.isfinite(fn)
    if not ok:
        tau, w, fn = 0.0, 0.0, 0.0
    gain = jw / t_c
    u = tau - bw * w - rw * fn + gain * w
    first = ok and not started[i, j]
    prev = gain * w if first else ob[0, i, j]
    prev_fn = fn if first else ob[1, i, j]
    alpha = dt / (t_c + dt)
    filtered = prev + alpha * (u - prev)
    nominal_filtered = prev_fn + alpha * (fn - prev_fn)
    disturbance = filtered - gain * w
    if ok:
        ob[0, i, j], ob[1, i, j], ob[2, i, j] = filtered, nominal_filtered, disturbance
        ob[3, i, j] = nominal_filtered + disturbance / rw
        started[i, j] = True
    return ob[3, i, j]


@kernel
def observer_batch(op, ob, started, tau, w, fn, dt, out):  # type: ignore[no-untyped-def]
    for i in range(tau.shape[0]):
        for j in range(3):
            out[i, j] = observer_elem(op, ob, started, i, j, tau[i, j], w[i, j], fn[i, j], dt)


@kernel
def supervise_elem(on, i, j, slip, on_th, off_th, driven):  # type: ignore[no-untyped-def]
    """Eq. 14 with hysteresis on |λ̄| for wheel j, row i (slip.py's Supervisor)."""
    mag = abs(slip)
    state = on[i, j]
    if math.isfinite(mag):
        if mag > on_th:
            state = True
        if mag < off_th:
            state = False
    on[i, j] = state and driven
    return on[i, j]


@kernel
def supervisor_batch(on, slip, on_th, off_th, drv):  # type: ignore[no-untyped-def]
    for i in range(slip.shape[0]):
        for j in range(3):
            supervise_elem(on, i, j, slip[i, j], on_th, off_th, drv[j] > 0.5)


@kernel
def sliding_elem(sp, q, i, j, omega, traction):  # type: ignore[no-untyped-def]
    """The sliding-mode torque of wheel j, row i (SlipController.sliding_torque)."""
    slip, d = q[i, Q_SLIP, j], q[i, Q_DIR, j]
    e = slip - (sp[S_CD] if slip >= 0.0 else -sp[S_CD])
    s = _sign(e) if sp[S_SWITCH] < 0.5 else _clip(e / sp[S_PHI], -1.0, 1.0)
    rw, jw = sp[S_RW], sp[S_JW]
    tau_e = (rw * d * traction + sp[S_BW] * (d * omega)
             - (jw / rw) * q[i, Q_VE, j] * q[i, Q_KAPPA, j] * sp[S_K] * e - sp[S_RHO] * s)
    return d * tau_e


@kernel
def sliding_batch(sp, q, omega, traction, out):  # type: ignore[no-untyped-def]
    for i in range(omega.shape[0]):
        for j in range(3):
            out[i, j] = sliding_elem(sp, q, i, j, omega[i, j], traction[i, j])


@kernel
def slip_stage_a(sp, i, rate, ws, dt, pid_st, rf, q):  # type: ignore[no-untyped-def]
    """Row i up to the nominal model: the PID torque (returned) and the smooth-slip state into q."""
    u = pid_row(sp, pid_st, i, sp[S_REF] - rate, dt)
    rate_f = filtered_rate_row(sp, i, rate, ws, dt, rf)
    for j in range(3):
        smooth_slip_elem(ws[i, j], rate_f, sp[S_RW], sp[S_L2], sp[S_A], sp[S_FLOOR], q, i, j)
    return u


@kernel
def slip_nominal(sp, cv, mf, i, angle, q, normal, fn):  # type: ignore[no-untyped-def]
    """The nominal traction d·N̂·μ(λ̄) of row i at ξ = 1 (control/nominal.py's model, in-kernel)."""
    theta = angle if math.isfinite(angle) else sp[S_REST]
    clamp_normals(cv, theta, normal, i)
    for j in range(3):
        mu = magic_mu(mf[0, j], mf[1, j], mf[2, j], mf[3, j], q[i, Q_SLIP, j])
        fn[i, j] = q[i, Q_DIR, j] * (normal[i, j] * mu)


@kernel
def slip_stage_b(sp, op, i, u_pid, rate, ws, tq, dt, decay, q, fn, ob, ob_started, on, w3, raw, torque, slip_out):  # type: ignore[no-untyped-def]
    """Row i from the nominal traction on: observer, supervisor, sliding law, hand-over, limiter.

    Returns the limiter's fault flag; ``on`` is the supervisor state, w3 the controller's (B, 3) state.
    """
    for j in range(3):
        applied = tq[i, j] if math.isfinite(tq[i, j]) else w3[W_LAST, i, j]
        tr = observer_elem(op, ob, ob_started, i, j, applied, ws[i, j], fn[i, j], dt)
        w3[W_TRACTION, i, j] = tr
        was_on = on[i, j]
        now_on = supervise_elem(on, i, j, q[i, Q_SLIP, j], sp[S_ON], sp[S_OFF], sp[S_DRV0 + j] > 0.5)
        slip_tq = sliding_elem(sp, q, i, j, ws[i, j], tr)
        w3[W_SLIP_TQ, i, j] = slip_tq
        source = slip_tq if now_on else u_pid
        offset = w3[W_LAST, i, j] - source if now_on != was_on else w3[W_OFFSET, i, j] * decay
        w3[W_OFFSET, i, j] = offset if math.isfinite(offset) else 0.0
        raw[i, j] = source + w3[W_OFFSET, i, j]
    fault = limit_row(sp[S_LIM], sp[S_DRV0:S_DRV0 + 3], i, raw, torque)
    for j in range(3):
        w3[W_LAST, i, j] = torque[i, j]
        slip_out[i, j] = q[i, Q_DIR, j] * q[i, Q_SLIP, j] if math.isfinite(rate) else math.nan
    return fault


@kernel
def slip_fused_batch(sp, op, cv, mf, rate, angle, ws, tq, dt, decay, pid_st, rf, q, normal, fn, ob, ob_started,
                     on, w3, raw, torque, slip_out, fault):  # type: ignore[no-untyped-def]
    """SlipController.update for every row with the profile's nominal model compiled in."""
    for i in range(rate.shape[0]):
        u = slip_stage_a(sp, i, rate[i], ws, dt, pid_st, rf, q)
        slip_nominal(sp, cv, mf, i, angle[i], q, normal, fn)
        fault[i] = slip_stage_b(sp, op, i, u, rate[i], ws, tq, dt, decay, q, fn, ob, ob_started, on, w3, raw,
                                torque, slip_out)


@kernel
def slip_stage_a_batch(sp, rate, ws, dt, pid_st, rf, q, u_out):  # type: ignore[no-untyped-def]
    for i in range(rate.shape[0]):
        u_out[i] = slip_stage_a(sp, i, rate[i], ws, dt, pid_st, rf, q)


@kernel
def slip_stage_b_batch(sp, op, u_pid, rate, ws, tq, dt, decay, q, fn, ob, ob_started, on, w3, raw, torque,
                       slip_out, fault):  # type: ignore[no-untyped-def]
    for i in range(rate.shape[0]):
        fault[i] = slip_stage_b(sp, op, i, u_pid[i], rate[i], ws, tq, dt, decay, q, fn, ob, ob_started, on, w3,
                                raw, torque, slip_out)
