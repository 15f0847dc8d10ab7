"""The static test decided at points: the series of the flow against the symbolic ad fields, the
agreement of the two methods on every gallery system and on random polynomial systems, the
stated bounds and certificates, the hints, and progress and time limits."""

import random
from fractions import Fraction

import pytest
import sympy as sp
from hypothesis import HealthCheck, given, settings

import fldisc as fd
from fldisc import errors as E
from fldisc.linearization.static_points import degree_bounds
from fldisc.pointwise.series import SMALL_PRIME, Backend, FlowSeries
from strategies import conjugated_brunovsky
from user_models import acrobot, dense_polynomial, monod_chemostat, random_polynomial

x1, x2, x3, u = sp.symbols("x1 x2 x3 u", real=True)


def _ours_named():
    """A system whose symbols are named like fldisc's own (h, v1, z1)."""
    h, v1, z1, w = sp.symbols("h v1 z1 w", real=True)
    return fd.ControlAffineSystem([h, v1, z1], [v1 + h**2, z1 * h, 0], [[0], [0], [1]], [w], name="ours")


def _mixed():
    return fd.ControlAffineSystem([x1, x2, x3], [sp.sin(x2) * sp.exp(x1), sp.log(x3**2 + 1) + sp.cos(x1) * x2,
                                                 sp.sqrt(x1**2 + 2) / (1 + x2**2)],
                                  [[sp.cos(x3)], [x1], [sp.tan(x2)]], [u], name="mixed")


# --- the series against the symbolic fields ------------------------------------------------------

def _agrees(kind, expected, got) -> bool:
    if kind == "mod":
        q = sp.Rational(expected)
        return (int(q.p) - int(got) * int(q.q)) % SMALL_PRIME == 0
    if kind == "frac":
        return sp.Rational(expected) == sp.Rational(got.numerator, got.denominator)
    return abs(float(sp.N(expected, 30)) - float(got)) <= 1e-20 * (1 + abs(float(sp.N(expected, 30))))


@pytest.mark.parametrize("make, K, kinds", [
    (lambda: fd.examples.paper_example().extended, 3, ("mod", "frac", "float")),
    (lambda: fd.examples.curved_chain(5).system, 4, ("mod",)),
    (lambda: monod_chemostat()[0], 1, ("mod", "float")),
    (lambda: _ours_named(), 2, ("mod", "frac")),
    (lambda: _mixed(), 2, ("float",)),
    (lambda: fd.examples.pvtol().system, 2, ("float",)),
])
def test_series_give_the_ad_fields_and_their_jacobians(make, K, kinds):
    system = make()
    x, n = system.x, system.n
    rng = random.Random(3)
    point = [sp.Rational(rng.randint(1, 30), rng.randint(2, 9)) for _ in x]
    values = [sp.Rational(rng.randint(1, 30), rng.randint(2, 9)) for _ in system.params]
    sub = dict(zip(list(x) + list(system.params), point + values))
    for kind in kinds:
        B = Backend(kind)
        S = FlowSeries(list(system.f), [list(system.g[:, k]) for k in range(system.m)], x, system.params, B,
                       [B.number(v) for v in point], [B.number(v) for v in values], K)
        for k in range(system.m):
            Y = system.g[:, k]
            for j in range(K + 1):
                if j:
                    Y = fd.ad(system.f, Y, x)
                v, D = S.field(j, k)
                val, jac = Y.xreplace(sub), Y.jacobian(sp.Matrix(x)).xreplace(sub)
                for c in range(n):
                    assert _agrees(kind, val[c], v[c]), (kind, j, k, c)
                    assert all(_agrees(kind, jac[c, q], D[c, q]) for q in range(n)), (kind, j, k, c)


def test_degree_bounds_bound_the_ad_fields():
    s = fd.examples.curved_chain(4).system
    dF, dG, dq = degree_bounds(s.f, s.g, s.x)
    Y = s.g
    for j in range(4):
        assert max(sp.Poly(e, *s.x).total_degree() for e in Y if e != 0) <= dG + j * max(dF + dq - 1, 0)
        Y = fd.ad(s.f, Y, s.x)


# --- the two methods agree -------------------------------------------------------------------------

def _signature(v):
    ranks = [st.dim for st in v.steps]
    w = v.witness
    if isinstance(w, tuple) or w is None:
        return bool(v), ranks, w if w is None else w[:2]
    return bool(v), ranks, (w.step, tuple(w.pair))


def _assert_agree(system, **kw):
    p, s = fd.static_fl_test(system, **kw), fd.static_fl_test(system, method="symbolic", **kw)
    assert _signature(p) == _signature(s), (system.name, p.reason, s.reason)
    return p


SLOW_SYMBOLIC = {"PVTOL", "two-link arm"}


@pytest.mark.parametrize("name", sorted(fd.examples.GALLERY))
def test_both_methods_agree_on_the_gallery(name):
    ex = fd.examples.GALLERY[name]()
    for system in {ex.system, ex.extended}:
        params = ex.params if name in SLOW_SYMBOLIC else None
        _assert_agree(system, params=params)


@pytest.mark.parametrize("n, seed, m", [(3, 0, 1), (3, 1, 2), (4, 2, 1), (4, 3, 2), (5, 4, 1)])
def test_both_methods_agree_on_random_polynomial_systems(n, seed, m):
    _assert_agree(random_polynomial(n, seed, m))


def test_both_methods_agree_on_user_models():
    assert _assert_agree(dense_polynomial(4)[0])
    assert _assert_agree(monod_chemostat()[0])
    _assert_agree(_ours_named())
    _assert_agree(_mixed())


@settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(conjugated_brunovsky(max_n=4))
def test_both_methods_agree_on_conjugated_brunovsky_systems(c):
    assert _assert_agree(c.system)


def test_agreement_near_an_operating_point_and_on_a_rank_drop():
    ext = fd.examples.paper_example().extended
    assert _assert_agree(ext, at=[0.1, 0.2, 0.3, 0.1, 0.2])
    v = _assert_agree(ext, at=[0, 0, -1, 0, 0])
    assert not v and v.witness.kind == "rank drop"


def test_the_acrobot_with_numeric_parameters_agrees():
    s = acrobot()
    values = dict(zip(s.params, [1, 1, 1, sp.Rational(1, 2), sp.Rational(1, 2), sp.Rational(1, 12),
                                 sp.Rational(1, 12), sp.Rational(981, 100)]))
    v = _assert_agree(s, params=values)
    assert not v


# --- what the verdicts say -------------------------------------------------------------------------

def test_a_rational_failure_carries_an_exact_certificate():
    plant = fd.examples.paper_example().system
    v = fd.static_fl_test(plant)
    cert = v.witness.certificate
    assert cert is not None and all(c.is_Rational for c in cert.values())
    assert "exact certificate" in v.reason
    g1, g2 = plant.g_column(0), plant.g_column(1)
    M = sp.Matrix.hstack(g1, g2, fd.lie_bracket(g1, g2, plant.x)).xreplace(cert)
    assert M.rank() == 3          # the bracket leaves G_0 at the certificate's point, exactly
    assert v.witness.bracket == sp.ImmutableMatrix(fd.lie_bracket(v.witness.a, v.witness.b, plant.x))


def test_reasons_state_the_bound_or_its_absence():
    v = fd.static_fl_test(fd.examples.paper_example().extended)
    assert "Schwartz–Zippel" in v.reason and "at most" in v.reason
    w = fd.static_fl_test(fd.examples.pvtol().extended)
    assert "no probability bound" in w.reason


def test_single_input_failures_do_not_offer_a_compensator():
    s = acrobot()
    v = fd.static_fl_test(s)
    assert not v and "Charlet" in v.reason and "may still" not in v.reason
    cart = fd.examples.cart_pole()
    w = fd.static_fl_test(cart.system, params=cart.params)
    assert not w and "no dynamic compensator can help" in w.reason
    multi = fd.static_fl_test(fd.examples.paper_example().system)
    assert "dynamic compensator" in multi.reason and "may still linearize" in multi.reason


def test_single_input_relative_degree_error_has_no_compensator_hint():
    s = fd.examples.curved_chain(3).system
    with pytest.raises(E.RelativeDegreeError) as exc:
        fd.linearize_by_outputs(s, [s.x[2]])
    assert "cannot help a single-input system" in str(exc.value)
    ex = fd.examples.paper_example()
    with pytest.raises(E.RelativeDegreeError, match="a dynamic compensator"):
        fd.linearize_by_outputs(ex.system, list(ex.outputs))


def test_unsupported_functions_are_decided_symbolically():
    s = fd.ControlAffineSystem([x1, x2], [x2, sp.atan(x1)], [[0], [1]], [u], name="atan")
    v = fd.static_fl_test(s)
    assert v and "decided symbolically" in v.reason and "atan" in v.reason


def test_pointwise_steps_build_their_fields_when_read():
    ext = fd.examples.paper_example().extended
    p, s = fd.static_fl_test(ext), fd.static_fl_test(ext, method="symbolic")
    for a, b in zip(p.steps, s.steps):
        assert a.dim == b.dim and list(a.fields) == list(b.fields)


def test_unknown_method():
    with pytest.raises(E.InvalidInputError, match="method"):
        fd.static_fl_test(fd.examples.paper_example().system, method="fast")


# --- progress and time limits ----------------------------------------------------------------------

class Stop(Exception):
    pass


@pytest.mark.parametrize("method", ["pointwise", "symbolic"])
def test_a_raising_callback_stops_the_static_test(method):
    seen = []

    def cb(done, total, message):
        seen.append(message)
        if done == 2:
            raise Stop(message)

    with pytest.raises(Stop, match="G_1"):
        fd.static_fl_test(fd.examples.curved_chain(5).system, method=method, progress=cb)
    assert seen[-2:] == ["G_0", "G_1"] and len(seen) <= 3


def test_a_tiny_timeout_names_the_step():
    """The limit is passed deterministically: the first report sleeps past it, so the next
    check (at a report or by the interval timer) raises, naming the step reached."""
    import time

    def slow(done, total, msg):
        time.sleep(0.2)

    with pytest.raises(E.TimeLimitError, match=r"static_fl_test\(curved chain \(n = 12\)\): time limit") as exc:
        fd.static_fl_test(fd.examples.curved_chain(12).system, timeout=0.1, progress=slow)
    assert exc.value.step.startswith(("G_", "the program of f and g")) and exc.value.step in str(exc.value)


def test_linearize_by_outputs_reports_and_stops():
    s, y = dense_polynomial(3, seed=5)
    seen = []
    lin = fd.linearize_by_outputs(s, [y], progress=lambda d, t, msg: seen.append(msg))
    assert lin.relative_degrees == (3,)
    assert seen[0].startswith("relative degree of") and "the decoupling matrix" in seen
    assert any("L_g L_f^2" in msg for msg in seen)
    s2, y2 = dense_polynomial(4, seed=6)

    def stop(done, total, msg):
        raise Stop(msg)

    with pytest.raises(Stop, match="relative degree"):
        fd.linearize_by_outputs(s2, [y2], progress=stop)
    with pytest.raises(E.TimeLimitError) as exc:
        fd.linearize_by_outputs(dense_polynomial(5, seed=7)[0], [sp.Symbol("x1", real=True)], timeout=1e-3)
    assert exc.value.owner.startswith("linearize_by_outputs")


def test_keyboard_interrupt_is_not_swallowed():
    def interrupt(done, total, msg):
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        fd.static_fl_test(fd.examples.curved_chain(4).system, progress=interrupt)


def test_fractions_in_the_rational_backend_are_exact():
    B = Backend("frac")
    assert B.number(sp.Rational(3, 7)) == Fraction(3, 7) and B.inv(Fraction(3, 7)) == Fraction(7, 3)


# --- the singular set's test of a point, with the parameters left symbolic -------------------------

def test_a_point_on_the_singular_set_for_every_parameter_value():
    a = sp.Symbol("a", positive=True)
    s = fd.ControlAffineSystem([x1, x2], [x2, a * x1], [[0], [x1]], [u], params=[a], name="bilinear")
    with pytest.raises(E.SingularPointError, match="for every parameter value"):
        fd.linearize_by_outputs(s, [x1], at=[0, 1])
    fd.linearize_by_outputs(s, [x1], at=[1, 0])
    t = fd.ControlAffineSystem([x1, x2], [x2, a * x1], [[0], [x1 - a]], [u], params=[a], name="shifted")
    fd.linearize_by_outputs(t, [x1], at=[0, 1])   # x1 − a vanishes there only for a = 0
