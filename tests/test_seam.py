"""The public numeric seam: ``lin.numeric(params)`` and ``scheme.numeric(params, h)``.

Each bound callable is compared with its symbolic source evaluated by sympy, on gallery systems
with parameters (kinematic car, PVTOL, lander, two masses), with an angle state (kinematic car,
PVTOL) and with states named like fldisc's own symbols (lander: h; two masses: v1; curved
chain: z1).
"""

from __future__ import annotations

import threading

import numpy as np
import pytest
import sympy as sp

import fldisc as fd
from fldisc.errors import (DimensionError, DomainError, NonFiniteError, ParameterError,
                           SingularPointError, StepSizeError)
from fldisc.linearization.numeric_side import LinearizationNumeric
from fldisc.schemes.discrete import SchemeNumeric
from fldisc.schemes.fl import FLSchemeNumeric

SYSTEMS = ("kinematic_car", "pvtol", "lander", "two_masses", "curved_chain")


def example(name):
    return getattr(fd.examples, name)()


def near(ex, k=0):
    """A regular point near x0 (a deterministic small perturbation)."""
    rng = np.random.default_rng(k)
    return np.asarray(ex.x0, float) + 0.01 * rng.standard_normal(len(ex.x0))


def evaluate(expr, ex, x, extra=None):
    """A sympy matrix evaluated at x (and the example's parameter values) by substitution."""
    subs = {**dict(zip(ex.extended.x, x)), **(ex.params or {}), **(extra or {})}
    return np.array(sp.Matrix(expr).evalf(subs=subs).tolist(), dtype=float)


@pytest.fixture(scope="module", params=SYSTEMS)
def ex(request):
    return example(request.param)


def test_values_are_named_and_ordered(ex):
    num = ex.linearization.numeric(ex.params)
    s = ex.extended
    assert num.values.names == tuple(p.name for p in s.params)
    assert tuple(num.values) == s.param_values(ex.params)
    assert isinstance(num, LinearizationNumeric) and num.linearization is ex.linearization


def test_phi_dphi_feedback_match_sympy(ex):
    lin = ex.linearization
    num = lin.numeric(ex.params)
    x = near(ex)
    v = np.array([0.3, -0.2][:lin.system.m] + [0.1] * max(0, lin.system.m - 2))
    np.testing.assert_allclose(num.phi(x), evaluate(lin.phi, ex, x)[:, 0], rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(num.dphi(x), evaluate(lin.jacobian, ex, x), rtol=1e-12, atol=1e-12)
    fb = evaluate(lin.feedback, ex, x, dict(zip(lin.v, v)))[:, 0]
    np.testing.assert_allclose(num.feedback(x, v), fb, rtol=1e-10, atol=1e-12)
    X = np.stack([x, near(ex, 1), near(ex, 2)])
    np.testing.assert_allclose(num.phi_batch(X), np.stack([num.phi(r) for r in X]), rtol=1e-13)


def test_factors_match_the_singular_set(ex):
    lin = ex.linearization
    num = lin.numeric(ex.params)
    X = np.stack([near(ex, 3), near(ex, 4)])
    F = num.factors(X)
    assert F.shape == (2, len(lin.singular_set))
    for row, x in zip(F, X):
        want = [float(evaluate(sp.Matrix([f]), ex, x)[0, 0]) for f in lin.singular_set]
        np.testing.assert_allclose(row, want, rtol=1e-12, atol=1e-12)


def test_gain_law_and_closed_rhs(ex):
    lin = ex.linearization
    num = lin.numeric(ex.params)
    K = lin.pole_placement(-1.5)
    x = near(ex, 5)
    u = num.gain_law(x, K.ravel())
    np.testing.assert_allclose(u, num.feedback(x, K @ num.phi(x)), rtol=1e-10, atol=1e-12)
    s = lin.system
    rhs = evaluate(s.f + s.g * sp.Matrix(u), ex, x)[:, 0]
    np.testing.assert_allclose(num.closed_rhs(list(x), list(K.ravel())), rhs, rtol=1e-10, atol=1e-12)


def test_inverse_round_trip_and_along(ex):
    num = ex.linearization.numeric(ex.params)
    x = near(ex, 6)
    num.check_regular(x)
    got = num.inverse(num.phi(x), x + 1e-3)
    np.testing.assert_allclose(got, x, rtol=0, atol=1e-10)
    z0, z1 = num.phi(x), num.phi(x) + 0.01
    y = num.inverse_along(z0, z1, x)
    np.testing.assert_allclose(num.phi(y), z1, rtol=0, atol=1e-10)


def test_branch_candidates_contain_the_point_when_any(ex):
    num = ex.linearization.numeric(ex.params)
    x = near(ex, 7)
    cands = num.branch_candidates(num.phi(x))
    assert num.has_branches == bool(cands)
    if cands:
        assert any(np.allclose(c, x, atol=1e-9) for c in cands)


def test_point_rejects_bad_input(ex):
    num = ex.linearization.numeric(ex.params)
    with pytest.raises(DimensionError, match="has shape"):
        num.point(np.zeros(num.n + 1))
    with pytest.raises(NonFiniteError, match="not finite"):
        num.point([np.nan] * num.n, "z")


def test_bound_object_is_cached_frozen_and_keyed_by_values():
    ex = fd.examples.kinematic_car()
    lin = ex.linearization
    a, b = lin.numeric({"L": 2.0}), lin.numeric({"L": 2.0})
    c = lin.numeric({"L": 3.0})
    assert a is b and a is not c and a.compiled is c.compiled
    assert not np.allclose(a.feedback(ex.x0 + 0.1, np.ones(2)), c.feedback(ex.x0 + 0.1, np.ones(2)))
    with pytest.raises(AttributeError):
        a.values = (1.0,)
    with pytest.raises(ParameterError, match="L"):
        lin.numeric({"L": -1.0})
    with pytest.raises(ParameterError, match="no value"):
        lin.numeric()


def test_two_threads_get_one_bound_object():
    lin = fd.examples.pvtol().linearization
    params = {"epsilon": 0.07, "g": 1.0}
    got, barrier = [], threading.Barrier(4)

    def build():
        barrier.wait()
        got.append(lin.numeric(params))
    threads = [threading.Thread(target=build) for _ in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert len(got) == 4 and all(g is got[0] for g in got)


def test_check_regular_names_singular_and_outside_points():
    num = fd.examples.paper_example().linearization.numeric()
    with pytest.raises(SingularPointError, match="singular set"):
        num.check_regular(np.array([0.0, 0.0, -1.0, 0.0, 0.0]))
    tanks = fd.examples.two_tanks()
    tnum = tanks.linearization.numeric(tanks.params)
    with pytest.raises(DomainError, match="the start of Φ⁻¹"):
        tnum.inverse(tnum.phi(np.asarray(tanks.x0, float)), -np.abs(np.asarray(tanks.x0, float)))


# --- schemes ---------------------------------------------------------------------------------
@pytest.mark.parametrize("kind", ["euler", "lifted forward", "lifted midpoint", "lifted backward"])
def test_scheme_step_matches_the_public_step(ex, kind):
    scheme = ex.scheme(kind)
    num = scheme.numeric(ex.params)
    assert isinstance(num, SchemeNumeric) and num.h == scheme.h_value and num.values == \
        ex.extended.param_values(ex.params)
    x, mu = near(ex, 8), np.full(scheme.m, 0.1)
    np.testing.assert_array_equal(num.step(x, mu), scheme.step(x, mu, params=ex.params))
    assert num is scheme.numeric(ex.params)
    assert scheme.numeric(ex.params, h=scheme.h_value / 2) is not num


@pytest.mark.parametrize("kind", ["lifted forward", "lifted midpoint", "lifted backward"])
def test_fl_feedback_makes_the_step_linear_in_z(ex, kind):
    scheme = ex.scheme(kind)
    num = scheme.numeric(ex.params)
    assert isinstance(num, FLSchemeNumeric)
    x, v = near(ex, 9), np.full(scheme.m, 0.2)
    Ah, Bh = scheme.linear_matrices()
    z1 = num.lin.phi(num.step(x, num.feedback(x, v)))
    np.testing.assert_allclose(z1, Ah @ num.lin.phi(x) + Bh @ v, rtol=0, atol=1e-10)
    np.testing.assert_allclose(num.feedback(x, v), scheme.feedback(x, v, params=ex.params), rtol=1e-14)
    zeta = num.base_z(num.lin.phi(x), v)
    np.testing.assert_allclose(num.lin.phi(num.base_point(x, v)), zeta, rtol=0, atol=1e-10)


def test_symbolic_step_needs_a_value():
    ex = fd.examples.paper_example()
    dt = sp.Symbol("dt", positive=True)
    scheme = fd.fl_discretization(ex.linearization, fd.midpoint_map(), dt)
    num = scheme.numeric()
    assert num.h is None
    with pytest.raises(StepSizeError, match="symbolic"):
        num.step(ex.x0, np.zeros(2))
    x1 = scheme.numeric(h=0.01).step(ex.x0, np.zeros(2))
    np.testing.assert_array_equal(x1, ex.scheme("lifted midpoint").numeric().step(ex.x0, np.zeros(2)))
    with pytest.raises(StepSizeError):
        scheme.numeric(h=-1.0)


def test_two_step_feedback_is_linear_in_the_augmented_z():
    ex = fd.examples.kinematic_car()
    for method in ("AB2", "BDF2"):
        scheme = fd.schemes.lifted_two_step(ex.extended, ex.linearization, method, 0.01)
        num = scheme.numeric(ex.params)
        X = num.start(near(ex, 10), np.full(scheme.m, 0.1))
        v = np.array([0.3, -0.1])
        Xn = num.step(X, num.feedback(X, v))
        A, B = scheme.linear_matrices()
        n = scheme.n_base
        Z = np.concatenate([num.lift.phi(X[:n]), num.lift.phi(X[n:])])
        Zn = np.concatenate([num.lift.phi(Xn[:n]), num.lift.phi(Xn[n:])])
        np.testing.assert_allclose(Zn, A @ Z + B @ v, rtol=0, atol=1e-9)


def test_exact_scheme_feedback():
    ex = fd.examples.pvtol()
    scheme = fd.schemes.lifted_exact(ex.extended, ex.linearization, 0.01)
    num = scheme.numeric(ex.params)
    x, v = near(ex, 11), np.array([0.2, 0.1])
    np.testing.assert_allclose(num.feedback(x, v), num.lin.feedback(x, v), rtol=0)
    Ad, Bd = scheme.linear_matrices()
    z1 = num.lin.phi(num.step(x, num.feedback(x, v)))
    np.testing.assert_allclose(z1, Ad @ num.lin.phi(x) + Bd @ v, rtol=0, atol=1e-9)


def test_the_seams_are_bounded_and_forgotten_by_clear_caches():
    car = fd.examples.kinematic_car()
    lin, scheme = car.linearization, car.scheme("euler")
    first, step = lin.numeric({"L": 2.5}), scheme.numeric({"L": 2.5})
    assert lin.numeric({"L": 2.5}) is first and scheme.numeric({"L": 2.5}) is step
    fd.clear_caches()
    assert lin.numeric({"L": 2.5}) is not first and scheme.numeric({"L": 2.5}) is not step
    kept = [lin.numeric({"L": 1.0 + k}) for k in range(40)]
    assert lin.numeric({"L": 40.0}) is kept[-1] and lin.numeric({"L": 1.0}) is not kept[0]
