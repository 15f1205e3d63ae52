"""Clamping model (Eqs. 2-6 + Table 2): positive, balanced normal forces that scale with the piston."""

from __future__ import annotations

import numpy as np
import pytest

from crawlerbench.model.clamping import clamp_system, normal_forces_n, wheel_angles_rad
from crawlerbench.model.params import plant_params

ANGLES = np.linspace(-np.pi, np.pi, 73)


@pytest.fixture(scope="module")
def params(profile):
    return plant_params(profile, "3wd")


def test_positive_and_several_kn_per_wheel_pair(params):
    n = normal_forces_n(params.clamp, ANGLES, params.weight_in_plane_n)
    assert np.all(n > 0)
    n_rest = normal_forces_n(params.clamp, np.array([-1.1]), params.weight_in_plane_n)[0]
    assert np.all((n_rest > 5_000) & (n_rest < 15_000))  # 5 kN load cells saturate on some wheels


def test_solution_satisfies_the_balance_equations(params):
    a, rhs = clamp_system(params.clamp, ANGLES, params.weight_in_plane_n)
    z = np.linalg.solve(a, rhs[..., None])[..., 0]
    phi = wheel_angles_rad(ANGLES, params.clamp.drivetrain_angle_rad)
    raw = z[:, :3]
    g = params.clamp
    w = params.weight_in_plane_n
    assert np.allclose((raw * np.sin(phi)).sum(axis=1), w)  # ΣF_y: the wheels carry the weight
    assert np.allclose((raw * np.cos(phi)).sum(axis=1), 0.0, atol=1e-6)  # ΣF_x
    assert np.allclose(g.l_1a_m * raw[:, 0], g.l_la_m * z[:, 3])  # ΣM_A
    assert np.allclose(g.l_3b_m * raw[:, 2], g.l_rb_m * z[:, 4])  # ΣM_B
    assert np.allclose(g.l_2c_m * raw[:, 1] + g.l_rc_m * z[:, 4] - g.l_lc_m * z[:, 3], g.l_pc_m * g.piston_force_n)
    # Table 2 correction applied on top
    corrected = normal_forces_n(params.clamp, ANGLES, w)
    assert np.allclose(corrected, raw * (1 - np.array([0.1412, 0.0170, 0.0930])))


def test_s2_scales_the_piston_share_by_06(params):
    w = params.weight_in_plane_n
    full = normal_forces_n(params.clamp, ANGLES, w, 1.0)
    s2 = normal_forces_n(params.clamp, ANGLES, w, 0.6)
    no_weight_full = normal_forces_n(params.clamp, ANGLES, 0.0, 1.0)
    no_weight_s2 = normal_forces_n(params.clamp, ANGLES, 0.0, 0.6)
    assert np.allclose(no_weight_s2, 0.6 * no_weight_full)  # the piston part scales exactly
    # with the weight on: linear superposition, piston share scaled by 0.6, gravity share unchanged
    gravity_share = full - no_weight_full
    assert np.allclose(s2, no_weight_s2 + gravity_share, atol=1e-6)
    at_rest = normal_forces_n(params.clamp, np.array([-1.1]), w, 0.6).sum() / normal_forces_n(
        params.clamp, np.array([-1.1]), w, 1.0).sum()
    assert 0.6 <= at_rest < 0.7  # the weight share (about 4 kN at rest) does not scale
