"""The probability bound of Grizzle's pointwise test: degrees tracked along the chain, the
union bound over zero decisions, exact bracket certificates, and no bound in floating point."""

import random
import re

import pytest
import sympy as sp

import fldisc as fd
from fldisc.grizzle import decide
from fldisc.pointwise.arith import PRIME, ModPrime, schwartz_zippel_bound

h = sp.Symbol("h", positive=True)
BOUND = re.compile(r"wrong with probability at most ([0-9.e+-]+) \(Schwartz–Zippel, degree ≤ (\d+), "
                   r"(\d+) decisions\)")


def test_heights_follow_the_arithmetic():
    A = ModPrime()
    rng = random.Random(1)
    x, y = A.random(rng), A.random(rng)
    assert ((x * y + 1) / x).d == 3       # x·y: 2; + a constant: 2; / x: 3
    assert (x ** 3).d == 3 and (x ** -2).d == 2
    assert (x * 0).d == 0 and not A.is_zero(x) and A.zero_heights == []
    assert A.is_zero(x * 0) and A.zero_heights == []     # a constant zero is no decision
    assert A.is_zero(x - x) and A.zero_heights == [2]    # a zero found at the point is one


def test_union_bound_formula():
    assert schwartz_zippel_bound([]) == (0.0, 0, 0)
    bound, D, N = schwartz_zippel_bound([4, 10, 1])
    assert (D, N) == (10, 3) and bound == pytest.approx(15 / (PRIME - 15), rel=1e-12)
    assert schwartz_zippel_bound([PRIME])[0] == 1.0


def _captured_run(monkeypatch, scheme, **kw):
    """The verdict and the arithmetic the pointwise test used."""
    seen = []
    original = decide.choose_arithmetic

    def capture(pb):
        A = original(pb)
        seen.append(A)
        return A

    monkeypatch.setattr(decide, "choose_arithmetic", capture)
    return fd.grizzle_test(scheme, **kw), seen[0]


@pytest.mark.parametrize("case", ["paper euler", "coupled b = 0", "coupled", "chain"])
def test_rational_verdicts_print_the_bound_their_decisions_give(monkeypatch, paper, case):
    x1, x2, u, b = sp.symbols("x1 x2 u b", real=True)
    coupled = fd.ControlAffineSystem([x1, x2], [b * x2, 0], [[0], [1]], [u], params=[b], name="coupled")
    scheme, kw = {
        "paper euler": (fd.euler_discretization(paper.extended, h), {}),
        "coupled b = 0": (fd.euler_discretization(coupled, h), {"params": {b: 0}}),
        "coupled": (fd.euler_discretization(coupled, h), {}),
        "chain": (fd.examples.curved_chain(4).scheme("euler", h), {}),
    }[case]
    v, A = _captured_run(monkeypatch, scheme, **kw)
    assert isinstance(A, ModPrime)
    match = BOUND.search(v.reason)
    assert match, v.reason
    bound, D, N = schwartz_zippel_bound(A.zero_heights)
    assert float(match.group(1)) == float(f"{bound:.1g}") and 0 < bound < 1
    assert (int(match.group(2)), int(match.group(3))) == (D, N)
    if case == "coupled b = 0":
        assert not v and "stops growing" in v.reason


def test_a_full_dimensional_bracket_failure_is_an_exact_certificate(paper):
    v = fd.grizzle_test(fd.euler_discretization(paper.extended, h))
    step = v.steps[-1]
    assert not v and step.dim_sum == step.dim + paper.extended.m
    assert "exact certificate" in v.reason and BOUND.search(v.reason)


@pytest.mark.parametrize("make", ["unicycle euler", "lifted forward"])
def test_floating_point_verdicts_claim_no_bound(paper, make):
    if make == "unicycle euler":
        scheme = fd.examples.unicycle().scheme("euler", h)
    else:
        scheme = fd.fl_discretization(paper.linearization, fd.forward_euler_map(), h)
    v = fd.grizzle_test(scheme)
    assert "floating point" in v.reason and "no probability bound" in v.reason
    assert "Schwartz–Zippel" not in v.reason
