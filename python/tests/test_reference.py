"""cdacn's acrobot from Python equals the thesis's acrobot written the Gymnasium way in numpy
(bench/acrobot_numpy.py, the bench's plain-Python baseline), to round-off."""
import math
import pathlib
import sys

import numpy as np

import cdacn

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[2] / "bench"))
from acrobot_numpy import NumpyAcrobot  # noqa: E402


def test_numpy_acrobot_matches_cdacn():
    start = [0.3, -0.2, 0.5, -1.0]
    ref = NumpyAcrobot()
    env = cdacn.make("acrobot")
    ref_obs = ref.reset(start)
    obs, _ = env.reset(seed=0, options={"state": start})
    np.testing.assert_allclose(obs, ref_obs, rtol=0, atol=1e-6)
    for t in range(500):
        a = np.array([math.sin(0.1 * t) * 1.3])
        ref_obs, ref_r, _, ref_trunc, _ = ref.step(a)
        obs, r, term, trunc, _ = env.step(a)
        np.testing.assert_allclose(env.physical_state, ref.state, rtol=0, atol=1e-9)
        np.testing.assert_allclose(obs, ref_obs, rtol=0, atol=1e-6)
        assert abs(r - ref_r) < 1e-9 and not term and trunc == ref_trunc
