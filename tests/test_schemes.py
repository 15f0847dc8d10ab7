"""Discrete systems, induced schemes and the FL schemes of the main theorem."""

import math

import numpy as np
import pytest
import sympy as sp
from hypothesis import given, settings

import fldisc as fd
from fldisc.errors import (ConvergenceError, InvalidInputError, SingularPointError, StepSizeError)
from strategies import conjugated_brunovsky

h = sp.Symbol("h", positive=True)
MAPS = {
    "forward": fd.forward_euler_map,
    "backward": fd.backward_euler_map,
    "midpoint": fd.midpoint_map,
    "theta=0.3": lambda: fd.theta_map(0.3),
}


def test_euler_scheme_is_the_papers(paper):
    x1, x2, x3, x4, w = paper.extended.x
    mu1, mu2 = paper.extended.u
    euler = fd.euler_discretization(paper.extended, h)
    H = euler.h
    assert H is h  # the user's step symbol is kept
    expected = sp.Matrix([x1 + H * (x2 + 2 * x2 * (x3 + x4 * w)), x2 + H * (x3 + x4 * w), x3 + H * mu1,
                          x4 + H * (1 + x3) * w, w + H * mu2])
    assert euler.is_explicit
    assert sp.expand(euler.F - expected) == sp.zeros(5, 1)


@pytest.mark.parametrize("bad", [0, -0.1, float("nan"), float("inf"), "0.1", True, sp.Symbol("k")])
def test_bad_step_sizes(paper, bad):
    with pytest.raises(StepSizeError):
        fd.euler_discretization(paper.extended, bad)


def test_symbolic_step_needs_a_number_to_step(paper):
    euler = fd.euler_discretization(paper.extended, h)
    with pytest.raises(StepSizeError, match="symbolic"):
        euler.step(paper.x0, [0, 0])
    with pytest.raises(StepSizeError):
        euler.step(paper.x0, [0, 0], h=-1.0)


def test_forward_induced_scheme_is_euler(paper):
    induced = fd.induced_scheme(paper.extended, fd.forward_euler_map(), h)
    euler = fd.euler_discretization(paper.extended, h)
    assert sp.expand(induced.F - euler.F) == sp.zeros(5, 1)


@pytest.mark.parametrize("name,theta", [("backward", 1), ("midpoint", sp.Rational(1, 2)),
                                        ("theta=0.3", sp.Rational(3, 10))])
def test_implicit_induced_schemes_collocate(paper, name, theta):
    """x⁺ − x − hX((1 − θ)x + θx⁺) = 0 is the residual (up to the base-point unknowns)."""
    s = paper.extended
    scheme = fd.induced_scheme(s, MAPS[name](), h)
    rng = np.random.default_rng(1)
    xk = paper.x0 + 0.1 * rng.standard_normal(5)
    mu = rng.standard_normal(2)
    xn = scheme.step(xk, mu, h=0.05)
    X = s.rhs_numeric
    colloc = (1 - float(theta)) * xk + float(theta) * xn
    assert np.allclose(xn - xk, 0.05 * X(colloc, mu, ())[:, 0], atol=1e-12, rtol=0)


def test_newton_agrees_with_the_explicit_step(paper):
    euler = fd.euler_discretization(paper.extended, 0.01)
    mu = np.array([0.4, -1.2])
    assert np.allclose(euler.solve_step(paper.x0, mu), euler.step(paper.x0, mu), atol=1e-14, rtol=0)


def test_newton_failure_is_reported():
    """Backward Euler for dx/dt = x² + u has no real step when 1 − 4h(x + hu) < 0."""
    x, u = sp.symbols("x u", real=True)
    s = fd.ControlAffineSystem([x], [x**2], [[1]], [u], name="quadratic")
    scheme = fd.induced_scheme(s, fd.backward_euler_map(), 1.0)
    with pytest.raises(ConvergenceError, match="did not converge"):
        scheme.step([2.0], [0.0])


@pytest.mark.parametrize("name", MAPS)
def test_certificate_on_the_paper_example(paper, name):
    scheme = fd.fl_discretization(paper.linearization, MAPS[name](), h)
    verdict = scheme.verify(at=paper.x0)
    assert verdict, verdict.reason
    assert "symbolically" in verdict.reason


@pytest.mark.parametrize("name", MAPS)
def test_the_papers_feedback_is_exact_only_for_the_forward_map(paper, name):
    scheme = fd.fl_discretization(paper.linearization, MAPS[name](), h)
    verdict = scheme.verify(at=paper.x0, feedback="paper")
    assert bool(verdict) == (name == "forward")
    if name != "forward":
        assert verdict.witness is not None and verdict.steps[-1][1] > 1e-8


@pytest.mark.parametrize("name", MAPS)
def test_linear_form(paper, name):
    R = MAPS[name]()
    scheme = fd.fl_discretization(paper.linearization, R, h)
    A, B = sp.Matrix(paper.linearization.A), sp.Matrix(paper.linearization.B)
    Ah, Bh = scheme.linear_form
    I = sp.eye(5)
    th = R.theta
    assert sp.expand((I - th * h * A) * Ah - (I + (1 - th) * h * A)) == sp.zeros(5, 5)
    assert sp.expand((I - th * h * A) * Bh - h * B) == sp.zeros(5, 2)


def test_forward_linear_form_is_the_papers_corrected(paper):
    """ex1_dlin with its typo corrected: z2⁺ = z2 + h z3 (the paper prints h z4)."""
    scheme = fd.fl_discretization(paper.linearization, fd.forward_euler_map(), h)
    Ah, Bh = scheme.linear_form
    z = sp.Matrix(sp.symbols("z1:6"))
    v1, v2 = sp.symbols("v1 v2")
    rhs = Ah * z + Bh * sp.Matrix([v1, v2])
    expected = sp.Matrix([z[0] + h * z[1], z[1] + h * z[2], z[2] + h * v1, z[3] + h * z[4], z[4] + h * v2])
    assert sp.expand(rhs - expected) == sp.zeros(5, 1)


def test_forward_fl_scheme_closed_form_and_newton_agree(paper):
    lin = paper.linearization
    scheme = fd.fl_discretization(lin, fd.forward_euler_map(), h)
    closed = scheme.explicit_form(paper.x0)
    assert closed is not None
    fun = fd.numeric.compile_matrix(closed, scheme.x, scheme.u, (scheme.h,), ())
    rng = np.random.default_rng(3)
    for _ in range(3):
        xi = paper.x0 + 0.05 * rng.standard_normal(5)
        mu = rng.standard_normal(2)
        assert np.allclose(fun(xi, mu, (0.01,), ())[:, 0], scheme.step(xi, mu, h=0.01), atol=1e-12, rtol=0)


def test_image_form_is_ex1_disc_nonlin(paper):
    lin, s = paper.linearization, paper.extended
    scheme = fd.fl_discretization(lin, fd.forward_euler_map(), h)
    expected = lin.phi + scheme.h * lin.jacobian * s.rhs
    assert sp.expand(scheme.image_form - expected) == sp.zeros(5, 1)


def test_base_point_and_feedback(paper):
    """For θ ≠ 0 the feedback is evaluated where the scheme evaluates the field, not at ξ_k."""
    lin = paper.linearization
    scheme = fd.fl_discretization(lin, fd.midpoint_map(), h)
    xi, v = paper.x0, np.array([0.5, -0.3])
    y = scheme.base_point(xi, v, h=0.1)
    xn = scheme.step(xi, scheme.feedback(xi, v, h=0.1), h=0.1)
    assert np.allclose(lin.phi_numeric(y), (lin.phi_numeric(xi) + lin.phi_numeric(xn)) / 2, atol=1e-12)
    assert not np.allclose(scheme.feedback(xi, v, h=0.1), scheme.paper_feedback(xi, v), atol=1e-6)


def test_feedback_on_the_singular_set_is_refused(paper):
    scheme = fd.fl_discretization(paper.linearization, fd.forward_euler_map(), h)
    on_singular = np.array([0.0, 0.0, 0.0, 1.0, 1.0])  # 1 + x3 − w x4 = 0
    with pytest.raises(SingularPointError, match="singular set"):
        scheme.feedback(on_singular, [0.0, 0.0], h=0.01)


def test_fl_discretization_needs_a_theta_map_and_a_linearization(paper):
    p, q = sp.symbols("p q")
    other = fd.DiscretizationMap([p], [p + q + q**2], [p], [q], name="quadratic")
    with pytest.raises(InvalidInputError, match="θ-family"):
        fd.fl_discretization(paper.linearization, other, h)
    with pytest.raises(InvalidInputError, match="Linearization"):
        fd.fl_discretization(paper.extended, fd.forward_euler_map(), h)


@settings(max_examples=6)
@given(conjugated_brunovsky(max_n=3))
def test_certificate_on_random_systems(r):
    lin = fd.linearize_by_outputs(r.system, r.outputs)
    for name, make in MAPS.items():
        verdict = fd.fl_discretization(lin, make(), h).verify(samples=3)
        assert verdict, (name, verdict.reason)


@settings(max_examples=6)
@given(conjugated_brunovsky(max_n=3))
def test_implicit_step_agrees_with_the_explicit_form(r):
    """Where the scheme has a closed form (forward map), Newton on Φ gives the same step."""
    lin = fd.linearize_by_outputs(r.system, r.outputs)
    scheme = fd.fl_discretization(lin, fd.forward_euler_map(), h)
    n, m = r.system.n, r.system.m
    closed = scheme.explicit_form([0] * n)
    assert closed is not None
    fun = fd.numeric.compile_matrix(closed, scheme.x, scheme.u, (scheme.h,), ())
    xi, mu = np.full(n, 0.1), np.linspace(-0.5, 0.5, m)
    newton = scheme.step(xi, mu, h=0.01)
    assert np.allclose(fun(xi, mu, (0.01,), ())[:, 0], newton, atol=1e-11, rtol=0)
    assert math.isfinite(float(np.max(np.abs(newton))))


def test_newton_from_a_given_start_finds_the_other_root():
    """Backward Euler for dx/dt = x² from x = 1 with h = 0.1 has two roots, (1 ± √0.6)/0.2."""
    x, u = sp.symbols("x u", real=True)
    s = fd.ControlAffineSystem([x], [x**2], [[1]], [u], name="quadratic")
    scheme = fd.induced_scheme(s, fd.backward_euler_map(), 0.1)
    near, far = (1 - math.sqrt(0.6)) / 0.2, (1 + math.sqrt(0.6)) / 0.2
    assert scheme.step([1.0], [0.0])[0] == pytest.approx(near, abs=1e-12)
    assert scheme.solve_step([1.0], [0.0], start=[9.0])[0] == pytest.approx(far, abs=1e-12)


def test_certificate_with_a_given_feedback_is_labelled_as_such(paper):
    scheme = fd.fl_discretization(paper.linearization, fd.midpoint_map(), h)
    ours = scheme.verify(at=paper.x0, feedback=lambda xi, v: scheme.feedback(xi, v, h=1e-2))
    assert ours and "the given feedback" in ours.reason and "symbolically" not in ours.reason
    with pytest.raises(InvalidInputError, match="feedback must be"):
        scheme.verify(feedback="ours")


@pytest.mark.parametrize("theta", [0, sp.Rational(3, 10), sp.Rational(1, 2), 1])
@pytest.mark.parametrize("degrees", [(3, 2), (4,), (2, 2, 1)])
def test_numeric_linear_form_is_the_symbolic_one(theta, degrees):
    """A_h, B_h from scipy.signal.cont2discrete (generalized bilinear transform, α = θ) equal the
    symbolic linear_form at several h."""
    A, B = fd.brunovsky(list(degrees))
    Ahs, Bhs = fd.linear_form(fd.theta_map(theta), A, B, h)
    for hv in (1e-3, 0.05, 0.7):
        Ah, Bh = fd.linear_form_numeric(float(theta), np.array(A, float), np.array(B, float), hv)
        np.testing.assert_allclose(Ah, np.array(Ahs.subs(h, hv), float), rtol=1e-12, atol=1e-14)
        np.testing.assert_allclose(Bh, np.array(Bhs.subs(h, hv), float), rtol=1e-12, atol=1e-14)


def test_fl_scheme_linear_matrices_use_its_theta(paper):
    s = fd.fl_discretization(paper.linearization, fd.theta_map(0.3), h)
    Ahs, Bhs = s.linear_form
    Ah, Bh = s.linear_matrices(0.02)
    np.testing.assert_allclose(Ah, np.array(Ahs.subs(s.h, 0.02), float), rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(Bh, np.array(Bhs.subs(s.h, 0.02), float), rtol=1e-12, atol=1e-14)


# --- formulas of a linearization, numeric-first certificates, budgets --------------------------

def monod():
    """The Monod chemostat: biomass X on substrate S, dilution rate D, output X/(S_f − S) − r."""
    X, S = sp.symbols("X S", positive=True)
    mu_m, K_s, S_f, Y, r = sp.symbols("mu_m K_s S_f Y r", positive=True)
    D = sp.Symbol("D", real=True)
    mu = mu_m * S / (K_s + S)
    system = fd.ControlAffineSystem([X, S], [mu * X, -mu * X / Y], [[-X], [S_f - S]], [D],
                                    params=[mu_m, K_s, S_f, Y, r], name="Monod chemostat")
    values = {mu_m: 1.0, K_s: 0.5, S_f: 2.0, Y: 0.5, r: 0.3}
    return system, X / (S_f - S) - r, values


def named_like_ours():
    """A system whose symbols are named like fldisc's own: states z1, v1, parameter h."""
    z1, v1, u = sp.symbols("z1 v1 u", real=True)
    hp = sp.Symbol("h", positive=True)
    system = fd.ControlAffineSystem([z1, v1], [v1, -hp * z1 + z1**3], [[0], [1 + z1**2]], [u],
                                    params=[hp], name="named like ours")
    return system, z1, {hp: 2.0}


def test_monod_linearization_and_certificates():
    system, y, values = monod()
    lin = fd.linearize_by_outputs(system, [y])
    assert lin.relative_degrees == (2,) and lin.phi[0] == y
    assert lin.verify(method="symbolic")
    numeric = lin.verify(params=values)
    assert numeric and "Schwartz–Zippel" in numeric.reason
    mid = fd.fl_discretization(lin, fd.midpoint_map(), 0.1)
    cert = mid.verify(at=[0.3, 1.0], params=values)
    assert cert and "Schwartz–Zippel" in cert.reason
    assert mid.verify(at=[0.3, 1.0], params=values, method="symbolic")
    assert not mid.verify(at=[0.3, 1.0], params=values, feedback="paper")


@pytest.mark.parametrize("make", ["paper", "car", "pendulum", "named"])
def test_verify_numeric_agrees_with_symbolic(make, paper):
    if make == "paper":
        lin, params = paper.linearization, None
    elif make == "car":
        ex = fd.examples.kinematic_car()
        lin, params = ex.linearization, ex.params
    elif make == "pendulum":
        x1, x2, u = sp.symbols("x1 x2 u", real=True)
        pend = fd.ControlAffineSystem([x1, x2], [x2, -sp.sin(x1)], [[0], [1]], [u])
        lin, params = fd.linearize_by_outputs(pend, [x1]), None
    else:
        system, y, params = named_like_ours()
        lin = fd.linearize_by_outputs(system, [y])
    numeric, symbolic = lin.verify(params=params), lin.verify(method="symbolic")
    assert numeric and symbolic
    rational = make in ("paper", "named")
    assert ("Schwartz–Zippel" in numeric.reason) == rational
    assert ("no probability bound" in numeric.reason) == (not rational)


def test_verify_numeric_finds_a_wrong_feedback_exactly(paper):
    lin = paper.linearization
    wrong = fd.Linearization(lin.system, lin.outputs, lin.relative_degrees, lin.phi,
                             lin.decoupling_matrix, sp.zeros(2, 1), lin.beta)
    v = wrong.verify()
    assert not v and "exactly" in v.reason and set(v.witness) >= set(lin.system.x)
    assert not wrong.verify(method="symbolic")


def test_schwartz_zippel_bound_of_verify(paper):
    """The printed bound is (D/(|S| − D'))^k for the degree bound of the residual."""
    from fldisc.linearization.formulas import GRID_SIZE, closed_loop_degree

    lin = paper.linearization
    d = closed_loop_degree(lin)
    v = lin.verify(points=2)
    expected = (d.num / (2 * GRID_SIZE - d.den)) ** 2
    assert f"at most {expected:.1g} " in v.reason and f"degree ≤ {d.num}," in v.reason
    assert 0 < expected < 1


def test_identically_zero_decides_structure_without_simplifying():
    from fldisc.schemes.base import identically_zero

    x, y = sp.symbols("x y", real=True)
    assert identically_zero(sp.Matrix([sp.sin(x)**2 + sp.cos(x)**2 - 1, (x**2 - y**2) - (x - y) * (x + y)]))
    assert not identically_zero(sp.Matrix([0, 1 / (x - y) - 1 / (y - x)]))


def _schemes_and_calls(paper):
    lin = paper.linearization
    mid = fd.fl_discretization(lin, fd.midpoint_map(), 0.01)
    euler = fd.euler_discretization(paper.extended, h)
    return {
        "fl_discretization": lambda **kw: fd.fl_discretization(lin, fd.midpoint_map(),
                                                               0.01, **kw),
        "certificate": lambda **kw: mid.verify(at=paper.x0, **kw),
        "certificate symbolic": lambda **kw: mid.verify(at=paper.x0, method="symbolic", **kw),
        "verify": lambda **kw: lin.verify(**kw),
        "verify symbolic": lambda **kw: lin.verify(method="symbolic", **kw),
        "grizzle pointwise": lambda **kw: fd.grizzle_test(euler, **kw),
        "grizzle symbolic": lambda **kw: fd.grizzle_test(euler, method="symbolic", **kw),
        "exact certificate": lambda **kw: fd.schemes.lifted_exact(paper.extended, lin, 0.01).verify(
            at=paper.x0, **kw),
        "AB2 certificate": lambda **kw: fd.schemes.lifted_two_step(paper.extended, lin, "AB2", 0.01).verify(
            at=paper.x0, **kw),
    }


CALLS = ["fl_discretization", "certificate", "certificate symbolic", "verify", "verify symbolic",
         "grizzle pointwise", "grizzle symbolic", "exact certificate", "AB2 certificate"]


class Stop(Exception):
    pass


@pytest.mark.parametrize("name", CALLS)
def test_a_raising_callback_stops_the_call(paper, name):
    call = _schemes_and_calls(paper)[name]
    seen = []
    assert call(progress=lambda *a: seen.append(a)) is not None
    assert seen and all(len(a) == 3 and isinstance(a[2], str) for a in seen)

    def stop(done, total, message):
        raise Stop(message)

    with pytest.raises(Stop):
        call(progress=stop)

    def interrupt(done, total, message):
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        call(progress=interrupt)


@pytest.mark.parametrize("name", CALLS)
def test_a_tiny_timeout_names_the_step(paper, name):
    call = _schemes_and_calls(paper)[name]
    with pytest.raises(fd.errors.TimeLimitError, match="time limit .* reached at") as info:
        call(timeout=1e-9)
    assert info.value.step and info.value.owner


def test_bad_progress_and_timeout_are_named(paper):
    lin = paper.linearization
    with pytest.raises(InvalidInputError, match="progress"):
        lin.verify(progress="verbose")
    with pytest.raises(InvalidInputError, match="timeout"):
        fd.fl_discretization(lin, fd.midpoint_map(), 0.01, timeout=-1)
    with pytest.raises(InvalidInputError, match="method"):
        lin.verify(method="exact")
