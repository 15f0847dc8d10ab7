"""fldisc.simulation.digital and .designs: the digital loop in C against the solve_ivp digital
reference, its Python twin, the zero-order-hold map and the schemes' one-step error against it,
the discrete designs in z, the step limit by scan and bisection, basins, bad input."""

import numpy as np
import pytest
import sympy as sp

import fldisc as fd
from fldisc.errors import (DimensionError, DivergenceError, HorizonError, InvalidInputError, LeftDomainError,
                           NonFiniteError, ParameterError, SingularPointError, StepSizeError)
from fldisc.simulation import (Basin, LinearLaw, TrackingLaw, basin, chain_gain, closed_loop_matrix, design_law,
                               digital_loop, discrete_gain, exact_step, global_error, horizon_for,
                               largest_converging_step, lqr_gain, observed_order, outcomes, prediction_error,
                               reference_trajectory, zoh_step)
from fldisc.simulation import digital as digital_module

Q, R = np.eye(5), 0.01 * np.eye(2)


@pytest.fixture(scope="module")
def ex():
    return fd.examples.paper_example()


@pytest.fixture(scope="module")
def schemes(ex):
    return {"forward": ex.scheme("lifted forward"), "midpoint": ex.scheme("lifted midpoint"),
            "euler": ex.scheme("euler")}


# --- the digital loop against the solve_ivp reference ------------------------------------------

@pytest.mark.parametrize("h", [0.01, 0.05, 0.1])
def test_the_c_loop_equals_the_solve_ivp_digital_reference(ex, schemes, h):
    run = digital_loop(schemes["forward"], ex.x0, ex.controller, h, 5.0)
    assert run.ok and run.method == "digital, compiled" and run.x.shape == (round(5.0 / h) + 1, 5)
    ref = reference_trajectory(ex.extended, ex.controller, ex.x0, run, loop="digital")
    assert global_error(run, ref).max() < 1e-9
    np.testing.assert_allclose(run.u, ref.u, rtol=1e-9, atol=1e-9)


def test_the_base_point_feedback_on_the_plant(ex, schemes):
    """A LinearLaw on the lifted midpoint scheme acts at the base point: the same controller as a
    callable in the solve_ivp reference."""
    mid, K, h = schemes["midpoint"], ex.controller.K, 0.05
    run = digital_loop(mid, ex.x0, LinearLaw(K), h, 5.0)
    lin = ex.linearization
    law = lambda xi: mid.feedback(xi, K @ lin.phi_numeric(xi), h=h)  # noqa: E731
    ref = reference_trajectory(ex.extended, law, ex.x0, run, loop="digital")
    assert global_error(run, ref).max() < 1e-9
    # and it is not the law at ξ_k
    other = digital_loop(mid, ex.x0, ex.controller, h, 5.0)
    assert global_error(run, other).max() > 1e-4


def test_one_runge_kutta_step_is_exact_for_example_1(ex, schemes):
    """With the input held, Example 1's flow is a polynomial of degree 6 in t; the 8th-order
    method integrates it exactly, so one substep per held step suffices."""
    for h in (0.05, 0.2, 1.0):
        mu = np.array([5.0, -3.0])
        one = digital_module.kernel_of(ex.linearization).step(ex.x0, mu, h, 1, ())
        np.testing.assert_allclose(one, zoh_step(ex.extended, ex.x0, mu, h), rtol=0, atol=5e-14 * (1 + h) ** 3)
    a = digital_loop(schemes["forward"], ex.x0, ex.controller, 0.1, 5.0, substeps=1)
    b = digital_loop(schemes["forward"], ex.x0, ex.controller, 0.1, 5.0, substeps=10)
    assert np.abs(a.x - b.x).max() < 1e-13


@pytest.mark.parametrize("name", ["pvtol", "unicycle", "flexible_joint"])
def test_gallery_systems_against_the_reference(name):
    ex = getattr(fd.examples, name)()
    s = ex.scheme("lifted forward")
    run = digital_loop(s, ex.x0, ex.controller, 0.05, 1.0)
    ref = reference_trajectory(ex.extended, ex.controller, ex.x0, run, loop="digital")
    assert global_error(run, ref).max() < 1e-9


def test_tracking_on_the_plant(ex, schemes):
    t = sp.Symbol("t", real=True)
    law = TrackingLaw(ex.controller.K, [sp.sin(t) / 5, sp.cos(t) / 5], t, ex.linearization)
    run = digital_loop(schemes["forward"], ex.x0, law, 0.05, 5.0)
    ref = reference_trajectory(ex.extended, law, ex.x0, run, loop="digital")
    assert global_error(run, ref).max() < 1e-9
    disc = TrackingLaw(ex.controller.K, [sp.sin(t) / 5, sp.cos(t) / 5], t, ex.linearization, feedforward="discrete")
    assert global_error(digital_loop(schemes["forward"], ex.x0, disc, 0.05, 5.0), run).max() > 1e-6


def test_python_and_c_agree_and_a_batch_equals_its_rows(ex, schemes):
    for s, law in ((schemes["forward"], ex.controller), (schemes["midpoint"], LinearLaw(ex.controller.K))):
        c = digital_loop(s, ex.x0, law, 0.05, 3.0)
        p = digital_loop(s, ex.x0, law, 0.05, 3.0, method="step")
        assert p.method == "digital, step" and np.abs(c.x - p.x).max() < 1e-12
    rng = np.random.default_rng(1)
    X0 = ex.x0 + 0.2 * rng.standard_normal((1100, 5))    # split over the cores (≥ 2·512 rows)
    batch = digital_loop(schemes["forward"], X0, ex.controller, 0.1, 2.0, keep="final", on_failure="return")
    assert batch.x.shape == (1100, 2, 5)
    for r in (0, 549, 550, 1099):
        one = digital_loop(schemes["forward"], X0[r], ex.controller, 0.1, 2.0, on_failure="return")
        if one.ok:
            np.testing.assert_array_equal(batch.x[r, -1], one.x[-1])
        else:
            assert any(f.row == r for f in batch.failures)


def test_a_callable_controller_runs_in_python(ex, schemes):
    run = digital_loop(schemes["euler"], ex.x0, ex.controller, 0.05, 2.0)
    called = digital_loop(schemes["euler"], ex.x0, lambda xi: ex.controller(xi), 0.05, 2.0)
    assert called.method == "digital, step" and np.abs(run.x - called.x).max() < 1e-12
    with pytest.raises(InvalidInputError, match="compiled"):
        digital_loop(schemes["euler"], ex.x0, lambda xi: ex.controller(xi), 0.05, 2.0, method="compiled")


def test_a_bare_system_takes_the_law_at_the_sample(ex, schemes):
    a = digital_loop(ex.extended, ex.x0, ex.controller, 0.05, 2.0)
    b = digital_loop(schemes["forward"], ex.x0, ex.controller, 0.05, 2.0)
    assert np.array_equal(a.x, b.x) and "under the controller" not in a.label


def test_failures_are_named(ex, schemes):
    law = design_law(schemes["forward"], "deadbeat", 0.1)
    with pytest.raises(LeftDomainError, match="singular set") as info:
        digital_loop(schemes["forward"], ex.x0, law, 0.1, 2.0)
    assert info.value.k == 1 and info.value.partial.steps == 0
    run = digital_loop(schemes["midpoint"], ex.x0, design_law(schemes["midpoint"], "deadbeat", 0.01), 0.01, 1.0,
                       on_failure="return")
    assert not run.ok and run.failure.kind == "diverged" and np.all(np.isfinite(run.x))
    with pytest.raises(DivergenceError):
        digital_loop(schemes["forward"], ex.x0, ex.controller, 0.5, 10.0, bound_factor=10.0)


def test_without_fallback_a_failed_base_point_is_a_failure(ex, schemes):
    """fallback=False: where the C loop's Newton solve for the base point fails, the controller
    fails, and no step is taken in Python."""
    mid = schemes["midpoint"]
    law = design_law(mid, "deadbeat", 0.5)
    calls = []
    original = digital_module._python_step
    digital_module._python_step = lambda *a, **k: calls.append(1) or original(*a, **k)
    try:
        strict = digital_loop(mid, ex.x0, law, 0.5, 10.0, substeps=1, on_failure="return", fallback=False)
        assert not calls
        digital_loop(mid, ex.x0, law, 0.5, 10.0, substeps=1, on_failure="return")
        assert calls                                            # the default takes those steps in Python
    finally:
        digital_module._python_step = original
    assert strict.failure.kind == "left the domain" and "fallback=False" in strict.failure.message
    with pytest.raises(InvalidInputError):
        digital_loop(mid, ex.x0, law, 0.5, 10.0, fallback="no")


def test_bad_input(ex, schemes):
    s = schemes["forward"]
    cases = [(dict(method="fast"), InvalidInputError), (dict(substeps=0), InvalidInputError),
             (dict(substeps=1.5), InvalidInputError), (dict(on_failure="ignore"), InvalidInputError),
             (dict(bound_factor=1.0), InvalidInputError), (dict(params={"eps": 1.0}), ParameterError)]
    for kw, exc in cases:
        with pytest.raises(exc):
            digital_loop(s, ex.x0, ex.controller, 0.05, 1.0, **kw)
    with pytest.raises(StepSizeError):
        digital_loop(s, ex.x0, ex.controller, -0.05, 1.0)
    with pytest.raises(HorizonError):
        digital_loop(s, ex.x0, ex.controller, 0.03, 1.0)
    with pytest.raises(DimensionError):
        digital_loop(s, ex.x0[:4], ex.controller, 0.05, 1.0)
    with pytest.raises(NonFiniteError):
        digital_loop(s, [np.nan, 0, 0, 0, 0], ex.controller, 0.05, 1.0)
    with pytest.raises(SingularPointError):
        digital_loop(s, [0, 0, 0, 1.0, 1.0], ex.controller, 0.05, 1.0)
    with pytest.raises(InvalidInputError):
        digital_loop("scheme", ex.x0, ex.controller, 0.05, 1.0)
    with pytest.raises(InvalidInputError):
        digital_loop(s, ex.x0, 3.0, 0.05, 1.0)
    with pytest.raises(InvalidInputError):
        digital_loop(s, ex.x0, ex.controller, 0.05)
    with pytest.raises(InvalidInputError):
        digital_loop(ex.scheme("lifted forward", sp.Symbol("h", positive=True)), ex.x0, ex.controller, T=1.0)


# --- the zero-order-hold map and the schemes' one-step error -----------------------------------

def test_the_zoh_map(ex, schemes):
    xi, mu, h = ex.x0, np.array([1.0, 2.0]), 0.1
    xn = zoh_step(schemes["euler"], xi, mu, h)
    assert xn[4] == pytest.approx(xi[4] + h * mu[1], abs=1e-15) and xn[2] == pytest.approx(xi[2] + h * mu[0])
    assert xn[3] == pytest.approx(xi[3] + h * (1 + xi[2] + h * mu[0] / 2) * xi[4], abs=1e-14)  # u2 = w_k held
    flow = exact_step(ex.extended, xi, mu, h)                                              # w ramps
    assert abs(flow[3] - xn[3]) > 1e-4
    plain = ex.system
    np.testing.assert_allclose(zoh_step(plain, xi[:4], mu, h), exact_step(plain, xi[:4], mu, h), atol=1e-13)
    with pytest.raises(DimensionError):
        zoh_step(ex.extended, xi, [1.0], h)
    with pytest.raises(NonFiniteError):
        zoh_step(ex.extended, xi, [np.inf, 0], h)
    with pytest.raises(StepSizeError):
        zoh_step(ex.extended, xi, mu, 0.0)
    with pytest.raises(InvalidInputError):
        zoh_step("system", xi, mu, h)


def test_every_scheme_predicts_the_digital_plant_to_first_order(ex, schemes):
    hs = np.array([0.02, 0.01, 0.005, 0.0025])
    mu = ex.controller(ex.x0)
    for s in schemes.values():
        assert abs(observed_order(prediction_error(s, ex.x0, mu, hs), hs) - 2) < 0.2
    # even the exact flow of the extended system is only a first-order model of the digital plant
    flow = [np.abs(exact_step(ex.extended, ex.x0, mu, h) - zoh_step(ex.extended, ex.x0, mu, h)).max() for h in hs]
    assert abs(observed_order(flow, hs) - 2) < 0.2
    with pytest.raises(InvalidInputError):
        prediction_error(ex.extended, ex.x0, mu, hs)


# --- designs -----------------------------------------------------------------------------------

@pytest.mark.parametrize("name", ["forward", "midpoint"])
@pytest.mark.parametrize("h", [0.01, 0.2])
def test_the_designs_do_what_they_say(ex, schemes, name, h):
    s, Kc, lin = schemes[name], ex.controller.K, ex.linearization
    lam = np.linalg.eigvals(np.array(lin.A, float) + np.array(lin.B, float) @ Kc)
    M = closed_loop_matrix(s, discrete_gain(s, "poles", h, gain=Kc), h)
    np.testing.assert_allclose(np.sort_complex(np.linalg.eigvals(M)), np.sort_complex(np.exp(lam * h)), rtol=1e-7)
    D = closed_loop_matrix(s, discrete_gain(s, "deadbeat", h), h)
    assert np.abs(np.linalg.matrix_power(D, 3)).max() < 1e-6 * np.abs(D).max() ** 3
    Kd = discrete_gain(s, "lqr", h, Q=Q, R=R)
    Ah, Bh = s.linear_matrices(h)
    assert np.abs(np.linalg.eigvals(Ah + Bh @ Kd)).max() < 1
    # Kd is the minimiser: the Riccati equation holds with P from the closed loop's Lyapunov equation
    from scipy.linalg import solve_discrete_lyapunov
    Mcl = Ah + Bh @ Kd
    P = solve_discrete_lyapunov(Mcl.T, h * (Q + Kd.T @ R @ Kd))
    np.testing.assert_allclose(Kd, -np.linalg.solve(h * R + Bh.T @ P @ Bh, Bh.T @ P @ Ah), rtol=1e-6, atol=1e-8)
    law = design_law(s, "poles", h, gain=Kc)
    assert isinstance(law, LinearLaw) and law.linearization is lin
    emu = design_law(s, "emulation", h, gain=Kc)
    assert np.allclose(emu(ex.x0), ex.controller(ex.x0))


def test_the_lqr_design_tends_to_the_continuous_one(ex, schemes):
    Kc = lqr_gain(ex.linearization, Q, R)
    for name in ("forward", "midpoint"):
        assert np.abs(discrete_gain(schemes[name], "lqr", 1e-4, Q=Q, R=R) - Kc).max() < 1e-2 * np.abs(Kc).max()


def test_chain_gain_places_repeated_poles():
    h = 0.1
    s = fd.fl_discretization(_chain_system()[1], fd.forward_euler_map(), h)
    Ah, Bh = s.linear_matrices(h)
    K = chain_gain(Ah, Bh, [3, 1], [np.poly([0.5, 0.5, 0.5]), np.poly([0.2])])
    np.testing.assert_allclose(np.poly(Ah[:3, :3] + Bh[:3, :1] @ K[:1, :3]), np.poly([0.5] * 3), atol=1e-10)
    with pytest.raises(InvalidInputError, match="block diagonal"):
        chain_gain(np.ones((4, 4)), Bh, [3, 1], [np.poly([0.5] * 3), np.poly([0.2])])
    with pytest.raises(InvalidInputError, match="monic"):
        chain_gain(Ah, Bh, [3, 1], [[2.0, 0, 0, 0], np.poly([0.2])])
    with pytest.raises(DimensionError):
        chain_gain(Ah, Bh, [2, 1], [np.poly([0.5] * 2), np.poly([0.2])])


def _chain_system():
    x = sp.symbols("x1:5", real=True)
    u = sp.symbols("u1:3", real=True)
    s = fd.ControlAffineSystem(list(x), [x[1], x[2], 0, 0], [[0, 0], [0, 0], [1, 0], [0, 1]], list(u))
    return s, fd.linearize_by_outputs(s, [x[0], x[3]])


def test_design_bad_input(ex, schemes):
    s = schemes["forward"]
    with pytest.raises(InvalidInputError, match="FL scheme"):
        discrete_gain(schemes["euler"], "poles", 0.1, gain=ex.controller.K)
    with pytest.raises(InvalidInputError, match="FL scheme"):
        design_law(schemes["euler"], "deadbeat", 0.1)
    with pytest.raises(InvalidInputError):
        discrete_gain(s, "hinf", 0.1)
    with pytest.raises(InvalidInputError, match="continuous gain"):
        discrete_gain(s, "poles", 0.1)
    with pytest.raises(InvalidInputError, match="weight Q"):
        discrete_gain(s, "lqr", 0.1, R=R)
    with pytest.raises(DimensionError):
        discrete_gain(s, "lqr", 0.1, Q=np.eye(4), R=R)
    with pytest.raises(InvalidInputError, match="symmetric"):
        discrete_gain(s, "lqr", 0.1, Q=np.triu(np.ones((5, 5))), R=R)
    with pytest.raises(InvalidInputError, match="positive"):
        discrete_gain(s, "lqr", 0.1, Q=Q, R=-R)
    with pytest.raises(NonFiniteError):
        discrete_gain(s, "lqr", 0.1, Q=np.full((5, 5), np.inf), R=R)
    with pytest.raises(StepSizeError):
        discrete_gain(s, "deadbeat", 0.0)
    with pytest.raises(InvalidInputError):
        design_law(s, "emulation", 0.1)


# --- measuring loops ---------------------------------------------------------------------------

def test_largest_converging_step():
    lim = largest_converging_step(lambda h: h < 0.1234, h_max=0.2, grid_step=0.01, tol=1e-6)
    assert lim.bracket[0] < 0.1234 <= lim.bracket[1] and lim.reconverges is None and len(lim.scan) == 13
    window = largest_converging_step(lambda h: h < 0.05 or h > 0.1, h_max=0.2, grid_step=0.01, full_scan=True)
    assert abs(window.h - 0.05) < 1e-4 and window.reconverges is True and len(window.scan) == 20
    assert largest_converging_step(lambda h: False, h_max=0.1, grid_step=0.01).h == 0.0
    assert largest_converging_step(lambda h: True, h_max=0.1, grid_step=0.01).bracket == (0.1, np.inf)
    with pytest.raises(StepSizeError):
        largest_converging_step(lambda h: True, grid_step=-1)
    with pytest.raises(InvalidInputError):
        largest_converging_step(lambda h: True, h_max=0.1, grid_step=0.2)
    with pytest.raises(InvalidInputError):
        largest_converging_step(0.1)
    coarse = largest_converging_step(lambda h: h < 0.33, grid=[0.1, 0.2, 0.5, 1.0], tol=1e-3)
    assert coarse.bracket[0] < 0.33 <= coarse.bracket[1] and coarse.scan.tolist() == [0.1, 0.2, 0.5]
    with pytest.raises(InvalidInputError):
        largest_converging_step(lambda h: True, grid=[0.2, 0.1])


def test_the_papers_law_on_the_plant_converges_below_the_bisected_step(ex, schemes):
    def converges(h):
        run = digital_loop(schemes["forward"], ex.x0, ex.controller, h, horizon_for(h, 20.0), substeps=1,
                           on_failure="return")
        return outcomes(run)[0] == 0
    lim = largest_converging_step(converges, h_max=0.3, grid_step=0.02, tol=1e-3)
    assert 0.1 < lim.h < 0.2 and converges(lim.bracket[0]) and not converges(lim.bracket[1])


def test_outcomes_and_basins(ex, schemes):
    s, lin = schemes["forward"], ex.linearization
    run = digital_loop(s, [ex.x0, 4 * ex.x0, [0.5, 0.2, -3.0, 0.2, 0.0]], ex.controller, 0.1, 20.0,
                       on_failure="return")
    assert outcomes(run).tolist()[0] == 0 and set(outcomes(run).tolist()[1:]) <= {2, 3}
    short = digital_loop(s, ex.x0, ex.controller, 0.1, 1.0)
    assert outcomes(short).tolist() == [1] and outcomes(short, tol=1.0).tolist() == [0]
    xs, ys = np.linspace(-1, 1, 5), np.linspace(-2, 2, 4)
    b = basin(lambda X0: digital_loop(s, X0, ex.controller, 0.1, 20.0, keep="final", on_failure="return"),
              ex.x0, (2, 4), xs, ys, 0.1, 20.0, lin=lin)
    assert isinstance(b, Basin) and b.outcome.shape == (4, 5) and 0 < b.area < 1
    assert b.outcome[-1, 0] == 3          # x3 = −1, w = 2: across the singular set 1 + x3 − w x4 = 0
    assert sum(b.fraction(k) for k in range(4)) == pytest.approx(1.0)
    with pytest.raises(InvalidInputError):
        basin(lambda X0: None, ex.x0, (2, 2), xs, ys, 0.1, 20.0)
    with pytest.raises(InvalidInputError):
        outcomes(np.zeros(3))
    assert horizon_for(0.03, 1.0) == pytest.approx(1.02) and horizon_for(0.05, 1.0) == pytest.approx(1.0)


@pytest.mark.parametrize("method", ["compiled", "step"])
def test_the_digital_loop_stops_where_the_plant_leaves_its_domain(method):
    p, u = sp.Symbol("p", positive=True), sp.Symbol("u", real=True)
    drain = fd.ControlAffineSystem([p], [-1], [[1]], [u], name="drain")
    law = LinearLaw([[-30.0]], fd.linearize_by_outputs(drain, [p]))   # u = 1 − 30p held over h = 0.1
    with pytest.raises(LeftDomainError, match=r"p > 0 fails \(p is declared positive\): p = -0.05") as info:
        digital_loop(fd.euler_discretization(drain, 0.1), [0.025], law, T=1.0, method=method)
    assert info.value.k == 1
