"""The slip controller's one-kernel path (compiled nominal model) is the same law as the path around
the nominal model's Python callables, and a batch row is its batch-of-one run."""

from __future__ import annotations

import dataclasses

import numpy as np

from crawlerbench.config import load_profile, load_scenario
from crawlerbench.control.factory import make_controller, make_slip
from crawlerbench.trial.simulate import simulate


def test_compiled_nominal_model_equals_the_callables():
    profile, s1 = load_profile().doc, load_scenario("s1").doc
    fused = make_slip(profile, "3wd", s1)
    generic = make_slip(profile, "3wd", s1)
    generic.nominal = dataclasses.replace(generic.nominal, compiled=None)
    a = simulate(profile, "3wd", s1, fused, duration_s=6.0, seed=2, xi_scale=[0.5, 0.8])
    b = simulate(profile, "3wd", s1, generic, duration_s=6.0, seed=2, xi_scale=[0.5, 0.8])
    assert a.supervisor_on.any()  # the slip law really acted
    np.testing.assert_allclose(a.torque_cmd_nm, b.torque_cmd_nm, rtol=0, atol=1e-9)
    np.testing.assert_array_equal(a.supervisor_on, b.supervisor_on)


def test_slip_controller_batch_row_is_its_single_run():
    profile, s1 = load_profile().doc, load_scenario("s1").doc
    scales = [0.5, 1.0]
    batch = simulate(profile, "3wd", s1, make_controller("slip", profile, "3wd", s1), duration_s=4.0,
                     xi_scale=scales, noise=False)
    for i, sc in enumerate(scales):
        one = simulate(profile, "3wd", s1, make_controller("slip", profile, "3wd", s1), duration_s=4.0,
                       xi_scale=sc, noise=False)
        np.testing.assert_array_equal(batch.torque_cmd_nm[:, i], one.torque_cmd_nm[:, 0])
        np.testing.assert_array_equal(batch.supervisor_on[:, i], one.supervisor_on[:, 0])
