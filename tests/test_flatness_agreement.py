"""Agreement of the forward-flatness test with itself and with Grizzle's test.

- the two implementations (the distribution sequence at random points, the dual codistribution
  sequence symbolically) give the same records on every explicit scheme;
- ``verdict.static`` is Grizzle's verdict, with the same dimensions where it holds
  (dim Δ_k = dim D_k);
- the paper's appendix: for the Euler scheme of the extended Example 1, Δ_1 = span{∂x3, ∂w}.

The cheap cases run by default; the slow ones (the symbolic dual path takes 5 s and more, or
Grizzle's own test is slow) only with FLDISC_SLOW=1.
"""

import os
import random

import pytest
import sympy as sp

import fldisc as fd
from fldisc.errors import StandingAssumptionError

slow = pytest.mark.skipif(not os.environ.get("FLDISC_SLOW"),
                          reason="slow symbolic reference (set FLDISC_SLOW=1 to run)")
h = sp.Symbol("h", positive=True)


def scheme(name, kind):
    ex = fd.examples.GALLERY[name]()
    step = sp.Symbol("dt", positive=True) if name == "lander" else h
    if kind == "euler plant":
        return fd.euler_discretization(ex.system, step)
    return ex.scheme(kind, step)


# (system, scheme, forward-flat, static)
FAST = [("paper Example 1", "euler", False, False),
        ("paper Example 1", "euler plant", False, False),
        ("unicycle", "euler", True, True), ("unicycle", "euler plant", True, False),
        ("kinematic car", "euler", True, True), ("flexible joint", "euler", True, True),
        ("ball and beam", "euler", False, False), ("two tanks", "euler", True, True),
        ("lander", "euler", True, True), ("two masses", "euler", True, True)]
SLOW = [("kinematic car", "euler plant", True, False), ("PVTOL", "euler", False, False),
        ("PVTOL", "euler plant", False, False), ("cart-pole", "euler", False, False),
        ("exp-sqrt chain", "euler", True, True)]
LIFTED_FAST = ["paper Example 1", "unicycle", "flexible joint"]
LIFTED_SLOW = ["PVTOL", "kinematic car", "two tanks", "two masses", "lander"]


def signature(v):
    return bool(v), bool(v.static), v.steps, v.witness


def check(name, kind, flat, static):
    s = scheme(name, kind)
    fast = fd.forward_flatness_test(s)
    assert (bool(fast), bool(fast.static)) == (flat, static), fast.reason
    dual = fd.forward_flatness_test(s, method="dual")
    assert signature(fast) == signature(dual), (fast.reason, dual.reason)
    check_grizzle(s, fast)


def check_grizzle(s, v):
    g = fd.grizzle_test(s)
    assert bool(v.static) == bool(g), (v.static.reason, g.reason)
    if g:
        assert [st.dim for st in v.steps] == [st.dim_next for st in g.steps]


@pytest.mark.parametrize("name, kind, flat, static", FAST, ids=[f"{a}-{b}" for a, b, *_ in FAST])
def test_both_paths_and_grizzle_agree(name, kind, flat, static):
    check(name, kind, flat, static)


@slow
@pytest.mark.parametrize("name, kind, flat, static", SLOW, ids=[f"{a}-{b}" for a, b, *_ in SLOW])
def test_both_paths_and_grizzle_agree_slow(name, kind, flat, static):
    check(name, kind, flat, static)


@pytest.mark.parametrize("name", LIFTED_FAST)
def test_lifted_schemes_are_static_like_grizzle_says(name):
    s = scheme(name, "lifted forward")
    v = fd.forward_flatness_test(s)
    assert v and v.static, v.reason
    check_grizzle(s, v)


@slow
@pytest.mark.parametrize("name", LIFTED_SLOW)
def test_lifted_schemes_are_static_like_grizzle_says_slow(name):
    test_lifted_schemes_are_static_like_grizzle_says(name)


def test_paper_appendix_delta_1():
    """The appendix finds, for the Euler scheme of the extended Example 1, Δ₁ = span{∂μ1, ∂μ2,
    ∂x3, ∂w} on X × U: its X part, our Δ_1, is span{∂x3, ∂w}, i.e. P_1 = span{dx1, dx2, dx4};
    the pointwise verdict builds the same objects symbolically on access."""
    ex = fd.examples.paper_example()
    v = fd.forward_flatness_test(fd.euler_discretization(ex.extended, h))
    assert v.steps[0].dim == 2 and v.steps[0].projectable
    P1 = sp.Matrix([[1, 0, 0, 0, 0], [0, 1, 0, 0, 0], [0, 0, 0, 1, 0]])
    assert v.codistributions[0] == P1
    assert v.distributions[0] == sp.Matrix([[0, 0], [0, 0], [1, 0], [0, 0], [0, 1]])
    assert [P.rows for P in v.codistributions] == [5 - s.dim for s in v.steps]


def random_map(seed):
    """A random quadratic map x⁺ = F(x, u) (n = 2 or 3), or None when it breaks a standing
    assumption."""
    rng = random.Random(seed)
    x, u = sp.symbols("x1:4", real=True), sp.symbols("u1:3", real=True)
    n = rng.choice([2, 3])
    m = rng.choice([1, 2]) if n == 3 else 1
    xs, us = x[:n], u[:m]
    monomials = [sp.S.One, *xs, *us] + [a * b for a in xs + us for b in xs + us]
    F = [xs[i] * rng.choice([0, 1]) + sum(rng.choice([-2, -1, 1, 2]) * t
                                          for t in rng.sample(monomials, 3)) for i in range(n)]
    try:
        return fd.discrete_system(xs, us, F, name=f"random map {seed}")
    except StandingAssumptionError:
        return None


@pytest.mark.parametrize("seed", [0, 2, 4, 5, 9, 24, 27])
def test_both_paths_agree_on_random_quadratic_maps(seed):
    d = random_map(seed)
    assert d is not None
    fast, ref = fd.forward_flatness_test(d), fd.forward_flatness_test(d, method="dual")
    assert signature(fast) == signature(ref), (fast.reason, ref.reason)


@pytest.mark.parametrize("seed", [2, 4, 6, 7, 8, 18, 23, 24])
def test_single_input_random_maps_flat_iff_static(seed):
    d = random_map(seed)
    assert d is not None and d.m == 1
    v = fd.forward_flatness_test(d)
    assert bool(v) == bool(v.static), v.reason
