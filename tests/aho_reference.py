"""Independent NumPy transcriptions of the thesis's AHO equations (not collected by pytest).

Typed from the thesis text, not from :mod:`cpgdesign.design.models.aho`, so that a test comparing
the two checks the CasADi models: (3.17), (3.19) + (3.21), (3.26) + (3.28), (3.34); and
the data of the thesis's examples (sec. 3.6).
"""

import numpy as np
from scipy.integrate import solve_ivp

RTOL, ATOL = 1e-11, 1e-12

#: sec. 3.6.1 (Fig 3.1): input cos(30 t), gains and initial state of (3.17).
FIG31 = dict(mu=1.0, gamma=10.0, eta=50.0, kappa=2.0, x0=(0.0, 1.0, 40.0, 2.0), omega=30.0, phase=np.pi / 2)
#: sec. 3.6.2 (Fig 3.3): plant schedule and gains of (3.21); alpha = 1.
FIG33 = dict(mu=2.0, gamma=1.0, eta=3.0, kappa=1.0, alpha=1.0, plants=((0.0, 1.0, 2.0, 4.0), (30.0, 1.0, 5.0, 16.0)))
#: sec. 3.6.3 (Fig 3.4): modal plant (3.26) and gains of (3.28); all 12 states 1 at t = 0.
NABLA = np.array([[2.0, 1.0, 1.0], [1.0, 9.0, 5.0], [1.0, 5.0, 3.0]])
LAMBDA = np.array([[9.0, 0.0, 0.0], [0.0, 4.0, 6.0], [0.0, 6.0, 16.0]])
FIG34 = dict(mu=2.0, gamma=1.0, eta=1.0, kappa=1.0, zeta=1.0, alpha=1.0)


def oscillator_rhs(x, z, mu, gamma, eta, kappa):
    """(3.17)."""
    x1, x2, y1, y2 = x
    sigma = mu * (y2**2 - x1**2 - x2**2)
    return np.array([sigma * x1 + y1 * x2 + gamma * (z - x1), -y1 * x1 + sigma * x2,
                     eta * x2 * (z - x1), kappa * (z**2 + x2**2 - y2**2)])


def modal_loop_rhs(X, nabla, lam, mu, gamma, eta, kappa, zeta, alpha):
    """(3.26) z'' + nabla z' + Lambda z = u with (3.28); state (z, z', x1, x2, y1, y2, y3)."""
    n = nabla.shape[0]
    z, zd = X[:n], X[n:2 * n]
    x1, x2, y1, y2 = X[2 * n:2 * n + 4]
    y3 = X[2 * n + 4:]
    sigma = mu * (alpha**2 - x1**2 - x2**2)
    u = np.concatenate([[y2], y3]) * y1 * x2
    zdd = u - nabla @ zd - lam @ z
    return np.concatenate([zd, zdd, [sigma * x1 + y1 * x2 + gamma * (z[0] - x1), -y1 * x1 + sigma * x2,
                                     eta * x2 * (z[0] - x1), kappa * (alpha**2 - z[0]**2 - x2**2)],
                           -zeta * z[1:] * x1])


def single_loop_rhs(X, m, d, k, mu, gamma, eta, kappa, alpha):
    """(3.19) m z'' + d z' + k z = u with (3.21); state (z, z', x1, x2, y1, y2)."""
    z, zd, x1, x2, y1, y2 = X
    sigma = mu * (alpha**2 - x1**2 - x2**2)
    u = x2 * y1 * y2
    return np.array([zd, (u - d * zd - k * z) / m, sigma * x1 + y1 * x2 + gamma * (z - x1),
                     -y1 * x1 + sigma * x2, eta * x2 * (z - x1), kappa * (alpha**2 - z**2 - x2**2)])


def hebbian_rhs(x, z, eps):
    """(3.34) as printed (r := x1^2 + x2^2)."""
    x1, x2, w = x
    r = x1**2 + x2**2
    return np.array([(1 - r**2) * x1 + w * x2, -w * x1 + (1 - r**2) * x2 + eps * z, -eps * z * x1 / np.sqrt(r)])


def solve(rhs, x0, t_eval):
    """DOP853 with rtol 1e-11 on ``t_eval`` (``rhs(t, x)``)."""
    sol = solve_ivp(rhs, (t_eval[0], t_eval[-1]), np.asarray(x0, float), method="DOP853", rtol=RTOL, atol=ATOL,
                    t_eval=t_eval)
    assert sol.success
    return sol.y.T
