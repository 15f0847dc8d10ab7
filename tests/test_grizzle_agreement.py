"""The pointwise path against the symbolic reference: the same verdict, the same dimensions at
every step and the same failing pair, on the gallery and on random systems; and the pointwise
path on nonlinear systems that are linear in hidden coordinates.

The cheap cases run by default. The slow ones (the symbolic path takes from 10 s to several
minutes on them) run when the environment variable FLDISC_SLOW is set; benchmarks/bench_grizzle.py
``--methods pointwise,symbolic`` prints the same comparison for the whole gallery with timings.
"""

import os
import random

import pytest
import sympy as sp
from hypothesis import given, settings, strategies as st

import fldisc as fd

h = sp.Symbol("h", positive=True)
slow = pytest.mark.skipif(not os.environ.get("FLDISC_SLOW"),
                          reason="slow symbolic reference (set FLDISC_SLOW=1 to run)")


def signature(v):
    """What both paths must agree on."""
    w = v.witness
    wit = None if w is None else (w.kind, w.step, w.pair, w.dim)
    steps = [(s.i, s.dim, s.dim_sum, s.dim_intersection, s.dim_next,
              None if s.involutive is None else bool(s.involutive)) for s in v.steps]
    return bool(v), steps, wit


def _scheme(name, kind):
    if name.startswith("curved chain "):
        ex = fd.examples.curved_chain(int(name.split()[-1]))
    else:
        ex = fd.examples.GALLERY[name]()
    step = sp.Symbol("dt", positive=True) if name == "lander" else h
    return ex.scheme(kind, step)


# (system, scheme, expected verdict); the symbolic path takes a few seconds at most on these
FAST = [("paper Example 1", "euler", False), ("paper Example 1", "lifted forward", True),
        ("PVTOL", "euler", False), ("unicycle", "euler", True),
        ("two tanks", "euler", True), ("lander", "euler", True), ("lander", "lifted forward", True),
        ("exp-sqrt chain", "euler", True), ("ball and beam", "euler", False),
        ("curved chain 3", "euler", True), ("curved chain 3", "lifted forward", True),
        ("two masses", "euler", True)]
# the symbolic path takes 5 s to several minutes on these (measured on a shared 2-core VM: the
# two-link arm's Euler and lifted schemes about 8 min each, the kinematic car's lifted scheme 2 min)
SLOW = [("unicycle", "lifted forward", True), ("flexible joint", "euler", True),
        ("flexible joint", "lifted forward", True), ("kinematic car", "euler", True),
        ("kinematic car", "lifted forward", True), ("PVTOL", "lifted forward", True),
        ("two tanks", "lifted forward", True), ("exp-sqrt chain", "lifted forward", True),
        ("two masses", "lifted forward", True), ("cart-pole", "euler", False),
        ("curved chain 4", "euler", True), ("curved chain 4", "lifted forward", True),
        ("curved chain 5", "euler", True), ("curved chain 5", "lifted forward", True),
        ("two-link arm", "euler", True), ("two-link arm", "lifted forward", True)]


def _agree(name, kind, expected):
    scheme = _scheme(name, kind)
    fast, ref = fd.grizzle_test(scheme), fd.grizzle_test(scheme, method="symbolic")
    assert bool(fast) == expected, fast.reason
    assert signature(fast) == signature(ref), (fast.reason, ref.reason)


@pytest.mark.parametrize("name, kind, expected", FAST, ids=[f"{a}-{b}" for a, b, _ in FAST])
def test_both_paths_agree_on_the_gallery(name, kind, expected):
    _agree(name, kind, expected)


@slow
@pytest.mark.parametrize("name, kind, expected", SLOW, ids=[f"{a}-{b}" for a, b, _ in SLOW])
def test_both_paths_agree_on_the_gallery_slow(name, kind, expected):
    _agree(name, kind, expected)


@pytest.mark.parametrize("name", list(fd.examples.GALLERY))
def test_every_lifted_scheme_holds_and_the_euler_verdicts(name):
    """The lifted forward scheme is linear in the chart Φ: it must pass, with the Kalman ranks of
    the Brunovsky pair. The Euler verdicts: linearizable except for PVTOL, Example 1
    and the systems that are not static feedback linearizable even in continuous time."""
    ex = fd.examples.GALLERY[name]()
    step = sp.Symbol("dt", positive=True) if name == "lander" else h
    euler = fd.grizzle_test(ex.scheme("euler", step))
    assert bool(euler) == (name not in ("PVTOL", "paper Example 1", "cart-pole", "ball and beam")), euler.reason
    if not ex.is_linearizable:
        return
    v = fd.grizzle_test(ex.scheme("lifted forward", step), at=ex.x0)
    assert v, v.reason
    A, B = ex.linearization.A, ex.linearization.B
    kalman = [sp.Matrix.hstack(*[A**j * B for j in range(k)]).rank() for k in range(1, len(v.steps) + 1)]
    assert [s.dim_next for s in v.steps] == kalman


@st.composite
def random_systems(draw, n_max=2):
    """Euler schemes of random polynomial systems (degree ≤ 2, coefficients in {−1, 0, 1})."""
    n = draw(st.integers(2, n_max))
    rng = random.Random(draw(st.integers(0, 10**6)))
    x = sp.symbols(f"x1:{n + 1}", real=True)
    u = sp.Symbol("u", real=True)
    monomials = [sp.S.One] + list(x) + [a * b for i, a in enumerate(x) for b in x[i:]]
    poly = lambda: sum(rng.choice([-1, 0, 0, 1]) * mono for mono in monomials)
    f = [poly() for _ in range(n)]
    g = [[poly() if rng.random() < 0.5 else rng.choice([0, 1])] for _ in range(n)]
    if all(e[0] == 0 for e in g):
        g[-1][0] = sp.S.One
    return fd.euler_discretization(fd.ControlAffineSystem(list(x), f, g, [u], name="random"), h)


@settings(max_examples=8)
@given(random_systems())
def test_both_paths_agree_on_random_polynomial_systems(scheme):
    assert signature(fd.grizzle_test(scheme)) == signature(fd.grizzle_test(scheme, method="symbolic"))


@slow
@settings(max_examples=40)
@given(random_systems(n_max=3))
def test_both_paths_agree_on_random_polynomial_systems_slow(scheme):
    assert signature(fd.grizzle_test(scheme)) == signature(fd.grizzle_test(scheme, method="symbolic"))


@st.composite
def hidden_linear(draw):
    """x⁺ = T(A T⁻¹(x) + B u) with (A, B) random and T(x) = x + (0, p₂(x₁), p₃(x₁, x₂), …)
    lower-triangular (polynomial, or with a sine): linear in the coordinates T⁻¹(x)."""
    n = draw(st.integers(2, 4))
    m = draw(st.integers(1, min(2, n - 1)))
    rng = random.Random(draw(st.integers(0, 10**6)))
    trig = draw(st.booleans())
    x = sp.symbols(f"x1:{n + 1}", real=True)
    u = sp.symbols(f"u1:{m + 1}", real=True)
    A = sp.Matrix(n, n, lambda i, j: rng.choice([-1, 0, 1, 2]))
    B = sp.Matrix(n, m, lambda i, j: rng.choice([-1, 0, 1]))
    if B.rank() < m:
        B = sp.eye(n)[:, :m]
    bumps = [sp.S.Zero] + [rng.choice([1, -1]) * (sp.sin(x[i - 1]) if trig else x[i - 1] ** 2)
                           + rng.choice([0, 1]) * x[0] * x[i - 1] for i in range(1, n)]
    T = sp.Matrix([x[i] + bumps[i] for i in range(n)])
    Tinv, done = [], {}
    for i in range(n):  # forward substitution: T is unipotent lower triangular
        Tinv.append(sp.expand(x[i] - bumps[i].xreplace(done)))
        done[x[i]] = Tinv[-1]
    zeta = sp.Matrix(Tinv)
    F = T.xreplace(dict(zip(x, A * zeta + B * sp.Matrix(u))))
    s = fd.ControlAffineSystem(list(x), [0] * n, B, list(u), name="hidden linear")
    return fd.DiscreteSystem(s, h, F=F, name="x⁺ = T(A T⁻¹x + Bu)"), A, B


@settings(max_examples=15)
@given(hidden_linear())
def test_linear_systems_in_hidden_coordinates(case):
    scheme, A, B = case
    n = A.rows
    v = fd.grizzle_test(scheme)
    kalman = [sp.Matrix.hstack(*[A**j * B for j in range(k)]).rank() for k in range(1, n + 1)]
    if sp.Matrix.hstack(A, B).rank() < n:
        assert not v and "submersion" in v.reason
        return
    assert bool(v) == (kalman[-1] == n), v.reason
    assert [s.dim_next for s in v.steps if s.dim_next] == kalman[:len([s for s in v.steps if s.dim_next])]


@pytest.mark.parametrize("bump", ["sin(x1)", "x1**2 - sin(x1)"])
def test_a_kernel_field_free_of_u_has_a_zero_bracket_with_the_inputs(bump):
    """x⁺ = T(A T⁻¹x + Bu) with T = (x1, x2 + bump(x1)) and a controllable (A, B): its kernel
    field K1 = −(D_xF)⁻¹ D_uF does not depend on u, so [∂/∂u1, K1] = ∂K1/∂u1 = 0, which the
    pointwise path computes as rounding noise of its terms and must count as zero."""
    x1, x2, u1 = sp.symbols("x1 x2 u1", real=True)
    A, B = sp.Matrix([[-1, -1], [-1, 1]]), sp.Matrix([-1, 1])
    b = sp.sympify(bump, locals={"x1": x1})
    T, Tinv = sp.Matrix([x1, x2 + b]), sp.Matrix([x1, x2 - b])
    F = T.xreplace(dict(zip([x1, x2], A * Tinv + B * sp.Matrix([u1]))))
    s = fd.ControlAffineSystem([x1, x2], [0, 0], B, [u1], name="hidden linear")
    scheme = fd.DiscreteSystem(s, h, F=F, name="x⁺ = T(A T⁻¹x + Bu)")
    fast, reference = fd.grizzle_test(scheme), fd.grizzle_test(scheme, method="symbolic")
    assert fast, fast.reason
    assert [s.dim_next for s in fast.steps] == [1, 2]
    assert signature(fast) == signature(reference)

@slow
def test_both_paths_agree_on_the_augmented_ab2_scheme():
    """Chapter 10's claim: on Example 1's lifted AB2 scheme (10 states, a singular 10 × 10 block)
    the symbolic path, though it takes minutes, reaches the pointwise verdict and dimensions."""
    ex = fd.examples.paper_example()
    scheme = fd.schemes.lifted_two_step(ex.extended, ex.linearization, "AB2", h)
    fast = fd.grizzle_test(scheme)
    assert fast and [s.dim_next for s in fast.steps] == [2, 4, 6, 8, 9, 10]
    assert signature(fast) == signature(fd.grizzle_test(scheme, method="symbolic"))
