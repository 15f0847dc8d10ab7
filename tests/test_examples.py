"""fldisc.examples.paper_example(): the paper's Example 1 with its simulation data."""

import numpy as np
import sympy as sp

import fldisc as fd

x1, x2, x3, x4, w = sp.symbols("x1 x2 x3 x4 w", real=True)
u1, u2, mu1, mu2 = sp.symbols("u1 u2 mu1 mu2", real=True)


def zero(mat):
    return all(sp.simplify(sp.cancel(e)) == 0 for e in sp.Matrix(mat))


def test_paper_example_is_cached():
    assert fd.examples.paper_example() is fd.examples.paper_example()


def test_plant(paper):
    """Paper, eq. (unicycle)."""
    s = paper.system
    assert isinstance(s, fd.ControlAffineSystem)
    assert s.x == (x1, x2, x3, x4) and s.u == (u1, u2)
    assert zero(s.f - sp.Matrix([x2 + 2 * x2 * x3, x3, 0, 0]))
    assert zero(s.g - sp.Matrix([[0, 2 * x2 * x4], [0, x4], [1, 0], [0, 1 + x3]]))


def test_compensator(paper):
    """u1 = μ1, u2 = w, dw/dt = μ2."""
    c = paper.compensator
    assert isinstance(c, fd.DynamicCompensator)
    assert c.w == (w,) and c.mu == (mu1, mu2)
    u = c.alpha + c.beta * sp.Matrix(c.mu)
    wdot = c.gamma + c.delta * sp.Matrix(c.mu)
    assert zero(u - sp.Matrix([mu1, w]))
    assert zero(wdot - sp.Matrix([mu2]))


def test_extended_system(paper):
    """Paper, eq. (unicycle_extended)."""
    e = paper.extended
    assert e.x == (x1, x2, x3, x4, w) and e.u == (mu1, mu2)
    assert zero(e.f - sp.Matrix([x2 + 2 * x2 * (x3 + x4 * w), x3 + x4 * w, 0, (1 + x3) * w, 0]))
    assert e.g == sp.Matrix([[0, 0], [0, 0], [1, 0], [0, 0], [0, 1]])
    # it is the composition of the plant and the compensator: substitute u = (μ1, w), append ẇ
    rhs = paper.system.rhs.subs({u1: mu1, u2: w}).col_join(sp.Matrix([mu2]))
    assert zero(e.rhs - rhs)


def test_outputs(paper):
    y1, y2 = paper.outputs
    assert sp.expand(y1 - (x1 - x2**2)) == 0
    assert sp.expand(y2 - x4) == 0
    assert len(paper.outputs) == 2


def test_linearization(paper):
    lin = paper.linearization
    assert isinstance(lin, fd.Linearization)
    assert lin.system is paper.extended
    assert lin.relative_degrees == (3, 2)
    assert zero(lin.phi - sp.Matrix([x1 - x2**2, x2, x3 + x4 * w, x4, (1 + x3) * w]))
    assert [sp.expand(a - b) for a, b in zip(lin.outputs, paper.outputs)] == [0, 0]
    assert lin.verify()


def test_simulation_data(paper):
    """Paper, Section "Simulation Results": ξ(0) = ((0.5, 0.2, 0.1, 0.2), 0), h = 10⁻², 10 s."""
    assert isinstance(paper.x0, np.ndarray)
    np.testing.assert_array_equal(paper.x0, [0.5, 0.2, 0.1, 0.2, 0.0])
    assert paper.h == 0.01
    assert paper.T == 10.0
    # ξ(0) is a regular point: 1 + x3 − w x4 = 1.1 there
    paper.linearization.check_regular(paper.x0)


def test_controller(paper):
    """v = (−10(z1 + z2 + z3), −10(z4 + z5)), z = Φ(ξ), μ = Γ⁻¹(v − ((1 + x3)w², 0))."""
    law = paper.controller
    assert isinstance(law, fd.FeedbackLaw)
    assert law.K_expr == sp.Matrix([[-10, -10, -10, 0, 0], [0, 0, 0, -10, -10]])
    assert law.K.tolist() == [[-10.0, -10.0, -10.0, 0.0, 0.0], [0.0, 0.0, 0.0, -10.0, -10.0]]
    assert not law.K.flags.writeable
    rng = np.random.default_rng(7)
    for xi in [paper.x0] + [paper.x0 + rng.uniform(-0.3, 0.3, 5) for _ in range(5)]:
        a1, a2, a3, a4, ww = xi
        z = np.array([a1 - a2**2, a2, a3 + a4 * ww, a4, (1 + a3) * ww])
        v = np.array([-10 * (z[0] + z[1] + z[2]), -10 * (z[3] + z[4])])
        gamma = np.array([[1, a4], [ww, 1 + a3]])
        mu = np.linalg.solve(gamma, v - np.array([(1 + a3) * ww**2, 0]))
        np.testing.assert_allclose(law(xi), mu, rtol=1e-12, atol=1e-12)
    # at ξ(0): z = (0.46, 0.2, 0.1, 0.2, 0), v = (−7.6, −2), μ2 = −2/1.1, μ1 = −7.6 − 0.2 μ2
    np.testing.assert_allclose(law(paper.x0), [-7.6 + 0.4 / 1.1, -2 / 1.1], rtol=1e-13)


def test_closed_loop_is_stable_in_z(paper):
    """With the law, dz/dt = (A + BK) z; A + BK has its eigenvalues in the open left half-plane."""
    lin, law = paper.linearization, paper.controller
    Acl = np.array((lin.A + lin.B * law.K_expr).tolist(), dtype=float)
    assert np.all(np.linalg.eigvals(Acl).real < 0)
