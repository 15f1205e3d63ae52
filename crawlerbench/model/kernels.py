"""The model's compiled kernels: clamping (Eqs. 2-6), magic formula (Eq. 13) and the implicit step.

The one definition of the physics for every batch size: plain loops over the batch rows on float
scalars, compiled by numba (model/jit.py). Each row is solved on its own (its own Newton iterations
and line search), so a crawler's trajectory does not depend on which batch it runs in.

Parameters travel as flat float64 vectors built once per plant (``pack_params``): the indices below.
"""

from __future__ import annotations

import math

import numpy as np

from .jit import kernel

# plant vector
P_JC, P_JW, P_L2, P_RW, P_BW, P_ROLL, P_VISC, P_SMOOTH, P_FLOOR, P_L1, P_WEIGHT, P_PSI, P_H = range(13)
# clamp vector: beta, L_PC·piston force·scale, l_1a, l_la, l_3b, l_rb, l_2c, l_rc, l_pc, l_lc, reduction 1..3, weight
C_BETA, C_PISTON, C_1A, C_LA, C_3B, C_RB, C_2C, C_RC, C_PC, C_LC, C_RED1, C_RED2, C_RED3, C_WEIGHT = range(14)


@kernel
def _sign(x: float) -> float:
    return 1.0 if x > 0.0 else (-1.0 if x < 0.0 else 0.0)


@kernel
def clamp_normals(cv: np.ndarray, theta: float, out: np.ndarray, row: int) -> None:
    """Normal forces of wheels 1-3 at crawler angle ``theta`` into ``out[row]`` (Eqs. 2-6).

    F_L and F_R follow from M_A and M_B (F_L = L_1A/L_LA·N1, F_R = L_3B/L_RB·N3); the remaining
    3x3 system (M_C, F_y, F_x) in N1..N3 is solved by Cramer's rule.
    """
    beta = cv[C_BETA]
    s1, s2, s3 = math.sin(theta + beta), math.sin(theta), math.sin(theta - beta)
    c1, c2, c3 = math.cos(theta + beta), math.cos(theta), math.cos(theta - beta)
    a1 = -cv[C_LC] * cv[C_1A] / cv[C_LA]
    a2 = cv[C_2C]
    a3 = cv[C_RC] * cv[C_3B] / cv[C_RB]
    r0 = cv[C_PISTON]
    r1 = cv[C_WEIGHT]
    det = a1 * (s2 * c3 - s3 * c2) - a2 * (s1 * c3 - s3 * c1) + a3 * (s1 * c2 - s2 * c1)
    n1 = (r0 * (s2 * c3 - s3 * c2) - a2 * (r1 * c3) + a3 * (r1 * c2)) / det
    n2 = (a1 * (r1 * c3) - r0 * (s1 * c3 - s3 * c1) + a3 * (-r1 * c1)) / det
    n3 = (a1 * (-r1 * c2) - a2 * (-r1 * c1) + r0 * (s1 * c2 - s2 * c1)) / det
    out[row, 0] = max(n1 * (1.0 - cv[C_RED1]), 0.0)
    out[row, 1] = max(n2 * (1.0 - cv[C_RED2]), 0.0)
    out[row, 2] = max(n3 * (1.0 - cv[C_RED3]), 0.0)


@kernel
def clamp_normals_batch(cv: np.ndarray, theta: np.ndarray, out: np.ndarray) -> None:
    for i in range(theta.shape[0]):
        clamp_normals(cv, theta[i], out, i)


@kernel
def magic_mu(b: float, c: float, d: float, e: float, lam: float) -> float:
    """μ(λ) = D·sin(C·atan(Bλ − E(Bλ − atan Bλ)))."""
    bl = b * lam
    return d * math.sin(c * math.atan(bl - e * (bl - math.atan(bl))))


@kernel
def magic_mu_slope(b: float, c: float, d: float, e: float, lam: float) -> tuple[float, float]:
    """μ(λ) and dμ/dλ."""
    bl = b * lam
    inner = bl - e * (bl - math.atan(bl))
    outer = c * math.atan(inner)
    d_inner = b * ((1.0 - e) + e / (1.0 + bl * bl))
    slope = d * math.cos(outer) * c * d_inner / (1.0 + inner * inner)
    return d * math.sin(outer), slope


@kernel
def wheel_traction(pv, mf, j, omega, theta_dot, normal, xi, override):  # type: ignore[no-untyped-def]
    """(F, dF/dω, dF/dθ̇, λ) of wheel j: Eq. 12 guarded by the speed floor, Eq. 13 scaled by ξ·N.

    ``override`` replaces the force (and zeroes its derivatives) where finite (imposed traction).
    """
    rw, l2, floor = pv[P_RW], pv[P_L2], pv[P_FLOOR]
    w = rw * omega
    v = l2 * theta_dot
    aw, av = abs(w), abs(v)
    den = max(max(aw, av), floor)
    raw = (w - v) / den
    free = abs(raw) < 1.0
    lam = raw if free else _sign(raw)
    inv = 1.0 / den if free else 0.0
    sw = _sign(w) if (aw >= av and aw > floor) else 0.0
    sv = _sign(v) if (av > aw and av > floor) else 0.0
    dl_dw = inv * (1.0 - raw * sw)
    dl_dv = -inv * (1.0 + raw * sv)
    mu, slope = magic_mu_slope(mf[0, j], mf[1, j], mf[2, j], mf[3, j], lam)
    scale = xi * normal
    df_dl = scale * slope
    if math.isfinite(override):
        return override, 0.0, 0.0, lam
    return scale * mu, df_dl * dl_dw * rw, df_dl * dl_dv * l2, lam


@kernel
def _evaluate(pv, mf, i, tq, xi, ov, normal, roll_n, jc_h, jw_h, grav, td, om, td0, om0, sc):  # type: ignore[no-untyped-def]
    """Backward-Euler residuals of row i at (td, om): returns (r0, merit, tanh term).

    Fills the scratch ``sc`` (5, 3): force, dF/dω, dF/dθ̇, λ and the wheel residuals r_i.
    """
    rw, bw, l2 = pv[P_RW], pv[P_BW], pv[P_L2]
    fsum = 0.0
    for j in range(3):
        f, dfw, dfv, lam = wheel_traction(pv, mf, j, om[j], td, normal[i, j], xi[i, j], ov[i, j])
        sc[0, j], sc[1, j], sc[2, j], sc[3, j] = f, dfw, dfv, lam
        fsum += f
        sc[4, j] = jw_h * (om[j] - om0[j]) - tq[i, j] + rw * f + bw * om[j]
    th = math.tanh(td / pv[P_SMOOTH])
    f_roll = roll_n * th + pv[P_VISC] * td
    r0 = jc_h * (td - td0) - l2 * (fsum - f_roll) - grav
    w0, w1 = 1.0 / jc_h, 1.0 / jw_h
    ssum = 0.0
    for j in range(3):
        x = w1 * sc[4, j]
        ssum += x * x
    return r0, (w0 * r0) * (w0 * r0) + ssum, th


@kernel
def _newton_direction(pv, roll_n, jc_h, jw_h, r0, th, sc, dom):  # type: ignore[no-untyped-def]
    """The Newton step on the arrow Jacobian (each wheel couples only to θ̇): dθ̇, and dω into ``dom``."""
    l2, rw, bw = pv[P_L2], pv[P_RW], pv[P_BW]
    dfroll = roll_n * (1.0 - th * th) / pv[P_SMOOTH] + pv[P_VISC]
    dfv_sum, num, den_sum = 0.0, 0.0, 0.0
    for j in range(3):
        dfv_sum += sc[2, j]
    c0 = jc_h + l2 * dfroll - l2 * dfv_sum
    for j in range(3):
        d = jw_h + bw + rw * sc[1, j]
        ed = (-l2 * sc[1, j]) / d
        num += ed * sc[4, j]
        den_sum += ed * (rw * sc[2, j])
    dtd = (num - r0) / (c0 - den_sum)
    for j in range(3):
        d = jw_h + bw + rw * sc[1, j]
        dom[j] = (-sc[4, j] - (rw * sc[2, j]) * dtd) / d
    return dtd


@kernel
def _row_substep(pv, mf, i, tq, xi, ov, normal, roll_n, h, grav, td, om, sc, tr, dom, t_om, om0, limits):  # type: ignore[no-untyped-def]
    """One backward-Euler internal step of row i by Newton with a backtracking line search.

    ``om`` is updated in place; returns (new θ̇, iterations). ``sc`` holds the last evaluation.
    """
    jc_h, jw_h = pv[P_JC] / h, pv[P_JW] / h
    max_iter, tol, halvings = int(limits[0]), limits[1], int(limits[2])
    td0 = td
    for j in range(3):
        om0[j] = om[j]
    r0, merit, th = _evaluate(pv, mf, i, tq, xi, ov, normal, roll_n, jc_h, jw_h, grav, td, om, td0, om0, sc)
    iters = 0
    for _it in range(max_iter):
        iters += 1
        dtd = _newton_direction(pv, roll_n, jc_h, jw_h, r0, th, sc, dom)
        step = abs(dtd)
        for j in range(3):
            step = max(step, abs(dom[j]))
        if step < tol:
            for j in range(3):
                om[j] = om[j] + dom[j]
            return td + dtd, iters
        alpha = 1.0
        t_td, t_r0, t_merit, t_th = td, r0, merit, th
        for _ls in range(halvings):
            t_td = td + alpha * dtd
            for j in range(3):
                t_om[j] = om[j] + alpha * dom[j]
            t_r0, t_merit, t_th = _evaluate(pv, mf, i, tq, xi, ov, normal, roll_n, jc_h, jw_h, grav, t_td, t_om,
                                            td0, om0, tr)
            if not t_merit > merit * (1.0 - 1e-4 * alpha) + 1e-30:
                break
            alpha = 0.5 * alpha
        td, r0, merit, th = t_td, t_r0, t_merit, t_th
        for j in range(3):
            om[j] = t_om[j]
        sc[:, :] = tr
    return td, iters


@kernel
def _plant_row(pv, mf, cv, n_sub, h, limits, theta, td, om, wa, tq, xi, ov, normal, force, lam, i):  # type: ignore[no-untyped-def]
    """Row i of plant_step; returns its worst iteration count."""
    sc, tr = np.empty((5, 3)), np.empty((5, 3))
    dom, t_om, om0, om_i = np.empty(3), np.empty(3), np.empty(3), np.empty(3)
    worst = 0
    clamp_normals(cv, theta[i], normal, i)
    roll_n = pv[P_ROLL] * (normal[i, 0] + normal[i, 1] + normal[i, 2])
    th_i, td_i = theta[i], td[i]
    for j in range(3):
        om_i[j] = om[i, j]
    for _s in range(n_sub):
        grav = -pv[P_L1] * pv[P_WEIGHT] * math.cos(th_i + pv[P_PSI])
        td_i, iters = _row_substep(pv, mf, i, tq, xi, ov, normal, roll_n, h, grav, td_i, om_i, sc, tr, dom,
                                   t_om, om0, limits)
        worst = max(worst, iters)
        th_i = th_i + h * td_i
        for j in range(3):
            wa[i, j] = wa[i, j] + h * om_i[j]
    theta[i], td[i] = th_i, td_i
    for j in range(3):
        om[i, j] = om_i[j]
        force[i, j], lam[i, j] = sc[0, j], sc[3, j]
    return worst


@kernel
def plant_step(pv, mf, cv, n_sub, h, limits, theta, td, om, wa, tq, xi, ov, normal, force, lam):  # type: ignore[no-untyped-def]
    """Advance every row by n_sub internal steps of h with torques tq held; returns the worst iteration count.

    theta, td (B,), om, wa (B, 3) are updated in place; normal, force, lam (B, 3) receive the clamp
    forces at the start and the traction and slip of the last evaluation.
    """
    worst = 0
    for i in range(theta.shape[0]):
        worst = max(worst, _plant_row(pv, mf, cv, n_sub, h, limits, theta, td, om, wa, tq, xi, ov, normal, force,
                                      lam, i))
    return worst


@kernel
def surface_xi(at, xi, by_angle, t_s, theta, out):  # type: ignore[no-untyped-def]
    """ξ (B, 3) of a piecewise-constant schedule (model/surface.py) at time t_s and angles theta."""
    k = at.shape[1]
    for i in range(at.shape[0]):
        key = theta[i] if by_angle[i] else t_s
        n = 0
        for j in range(k):
            if at[i, j] <= key + 1e-12:
                n += 1
        idx = min(max(n - 1, 0), k - 1)
        for w in range(3):
            out[i, w] = xi[i, idx, w]
