"""Newton shooting on a period map (design/analysis/shooting.py): its stopping rules and steps.

Sources: the exact solution of a linear forced oscillator (a period map ``x -> A x + b`` whose
fixed point is ``(I - A)^{-1} b`` and on which one Newton step is exact); SciPy ``solve_ivp``
(tests/scipy_reference.py) for the CVODES period map; hand-counted iterations of the rules in
the docstrings.
"""

import casadi as ca
import numpy as np
import pytest
from numpy.testing import assert_allclose

import scipy_reference as ref
from cpgdesign.design.analysis.orbit import ode_system
from cpgdesign.design.analysis.shooting import (cvodes_flow, cyclic_defect, newton_shooting, newton_step,
                                                unrolled_newton)

A = np.array([[0.5, 0.2], [-0.3, 0.1]])
B = np.array([1.0, -2.0])
FIXED = np.linalg.solve(np.eye(2) - A, B)


def _affine(x):
    return A @ x + B, A


def test_one_step_is_exact_on_an_affine_map():
    sol = newton_shooting(_affine, [3.0, 4.0], tol=1e-14, max_iter=5)
    assert sol.converged and sol.iterations == 2  # the step, then the test
    assert_allclose(sol.x, FIXED, rtol=1e-14)


def test_max_iter_without_and_with_a_final_evaluation():
    calls = []

    def pm(x):  # a map Newton never converges on: the residual always 1
        calls.append(x.copy())
        return x + 1.0, 2 * np.eye(2)

    sol = newton_shooting(pm, [0.0, 0.0], tol=1e-12, max_iter=3)
    assert sol.status == "max_iter" and len(calls) == 3 and sol.residual == 1.0
    assert_allclose(sol.x, [-3.0, -3.0])  # stepped after the last evaluation
    calls.clear()
    sol = newton_shooting(pm, [0.0, 0.0], tol=1e-12, max_iter=3, final_evaluation=True)
    assert sol.status == "max_iter" and len(calls) == 4 and sol.iterations == 4
    assert_allclose(sol.x, calls[-1])  # the last start is the one evaluated


def test_failures_singular_and_lazy_monodromy():
    def boom(x):
        raise RuntimeError("integrator gave up")

    assert newton_shooting(boom, [1.0], tol=1e-9, max_iter=4, failures=(RuntimeError,)).status == "failed"
    with pytest.raises(RuntimeError):
        newton_shooting(boom, [1.0], tol=1e-9, max_iter=4)
    assert newton_shooting(lambda x: (x + 1, np.eye(1)), [1.0], tol=1e-9, max_iter=4).status == "singular"
    assert newton_shooting(lambda x: (x * np.nan, np.eye(1)), [1.0], tol=1e-9, max_iter=4).status == "nonfinite"
    used = []
    sol = newton_shooting(lambda x: (A @ x + B, lambda: used.append(1) or A), FIXED, tol=1e-12, max_iter=4)
    assert sol.converged and not used  # converged at the start: the monodromy never evaluated


def test_unrolled_newton_takes_the_numpy_iteration_s_steps():
    x = ca.MX.sym("x", 2)
    nonlin = ca.Function("pm", [x], [ca.vertcat(ca.sin(x[0]) + 0.3 * x[1], 0.2 * x[0] ** 2 - 0.5 * x[1] + 1)])
    jac = ca.Function("J", [x], [ca.jacobian(nonlin(x), x)])
    F = ca.Function("newton", [x], [unrolled_newton(lambda v: (nonlin(v), jac(v)), x, 4)])
    v = np.array([0.3, 0.9])
    for _ in range(4):
        v = newton_step(v, np.asarray(nonlin(v)).ravel(), np.asarray(jac(v)))
    # the same steps; casadi.solve and LAPACK's LU round differently
    assert_allclose(np.asarray(F([0.3, 0.9])).ravel(), v, rtol=1e-13)


def test_cyclic_defect_closes_on_the_first_start():
    W = ca.DM(np.arange(6.0).reshape(2, 3))
    E = ca.DM(np.arange(6.0).reshape(2, 3) + 10)
    assert_allclose(np.asarray(cyclic_defect(E, W)).ravel(),
                    (np.asarray(E) - np.roll(np.asarray(W), -1, axis=1)).ravel(order="F"))
    assert_allclose(np.asarray(cyclic_defect(E[:, :1], W[:, :1])).ravel(), [10.0, 10.0])


def test_cvodes_flow_orbit_of_a_forced_linear_oscillator_matches_scipy():
    t, x, p = ca.SX.sym("t"), ca.SX.sym("x", 2), ca.SX.sym("p", 1)
    ode = ca.Function("osc", [t, x, p], [ca.vertcat(x[1], -4 * x[0] - p[0] * x[1] + ca.cos(t))])
    flow = cvodes_flow(ode, 2 * np.pi, 1e-12)
    sol = newton_shooting(lambda v: flow(v, [0.5]), [0.0, 0.0], tol=1e-10, max_iter=6)
    assert sol.converged
    # the steady response to cos t of x'' + 0.5 x' + 4 x: Re(e^{jt} / (4 - 1 + 0.5 j)) at t = 0
    H = 1 / (3 + 0.5j)
    assert_allclose(sol.x, [H.real, -H.imag], atol=1e-9)
    end = ref.flow(ode_system(ode).f, sol.x, 2 * np.pi, [0.5])
    assert_allclose(end.y[:, -1], sol.x, atol=1e-8)
