"""The continuous-time static FL test and linearization by outputs (fldisc.linearization).

The paper's Example 1 by hand, bad input, and the core: property-based tests on random systems
that are feedback equivalent to Brunovsky chains by construction (so the answer is known), and
on random systems whose G_0 is not involutive by construction.
"""


import numpy as np
import pytest
import sympy as sp
from hypothesis import given, settings, strategies as st

import fldisc as fd
from strategies import brunovsky_matrices, conjugated_brunovsky, invertible_matrix, polynomial
from fldisc.errors import (ConvergenceError, DimensionError, ForeignSymbolError, NonFiniteError,
                           NotSympyError, RelativeDegreeError, SingularDecouplingError, SingularPointError)

x1, x2, x3, x4, w = XI = sp.symbols("x1 x2 x3 x4 w", real=True)
u1, u2, mu1, mu2 = sp.symbols("u1 u2 mu1 mu2", real=True)
q = sp.Symbol("q", real=True)

# The paper's values (Example 1, unicycle_extended), written out independently of the package.
PHI = sp.Matrix([x1 - x2**2, x2, x3 + x4 * w, x4, (1 + x3) * w])
GAMMA = sp.Matrix([[1, x4], [w, 1 + x3]])
DET = 1 + x3 - w * x4
X0 = np.array([0.5, 0.2, 0.1, 0.2, 0.0])


def zero(expr):
    """Every entry of ``expr`` (a matrix or a scalar) simplifies to zero."""
    entries = sp.Matrix(expr) if isinstance(expr, (sp.MatrixBase, list, tuple)) else [expr]
    return all(sp.simplify(sp.cancel(e)) == 0 for e in entries)


def phi_paper(xi):
    a1, a2, a3, a4, ww = xi
    return np.array([a1 - a2**2, a2, a3 + a4 * ww, a4, (1 + a3) * ww])


@pytest.fixture(scope="module")
def lin(paper):
    return paper.linearization


# --- the static FL test on Example 1 -----------------------------------------------------------

def test_example_1_is_not_static_feedback_linearizable(paper):
    s = paper.system
    v = fd.static_fl_test(s)
    assert not v and v.holds is False
    wit = v.witness
    assert wit.step == 0
    assert wit.a == s.g_column(0) and wit.a == sp.Matrix([0, 0, 1, 0])
    assert zero(wit.b - sp.Matrix([2 * x2 * x4, x4, 0, 1 + x3]))
    assert zero(wit.bracket - sp.Matrix([0, 0, 0, 1]))
    # independently: ∂/∂x4 is not in span{g1, g2} (off x4 = 0), e.g. at x = (0, 1, 0, 1)
    M = s.g.subs({x1: 0, x2: 1, x3: 0, x4: 1})
    assert M.row_join(sp.Matrix([0, 0, 0, 1])).rank() == 3 > M.rank()
    assert "G_0" in v.reason
    assert v.steps[0].i == 0 and v.steps[0].dim == 2


def test_extended_example_1_is_static_feedback_linearizable(paper):
    v = fd.static_fl_test(paper.extended)
    assert v and v.holds is True and v.witness is None
    ranks = [step.dim for step in v.steps]
    assert ranks == [2, 4, 5, 5, 5]       # G_0 = span{e3, e5}; G_1 adds ad_F e3, ad_F e5; …
    assert len(v.steps) == 5


def test_extended_example_1_near_x0_and_on_a_rank_drop(paper):
    assert fd.static_fl_test(paper.extended, at=X0)
    # G_1 = span{e3, e5, ad_F e3, ad_F e5} drops rank where 1 + x3 − w x4 = 0
    v = fd.static_fl_test(paper.extended, at=[0, 0, -1, 0, 0])
    assert not v
    assert v.witness.kind == "rank drop" and v.witness.step == 1


def test_non_involutive_at_the_last_checked_step():
    """n = 3, m = 1: G_0 is a line (involutive), G_1 = span{∂3, (2x3, 1, 0)} is not, G_2 = ℝ³.
    The failure sits at i = n − 2, the last G_i whose involutivity the theorem asks for."""
    a = sp.symbols("a1:4", real=True)
    s = fd.ControlAffineSystem(x=a, f=[a[1] + a[2]**2, a[2], 0], g=[0, 0, 1], u=[u1], name="last")
    v = fd.static_fl_test(s)
    assert not v
    assert v.witness.step == 1
    assert zero(v.witness.bracket - sp.Matrix([2, 0, 0])) or \
        zero(v.witness.bracket + sp.Matrix([2, 0, 0]))
    # by hand: ad_f g = −Df·e3 = −(2x3, 1, 0) and ad_f² g = e1, so G_2 has rank 3
    assert zero(fd.ad(s.f, s.g, a, 1) + sp.Matrix([2 * a[2], 1, 0]))
    assert zero(fd.ad(s.f, s.g, a, 2) - sp.Matrix([1, 0, 0]))
    assert [st_.dim for st_ in v.steps] == [1, 2]


def test_static_fl_test_on_linear_systems():
    X = sp.symbols("a1:4")
    v1 = sp.Symbol("v")
    A = sp.Matrix([[0, 1, 0], [0, 0, 1], [-1, -2, -3]])
    ctrl = fd.ControlAffineSystem(x=X, f=A * sp.Matrix(X), g=[0, 0, 1], u=[v1])
    assert fd.static_fl_test(ctrl)
    # a drift that leaves e1 alone is not controllable from b = e1: (b, Ab, A²b) = (e1, 0, 0)
    A2 = sp.Matrix([[0, 0, 0], [0, 0, 1], [0, -1, 0]])
    unctrl = fd.ControlAffineSystem(x=X, f=A2 * sp.Matrix(X), g=[1, 0, 0], u=[v1])
    res = fd.static_fl_test(unctrl)
    assert not res
    assert res.witness == fd.Witness("static", "rank", step=2, dim=1)
    assert res.steps[-1].dim == 1


def test_static_fl_test_rank_drop_at_a_point():
    a, b = sp.symbols("a b", real=True)
    s = fd.ControlAffineSystem(x=[a, b], f=[b, 0], g=[0, a**2], u=[u1])   # g vanishes at a = 0
    assert fd.static_fl_test(s)
    assert fd.static_fl_test(s, at=[1, 0])
    v = fd.static_fl_test(s, at=[0, 3])
    assert not v and (v.witness.kind, v.witness.step) == ("rank drop", 0)


# --- linearize_by_outputs on the extended Example 1 ------------------------------------------------

def test_phi_and_relative_degrees(paper, lin):
    assert isinstance(lin, fd.Linearization)
    assert lin.system == paper.extended
    assert lin.relative_degrees == (3, 2)
    assert lin.phi.shape == (5, 1)
    assert zero(lin.phi - PHI)
    assert zero(lin.jacobian - PHI.jacobian(XI))
    assert zero(lin.decoupling_matrix - GAMMA)


def test_brunovsky_matrices(lin):
    A = sp.Matrix([[0, 1, 0, 0, 0],
                   [0, 0, 1, 0, 0],
                   [0, 0, 0, 0, 0],
                   [0, 0, 0, 0, 1],
                   [0, 0, 0, 0, 0]])
    B = sp.Matrix([[0, 0], [0, 0], [1, 0], [0, 0], [0, 1]])
    assert lin.A == A and lin.B == B
    assert fd.brunovsky([3, 2]) == (A, B)
    assert fd.brunovsky([1]) == (sp.zeros(1, 1), sp.ones(1, 1))


def test_det_dphi_and_singular_set(lin):
    assert sp.expand(lin.jacobian.det() - DET) == 0
    assert sp.expand(lin.decoupling_matrix.det() - DET) == 0
    assert len(lin.singular_set) == 1
    s = lin.singular_set[0]
    assert sp.expand(s - DET) == 0 or sp.expand(s + DET) == 0


def test_verify_holds(lin):
    v = lin.verify(method="symbolic")
    assert v and v.witness is None
    assert zero(v.steps[0][1])


def test_verify_can_fail(lin):
    """A wrong feedback (the drift term dropped) must not verify."""
    wrong = fd.Linearization(lin.system, lin.outputs, lin.relative_degrees, lin.phi,
                             lin.decoupling_matrix, sp.zeros(2, 1), lin.beta)
    assert not wrong.verify()
    v = wrong.verify(method="symbolic")
    assert not v
    assert not zero(v.witness)
    # the residual is B·(−drift) = (0, 0, −(1+x3) w², 0, 0)
    assert zero(v.witness - sp.Matrix([0, 0, (1 + x3) * w**2, 0, 0]))


def test_feedback_is_the_papers(lin):
    v1, v2 = lin.v
    mu_paper = GAMMA.inv() * (sp.Matrix([v1, v2]) - sp.Matrix([(1 + x3) * w**2, 0]))
    assert zero(lin.feedback - mu_paper)
    assert zero(lin.beta - GAMMA.inv())
    assert zero(lin.alpha + GAMMA.inv() * sp.Matrix([(1 + x3) * w**2, 0]))
    assert lin.feedback.free_symbols <= set(XI) | {v1, v2}


def test_closed_loop_is_linear_by_direct_substitution(lin):
    """Independent of verify(): DΦ_paper (F + G μ_paper) = AΦ_paper + Bv."""
    ext = lin.system
    v1, v2 = lin.v
    mu = GAMMA.inv() * (sp.Matrix([v1, v2]) - sp.Matrix([(1 + x3) * w**2, 0]))
    lhs = PHI.jacobian(XI) * (ext.f + ext.g * mu)
    rhs = sp.Matrix([PHI[1], PHI[2], v1, PHI[4], v2])
    assert zero(lhs - rhs)


def test_phi_numeric(lin):
    rng = np.random.default_rng(1)
    for _ in range(5):
        xi = X0 + rng.uniform(-1, 1, 5)
        np.testing.assert_allclose(lin.phi_numeric(xi), phi_paper(xi), rtol=1e-13, atol=1e-13)


# --- inverse, inverse_expr, controller -----------------------------------------------------------

def test_inverse_round_trips_near_x0(lin):
    rng = np.random.default_rng(0)
    for _ in range(25):
        xi = X0 + rng.uniform(-0.05, 0.05, 5)
        z = phi_paper(xi)
        back = lin.inverse(z, guess=X0)
        np.testing.assert_allclose(back, xi, rtol=0, atol=1e-10)
        np.testing.assert_allclose(phi_paper(back), z, rtol=0, atol=1e-12)


def test_inverse_returns_the_branch_through_the_guess(lin):
    # Φ is 2-to-1: w solves x4 w² − (1 + z3) w + z5 = 0 (x4 = z4); the other preimage of Φ(ξ)
    xi = np.array([0.5, 0.2, 0.1, 0.2, 0.3])
    z = phi_paper(xi)
    w_other = (1 + z[2]) / z[3] - xi[4]                 # the sum of the roots is (1 + z3)/z4
    other = np.array([z[0] + z[1] ** 2, z[1], z[2] - z[3] * w_other, z[3], w_other])
    np.testing.assert_allclose(phi_paper(other), z, atol=1e-12)
    np.testing.assert_allclose(lin.inverse(z, guess=xi + 0.01), xi, atol=1e-10)
    np.testing.assert_allclose(lin.inverse(z, guess=other + 0.01), other, atol=1e-10)


@pytest.mark.parametrize("point", [[0.5, 0.2, -1.0, 0.0, 3.0], [0.5, 0.2, 0.0, 1.0, 1.0],
                                   [0.0, 0.0, 1.0, 2.0, 1.0]])
def test_inverse_raises_on_the_singular_set(lin, point):
    a1, a2, a3, a4, ww = point
    assert 1 + a3 - ww * a4 == 0
    with pytest.raises(SingularPointError, match="singular"):
        lin.inverse(phi_paper(X0), guess=point)
    with pytest.raises(SingularPointError):
        lin.check_regular(point)
    with pytest.raises(NonFiniteError):
        lin.check_regular([np.nan, 0, 0, 0, 0])


def test_inverse_raises_when_newton_cannot_converge(lin):
    # z with (1 + z3)² < 4 z4 z5 has no real preimage: w would solve z4 w² − (1 + z3) w + z5 = 0
    z = np.array([0.0, 0.0, 0.0, 1.0, 1.0])
    with pytest.raises(ConvergenceError, match="Newton"):
        lin.inverse(z, guess=X0)


def test_inverse_counts_newton_steps(lin):
    # Φ is affine in x1 and DΦ·e1 = e1: a shift of x1 alone is undone by exactly one Newton step
    target = X0 + np.array([0.3, 0, 0, 0, 0])
    np.testing.assert_allclose(lin.inverse(phi_paper(target), guess=X0, maxiter=1), target,
                               atol=1e-14)
    with pytest.raises(ConvergenceError):
        lin.inverse(phi_paper(target), guess=X0, maxiter=0)


def test_inverse_iteration_limit(lin):
    z = phi_paper(X0 + 0.1)
    with pytest.raises(ConvergenceError):
        lin.inverse(z, guess=X0, maxiter=1)
    np.testing.assert_allclose(lin.inverse(phi_paper(X0), guess=X0, maxiter=0), X0)
    np.testing.assert_allclose(lin.inverse(z, guess=X0, maxiter=20), X0 + 0.1, atol=1e-10)


def test_inverse_expr_composes_to_the_identity(lin):
    inv = lin.inverse_expr(X0)
    assert inv is not None and inv.shape == (5, 1)
    assert inv.free_symbols <= set(lin.z)
    f_inv = sp.lambdify([list(lin.z)], inv, "numpy")
    rng = np.random.default_rng(2)
    for _ in range(20):
        xi = X0 + rng.uniform(-0.1, 0.1, 5)
        np.testing.assert_allclose(np.asarray(f_inv(phi_paper(xi)), float).ravel(), xi, atol=1e-12)
        z = phi_paper(X0) + rng.uniform(-0.1, 0.1, 5)
        np.testing.assert_allclose(phi_paper(np.asarray(f_inv(z), float).ravel()), z, atol=1e-12)
    # symbolically: Φ(Φ⁻¹(z)) = z
    zsub = dict(zip(XI, inv))
    assert zero(PHI.subs(zsub) - sp.Matrix(lin.z))


def test_inverse_expr_picks_the_other_branch_from_the_other_preimage(lin):
    xi = np.array([0.5, 0.2, 0.1, 0.2, 0.3])
    z = phi_paper(xi)
    w_other = (1 + z[2]) / z[3] - xi[4]
    other = [z[0] + z[1] ** 2, z[1], z[2] - z[3] * w_other, z[3], w_other]
    for point in (xi, other):
        inv = lin.inverse_expr(tuple(point))
        vals = [complex(e.subs(dict(zip(lin.z, z)))) for e in inv]
        np.testing.assert_allclose(np.real(vals), point, atol=1e-9)


def test_controller_at_x0_by_hand(lin):
    K = [[-10, -10, -10, 0, 0], [0, 0, 0, -10, -10]]
    law = lin.controller(K)
    assert isinstance(law, fd.FeedbackLaw)
    # z(x0) = (0.46, 0.2, 0.1, 0.2, 0): v = (−7.6, −2); Γ = [[1, 0.2], [0, 1.1]], drift = (0, 0)
    mu2 = -2 / 1.1
    mu1 = -7.6 - 0.2 * mu2
    np.testing.assert_allclose(law(X0), [mu1, mu2], rtol=1e-13)


def test_controller_off_x0_against_the_papers_formula(lin):
    K = np.array([[-1, 2, -3, 4, -5], [6, -7, 8, -9, 1]], float)
    law = lin.controller(sp.Matrix(K.astype(int)))
    rng = np.random.default_rng(3)
    for _ in range(5):
        xi = X0 + rng.uniform(-0.5, 0.5, 5)
        _, _, a3, a4, ww = xi
        gamma = np.array([[1, a4], [ww, 1 + a3]])
        v = K @ phi_paper(xi)
        expected = np.linalg.solve(gamma, v - np.array([(1 + a3) * ww**2, 0]))
        np.testing.assert_allclose(law(xi), expected, rtol=1e-12, atol=1e-12)
    with pytest.raises(SingularPointError):
        law([0, 0, -1, 0, 0])
    with pytest.raises(DimensionError):
        lin.controller([[1, 2, 3, 4, 5]])


# --- bad input to linearize_by_outputs -----------------------------------------------------------

def test_wrong_number_of_outputs(paper):
    ext = paper.extended
    with pytest.raises(DimensionError, match="Example 1"):
        fd.linearize_by_outputs(ext, [x1 - x2**2])
    with pytest.raises(DimensionError, match="Example 1"):
        fd.linearize_by_outputs(ext, [x1 - x2**2, x4, w])


def test_outputs_with_foreign_symbols(paper):
    with pytest.raises(ForeignSymbolError, match="q"):
        fd.linearize_by_outputs(paper.extended, [x1 - q * x2**2, x4])
    with pytest.raises(ForeignSymbolError):
        fd.linearize_by_outputs(paper.extended, [x1 - x2**2, x4 + mu1])   # an input
    with pytest.raises(ForeignSymbolError):
        fd.linearize_by_outputs(paper.system, [x1 - x2**2, w])            # w is not a plant state


def test_outputs_that_are_not_sympy(paper):
    with pytest.raises(NotSympyError):
        fd.linearize_by_outputs(paper.extended, ["x1 - x2**2", x4])


def test_output_without_relative_degree(paper):
    with pytest.raises(RelativeDegreeError, match="Example 1"):
        fd.linearize_by_outputs(paper.extended, [sp.Integer(1), x4])
    # a first integral of the drift on which g acts trivially: L_g L_f^k y ≡ 0 for all k
    a, b = sp.symbols("a b", real=True)
    s = fd.ControlAffineSystem(x=[a, b], f=[a, 0], g=[0, 1], u=[u1], name="decoupled")
    with pytest.raises(RelativeDegreeError, match="decoupled"):
        fd.relative_degree(s, a)
    with pytest.raises(RelativeDegreeError, match="decoupled"):
        fd.linearize_by_outputs(s, [a**2 + 1])


def test_relative_degree_and_chain(paper):
    r, chain = fd.relative_degree(paper.extended, x1 - x2**2)
    assert r == 3 and len(chain) == 4
    assert zero(sp.Matrix(chain[:3]) - PHI[:3, 0])
    assert zero(chain[3] - (1 + x3) * w**2)                 # L_F³ y1
    r, chain = fd.relative_degree(paper.extended, x4)
    assert r == 2 and zero(chain[2])                        # L_F² y2 = 0


def test_relative_degrees_not_adding_up(paper):
    with pytest.raises(RelativeDegreeError, match="add up"):
        fd.linearize_by_outputs(paper.extended, [x2, x4])       # (2, 2): 4 ≠ 5
    with pytest.raises(RelativeDegreeError):
        fd.linearize_by_outputs(paper.extended, [x1 - x2**2, w])  # (3, 1): 4 ≠ 5


def test_singular_decoupling_matrix():
    # ẋ1 = x3, ẋ2 = x3 + x1, ẋ3 = u1, ẋ4 = u2 (linear and controllable). The outputs (x1, x2)
    # both have relative degree 2 (2 + 2 = n) and the same Γ row (1, 0).
    a = sp.symbols("a1:5", real=True)
    s = fd.ControlAffineSystem(x=a, f=[a[2], a[2] + a[0], 0, 0], g=[[0, 0], [0, 0], [1, 0], [0, 1]],
                               u=[u1, u2], name="twin chains")
    assert fd.static_fl_test(s)
    assert fd.relative_degree(s, a[0])[0] == fd.relative_degree(s, a[1])[0] == 2
    with pytest.raises(SingularDecouplingError, match="twin chains"):
        fd.linearize_by_outputs(s, [a[0], a[1]])
    # the outputs (x2 − x1, x4) linearize it: degrees (3, 1), Γ = I
    lin = fd.linearize_by_outputs(s, [a[1] - a[0], a[3]])
    assert lin.relative_degrees == (3, 1)
    assert lin.decoupling_matrix == sp.eye(2)
    assert lin.verify()


def test_decoupling_matrix_singular_on_a_thin_set():
    # ẋ1 = x3, ẋ2 = x3 + x4², ẋ3 = u1, ẋ4 = u2, y = (x1, x2): Γ = [[1, 0], [1, 2x4]]
    a = sp.symbols("a1:5", real=True)
    s = fd.ControlAffineSystem(x=a, f=[a[2], a[2] + a[3]**2, 0, 0],
                               g=[[0, 0], [0, 0], [1, 0], [0, 1]], u=[u1, u2], name="thin")
    lin = fd.linearize_by_outputs(s, [a[0], a[1]])
    assert lin.relative_degrees == (2, 2)
    assert zero(lin.decoupling_matrix - sp.Matrix([[1, 0], [1, 2 * a[3]]]))
    assert lin.singular_set == (a[3],)
    assert lin.verify()
    with pytest.raises(SingularPointError, match="thin"):
        fd.linearize_by_outputs(s, [a[0], a[1]], at=[1.0, 2.0, 3.0, 0.0])
    fd.linearize_by_outputs(s, [a[0], a[1]], at=[1.0, 2.0, 3.0, 0.5])


def test_at_a_point_on_the_singular_set(paper):
    with pytest.raises(SingularPointError, match="singular"):
        fd.linearize_by_outputs(paper.extended, [x1 - x2**2, x4], at=[0.0, 0.0, -1.0, 0.0, 0.0])
    with pytest.raises(SingularPointError):
        fd.linearize_by_outputs(paper.extended, [x1 - x2**2, x4], at=[1.0, 2.0, 1.0, 2.0, 1.0])
    ok = fd.linearize_by_outputs(paper.extended, [x1 - x2**2, x4], at=X0)
    assert ok.relative_degrees == (3, 2)


# --- property-based: random systems feedback equivalent to Brunovsky chains -----------------------

# The example counts follow the loaded hypothesis profile (tests/conftest.py): the static test
# (brackets up to ad^{n−1}) is the expensive one; linearizing by outputs is cheap, so it gets more.
_SLOW = settings(max_examples=settings.default.max_examples)
_FAST = settings(max_examples=2 * settings.default.max_examples)


def _check_static_test(c):
    v = fd.static_fl_test(c.system)
    assert v, (c.system.f, c.system.g, v.reason)
    assert v.steps[-1].dim == c.system.n
    # the ranks of G_i are those of the Brunovsky form: Σ_j min(i + 1, r_j)
    assert [s.dim for s in v.steps] == [sum(min(i + 1, r) for r in c.chains)
                                            for i in range(c.system.n)]


@_SLOW
@given(st.one_of(conjugated_brunovsky(inputs=(1,)), conjugated_brunovsky(max_n=3, inputs=(2,))))
def test_random_linearizable_systems_pass_the_static_test(c):
    _check_static_test(c)


# Two inputs on ℝ⁴ (chains (1, 3), (2, 2), (3, 1)) is where the brackets ad_f^j g_k grow the most;
# a static test there takes seconds, so fewer examples.
@settings(max_examples=max(2, settings.default.max_examples // 4))
@given(conjugated_brunovsky(min_n=4, inputs=(2,)))
def test_random_two_input_systems_on_r4_pass_the_static_test(c):
    _check_static_test(c)


@_FAST
@given(conjugated_brunovsky())
def test_random_linearizable_systems_are_linearized_by_their_outputs(c):
    ys = [c.T[s] for s in c.starts]
    lin = fd.linearize_by_outputs(c.system, ys)
    assert lin.relative_degrees == c.chains
    A, B = brunovsky_matrices(c.chains)
    assert lin.A == A and lin.B == B
    # Φ recovers T, Γ = b, and the feedback inverts v = a(x) + b u
    assert zero(lin.phi - c.T)
    assert zero(lin.decoupling_matrix - c.b)
    assert zero(lin.feedback - c.b.inv() * (sp.Matrix(lin.v) - c.a))
    assert lin.singular_set == ()            # det DΦ = Π a_i and det Γ = det b are constants
    assert lin.verify()


@_FAST
@given(conjugated_brunovsky(max_n=3), st.lists(st.floats(-1, 1), min_size=3, max_size=3))
def test_random_linearizations_invert_numerically(c, pt):
    lin = fd.linearize_by_outputs(c.system, [c.T[s] for s in c.starts])
    x0 = np.array(pt[:c.system.n])
    z = lin.phi_numeric(x0)
    zt = np.array([float(e.subs(dict(zip(c.x, x0)))) for e in c.T])
    np.testing.assert_allclose(z, zt, rtol=1e-12, atol=1e-12)
    # T is triangular with constant diagonal: Newton from a nearby guess converges to x0
    back = lin.inverse(z, guess=x0 + 1e-3)
    np.testing.assert_allclose(back, x0, atol=1e-9)


# --- property-based: random systems whose G_0 is not involutive -----------------------------------

@st.composite
def contact_systems(draw):
    """n = 3, m = 2: g1 = ∂1, g2 = ∂2 + ξ1 ∂3 ([g1, g2] = ∂3 ∉ G_0), a random drift, seen in
    coordinates x = Pξ for a random invertible integer matrix P."""
    xi = sp.symbols("xi1:4", real=True)
    x = sp.symbols("x1:4", real=True)
    P = invertible_matrix(draw, 3)
    f = sp.Matrix([polynomial(draw, xi, terms=3) for _ in range(3)])
    g = sp.Matrix([[1, 0], [0, 1], [0, xi[0]]])
    back = dict(zip(xi, P.inv() * sp.Matrix(x)))
    F = (P * f).subs(back).applyfunc(sp.expand)
    G = (P * g).subs(back).applyfunc(sp.expand)
    s = fd.ControlAffineSystem(x=x, f=F, g=G, u=sp.symbols("u1:3"), name="contact")
    return s, P


@_FAST
@given(contact_systems())
def test_random_non_involutive_g0_fails_with_witness(sp_):
    s, P = sp_
    v = fd.static_fl_test(s)
    assert not v
    wit = v.witness
    assert wit.step == 0
    assert {wit.a, wit.b} == {s.g_column(0), s.g_column(1)}
    # brackets are natural under diffeomorphisms: [P_* g1, P_* g2] = P_*[g1, g2] = ±P e3
    assert zero(wit.bracket - P[:, 2]) or zero(wit.bracket + P[:, 2])
    # and it is outside G_0 everywhere: det[g1, g2, P e3] = det P ≠ 0 in x-coordinates
    assert sp.simplify(sp.Matrix.hstack(s.g, P[:, 2]).det()) != 0
    assert len(v.steps) == 1 and v.steps[0].dim == 2


def test_inverse_expr_at_a_removable_singularity_of_the_closed_form(paper):
    """At x4 = 0 the closed-form w-component is 0/0, but the point is regular: the branch is
    still the one through it (checked at nearby points)."""
    at = [0.5, 0.2, 0.1, 0.0, 0.3]
    lin = paper.linearization
    inv = lin.inverse_expr(at)
    near = [0.5, 0.2, 0.1, 0.01, 0.3]
    z = dict(zip(lin.z, lin.phi.subs(dict(zip(paper.extended.x, near)))))
    assert all(abs(float(c.subs(z)) - p) < 1e-9 for c, p in zip(inv, near))


def test_check_regular_refuses_a_state_outside_the_declared_domain():
    """A state declared positive, given a negative value, is refused by check_regular and by the
    certificate at that point, naming the condition and the value."""
    x1 = sp.Symbol("x1", positive=True)
    x2, u = sp.symbols("x2 u", real=True)
    pole = fd.ControlAffineSystem([x1, x2], [x2, 1 / x1], [[0], [1]], [u], name="pole")
    lin = fd.linearize_by_outputs(pole, [x1])
    lin.check_regular([0.6, 0.0])
    with pytest.raises(fd.errors.DomainError, match=r"x1 > 0 fails .*x1 = -0\.6"):
        lin.check_regular([-0.6, 0.0])
    scheme = fd.fl_discretization(lin, fd.forward_euler_map(), 0.1)
    with pytest.raises(fd.errors.DomainError, match="x1 > 0 fails"):
        scheme.verify(at=[-0.6, 0.0])
