"""Fit each wheel's magic formula (Eq. 13) to logged runs, with uncertainty (paper Section 5.2, Fig. 9).

Per sample and driven wheel, from signals.csv alone:

    λ   = Eq. 12 from the rim speed R_w·ω and the contact speed L2·θ̇ (model.traction.slip_ratio),
          with θ̇ Savitzky-Golay smoothed (the IMU rate is noisy and held at 43 Hz),
    F_t = (T − b·ω − J_w·ω̇) / R_w     (the wheel equation, Eq. 11, solved for the traction),
          with ω̇ the Savitzky-Golay derivative of the logged wheel speed,
    μ   = F_t / (ξ·N)                 (N from the clamp model at the logged angle, ξ from the scenario).

Samples at standstill (both speeds under ``min_speed_m_s``) carry no slip information and are dropped.
μ(λ) is fitted by bounded robust least squares (scipy ``least_squares``, soft-L1 loss whose scale is
2× the MAD of a first pass' residuals), from several starts because B, C, D, E trade off (Table 3's
huge std devs). Uncertainty: cov = s²·(JᵀWJ)⁺ with J the Jacobian of the residuals, W the robust
weights ρ'(z) and s² = Σ w·r² / (n − 4). R² = 1 − SS_res/SS_tot over every point that entered the
fit (unweighted: the robust weights do not flatter it). The identifiable quantities — slip stiffness
B·C·D (the slope at λ = 0), peak μ and the slip at the peak — get their std by the delta method.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import least_squares, minimize_scalar
from scipy.signal import savgol_coeffs, savgol_filter

from ..model.clamping import normal_forces_n
from ..model.traction import MagicFormula, slip_ratio
from .rundata import RunData

PARAM_NAMES = ("b", "c", "d", "e")
LOWER = np.array([0.1, 0.01, 1e-3, -5.0])
UPPER = np.array([5000.0, 3.0, 10.0, 1.2])
SATURATION_SHARE = 0.99  # a curve without an interior peak: its "peak slip" is where μ reaches 99 % of the max
# The data pass the peak when >= MIN_BEYOND_PEAK samples lie beyond max(2·λ_peak, λ_peak + 5·σ_λ): a fit to
# data that stop short of the peak puts its maximum right at the data's edge, where slip noise alone scatters
# a few samples past it.
PEAK_PASS_FACTOR = 2.0
PEAK_PASS_SIGMAS = 5.0
MIN_BEYOND_PEAK = 5
ENVELOPE_SHARE = 0.10  # a fitted peak more than 10 % above the data's largest |μ| is not supported by the data
FLAT_SHARE = 0.01  # the peak region: where the fitted μ is within 1 % of its maximum
RESOLUTION_SIGMAS = 3.0  # a rise to half the peak within 3 median slip sigmas is not resolved by the data


@dataclass(frozen=True)
class FitOptions:
    """Numerics of the data extraction; windows in samples (odd), speeds in m/s."""

    rate_window: int = 15  # crawler-rate smoothing: 0.3 s at 50 Hz (the IMU noise dominates the slip error)
    derivative_window: int = 7  # wheel-speed derivative window
    polyorder: int = 2
    min_speed_m_s: float = 0.01  # below this the IMU noise (~7e-4 m/s at the contact) swamps the slip
    torque_step_nm: float = 5.0  # samples next to a torque step this big: the derivative smears the kink
    lambda_max: float = 1.0  # peak search range
    mu_noise: float = 0.003  # 1-sigma scatter of μ itself (torque, derivative, clamp-model errors)
    min_slip_std: float = 1e-3
    f_scale: float = 2.0  # soft-L1 knee in units of the effective sigma: residuals beyond 2σ count linearly


@dataclass
class WheelData:
    """The (λ, μ) points of one wheel pooled over runs, with the run each point came from."""

    wheel: int
    slip: np.ndarray
    mu: np.ndarray
    slip_std: np.ndarray  # 1-sigma slip error from the crawler-rate noise (the x-axis is noisy too)
    run_index: np.ndarray


@dataclass
class WheelFit:
    """One wheel's fit: parameters, their std and covariance, R², identifiable quantities, warnings."""

    wheel: int
    params: np.ndarray  # b, c, d, e
    std: np.ndarray
    cov: np.ndarray
    r2: float
    n_points: int
    n_runs: int
    slip_stiffness: float
    slip_stiffness_std: float
    peak_mu: float
    peak_mu_std: float
    peak_slip: float
    peak_slip_std: float
    peak_kind: str  # "interior" or "saturating" (no maximum inside [0, lambda_max])
    peak_slip_range: tuple[float, float]  # where the fitted μ is within FLAT_SHARE of the peak
    slip_resolution: float  # median 1-sigma slip error of the data
    stiffness_resolved: bool  # False: the curve rises within the slip noise, B·C·D is only bounded below
    stiffness_lower_bound: float  # 0.5·peak μ / (RESOLUTION_SIGMAS·slip_resolution)
    passes_peak: bool
    max_abs_slip: float
    data: WheelData
    weight: np.ndarray  # 1/σ_eff² per point at the solution: the weights of R² (and of the fit)
    warnings: list[str] = field(default_factory=list)

    @property
    def magic(self) -> MagicFormula:
        b, c, d, e = (np.array([v]) for v in self.params)
        return MagicFormula(b, c, d, e)

    def as_dict(self) -> dict[str, object]:
        """JSON-ready summary (no data arrays)."""
        return {
            "wheel": self.wheel,
            "params": dict(zip(PARAM_NAMES, map(float, self.params), strict=True)),
            "std": dict(zip(PARAM_NAMES, map(float, self.std), strict=True)),
            "r2": self.r2,
            "n_points": self.n_points,
            "n_runs": self.n_runs,
            "slip_stiffness": {"value": self.slip_stiffness, "std": self.slip_stiffness_std},
            "peak_mu": {"value": self.peak_mu, "std": self.peak_mu_std},
            "peak_slip": {"value": self.peak_slip, "std": self.peak_slip_std, "kind": self.peak_kind,
                          "within_1pct_of_peak": list(self.peak_slip_range)},
            "slip_resolution": self.slip_resolution,
            "stiffness_resolved": self.stiffness_resolved,
            "stiffness_lower_bound": self.stiffness_lower_bound,
            "passes_peak": self.passes_peak,
            "max_abs_slip": self.max_abs_slip,
            "warnings": list(self.warnings),
        }


def mu_of(params: np.ndarray, slip: np.ndarray) -> np.ndarray:
    """μ(λ) of one wheel with params (b, c, d, e): the model's magic formula, not a copy of it."""
    b, c, d, e = (np.asarray([v], dtype=float) for v in params)
    return MagicFormula(b, c, d, e).mu(np.asarray(slip, dtype=float)[..., None])[..., 0]


def mu_and_slope_of(params: np.ndarray, slip: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """μ(λ) and dμ/dλ of one wheel (the model's formula)."""
    b, c, d, e = (np.asarray([v], dtype=float) for v in params)
    mu, slope = MagicFormula(b, c, d, e).mu_and_slope(np.asarray(slip, dtype=float)[..., None])
    return mu[..., 0], slope[..., 0]


def identifiable_quantities(params: Sequence[float], lambda_max: float = 1.0) -> tuple[float, float, float, str]:
    """(slip stiffness B·C·D, peak μ, slip at the peak, kind) of one curve on λ in [0, lambda_max].

    kind is "interior" when the maximum lies inside the range; otherwise the curve saturates and the
    reported slip is the smallest one where μ reaches SATURATION_SHARE of the maximum (the knee).
    """
    p = np.asarray(params, dtype=float)
    grid = np.linspace(0.0, lambda_max, 4001)
    mu = mu_of(p, grid)
    i = int(np.argmax(mu))
    stiffness = float(p[0] * p[1] * p[2])
    if 0 < i < grid.size - 1:
        lo, hi = grid[i - 1], grid[i + 1]
        res = minimize_scalar(lambda x: -float(mu_of(p, np.array([x]))[0]), bounds=(lo, hi), method="bounded",
                              options={"xatol": 1e-9})
        return stiffness, float(-res.fun), float(res.x), "interior"
    peak = float(mu[i])
    if peak <= 0:
        return stiffness, peak, float(grid[i]), "saturating"
    # the knee: first crossing of SATURATION_SHARE·peak, refined linearly between grid points
    target = SATURATION_SHARE * peak
    j = int(np.argmax(mu >= target))
    if j == 0:
        return stiffness, peak, 0.0, "saturating"
    x0, x1, y0, y1 = grid[j - 1], grid[j], mu[j - 1], mu[j]
    knee = x0 + (target - y0) * (x1 - x0) / (y1 - y0)
    return stiffness, peak, float(knee), "saturating"


def peak_region(params: np.ndarray, peak_mu: float, lambda_max: float = 1.0) -> tuple[float, float, float]:
    """(λ where μ first reaches half the peak, start and end of the within-FLAT_SHARE-of-peak region)."""
    grid = np.linspace(0.0, lambda_max, 4001)
    mu = mu_of(params, grid)
    half = float(grid[int(np.argmax(mu >= 0.5 * peak_mu))])
    flat = np.flatnonzero(mu >= (1.0 - FLAT_SHARE) * peak_mu)
    return half, float(grid[flat[0]]), float(grid[flat[-1]])


def _odd_window(n: int, want: int, polyorder: int) -> int:
    w = min(want, n if n % 2 else n - 1)
    return w if w > polyorder else 0


def rate_noise_rad_s(rate: np.ndarray, window: int, polyorder: int) -> float:
    """1-sigma noise of the Savitzky-Golay smoothed crawler rate, estimated from the log itself.

    With S the smoothing (a projection, centre coefficient g = Σc²), var(x − Sx) = σ²(1 − g) and the
    smoothed value has variance σ²·g; a robust (MAD) spread keeps the crawler's transients out of it.
    """
    if not window:
        return 0.0
    g = float(np.sum(savgol_coeffs(window, polyorder) ** 2))
    resid = rate - savgol_filter(rate, window, polyorder)
    sigma_raw = 1.4826 * float(np.median(np.abs(resid - np.median(resid)))) / math.sqrt(max(1.0 - g, 1e-6))
    return sigma_raw * math.sqrt(g)


def wheel_points(run: RunData, wheel: int, opts: FitOptions) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(λ, μ, σ_λ) of one wheel (1..3) of one run, standstill samples dropped."""
    sig = run.signals
    p = run.params()
    t = sig["t_s"]
    dt = float(np.median(np.diff(t)))
    rate = sig["crawler_rate_rad_s"]
    theta = sig["crawler_angle_rad"]
    omega = sig[f"wheel{wheel}_speed_rad_s"]
    torque = sig[f"wheel{wheel}_torque_meas_nm"]
    wr = _odd_window(t.size, opts.rate_window, opts.polyorder)
    wd = _odd_window(t.size, opts.derivative_window, opts.polyorder)
    rate_s = savgol_filter(rate, wr, opts.polyorder) if wr else rate
    omega_dot = savgol_filter(omega, wd, opts.polyorder, deriv=1, delta=dt) if wd else np.gradient(omega, dt)
    rim_m_s = p.wheel_radius_m * omega
    contact_m_s = p.contact_radius_m * rate_s
    slip = slip_ratio(rim_m_s, contact_m_s, p.slip_speed_floor_m_s)
    den = np.maximum(np.maximum(np.abs(rim_m_s), np.abs(contact_m_s)), p.slip_speed_floor_m_s)
    slip_std = np.maximum(p.contact_radius_m * rate_noise_rad_s(rate, wr, opts.polyorder) / den, opts.min_slip_std)
    traction_n = (torque - p.wheel_viscous_nms_per_rad * omega - p.wheel_inertia_kgm2 * omega_dot) / p.wheel_radius_m
    normal = normal_forces_n(p.clamp, theta, p.weight_in_plane_n, p.piston_scale)[:, wheel - 1]
    xi = run.xi(t, theta)[:, wheel - 1]
    with np.errstate(divide="ignore", invalid="ignore"):
        mu = traction_n / (xi * normal)
    moving = np.maximum(np.abs(rim_m_s), np.abs(contact_m_s)) > opts.min_speed_m_s
    ok = moving & np.isfinite(slip) & np.isfinite(mu) & (normal > 0)
    steps = np.flatnonzero(np.abs(np.diff(torque)) > opts.torque_step_nm)
    half = wd // 2 + 1
    for i in steps:
        ok[max(i - half + 1, 0): i + half + 1] = False
    edge = max(wr, wd) // 2  # Savitzky-Golay edge samples are extrapolated: drop them
    if edge:
        ok[:edge] = False
        ok[-edge:] = False
    return slip[ok], mu[ok], slip_std[ok]


def pooled_points(runs: Sequence[RunData], wheel: int, opts: FitOptions) -> WheelData | None:
    """All runs in which the wheel is driven; None when it is driven in none (no encoder, no torque)."""
    slips, mus, sds, idx = [], [], [], []
    for k, run in enumerate(runs):
        if not run.driven[wheel - 1] or run.scenario.traction_schedule:
            continue  # undriven: no encoder, no torque; imposed traction: no surface to identify
        s, m, sd = wheel_points(run, wheel, opts)
        slips.append(s)
        mus.append(m)
        sds.append(sd)
        idx.append(np.full(s.size, k))
    if not slips:
        return None
    return WheelData(wheel, np.concatenate(slips), np.concatenate(mus), np.concatenate(sds), np.concatenate(idx))


def _starts(mu_peak_guess: float) -> list[np.ndarray]:
    d0 = float(np.clip(mu_peak_guess, 2e-3, 5.0))
    return [np.array(s) for s in (
        (10.0, 1.9, d0, 0.5), (30.0, 1.5, d0, 0.0), (100.0, 1.2, d0, 0.9), (1000.0, 1.0, d0, 1.0),
        (50.0, 0.5, 2.0 * d0, 1.0), (5.0, 2.0, d0, -1.0),
    )]


def _soft_l1_weight(r: np.ndarray, f_scale: float) -> np.ndarray:
    """ρ'(z) of scipy's soft_l1 loss, z = (r/f)²: the IRLS weight of each residual."""
    return 1.0 / np.sqrt(1.0 + (r / f_scale) ** 2)


def _jacobian(params: np.ndarray, slip: np.ndarray) -> np.ndarray:
    jac = np.empty((slip.size, 4))
    for j in range(4):
        h = 1e-6 * max(abs(params[j]), 1e-3)
        up, dn = params.copy(), params.copy()
        up[j] += h
        dn[j] -= h
        jac[:, j] = (mu_of(up, slip) - mu_of(dn, slip)) / (2 * h)
    return jac


def _delta_std(params: np.ndarray, cov: np.ndarray, lambda_max: float) -> np.ndarray:
    """Delta-method std of (stiffness, peak μ, peak slip): sqrt(∇gᵀ·cov·∇g), ∇g by central differences."""
    grads = np.empty((3, 4))
    for j in range(4):
        h = 1e-4 * max(abs(params[j]), 1e-2)
        up, dn = params.copy(), params.copy()
        up[j] = min(up[j] + h, UPPER[j] + h)
        dn[j] = dn[j] - h
        gu = np.array(identifiable_quantities(up, lambda_max)[:3])
        gd = np.array(identifiable_quantities(dn, lambda_max)[:3])
        grads[:, j] = (gu - gd) / (up[j] - dn[j])
    var = np.einsum("ij,jk,ik->i", grads, cov, grads)
    return np.sqrt(np.maximum(var, 0.0))


def _sigma_eff(p: np.ndarray, data: WheelData, opts: FitOptions) -> np.ndarray:
    """Effective-variance sigma: μ scatter plus the slip error mapped through the curve's slope."""
    _, slope = mu_and_slope_of(p, data.slip)
    return np.sqrt(opts.mu_noise**2 + (slope * data.slip_std) ** 2)


def _residuals(p: np.ndarray, data: WheelData, opts: FitOptions) -> np.ndarray:
    """Robustified normalised residuals plus the log-σ term of the Gaussian likelihood.

    Without the log-σ term the effective variance could be inflated at will (a needle-steep curve
    makes every slope large); with it the cost is the negative log-likelihood, and the soft-L1
    loss is applied to the data residuals only, as sign(z)·sqrt(ρ(z²)).
    """
    sig = _sigma_eff(p, data, opts)
    z = (mu_of(p, data.slip) - data.mu) / sig
    f = opts.f_scale
    robust = np.sign(z) * f * np.sqrt(2.0 * (np.sqrt(1.0 + (z / f) ** 2) - 1.0))
    return np.concatenate([robust, np.sqrt(2.0 * np.log(sig / opts.mu_noise))])


def _solve(data: WheelData, opts: FitOptions) -> tuple[np.ndarray, float]:
    """(best parameters, the data's μ envelope) over the multi-start bounded fits.

    A needle peak inside the noisy steep region costs almost nothing (the effective sigma is huge there):
    among the starts, prefer solutions whose peak the data support (within ENVELOPE_SHARE of the data's
    largest |μ|), and take the unsupported best only when no start gives a supported one.
    """
    guess = float(np.percentile(np.abs(data.mu), 95))
    envelope = (1.0 + ENVELOPE_SHARE) * float(np.percentile(np.abs(data.mu), 99.5)) + 3.0 * opts.mu_noise
    supported, unsupported = [], []
    for x0 in _starts(guess):
        x0 = np.clip(x0, LOWER + 1e-9, UPPER - 1e-9)
        res = least_squares(_residuals, x0, bounds=(LOWER, UPPER), x_scale="jac", max_nfev=600, args=(data, opts))
        peak = identifiable_quantities(res.x, opts.lambda_max)[1]
        (supported if peak <= envelope else unsupported).append(res)
    return min(supported or unsupported, key=lambda r: r.cost).x, envelope


def _covariance(p: np.ndarray, data: WheelData, opts: FitOptions) -> tuple[np.ndarray, np.ndarray, float, np.ndarray]:
    """(covariance, standard deviations, weighted R², weights) of the robust fit at ``p``."""
    slip, mu = data.slip, data.mu
    sig = _sigma_eff(p, data, opts)
    r = mu_of(p, slip) - mu
    z = r / sig
    robust = _soft_l1_weight(z, opts.f_scale)
    jac = _jacobian(p, slip) / sig[:, None]
    dof = max(slip.size - 4, 1)
    s2 = float(np.sum(robust * z**2) / dof)
    cov = s2 * np.linalg.pinv(jac.T @ (robust[:, None] * jac))
    std = np.sqrt(np.maximum(np.diag(cov), 0.0))
    weight = 1.0 / sig**2
    mean_w = float(np.sum(weight * mu) / np.sum(weight))
    ss_res = float(np.sum(weight * r**2))
    ss_tot = float(np.sum(weight * (mu - mean_w) ** 2))
    r2 = 1.0 - ss_res / ss_tot if ss_tot > 0 else float("nan")
    return cov, std, r2, weight


@dataclass(frozen=True)
class _PeakCheck:
    """Whether the data resolve the curve's rise and pass its peak."""

    lam_half: float
    resolution: float
    resolved: bool
    k_min: float
    threshold: float
    beyond: int
    passes: bool
    max_abs: float


def _peak_check(p: np.ndarray, data: WheelData, opts: FitOptions, peak_mu: float, peak_slip: float
                ) -> tuple[_PeakCheck, float, float]:
    lam_half, flat_lo, flat_hi = peak_region(p, peak_mu, opts.lambda_max)
    resolution = float(np.median(data.slip_std))
    threshold = max(PEAK_PASS_FACTOR * peak_slip, peak_slip + PEAK_PASS_SIGMAS * resolution)
    beyond = int(np.sum(np.abs(data.slip) > threshold))
    check = _PeakCheck(lam_half=lam_half, resolution=resolution, resolved=lam_half >= RESOLUTION_SIGMAS * resolution,
                       k_min=0.5 * peak_mu / (RESOLUTION_SIGMAS * resolution), threshold=threshold, beyond=beyond,
                       passes=beyond >= MIN_BEYOND_PEAK, max_abs=float(np.max(np.abs(data.slip))))
    return check, flat_lo, flat_hi


def _fit_warnings(data: WheelData, p: np.ndarray, peak_mu: float, peak_slip: float, envelope: float,
                  pc: _PeakCheck) -> list[str]:
    warnings: list[str] = []
    if not pc.passes:
        warnings.append(
            f"wheel {data.wheel}: the data never passes the peak (max |slip| {pc.max_abs:.3g}, fitted peak slip "
            f"{peak_slip:.3g}, {pc.beyond} samples beyond {pc.threshold:.3g}): B, C, E and the peak are "
            "extrapolated; trust at most the slip stiffness"
        )
    if peak_mu > envelope:
        warnings.append(f"wheel {data.wheel}: the fitted peak μ {peak_mu:.3g} lies above every measured |μ| "
                        f"(envelope {envelope:.3g}): the peak is not supported by the data")
    if not pc.resolved:
        warnings.append(
            f"wheel {data.wheel}: the curve rises to half its peak within the slip noise (at |slip| {pc.lam_half:.3g} "
            f"< {RESOLUTION_SIGMAS:g} x {pc.resolution:.2g}): the slip stiffness is not resolved, only bounded "
            f"below (B·C·D >= {pc.k_min:.3g}); faster crawling or a less noisy rate sensor resolves it"
        )
    at_bound = [n for n, v, lo, hi in zip(PARAM_NAMES, p, LOWER, UPPER, strict=True)
                if math.isclose(v, lo, rel_tol=1e-6, abs_tol=1e-9) or math.isclose(v, hi, rel_tol=1e-6)]
    if at_bound:
        warnings.append(f"wheel {data.wheel}: {', '.join(at_bound)} at its bound: that parameter is not "
                        "determined by the data")
    return warnings


def fit_wheel(data: WheelData, opts: FitOptions | None = None) -> WheelFit:
    """Robust bounded fit of one wheel's (λ, μ) points."""
    opts = opts or FitOptions()
    if data.slip.size < 8:
        raise ValueError(f"wheel {data.wheel}: only {data.slip.size} usable samples (moving, driven): "
                         "expected at least 8")
    p, envelope = _solve(data, opts)
    cov, std, r2, weight = _covariance(p, data, opts)
    stiff, peak_mu, peak_slip, kind = identifiable_quantities(p, opts.lambda_max)
    q_std = _delta_std(p, cov, opts.lambda_max)
    pc, flat_lo, flat_hi = _peak_check(p, data, opts, peak_mu, peak_slip)
    return WheelFit(
        wheel=data.wheel, params=p, std=std, cov=cov, r2=r2, n_points=int(data.slip.size),
        n_runs=int(np.unique(data.run_index).size), slip_stiffness=stiff, slip_stiffness_std=float(q_std[0]),
        peak_mu=peak_mu, peak_mu_std=float(q_std[1]), peak_slip=peak_slip, peak_slip_std=float(q_std[2]),
        peak_kind=kind, peak_slip_range=(flat_lo, flat_hi), slip_resolution=pc.resolution,
        stiffness_resolved=bool(pc.resolved), stiffness_lower_bound=float(pc.k_min), passes_peak=pc.passes,
        max_abs_slip=pc.max_abs, data=data, weight=weight,
        warnings=_fit_warnings(data, p, peak_mu, peak_slip, envelope, pc),
    )


def fit_runs(runs: Sequence[RunData], wheels: Sequence[int] = (1, 2, 3),
             opts: FitOptions | None = None) -> tuple[dict[int, WheelFit], list[str]]:
    """Fit the requested wheels (1..3) over the runs; (fits by wheel, notes about skipped wheels)."""
    opts = opts or FitOptions()
    fits: dict[int, WheelFit] = {}
    notes: list[str] = []
    for run in runs:
        if run.scenario.traction_schedule:
            notes.append(f"{run.path}: the scenario {run.scenario.name} imposes the traction (traction_schedule): "
                         "no surface to fit, run skipped")
    for wheel in wheels:
        data = pooled_points(runs, wheel, opts)
        if data is None:
            notes.append(f"wheel {wheel}: driven in none of the usable runs (an undriven wheel has no encoder or "
                         "torque data): not fitted")
            continue
        try:
            fits[wheel] = fit_wheel(data, opts)
        except ValueError as exc:
            notes.append(f"{exc}: not fitted")
    return fits, notes


def plot_fits(fits: dict[int, WheelFit], path: str, prior: MagicFormula | None = None) -> str:
    """Fig. 9: per wheel the (λ, μ) data, the fitted curve, the prior curve dashed and the peak."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    n = max(len(fits), 1)
    fig, axes = plt.subplots(1, n, figsize=(4.6 * n, 3.8), squeeze=False)
    lam = np.linspace(-1.0, 1.0, 801)
    for ax, (wheel, f) in zip(axes[0], sorted(fits.items()), strict=False):
        ax.plot(f.data.slip, f.data.mu, ".", ms=2.5, alpha=0.45, color="tab:gray", label="data")
        ax.plot(lam, mu_of(f.params, lam), "-", color="tab:blue", lw=1.6, label=f"fit (R²={f.r2:.3f})")
        if prior is not None:
            i = wheel - 1
            pr = np.array([prior.b[i], prior.c[i], prior.d[i], prior.e[i]])
            ax.plot(lam, mu_of(pr, lam), "--", color="tab:orange", lw=1.0, label="profile")
        for sgn in (1, -1):
            ax.axvline(sgn * f.peak_slip, color="tab:green" if sgn < 0 else "tab:blue", ls=":", lw=0.8)
        ax.set_title(f"wheel {wheel}: peak μ {f.peak_mu:.3f} at λ {f.peak_slip:.3f}" +
                     ("" if f.passes_peak else " (peak not reached)"), fontsize=9)
        ax.set_xlabel("slip λ")
        ax.set_ylabel("μ = F_t / (ξN)")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, loc="lower right")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
