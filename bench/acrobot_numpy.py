"""The thesis's acrobot written the way Gymnasium writes Acrobot-v1 (numpy, its rk4 and _dsdt),
with the thesis's constants: dt 0.05, torque 5a for a continuous a in [-1, 1], |dtheta| <= 5,
reward 0.05 (-cos t1 - cos(t1 + t2)), no termination. The plain-Python baseline of
bench/python_bench.py; python/tests/test_reference.py checks it against cdacn.make("acrobot").
"""
from math import cos, pi, sin

import numpy as np


def wrap(x, m, M):
    diff = M - m
    while x > M:
        x = x - diff
    while x < m:
        x = x + diff
    return x


def bound(x, m, M):
    return min(max(x, m), M)


def rk4(derivs, y0, t):
    yout = np.zeros((len(t), len(y0)), np.float64)
    yout[0] = y0
    for i in np.arange(len(t) - 1):
        dt = t[i + 1] - t[i]
        dt2 = dt / 2.0
        y0 = yout[i]
        k1 = np.asarray(derivs(y0))
        k2 = np.asarray(derivs(y0 + dt2 * k1))
        k3 = np.asarray(derivs(y0 + dt2 * k2))
        k4 = np.asarray(derivs(y0 + dt * k3))
        yout[i + 1] = y0 + dt / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
    return yout[-1][:4]


class NumpyAcrobot:
    dt = 0.05
    LINK_LENGTH_1 = 1.0
    LINK_MASS_1 = 1.0
    LINK_MASS_2 = 1.0
    LINK_COM_POS_1 = 0.5
    LINK_COM_POS_2 = 0.5
    LINK_MOI = 1.0
    MAX_VEL_1 = 5.0
    MAX_VEL_2 = 5.0
    TORQUE_SCALE = 5.0
    MAX_STEPS = 500

    def __init__(self, seed=0):
        self.np_random = np.random.default_rng(seed)
        self.state = None
        self.steps = 0

    def reset(self, state=None):
        self.state = (np.asarray(state, dtype=np.float64) if state is not None
                      else self.np_random.uniform(low=-0.1, high=0.1, size=(4,)))
        self.steps = 0
        return self._get_ob()

    def step(self, a):
        torque = self.TORQUE_SCALE * float(np.clip(a[0], -1.0, 1.0))
        s_augmented = np.append(self.state, torque)
        ns = rk4(self._dsdt, s_augmented, [0, self.dt])
        ns[0] = wrap(ns[0], -pi, pi)
        ns[1] = wrap(ns[1], -pi, pi)
        ns[2] = bound(ns[2], -self.MAX_VEL_1, self.MAX_VEL_1)
        ns[3] = bound(ns[3], -self.MAX_VEL_2, self.MAX_VEL_2)
        self.state = ns
        self.steps += 1
        reward = 0.05 * (-cos(ns[0]) - cos(ns[0] + ns[1]))
        return self._get_ob(), reward, False, self.steps >= self.MAX_STEPS, {}

    def _get_ob(self):
        s = self.state
        return np.array([cos(s[0]), sin(s[0]), cos(s[1]), sin(s[1]), s[2], s[3]],
                        dtype=np.float32)

    def _dsdt(self, s_augmented):
        m1, m2 = self.LINK_MASS_1, self.LINK_MASS_2
        l1 = self.LINK_LENGTH_1
        lc1, lc2 = self.LINK_COM_POS_1, self.LINK_COM_POS_2
        I1 = I2 = self.LINK_MOI
        g = 9.8
        a = s_augmented[-1]
        theta1, theta2, dtheta1, dtheta2 = s_augmented[:-1]
        d1 = m1 * lc1**2 + m2 * (l1**2 + lc2**2 + 2 * l1 * lc2 * cos(theta2)) + I1 + I2
        d2 = m2 * (lc2**2 + l1 * lc2 * cos(theta2)) + I2
        phi2 = m2 * lc2 * g * cos(theta1 + theta2 - pi / 2.0)
        phi1 = (-m2 * l1 * lc2 * dtheta2**2 * sin(theta2)
                - 2 * m2 * l1 * lc2 * dtheta2 * dtheta1 * sin(theta2)
                + (m1 * lc1 + m2 * l1) * g * cos(theta1 - pi / 2) + phi2)
        ddtheta2 = (a + d2 / d1 * phi1 - m2 * l1 * lc2 * dtheta1**2 * sin(theta2) - phi2) / (
            m2 * lc2**2 + I2 - d2**2 / d1)
        ddtheta1 = -(d2 * ddtheta2 + phi1) / d1
        return dtheta1, dtheta2, ddtheta1, ddtheta2, 0.0
