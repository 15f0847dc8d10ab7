"""fldisc.simulation: closed loops (three implementations checked against each other), batches,
failures, bad input, the three reference loops, global error, convergence and stability in z."""

import math
import warnings

import numpy as np
import pytest
import sympy as sp
from hypothesis import given, settings
from hypothesis import strategies as st

import fldisc as fd
from fldisc.errors import (DimensionError, DivergenceError, DomainError, HorizonError,
                           InvalidInputError, LeftDomainError, NonFiniteError, SingularPointError,
                           StepSizeError)
from fldisc.simulation import (ConvergenceStudy, LinearLaw, Trajectory, closed_loop_eigenvalues,
                             closed_loop_matrix, convergence_study, global_error, initial_state,
                             largest_stable_step, methods_for, reference_trajectory, simulate,
                             spectral_radius)

H = sp.Symbol("h", positive=True)


@pytest.fixture(scope="module")
def ex():
    return fd.examples.paper_example()


@pytest.fixture(scope="module")
def schemes(ex):
    ext, lin = ex.extended, ex.linearization
    return {"forward": fd.fl_discretization(lin, fd.forward_euler_map(), H),
            "midpoint": fd.fl_discretization(lin, fd.midpoint_map(), H),
            "euler": fd.euler_discretization(ext, H)}


@pytest.fixture(scope="module")
def paper_run(ex, schemes):
    return simulate(schemes["forward"], ex.x0, ex.controller, ex.h, ex.T)


def z_residual(traj, lin, M):
    """max_k ‖Φ(ξ_{k+1}) − M Φ(ξ_k)‖∞ / (1 + ‖Φ(ξ_k)‖∞)."""
    Z = traj.z(lin)
    return float(np.max(np.abs(Z[1:] - Z[:-1] @ M.T) / (1 + np.abs(Z[:-1]).max(axis=1, keepdims=True))))


# --- the paper's run ---------------------------------------------------------------------------

def test_the_papers_run(ex, paper_run):
    traj = paper_run
    assert isinstance(traj, Trajectory) and traj.ok and traj.failure is None
    assert traj.method == "compiled" and traj.steps == 1000
    assert traj.x.shape == (1001, 5) and traj.u.shape == (1000, 2)
    np.testing.assert_allclose(traj.t, np.arange(1001) * 0.01, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(traj.x[0], ex.x0)
    assert np.max(np.abs(traj.x[-1])) < 1e-2  # stabilized
    # the controls are the law evaluated at the states
    for k in (0, 10, 500, 999):
        np.testing.assert_allclose(traj.u[k], ex.controller(traj.x[k]), rtol=1e-12, atol=1e-12)
    assert "Trajectory(" in repr(traj)


def test_the_law_is_the_papers_formula(ex):
    x1, x2, x3, x4, w = ex.extended.x
    z = ex.linearization.phi
    v = sp.Matrix([-10 * (z[0] + z[1] + z[2]), -10 * (z[3] + z[4])])
    paper = sp.Matrix([[1, x4], [w, 1 + x3]]).inv() * sp.Matrix([v[0] - (1 + x3) * w**2, v[1]])
    assert sp.simplify(paper - ex.controller.expr) == sp.zeros(2, 1)


def test_callable_module(ex, schemes):
    assert fd.simulate is simulate
    traj = fd.simulate(schemes["forward"], ex.x0, ex.controller, 0.05, 1.0)
    assert traj.steps == 20


# --- three implementations of the same loop ------------------------------------------------------

@pytest.mark.parametrize("name,law", [("forward", "feedback"), ("forward", "linear"), ("midpoint", "linear"),
                                      ("euler", "feedback"), ("euler", "linear")])
def test_fast_paths_equal_the_honest_loop(ex, schemes, name, law):
    dsys = schemes[name]
    controller = ex.controller if law == "feedback" else LinearLaw(ex.controller.K, ex.linearization)
    honest = simulate(dsys, ex.x0, controller, 0.01, 3.0, method="step")
    assert honest.method == "step"
    methods = methods_for(dsys, controller)
    assert len(methods) >= 2
    for method in methods[:-1]:
        fast = simulate(dsys, ex.x0, controller, 0.01, 3.0, method=method)
        np.testing.assert_allclose(fast.x, honest.x, rtol=0, atol=1e-10)
        np.testing.assert_allclose(fast.u, honest.u, rtol=0, atol=1e-8)


@pytest.mark.parametrize("name", ["forward", "midpoint"])
def test_the_lifted_loop_is_linear_in_z(ex, schemes, name):
    """The claim the linear path rests on, checked on the honest loop: z_{k+1} = (A_h + B_hK)z_k."""
    dsys, lin = schemes[name], ex.linearization
    honest = simulate(dsys, ex.x0, LinearLaw(ex.controller.K), 0.02, 4.0, method="step")
    M = closed_loop_matrix(dsys, ex.controller.K, 0.02)
    assert z_residual(honest, lin, M) < 1e-12


def test_the_euler_loop_and_the_papers_formula_on_midpoint_are_not(ex, schemes):
    lin, K = ex.linearization, ex.controller.K
    euler = simulate(schemes["euler"], ex.x0, ex.controller, 0.02, 4.0)
    M = closed_loop_matrix(schemes["forward"], K, 0.02)
    assert z_residual(euler, lin, M) > 1e-5
    # on the midpoint scheme μ_k = α(ξ_k) + β(ξ_k)v_k (the paper's formula) is not its feedback
    paper = simulate(schemes["midpoint"], ex.x0, ex.controller, 0.02, 4.0)
    assert paper.method == "step"
    assert z_residual(paper, lin, closed_loop_matrix(schemes["midpoint"], K, 0.02)) > 1e-5


@settings(max_examples=8, deadline=None)
@given(st.lists(st.floats(-0.2, 0.2), min_size=5, max_size=5), st.sampled_from([0.01, 0.04]))
def test_compiled_equals_honest_near_the_papers_point(ex, schemes, dx, h):
    x0 = ex.x0 + np.array(dx)
    for name in ("forward", "euler"):
        a = simulate(schemes[name], x0, ex.controller, h, 0.4, method="compiled")
        b = simulate(schemes[name], x0, ex.controller, h, 0.4, method="step")
        np.testing.assert_allclose(a.x, b.x, rtol=0, atol=1e-10)


@pytest.mark.parametrize("name,law", [("forward", "feedback"), ("midpoint", "linear"), ("euler", "feedback")])
def test_the_batch_path_equals_the_scalar_path(ex, schemes, name, law):
    dsys = schemes[name]
    controller = ex.controller if law == "feedback" else LinearLaw(ex.controller.K)
    rng = np.random.default_rng(1)
    X0 = ex.x0 + 0.1 * rng.standard_normal((6, 5))
    batch = simulate(dsys, X0, controller, 0.01, 2.0)
    assert batch.batch and batch.x.shape == (6, 201, 5) and batch.u.shape == (6, 200, 2) and batch.ok
    for i in range(6):  # the same method row by row: the same numbers
        one = simulate(dsys, X0[i], controller, 0.01, 2.0, method=batch.method)
        np.testing.assert_allclose(batch.x[i], one.x, rtol=0, atol=1e-13)
        np.testing.assert_allclose(batch.u[i], one.u, rtol=0, atol=1e-12)
    for method in methods_for(dsys, controller):  # every method: the same trajectory
        other = simulate(dsys, X0, controller, 0.01, 2.0, method=method)
        np.testing.assert_allclose(other.x, batch.x, rtol=0, atol=1e-9)


def test_the_closed_form_inverse_survives_its_removable_singularity(ex, schemes):
    """x4 = 0 and w = 0: Φ⁻¹'s w-component is 0/0 at z4 = 0; the loop falls back to Newton."""
    x0 = np.array([0.5, 0.2, 0.1, 0.0, 0.0])
    fast = simulate(schemes["forward"], x0, ex.controller, 0.01, 1.0)
    honest = simulate(schemes["forward"], x0, ex.controller, 0.01, 1.0, method="step")
    np.testing.assert_allclose(fast.x, honest.x, rtol=0, atol=1e-10)
    lin = simulate(schemes["forward"], x0, ex.controller, 0.01, 1.0, method="linear")
    np.testing.assert_allclose(lin.x, honest.x, rtol=0, atol=1e-10)


def test_a_callable_controller_runs_the_honest_loop(ex, schemes):
    traj = simulate(schemes["euler"], ex.x0, lambda xi: ex.controller(xi), 0.01, 1.0)
    assert traj.method == "step"
    ref = simulate(schemes["euler"], ex.x0, ex.controller, 0.01, 1.0)
    np.testing.assert_allclose(traj.x, ref.x, atol=1e-12)
    with pytest.raises(DimensionError):
        simulate(schemes["euler"], ex.x0, lambda xi: np.zeros(3), 0.01, 1.0)


# --- failures ------------------------------------------------------------------------------------

@pytest.mark.parametrize("name", ["forward", "midpoint"])
@pytest.mark.parametrize("method", ["auto", "step"])
def test_divergence_above_the_stability_bound(ex, schemes, name, method):
    law = LinearLaw(ex.controller.K)
    with pytest.raises(DivergenceError) as info:
        simulate(schemes[name], ex.x0, law, 0.5, 10.0, method=method)
    err = info.value
    assert not isinstance(err, LeftDomainError)
    assert err.failure.kind == "diverged" and err.t == pytest.approx(0.5 * err.k)
    assert "diverged at t =" in str(err) and "ξ_k =" in str(err)
    assert np.max(np.abs(err.state)) > 1e6
    partial = err.partial
    assert partial.steps == err.k - 1 and np.all(np.isfinite(partial.x))
    traj = simulate(schemes[name], ex.x0, law, 0.5, 10.0, method=method, on_failure="return")
    assert not traj.ok and traj.failure.k == err.k and len(traj.x) == err.k


@pytest.mark.parametrize("h", [0.3, 0.5])
def test_all_methods_agree_on_the_failure(ex, schemes, h):
    T = 10.5 if h == 0.3 else 10.0
    for name in ("forward", "midpoint"):
        law = LinearLaw(ex.controller.K)
        runs = [simulate(schemes[name], ex.x0, law, h, T, method=m, on_failure="return")
                for m in methods_for(schemes[name], law)]
        kinds = {(r.failure.kind, r.failure.k) for r in runs}
        assert len(kinds) == 1, kinds


def test_leaving_the_domain(ex, schemes):
    """The Euler step of the paper's law with h = 0.3 jumps across 1 + x3 − w·x4 = 0."""
    for method in ("compiled", "step"):
        with pytest.raises(LeftDomainError) as info:
            simulate(schemes["euler"], ex.x0, ex.controller, 0.3, 3.0, method=method)
        err = info.value
        assert err.k == 1 and err.t == pytest.approx(0.3)
        assert "left the domain of Φ" in str(err) and "changed sign" in str(err)
        assert 1 + err.state[2] - err.state[4] * err.state[3] < 0
        assert err.partial.steps == 0


def test_no_preimage_is_leaving_the_domain(ex, schemes):
    x0 = np.array([0.9914220815384828, 0.42705619155867297, -0.04453872672503553, -0.10061538402357678,
                   -0.75690171305782])
    for method in ("compiled", "linear", "step"):
        traj = simulate(schemes["forward"], x0, ex.controller, 0.05, 10.0, method=method, on_failure="return")
        assert traj.failure.kind == "left the domain" and traj.failure.k == 0 and traj.steps == 0


def test_a_batch_with_failing_rows(ex, schemes):
    rng = np.random.default_rng(3)
    X0 = ex.x0 + rng.uniform(-1, 1, size=(60, 5)) * [0.5, 0.5, 1.0, 0.5, 1.0]
    X0 = X0[np.abs(1 + X0[:, 2] - X0[:, 4] * X0[:, 3]) > 0.05]
    traj = simulate(schemes["euler"], X0, ex.controller, 0.1, 10.0, on_failure="return")
    failed = {f.row for f in traj.failures}
    assert failed and len(failed) < len(X0)
    for f in traj.failures:
        assert np.all(np.isnan(traj.x[f.row, f.last_good + 1:]))
        assert np.all(np.isfinite(traj.x[f.row, : f.last_good + 1]))
        assert f"batch row {f.row}" in f.message
    good = [i for i in range(len(X0)) if i not in failed]
    assert np.all(np.isfinite(traj.x[good]))
    one = simulate(schemes["euler"], X0[good[0]], ex.controller, 0.1, 10.0)
    np.testing.assert_allclose(traj.x[good[0]], one.x, atol=1e-12)
    with pytest.raises(LeftDomainError, match="batch row"):
        simulate(schemes["euler"], X0, ex.controller, 0.1, 10.0)


# --- bad input -----------------------------------------------------------------------------------

@pytest.mark.parametrize("h", [0, -0.01, float("nan"), float("inf"), "0.01"])
def test_bad_step(ex, schemes, h):
    with pytest.raises(StepSizeError):
        simulate(schemes["forward"], ex.x0, ex.controller, h, 10.0)


@pytest.mark.parametrize("T", [10.005, 0.004, -1.0, float("nan"), 0, None, "10"])
def test_bad_horizon(ex, schemes, T):
    with pytest.raises(HorizonError) as info:
        simulate(schemes["forward"], ex.x0, ex.controller, 0.01, T)
    if T == 10.005:
        assert "10.005" in str(info.value) and "not a multiple" in str(info.value)


def test_a_horizon_within_rounding_is_accepted(ex, schemes):
    assert simulate(schemes["forward"], ex.x0, ex.controller, 0.1, 0.30000000000000004).steps == 3
    assert simulate(schemes["forward"], ex.x0, ex.controller, 1 / 3, 1.0).steps == 3


@pytest.mark.parametrize("x0", [[0.5, 0.2, -1.0, 0.2, 0.0], [0.5, 0.2, -0.5, 0.5, 1.0]])
@pytest.mark.parametrize("name", ["forward", "midpoint", "euler"])
def test_initial_condition_on_the_singular_set(ex, schemes, x0, name):
    law = ex.controller if name != "midpoint" else LinearLaw(ex.controller.K)
    with pytest.raises(SingularPointError) as info:
        simulate(schemes[name], x0, law, 0.01, 1.0)
    assert "singular set" in str(info.value) and str(x0[2]) in str(info.value)


def test_a_singular_row_of_a_batch_is_named(ex, schemes):
    X0 = np.array([ex.x0, [0.5, 0.2, -1.0, 0.2, 0.0]])
    with pytest.raises(SingularPointError, match="batch row 1"):
        simulate(schemes["forward"], X0, ex.controller, 0.01, 1.0)


@pytest.mark.parametrize("bad", [float("nan"), float("inf")])
def test_non_finite_initial_condition(ex, schemes, bad):
    x0 = ex.x0.copy()
    x0[3] = bad
    with pytest.raises(NonFiniteError, match=r"x0\[3\] = (nan|inf)"):
        simulate(schemes["forward"], x0, ex.controller, 0.01, 1.0)
    X0 = np.array([ex.x0, x0])
    with pytest.raises(NonFiniteError, match=r"x0\[1, 3\]"):
        simulate(schemes["forward"], X0, ex.controller, 0.01, 1.0)


def test_outside_the_domain_of_the_inverse(ex):
    lin = ex.linearization
    np.testing.assert_allclose(initial_state(lin, lin.phi_numeric(ex.x0), ex.x0), ex.x0, atol=1e-14)
    with pytest.raises(DomainError, match=r"outside the domain of Φ⁻¹"):
        initial_state(lin, [0.0, 0.0, 0.0, 1.0, 1.0], ex.x0)  # (z3 + 1)² < 4 z4 z5: no preimage


def test_outside_the_domain_of_phi():
    x, u = sp.symbols("x u", real=True)
    s = fd.ControlAffineSystem([x], [0], [[1]], [u], name="log chart")
    lin = fd.linearize_by_outputs(s, [sp.log(x)])
    dsys = fd.euler_discretization(s, H)
    with pytest.raises(DomainError, match="outside the domain of Φ"):
        simulate(dsys, [-1.0], LinearLaw([[-1.0]], lin), 0.1, 1.0)


@pytest.mark.parametrize("x0,exc", [([0.5, 0.2, 0.1], DimensionError), ([[[0.5]]], DimensionError),
                                    (["a", 0, 0, 0, 0], InvalidInputError)])
def test_bad_shapes(ex, schemes, x0, exc):
    with pytest.raises(exc):
        simulate(schemes["forward"], x0, ex.controller, 0.01, 1.0)


def test_bad_arguments(ex, schemes):
    f = schemes["forward"]
    with pytest.raises(InvalidInputError):
        simulate("not a scheme", ex.x0, ex.controller, 0.01, 1.0)
    with pytest.raises(InvalidInputError):
        simulate(f, ex.x0, "not a controller", 0.01, 1.0)
    with pytest.raises(InvalidInputError, match="method"):
        simulate(f, ex.x0, ex.controller, 0.01, 1.0, method="rk4")
    with pytest.raises(InvalidInputError, match="does not apply"):
        simulate(schemes["euler"], ex.x0, ex.controller, 0.01, 1.0, method="linear")
    with pytest.raises(InvalidInputError, match="on_failure"):
        simulate(f, ex.x0, ex.controller, 0.01, 1.0, on_failure="ignore")
    with pytest.raises(StepSizeError, match="symbolic"):
        simulate(f, ex.x0, ex.controller, None, 1.0)
    with pytest.raises(InvalidInputError, match="linearization"):
        simulate(schemes["euler"], ex.x0, LinearLaw(ex.controller.K), 0.01, 1.0)
    with pytest.raises(NonFiniteError):
        LinearLaw([[float("nan")] * 5, [0] * 5])
    with pytest.raises(DimensionError):
        LinearLaw([[1, 2], [3, 4]], ex.linearization)


def test_linear_law(ex):
    law = LinearLaw(ex.controller.K, ex.linearization)
    assert law == LinearLaw.of(ex.controller) and hash(law) == hash(LinearLaw.of(ex.controller))
    np.testing.assert_allclose(law(ex.x0), ex.controller(ex.x0), rtol=1e-13)
    assert sp.simplify(law.continuous().expr - ex.controller.expr) == sp.zeros(2, 1)
    with pytest.raises(InvalidInputError):
        LinearLaw(ex.controller.K)(ex.x0)
    assert "LinearLaw" in repr(law)


# --- references, error, convergence ----------------------------------------------------------

@pytest.fixture(scope="module")
def refs(ex, paper_run):
    return {loop: reference_trajectory(ex.extended, ex.controller, ex.x0, paper_run, loop=loop)
            for loop in fd.simulation.LOOPS}


def test_the_three_references_are_distinct(refs, paper_run):
    for name, ref in refs.items():
        assert ref.x.shape == paper_run.x.shape and ref.label.endswith(f"{name} loop")
        assert "DOP853" in ref.method
    loops = list(refs)
    for i in range(3):
        for j in range(i + 1, 3):
            assert np.max(np.abs(refs[loops[i]].x - refs[loops[j]].x)) > 1e-3


def test_the_papers_error_claim(refs, paper_run):
    errs = {name: float(np.max(global_error(paper_run, ref))) for name, ref in refs.items()}
    assert 1e-3 < errs["continuous"] < 1e-1
    assert 1e-3 < errs["sampled"] < 1e-1
    assert errs["replay"] > 5 * errs["continuous"]


def test_reference_controls(ex, refs, paper_run):
    np.testing.assert_array_equal(refs["replay"].u, paper_run.u)
    for k in (0, 100):
        np.testing.assert_allclose(refs["sampled"].u[k], ex.controller(refs["sampled"].x[k]), rtol=1e-12)
        np.testing.assert_allclose(refs["continuous"].u[k], ex.controller(refs["continuous"].x[k]), rtol=1e-12)


@pytest.mark.parametrize("loop", ["continuous", "sampled", "replay"])
@pytest.mark.parametrize("name", ["forward", "euler"])
def test_each_reference_converges(ex, schemes, loop, name):
    study = convergence_study(schemes[name], ex.x0, ex.controller, [0.04, 0.02, 0.01], 1.0, loop=loop)
    assert isinstance(study, ConvergenceStudy)
    assert np.all(np.diff(study.errors) < 0)
    assert abs(study.order - 1) < 0.2, study


def test_the_sampled_loop_tends_to_the_continuous_loop(ex):
    diffs = []
    for h in (0.04, 0.02, 0.01):
        t = np.arange(round(1 / h) + 1) * h
        a = reference_trajectory(ex.extended, ex.controller, ex.x0, t, loop="continuous")
        b = reference_trajectory(ex.extended, ex.controller, ex.x0, t, loop="sampled")
        diffs.append(np.max(global_error(a, b)))
    assert abs(fd.simulation.observed_order(diffs, [0.04, 0.02, 0.01]) - 1) < 0.2


def test_reference_with_a_linear_law_and_batch(ex, schemes):
    t = np.linspace(0, 1, 11)
    a = reference_trajectory(schemes["midpoint"], LinearLaw(ex.controller.K, ex.linearization), ex.x0, t)
    b = reference_trajectory(ex.extended, ex.controller, ex.x0, t)
    np.testing.assert_allclose(a.x, b.x, atol=1e-12)
    X0 = np.array([ex.x0, ex.x0 * 0.5])
    c = reference_trajectory(ex.extended, ex.controller, X0, t)
    assert c.x.shape == (2, 11, 5)
    np.testing.assert_allclose(c.x[0], b.x, atol=1e-12)
    batch = simulate(schemes["forward"], X0, ex.controller, 0.1, 1.0)
    assert global_error(batch, c).shape == (2, 11)


def test_reference_bad_input(ex, paper_run):
    with pytest.raises(InvalidInputError, match="loop"):
        reference_trajectory(ex.extended, ex.controller, ex.x0, paper_run.t, loop="exact")
    with pytest.raises(InvalidInputError, match="controls"):
        reference_trajectory(ex.extended, ex.controller, ex.x0, paper_run.t, loop="replay")
    with pytest.raises(DimensionError):
        reference_trajectory(ex.extended, None, ex.x0, paper_run.t, loop="replay", controls=np.zeros((3, 2)))
    with pytest.raises(InvalidInputError, match="increasing"):
        reference_trajectory(ex.extended, ex.controller, ex.x0, [0.0, 1.0, 0.5])
    with pytest.raises(SingularPointError):
        reference_trajectory(ex.extended, ex.controller, [0.5, 0.2, -1.0, 0.2, 0.0], [0.0, 1.0])
    with pytest.raises(NonFiniteError):
        reference_trajectory(ex.extended, ex.controller, [0.5, 0.2, float("nan"), 0.2, 0.0], [0.0, 1.0])
    with pytest.raises(InvalidInputError):
        reference_trajectory(ex.extended, LinearLaw(ex.controller.K), ex.x0, [0.0, 1.0])


def test_a_reference_that_reaches_the_singular_set(ex):
    """With k1 = 0.5 the continuous loop is unstable; from ξ(0) it runs into 1 + x3 − w·x4 = 0."""
    law = LinearLaw(np.array([[-0.5] * 3 + [0, 0], [0, 0, 0, -0.5, -0.5]]), ex.linearization)
    with pytest.raises(DivergenceError) as info:
        reference_trajectory(ex.extended, law, ex.x0, np.linspace(0, 20, 201))
    assert info.value.t > 0 and "reference" in str(info.value)


def test_global_error(ex, paper_run, refs):
    e = global_error(paper_run, refs["continuous"])
    assert e.shape == (1001,) and e[0] == 0
    np.testing.assert_allclose(e, np.linalg.norm(paper_run.x - refs["continuous"].x, axis=1))
    other = simulate(fd.euler_discretization(ex.extended, H), ex.x0, ex.controller, 0.02, 10.0)
    with pytest.raises(InvalidInputError, match="grids differ"):
        global_error(other, refs["continuous"])
    with pytest.raises(InvalidInputError):
        global_error(paper_run, paper_run.x)


def test_the_fitted_order_over_two_decades(ex, schemes):
    hs = [0.1, 0.04, 0.02, 0.01, 0.004, 0.002, 0.001]
    study = convergence_study(schemes["forward"], ex.x0, ex.controller, hs, 10.0)
    assert abs(study.order - 1) < 0.15
    with pytest.raises(InvalidInputError):
        convergence_study(schemes["forward"], ex.x0, ex.controller, [0.1], 1.0)


# --- stability in z ------------------------------------------------------------------------------

def test_the_forward_stability_bound(ex, schemes):
    fwd, K = schemes["forward"], ex.controller.K
    lin = ex.linearization
    lam = np.linalg.eigvals(np.array(lin.A + lin.B * K, dtype=float))
    formula = min(2 * -l.real / abs(l)**2 for l in lam)  # |1 + hλ| < 1
    hstar = largest_stable_step(fwd, K)
    assert hstar == pytest.approx(formula, rel=1e-9)
    assert spectral_radius(fwd, K, hstar * (1 - 1e-6)) < 1 < spectral_radius(fwd, K, hstar * (1 + 1e-6))
    ev = closed_loop_eigenvalues(fwd, K, [0.01, 0.1])
    assert ev.shape == (2, 5) and np.all(np.diff(np.abs(ev), axis=1) <= 1e-15)
    np.testing.assert_allclose(np.sort_complex(ev[0]), np.sort_complex(1 + 0.01 * lam), atol=1e-12)


def test_the_bound_matches_the_simulation(ex, schemes):
    fwd, K = schemes["forward"], ex.controller.K
    hstar = largest_stable_step(fwd, K)
    below = simulate(fwd, ex.x0, ex.controller, 0.2, 40.0)
    assert 0.2 < hstar and np.max(np.abs(below.x[-1])) < 1e-3
    with pytest.raises(DivergenceError):
        simulate(fwd, ex.x0, ex.controller, 0.25, 40.0)


def test_the_midpoint_bound_and_unstable_gains(ex, schemes):
    assert largest_stable_step(schemes["midpoint"], ex.controller.K) == pytest.approx(0.2, rel=1e-6)
    weak = np.array([[-0.5] * 3 + [0, 0], [0, 0, 0, -10, -10]])
    assert largest_stable_step(schemes["forward"], weak) == 0.0
    with pytest.raises(InvalidInputError):
        closed_loop_matrix(schemes["euler"], ex.controller.K, 0.1)
    with pytest.raises(StepSizeError):
        closed_loop_matrix(schemes["forward"], ex.controller.K, -0.1)
    assert math.isinf(largest_stable_step(schemes["forward"], ex.controller.K, h_max=0.1))


# --- storage, tracking, no compiler --------------------------------------------------------------

@pytest.mark.parametrize("keep", ["final", 7, 1000])
@pytest.mark.parametrize("method", ["compiled", "linear", "step"])
def test_keeping_every_kth_state_is_the_full_trajectory_subsampled(ex, schemes, keep, method):
    full = simulate(schemes["forward"], ex.x0, ex.controller, 0.01, 1.0, method=method)
    part = simulate(schemes["forward"], ex.x0, ex.controller, 0.01, 1.0, method=method, keep=keep)
    stride = 100 if keep in ("final", 1000) else keep
    idx = sorted(set(range(0, 101, stride)) | {100})
    np.testing.assert_allclose(part.t, full.t[idx], rtol=0, atol=1e-14)
    np.testing.assert_allclose(part.x, full.x[idx], rtol=0, atol=1e-13)
    np.testing.assert_allclose(part.u, full.u[idx[:-1]], rtol=0, atol=1e-12)
    assert part.stride == stride


def test_a_kept_batch_marks_its_failures(ex, schemes):
    X0 = np.array([ex.x0, [0.5, 0.2, 0.1, 0.2, 4.0]])
    full = simulate(schemes["euler"], X0, ex.controller, 0.1, 10.0, on_failure="return")
    part = simulate(schemes["euler"], X0, ex.controller, 0.1, 10.0, on_failure="return", keep="final")
    assert [f.row for f in part.failures] == [f.row for f in full.failures]
    assert part.x.shape == (2, 2, 5)
    for f in part.failures:
        assert np.isnan(part.x[f.row, -1]).all()


def test_tracking_error_is_exactly_linear_on_the_lifted_scheme():
    ex = fd.examples.unicycle()
    lin = ex.linearization
    t = sp.Symbol("t", real=True)
    law = fd.simulation.TrackingLaw(ex.controller.K, [sp.sin(t / 2), sp.sin(t) / 2], t, lin)
    x0 = initial_state(lin, law.z_reference(lin, [0.0])[0] + 0.05, ex.x0)
    scheme = ex.scheme("lifted forward", 0.05)
    traj = simulate(scheme, x0, law, 0.05, 5.0)
    Ah, Bh = scheme.linear_matrices(0.05)
    K = np.asarray(ex.controller.K)
    R, W = law.z_reference(lin, traj.t), law.feedforward_values(lin, traj.t)
    E = traj.z(lin) - R
    forcing = R[:-1] @ Ah.T + W[:-1] @ Bh.T - R[1:]
    np.testing.assert_allclose(E[1:], E[:-1] @ (Ah + Bh @ K).T + forcing, rtol=0, atol=1e-11)
    discrete = fd.simulation.TrackingLaw(ex.controller.K, law.reference, t, lin, feedforward="discrete")
    traj2 = simulate(scheme, x0, discrete, 0.05, 5.0)
    E2 = traj2.z(lin) - R
    assert np.abs(E2[-1]).max() < np.abs(E[-1]).max()   # the discrete feedforward cancels the forcing in Im B_h


def test_without_a_compiler_simulate_takes_the_honest_loop(ex, schemes, monkeypatch):
    monkeypatch.setenv("CC", "/nonexistent/cc")
    assert methods_for(schemes["forward"], ex.controller) == ("compiled", "linear", "step")
    with pytest.warns(fd.errors.CompilationWarning, match="CC='/nonexistent/cc' is not found"):
        traj = simulate(schemes["forward"], ex.x0, ex.controller, 0.01, 0.2)
    assert traj.method == "step" and traj.ok


# --- declared domains, the user's exceptions, stability -------------------------------------------

P1, X2, U1 = sp.Symbol("p1", positive=True), sp.Symbol("x2", real=True), sp.Symbol("u", real=True)


@pytest.fixture(scope="module")
def pole():
    """A positive state with a pole at p1 = 0 that an Euler step from (0.05, −1) jumps across."""
    s = fd.ControlAffineSystem([P1, X2], [X2, 1 / P1], [[0], [1]], [U1], name="pole")
    lin = fd.linearize_by_outputs(s, [P1])
    return s, lin, LinearLaw([[-1.0, -2.0]], lin)


@pytest.mark.parametrize("kind,method", [("euler", "compiled"), ("euler", "step"), ("forward", "compiled"),
                                         ("forward", "linear"), ("forward", "step")])
def test_a_step_across_the_domain_boundary_is_named(pole, kind, method):
    s, lin, law = pole
    scheme = (fd.euler_discretization(s, 0.1) if kind == "euler"
              else fd.fl_discretization(lin, fd.forward_euler_map(), 0.1))
    with pytest.raises(LeftDomainError) as info:
        simulate(scheme, [0.05, -1.0], law, T=1.0, method=method)
    err = info.value
    assert err.k == 1 and err.state[0] == pytest.approx(-0.05)
    assert "(step k = 1)" in str(err) and "p1 > 0 fails (p1 is declared positive): p1 = -0.05" in str(err)
    assert err.partial.x.shape == (1, 2)   # only ξ_0 is kept: no state outside the domain


def test_a_batch_names_the_row_that_leaves_the_domain(pole):
    s, lin, law = pole
    traj = simulate(fd.euler_discretization(s, 0.1), [[1.0, 0.0], [0.05, -1.0]], law, T=1.0, on_failure="return")
    (f,) = traj.failures
    assert f.row == 1 and f.k == 1 and "p1 = -0.05" in f.message
    assert np.all(traj.x[0, :, 0] > 0) and np.isnan(traj.x[1, 1:]).all()


def test_a_square_root_argument_is_a_domain():
    q, v, u = sp.symbols("q v u", real=True)   # q is not declared: sqrt(q) declares q ≥ 0
    tank = fd.ControlAffineSystem([q, v], [v, -sp.sqrt(q)], [[0], [1]], [u], name="root")
    scheme = fd.euler_discretization(tank, 0.1)
    with pytest.raises(LeftDomainError, match=r"q ≥ 0 fails \(the argument of sqrt\(q\)\): q = -0.05"):
        simulate(scheme, [0.05, -1.0], lambda xi: np.zeros(1), T=1.0)


def test_the_users_controller_errors_propagate_unchanged(pole):
    s, _, _ = pole
    scheme = fd.euler_discretization(s, 0.1)

    class Broken(Exception):
        pass

    def controller(xi):
        raise Broken("the user's own bug")
    with pytest.raises(Broken, match="the user's own bug"):
        simulate(scheme, [1.0, 0.0], controller, T=1.0)
    with pytest.raises(ZeroDivisionError):
        simulate(scheme, [1.0, 0.0], lambda xi: [1 / float(xi[1])], T=1.0)   # ξ_0 has x2 = 0


def test_a_step_beyond_the_stable_range_warns(ex, schemes):
    with pytest.warns(fd.errors.StabilityWarning, match=r"h = 1e\+06 exceeds the largest stable step h\* = 0.2219"):
        traj = simulate(schemes["forward"], ex.x0, ex.controller, 1e6, 1e7, on_failure="return")
    assert not traj.ok
    with warnings.catch_warnings():
        warnings.simplefilter("error", fd.errors.StabilityWarning)
        assert simulate(schemes["forward"], ex.x0, ex.controller, 0.01, 1.0).ok


def monod_chemostat():
    """The Monod chemostat: biomass X and substrate S (both positive), dilution rate D, output
    X/(S_f − S) − r; the parameters stay symbolic."""
    X, S = sp.symbols("X S", positive=True)
    D = sp.Symbol("D", real=True)
    mu_m, K_s, Y, S_f, r = sp.symbols("mu_m K_s Y S_f r", positive=True)
    mu = mu_m * S / (K_s + S)
    system = fd.ControlAffineSystem([X, S], [mu * X, -mu * X / Y], [[-X], [S_f - S]], [D],
                                    params=[mu_m, K_s, Y, S_f, r], name="Monod chemostat")
    return system, X / (S_f - S) - r, {"mu_m": 1.0, "K_s": 0.5, "Y": 0.5, "S_f": 2.0}


@pytest.fixture(scope="module")
def monod():
    system, y, params = monod_chemostat()
    lin = fd.linearize_by_outputs(system, [y])
    return system, lin, LinearLaw([[-2.0, -3.0]], lin), params


@pytest.mark.parametrize("r,text", [(0.6, "stalls|singular set"), (0.3, "reaches the boundary S = 0")])
def test_the_monod_reference_stops_at_the_edge_of_its_domain(monod, r, text):
    # r > Y: the loop heads for washout (X → 0, S → S_f), where the law blows up: it meets the
    # singular set X = Y(S_f − S) of Φ or creeps towards it (the reference then stalls); r < Y: S
    # reaches 0. Either way a named error, where solve_ivp alone would creep for minutes.
    system, lin, law, params = monod
    with pytest.raises(LeftDomainError, match=text) as info:
        reference_trajectory(system, law, [0.3, 1.2], np.linspace(0, 20, 201), params={**params, "r": r})
    assert 0 < info.value.t < 20


@pytest.mark.parametrize("r,text", [(0.3, r"S > 0 fails \(S is declared positive\): S = -0.8048"),
                                    (0.6, r"X > 0 fails \(X is declared positive\): X = -0.3301")])
def test_the_monod_discrete_loop_stops_where_a_concentration_turns_negative(monod, r, text):
    system, lin, law, params = monod
    for method in ("compiled", "step"):
        with pytest.raises(LeftDomainError, match=text) as info:
            simulate(fd.euler_discretization(system, 0.1), [0.3, 1.2], law, T=20.0, params={**params, "r": r},
                     method=method)
        assert info.value.k == 1
