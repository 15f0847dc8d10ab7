"""The lifted schemes beyond the θ-family (two-step methods on the augmented state, the exact
discretization of the linear system), systems that are not affine in the input and their input
extension, and accuracy per cost: on the paper's example, a gallery system with an angle (the
unicycle), one with parameters (the flexible joint) and the non-affine hovering rotor."""


import numpy as np
import pytest
import sympy as sp

import fldisc as fd
from fldisc import errors as E
from fldisc.examples.nonaffine import hovering_rotor
from fldisc.simulation import exact_step, observed_order

h = sp.Symbol("h", positive=True)
PAPER = fd.examples.paper_example()
UNICYCLE = fd.examples.unicycle()
JOINT = fd.examples.flexible_joint()
ROTOR = hovering_rotor()
SYSTEMS = {"paper": PAPER, "unicycle": UNICYCLE, "flexible joint": JOINT, "rotor": ROTOR}


def params(ex):
    return dict(ex.params) or None


def two_step(ex, method, step=0.01):
    return fd.schemes.lifted_two_step(ex.extended, ex.linearization, method, step)


def exact(ex, step=0.01):
    return fd.schemes.lifted_exact(ex.extended, ex.linearization, step)


# --- two-step methods --------------------------------------------------------------------------

@pytest.mark.parametrize("name", SYSTEMS)
@pytest.mark.parametrize("method", ["AB2", "BDF2"])
def test_two_step_certificate(name, method):
    ex = SYSTEMS[name]
    s = two_step(ex, method)
    assert s.n == 2 * ex.extended.n and s.m == ex.extended.m
    cert = s.verify(at=ex.x0, params=params(ex))
    assert cert, cert.reason
    assert (s.chart_form is not None) == (method == "AB2")


@pytest.mark.parametrize("method", ["AB2", "BDF2"])
def test_paper_feedback_is_not_exact_for_two_step(method):
    s = two_step(PAPER, method)
    assert not s.verify(at=PAPER.x0, feedback="paper")
    given = s.verify(at=PAPER.x0, feedback=lambda X, v: s.feedback(X, v))
    assert given


def test_linear_form_is_controllable_with_doubled_indices():
    for method in ("AB2", "BDF2"):
        A, B = two_step(PAPER, method).linear_matrices(0.01)
        ranks = [np.linalg.matrix_rank(np.hstack([np.linalg.matrix_power(A, j) @ B for j in range(k)]))
                 for k in range(1, 8)]
        assert ranks == [2, 4, 6, 8, 9, 10, 10]


@pytest.mark.parametrize("name", ["paper", "unicycle", "flexible joint"])
def test_two_step_local_orders(name):
    ex = SYSTEMS[name]
    hs = 0.02 * 2.0 ** -np.arange(4)
    mu = ex.controller(ex.x0)
    for method in ("AB2", "BDF2"):
        e = two_step(ex, method).local_error(ex.x0, mu, hs, params=params(ex))
        assert abs(observed_order(e, hs) - 3) < 0.15, (method, e)
    # an input that changes from step to step: AB2 keeps order two, BDF2 drops to one
    rate = 10 * np.ones(ex.extended.m)
    e_ab = two_step(ex, "AB2").local_error(ex.x0, mu, hs, params=params(ex), mu_rate=rate)
    e_bdf = two_step(ex, "BDF2").local_error(ex.x0, mu, hs, params=params(ex), mu_rate=rate)
    assert abs(observed_order(e_ab, hs) - 3) < 0.15 and abs(observed_order(e_bdf, hs) - 2) < 0.15


def test_linear_law_makes_the_augmented_loop_linear():
    s = two_step(UNICYCLE, "AB2", 0.05)
    lin = UNICYCLE.linearization
    K = UNICYCLE.controller.K
    X0 = s.start(UNICYCLE.x0, UNICYCLE.controller(UNICYCLE.x0))
    traj = fd.simulate(s, X0, s.linear_law(K), T=1.0)
    Z = np.hstack([np.array([lin.phi_numeric(x) for x in traj.x[:, :4]]),
                   np.array([lin.phi_numeric(x) for x in traj.x[:, 4:]])])
    A, B = s.linear_matrices()
    M = A + B @ np.hstack([np.zeros_like(K), K])
    assert np.max(np.abs(Z[1:] - Z[:-1] @ M.T)) < 1e-10
    assert np.allclose(s.current(traj), traj.x[:, 4:])


def test_two_step_closed_loop_with_parameters():
    s = two_step(JOINT, "AB2", 0.01)
    X0 = s.start(JOINT.x0, JOINT.controller(JOINT.x0), params=JOINT.params)
    traj = fd.simulate(s, X0, s.on_current(JOINT.controller), T=1.0, params=JOINT.params)
    assert traj.ok and traj.x.shape == (101, 8)
    assert np.allclose(traj.x[1:, :4], traj.x[:-1, 4:])   # the memory is the previous state


def test_grizzle_on_the_augmented_rotor():
    s = fd.schemes.lifted_two_step(ROTOR.extended, ROTOR.linearization, "AB2", h)
    v = fd.grizzle_test(s)
    assert v and [st.dim_next for st in v.steps] == [1, 2, 3, 4, 5, 6]


def test_grizzle_refuses_the_implicit_bdf2():
    with pytest.raises(E.InvalidInputError, match="implicit"):
        fd.grizzle_test(fd.schemes.lifted_two_step(ROTOR.extended, ROTOR.linearization, "BDF2", h))


# --- the exact discretization ------------------------------------------------------------------

@pytest.mark.parametrize("name", SYSTEMS)
def test_exact_certificate_and_order(name):
    ex = SYSTEMS[name]
    s = exact(ex)
    assert s.verify(at=ex.x0, params=params(ex))
    hs = 0.02 * 2.0 ** -np.arange(4)
    # a state where the new input v = ψ(ξ, μ) that a held μ amounts to changes along the flow
    # (at the joint's initial state, at rest, dv/dt = 0 and the error is one order smaller)
    x0 = ex.x0 + 0.2 * np.sin(np.arange(1, ex.extended.n + 1))
    e = fd.simulation.local_error(s, x0, ex.controller(x0), hs, params=params(ex))
    assert abs(observed_order(e, hs) - 2) < 0.15          # order one with μ held


def test_exact_is_exact_with_v_held():
    lin = PAPER.linearization
    s = exact(PAPER)
    held = fd.ControlAffineSystem(PAPER.extended.x, PAPER.extended.f + PAPER.extended.g * lin.alpha,
                                  PAPER.extended.g * lin.beta, lin.v, name="v held")
    v = np.array([0.4, -0.3])
    for hv in (0.05, 0.01):
        one = s.step(PAPER.x0, s.feedback(PAPER.x0, v), h=hv)
        assert np.max(np.abs(one - exact_step(held, PAPER.x0, v, hv))) < 1e-11


def test_exact_linear_form_and_grizzle():
    Ad, Bd = fd.schemes.exact_linear_form(*fd.brunovsky([3]), h)
    assert Ad == sp.Matrix([[1, h, h**2 / 2], [0, 1, h], [0, 0, 1]]) and Bd == sp.Matrix([h**3 / 6, h**2 / 2, h])
    A, B = exact(PAPER).linear_matrices(0.1)
    from scipy.linalg import expm
    big = expm(np.block([[np.array(PAPER.linearization.A, float), np.array(PAPER.linearization.B, float)],
                         [np.zeros((2, 7))]]) * 0.1)
    assert np.allclose(A, big[:5, :5]) and np.allclose(B, big[:5, 5:])
    v = fd.grizzle_test(fd.schemes.lifted_exact(ROTOR.extended, ROTOR.linearization, h))
    assert v and [st.dim_next for st in v.steps] == [1, 2, 3]


def test_exact_simulates_fast_and_honestly():
    s = exact(PAPER)
    fast = fd.simulate(s, PAPER.x0, PAPER.controller, T=1.0)
    slow = fd.simulate(s, PAPER.x0, PAPER.controller, T=1.0, method="step")
    assert fast.method == "compiled" and np.allclose(fast.x, slow.x, atol=1e-12)


# --- systems that are not control affine -------------------------------------------------------

def test_nonlinear_system_and_extension():
    x, y, u = sp.symbols("x y u", real=True)
    s = fd.NonlinearSystem([x, y], [y, sp.sin(u) - x], [u], name="s")
    assert not s.is_affine and fd.NonlinearSystem([x], [x + u], [u]).is_affine
    ext = fd.input_extension(s)
    assert ext.x == (x, y, u) and ext.base is s and ext.g == sp.Matrix([0, 0, 1])
    assert fd.static_fl_test(ext)


def test_rotor_example():
    lin = ROTOR.linearization
    assert not ROTOR.system.is_affine and lin.relative_degrees == (3,)
    assert lin.singular_set == (sp.Symbol("Omega", real=True),) and lin.verify()
    traj = fd.simulate(ROTOR.scheme("lifted midpoint"), ROTOR.x0, fd.LinearLaw(ROTOR.controller.K),
                       T=ROTOR.T, params=ROTOR.params)
    assert abs(traj.x[-1, 0]) < 1e-2
    assert fd.schemes.lifted_two_step(ROTOR.extended, lin, "AB2", 0.01).verify(at=ROTOR.x0,
                                                                                     params=ROTOR.params)


# --- accuracy per cost -------------------------------------------------------------------------

def test_work_precision_and_plot():
    S = {"Euler": fd.euler_discretization(UNICYCLE.extended, h), "AB2": two_step(UNICYCLE, "AB2"),
         "midpoint": UNICYCLE.scheme("lifted midpoint", h)}
    wp = fd.simulation.work_precision(S, UNICYCLE.x0, UNICYCLE.controller, [0.1, 0.05, 0.025], 1.0, repeats=1)
    assert observed_order(wp.errors["AB2"], wp.hs) > 1.7 and observed_order(wp.errors["Euler"], wp.hs) < 1.3
    assert all(np.all(t > 0) for t in wp.times.values())
    fig = fd.plots.work_precision_plot([wp, wp])
    assert len(fig.axes) == 2


# --- bad input ---------------------------------------------------------------------------------

S_AB2 = two_step(PAPER, "AB2")
S_EX = exact(PAPER)
x1, u1 = sp.symbols("x1 u1", real=True)

BAD = [
    ("two_step: not a system", lambda: fd.schemes.lifted_two_step(PAPER.linearization, PAPER.linearization, "AB2", 0.1),
     E.InvalidInputError, "lifted_two_step"),
    ("two_step: not a linearization", lambda: fd.schemes.lifted_two_step(PAPER.extended, PAPER.system, "AB2", 0.1),
     E.InvalidInputError, "Linearization"),
    ("two_step: other system", lambda: fd.schemes.lifted_two_step(UNICYCLE.extended, PAPER.linearization, "AB2", 0.1),
     E.InvalidInputError, "not of"),
    ("two_step: method", lambda: fd.schemes.lifted_two_step(PAPER.extended, PAPER.linearization, "RK4", 0.1),
     E.InvalidInputError, "method must be one of"),
    ("two_step: step", lambda: fd.schemes.lifted_two_step(PAPER.extended, PAPER.linearization, "AB2", -1),
     E.StepSizeError, "lifted_two_step"),
    ("two_step: feedback shape", lambda: S_AB2.feedback(np.zeros(5), [0, 0]), E.DimensionError, "augmented state"),
    ("two_step: feedback nan", lambda: S_AB2.feedback(np.full(10, np.nan), [0, 0]), E.NonFiniteError, "not finite"),
    ("two_step: feedback v", lambda: S_AB2.feedback(np.r_[PAPER.x0, PAPER.x0], [0]), E.DimensionError, "v must be"),
    ("two_step: start shape", lambda: S_AB2.start([0, 0], [0, 0]), E.DimensionError, "start"),
    ("two_step: start nan", lambda: S_AB2.start([np.nan] * 5, [0, 0]), E.NonFiniteError, "start"),
    ("two_step: start singular", lambda: S_AB2.start([0.5, 0.2, -1.0, 0.0, 3.0], [0, 0]), E.SingularPointError, ""),
    ("two_step: certificate radius", lambda: S_AB2.verify(radius=-1), E.InvalidInputError, "radius"),
    ("two_step: certificate at", lambda: S_AB2.verify(at=[0, 0]), E.DimensionError, "certificate at"),
    ("two_step: certificate feedback", lambda: S_AB2.verify(feedback=3), E.InvalidInputError, "feedback must"),
    ("two_step: on_current", lambda: S_AB2.on_current(3), E.InvalidInputError, "callable"),
    ("two_step: linear_law gain", lambda: S_AB2.linear_law([[1, 2]]), E.DimensionError, "gain"),
    ("two_step: local_error shape", lambda: S_AB2.local_error([0, 0], [0, 0], [0.1]), E.DimensionError, "local_error"),
    ("two_step: local_error step", lambda: S_AB2.local_error(PAPER.x0, [0, 0], [0.0]), E.StepSizeError, "local_error"),
    ("two_step: params", lambda: two_step(JOINT, "AB2").verify(at=JOINT.x0), E.ParameterError, ""),
    ("exact: not a system", lambda: fd.schemes.lifted_exact(None, PAPER.linearization, 0.1), E.InvalidInputError,
     "lifted_exact"),
    ("exact: step symbol", lambda: fd.schemes.lifted_exact(PAPER.extended, PAPER.linearization, sp.Symbol("h")),
     E.StepSizeError, "positive"),
    ("exact: feedback shape", lambda: S_EX.feedback([0, 0], [0, 0]), E.DimensionError, "expected"),
    ("exact: feedback nan", lambda: S_EX.feedback([np.nan] * 5, [0, 0]), E.NonFiniteError, "not finite"),
    ("exact: certificate at", lambda: S_EX.verify(at=[1, 2]), E.DimensionError, "certificate at"),
    ("exact: certificate samples", lambda: S_EX.verify(samples=0), E.InvalidInputError, "samples"),
    ("exact_linear_form: not nilpotent", lambda: fd.schemes.exact_linear_form(sp.eye(2), sp.ones(2, 1), h),
     E.InvalidInputError, "nilpotent"),
    ("NonlinearSystem: x None", lambda: fd.NonlinearSystem(None, [0], [u1]), E.NotSympyError, "x (states)"),
    ("NonlinearSystem: no input", lambda: fd.NonlinearSystem([x1], [x1], []), E.DimensionError, "m = 0"),
    ("NonlinearSystem: foreign", lambda: fd.NonlinearSystem([x1], [sp.Symbol("q")], [u1], name="S"),
     E.ForeignSymbolError, "S: F"),
    ("NonlinearSystem: clash", lambda: fd.NonlinearSystem([x1], [x1], [x1]), E.InvalidInputError, "twice"),
    ("NonlinearSystem: name", lambda: fd.NonlinearSystem([x1], [x1], [u1], name=1), E.InvalidInputError, "name"),
    ("input_extension: not one", lambda: fd.input_extension(PAPER.system), E.InvalidInputError, "NonlinearSystem"),
    ("input_extension: nu count", lambda: fd.input_extension(fd.NonlinearSystem([x1], [u1**2], [u1]),
                                                             nu=sp.symbols("a b", real=True)), E.DimensionError, "new inputs"),
    ("input_extension: nu clash", lambda: fd.input_extension(fd.NonlinearSystem([x1], [u1**2], [u1]), nu=[x1]),
     E.InvalidInputError, "clash"),
    ("work_precision: empty", lambda: fd.simulation.work_precision({}, PAPER.x0, PAPER.controller, [0.1], 1.0),
     E.InvalidInputError, "non-empty"),
    ("work_precision: not a scheme", lambda: fd.simulation.work_precision({"a": 1}, PAPER.x0, PAPER.controller, [0.1], 1.0),
     E.InvalidInputError, "not a DiscreteSystem"),
    ("work_precision: two systems", lambda: fd.simulation.work_precision(
        {"a": S_EX, "b": exact(UNICYCLE)}, PAPER.x0, PAPER.controller, [0.1], 1.0), E.InvalidInputError, "same system"),
    ("work_precision: hs", lambda: fd.simulation.work_precision({"a": S_EX}, PAPER.x0, PAPER.controller, [-0.1], 1.0),
     E.InvalidInputError, "hs"),
    ("work_precision: repeats", lambda: fd.simulation.work_precision({"a": S_EX}, PAPER.x0, PAPER.controller, [0.1], 1.0,
                                                                     repeats=0), E.InvalidInputError, "repeats"),
    ("scheme_family: not a linearization", lambda: fd.schemes.scheme_family(PAPER.extended, None, 0.1),
     E.InvalidInputError, "scheme_family"),
    ("work_precision_plot: empty", lambda: fd.plots.work_precision_plot([]), E.InvalidInputError, "at least one"),
]


@pytest.mark.parametrize("call, exc, text", [row[1:] for row in BAD], ids=[row[0] for row in BAD])
def test_bad_input(call, exc, text):
    with pytest.raises(exc) as info:
        call()
    assert text in str(info.value)
