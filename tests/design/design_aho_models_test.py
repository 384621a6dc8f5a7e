"""CasADi AHO models against the thesis's equations (typed independently in aho_reference.py).

Sources: (3.17), (3.21), (3.26), (3.28), (3.34) of the thesis; solutions (3.18), (3.22),
(3.31) of Theorems 4-6; the modal transform's defining properties below (3.25); scipy's
generalized symmetric eigensolver as the independent mode-shape computation.
"""

import numpy as np
import pytest
import scipy.linalg
from numpy.testing import assert_allclose

import aho_reference as ref
from cpgdesign.design.models import aho
from cpgdesign.design.errors import SpecError
from cpgdesign.design.models.rio import plant_function

RNG = np.random.default_rng(4)


def _spd(n):
    a = RNG.normal(size=(n, n))
    return a @ a.T + n * np.eye(n)


def test_oscillator_vector_field_matches_317():
    g = dict(mu=1.3, gamma=10.0, eta=50.0, kappa=2.0)
    m = aho.adaptive_oscillator(**g)
    for _ in range(5):
        x, z = RNG.normal(size=4), RNG.normal()
        assert_allclose(np.asarray(m.f(x, z)).ravel(), ref.oscillator_rhs(x, z, **g), rtol=1e-13, atol=1e-12)
        assert_allclose(float(m.h(x, z)), x[0])


def test_oscillator_functions_named_for_codegen():
    m = aho.adaptive_oscillator(1, 1, 1, 1)
    assert m.f.name_in() == ["x", "z"] and m.f.name_out() == ["xdot"]
    assert m.h.name_out() == ["q"]
    c = aho.entrainment_controller(1, 1.0, 2.0, 1.0, 3.0, 1.0)
    assert (c.f.name(), c.h.name()) == ("aho_controller_f", "aho_controller_h")
    assert c.f.name_in() == ["x", "z"] and c.h.name_out() == ["u"]
    assert aho.entrainment_loop(c).f.name_in() == ["X", "M", "D", "K"]


def test_single_dof_loop_matches_319_321():
    g = dict(mu=2.0, gamma=1.0, eta=3.0, kappa=1.0)
    c = aho.entrainment_controller(1, 0.7, **g)
    loop = aho.entrainment_loop(c)
    for _ in range(5):
        X = RNG.normal(size=6)
        assert_allclose(np.asarray(loop.f(X, 1.5, 2.0, 4.0)).ravel(),
                        ref.single_loop_rhs(X, 1.5, 2.0, 4.0, alpha=0.7, **g), rtol=1e-13, atol=1e-12)


def test_multi_dof_loop_matches_326_328_in_modal_coordinates():
    n = 3
    M, D, K = _spd(n), _spd(n), _spd(n)
    lam, vecs = scipy.linalg.eigh(K, M)
    tr = aho.modal_transform(M, D, K, vecs[:, 1])
    g = dict(mu=2.0, gamma=1.0, eta=1.5, kappa=0.7, zeta=0.9)
    c = aho.entrainment_controller(n, 1.2, transform=tr, **g)
    loop = aho.entrainment_loop(c)
    E = tr.E
    for _ in range(3):
        zz = RNG.normal(size=3 * n + 3)  # modal state (z, z', x, y)
        X = np.concatenate([E @ zz[:n], E @ zz[n:2 * n], zz[2 * n:]])
        Xdot = np.asarray(loop.f(X, M, D, K)).ravel()
        modal = np.concatenate([tr.t_in @ Xdot[:n], tr.t_in @ Xdot[n:2 * n], Xdot[2 * n:]])
        assert_allclose(modal, ref.modal_loop_rhs(zz, tr.nabla, tr.Lam, alpha=1.2, **g), rtol=1e-10, atol=1e-10)


def test_modal_transform_properties_random_plant():
    n = 4
    M, D, K = _spd(n), _spd(n), _spd(n)
    lam, vecs = scipy.linalg.eigh(K, M)
    tr = aho.modal_transform(M, D, K, -3.0 * vecs[:, 2])
    e1, E2 = tr.E[:, 0], tr.E[:, 1:]
    assert_allclose(e1 @ M @ e1, 1.0, rtol=1e-12)
    assert_allclose(e1 @ M @ E2, np.zeros(n - 1), atol=1e-12)
    assert_allclose(E2.T @ M @ E2, np.eye(n - 1), atol=1e-12)
    assert_allclose(tr.omega1, np.sqrt(lam[2]), rtol=1e-12)
    assert_allclose(tr.Lam[0], np.r_[lam[2], np.zeros(n - 1)], atol=1e-10)
    assert_allclose(np.abs(e1), np.abs(vecs[:, 2]) / np.sqrt(vecs[:, 2] @ M @ vecs[:, 2]), rtol=1e-10)


def test_modal_transform_default_mode_is_lowest():
    M, D, K = _spd(3), _spd(3), _spd(3)
    lam = scipy.linalg.eigh(K, M, eigvals_only=True)
    assert_allclose(aho.modal_transform(M, D, K).omega1, np.sqrt(lam[0]), rtol=1e-12)


def test_modal_transform_sec363_is_identity():
    tr = aho.modal_transform(np.eye(3), ref.NABLA, ref.LAMBDA, [1.0, 0.0, 0.0])
    assert_allclose(tr.E, np.eye(3), atol=1e-15)
    assert_allclose((tr.omega1, tr.d), (3.0, 2.0))  # sec. 3.6.3: omega1 = 3; Fig 3.4: d = 2
    assert_allclose(tr.delta, [1.0, 1.0])  # Fig 3.4: delta = (1, 1)


def test_modal_transform_rejects_non_mode():
    with pytest.raises(SpecError, match="mode_shape"):
        aho.modal_transform(np.eye(3), ref.NABLA, ref.LAMBDA, [0.0, 1.0, 0.0])


def test_controller_rejects_missing_zeta():
    tr = aho.modal_transform(np.eye(3), ref.NABLA, ref.LAMBDA, [1.0, 0.0, 0.0])
    with pytest.raises(SpecError, match="zeta"):
        aho.entrainment_controller(3, 1.0, 2.0, 1.0, 1.0, 1.0, None, transform=tr)


@pytest.mark.parametrize("n", [1, 3])
def test_natural_oscillation_is_solution_theorems_5_6(n):
    if n == 1:
        M, D, K = np.eye(1), np.array([[2.0]]), np.array([[4.0]])
        c = aho.entrainment_controller(1, 1.3, 2.0, 1.0, 3.0, 1.0)
    else:
        M, D, K = np.eye(3), ref.NABLA, ref.LAMBDA
        c = aho.entrainment_controller(3, 1.3, 2.0, 1.0, 1.0, 1.0, 1.0,
                                       transform=aho.modal_transform(M, D, K, [1, 0, 0]))
    tgt = aho.entrainment_target(c, M, D, K)
    loop = aho.entrainment_loop(c)
    a, w = 1.3, tgt.omega
    for t in np.linspace(0, 2 * np.pi / w, 7):
        X = tgt.state(c, t)[0]
        # d/dt of (3.22)/(3.31): derivative of a sin, a cos; estimates constant
        s, co = np.sin(w * t), np.cos(w * t)
        dX = np.concatenate([a * w * co * tgt.q_shape, -a * w**2 * s * tgt.q_shape, [a * w * co, -a * w * s],
                             np.zeros(n + 1)])
        assert_allclose(np.asarray(loop.f(X, M, D, K)).ravel(), dX, atol=1e-12)


def test_loop_with_external_controller_equals_composed_loop():
    c = aho.entrainment_controller(1, 1.0, 2.0, 1.0, 3.0, 1.0)
    loop = aho.entrainment_loop(c)
    pl = plant_function(1)
    X = RNG.normal(size=6)
    z = X[:1]
    u = c.h(X[2:], z)  # an external controller would provide u from z
    manual = np.concatenate([np.asarray(pl(X[:2], u, 1.0, 2.0, 4.0)).ravel(), np.asarray(c.f(X[2:], z)).ravel()])
    assert_allclose(np.asarray(loop.f(X, 1.0, 2.0, 4.0)).ravel(), manual, rtol=1e-14)


def test_hebbian_vector_field_matches_334():
    m = aho.hebbian_oscillator(0.8)
    for _ in range(5):
        x, z = RNG.normal(size=3), RNG.normal()
        assert_allclose(np.asarray(m.f(x, z)).ravel(), ref.hebbian_rhs(x, z, 0.8), rtol=1e-13)


def test_gains_validated():
    with pytest.raises(SpecError, match=r"\[aho\]\.eta"):
        aho.adaptive_oscillator(1.0, 1.0, -1.0, 1.0)
    with pytest.raises(SpecError, match=r"\[aho\]\.mu"):
        aho.entrainment_controller(1, 1.0, 0.0, 1.0, 1.0, 1.0)
