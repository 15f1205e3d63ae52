"""The compiled kernels and their pure-Python fallback are one definition: same numbers either way."""

from __future__ import annotations

import os
import subprocess
import sys

import numpy as np

from crawlerbench.model import jit

SCRIPT = """
import numpy as np, sys
from crawlerbench.config import load_profile, load_scenario
from crawlerbench.control.factory import make_controller
from crawlerbench.model import jit
from crawlerbench.trial.simulate import simulate
profile = load_profile().doc
sc = load_scenario("s1").doc
r = simulate(profile, "3wd", sc, make_controller("slip", profile, "3wd", sc), duration_s=2.0, seed=4,
             xi_scale=[0.6, 1.0])
np.save(sys.argv[1], np.concatenate([r.crawler_angle_rad.ravel(), r.torque_cmd_nm.ravel(), r.slip.ravel()]))
print(jit.JIT_ENABLED)
"""


def _run(tmp_path, no_jit: bool) -> tuple[np.ndarray, str]:
    out = tmp_path / f"r{int(no_jit)}.npy"
    env = dict(os.environ, CRAWLERBENCH_NO_JIT="1" if no_jit else "0")
    p = subprocess.run([sys.executable, "-c", SCRIPT, str(out)], env=env, capture_output=True, text=True, timeout=600)
    assert p.returncode == 0, p.stderr
    return np.load(out), p.stdout.strip()


def test_python_fallback_gives_the_compiled_numbers(tmp_path):
    compiled, flag_c = _run(tmp_path, no_jit=False)
    python, flag_p = _run(tmp_path, no_jit=True)
    assert flag_p == "False"
    assert flag_c == str(jit.JIT_ENABLED)
    # libm's and LLVM's transcendental functions may round differently in the last place
    np.testing.assert_allclose(python, compiled, rtol=0, atol=1e-9)
