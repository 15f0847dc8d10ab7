"""Bad input gets a named error, never a silent NaN: one row per public entry point and kind of
bad input, each asserting the specific exception and that the message names the object; and a
fuzz of the numeric entry points (no NaN or inf is ever returned without an exception)."""

import os
import tempfile

import numpy as np
import pytest
import sympy as sp
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.special import j0

import fldisc as fd
from fldisc import errors as E

x1, x2, u = sp.symbols("x1 x2 u", real=True)
h = sp.Symbol("h", positive=True)
EX = fd.examples.paper_example()
SYS, LIN = EX.extended, EX.linearization
FWD = fd.fl_discretization(LIN, fd.forward_euler_map(), 0.01)
MID = fd.fl_discretization(LIN, fd.midpoint_map(), 0.01)
EUL = fd.euler_discretization(SYS, 0.01)
TRAJ = fd.simulate(EUL, EX.x0, EX.controller, T=0.05)
LANDER = fd.examples.lander()
PEND = fd.ControlAffineSystem([x1, x2], [x2, -sp.sin(x1)], [[0], [1]], [u], name="pendulum")
NAN = float("nan")
PHI = sp.Function("phi")
P1 = sp.Symbol("p1", positive=True)   # a positive state with a pole at p1 = 0
POLE = fd.ControlAffineSystem([P1, x2], [x2, 1 / P1], [[0], [1]], [u], name="pole")
POLE_LAW = fd.LinearLaw([[-1.0, -2.0]], fd.linearize_by_outputs(POLE, [P1]))
DRAIN = fd.ControlAffineSystem([P1], [-1], [[1]], [u], name="drain")   # p1 reaches 0 at t = p1(0)
RELAY = fd.ControlAffineSystem([x1, x2], [x2 + sp.sign(x1) / 10, -x1], [[0], [1]], [u], name="relay")


def relay_run():
    lin = fd.linearize_by_outputs(RELAY, [x1])   # DΦ holds DiracDelta(x1), the derivative of sign
    return fd.simulate(fd.euler_discretization(RELAY, 0.01), [0.3, 0.0], fd.LinearLaw([[-1, -2]], lin), T=0.1)


def divide_by_zero(xi):
    return 1 / 0

ROWS = [
    # (id, call, exception, text the message must contain)
    ("system: x None", lambda: fd.ControlAffineSystem(None, [0], [[1]], [u]), E.NotSympyError, "x (states)"),
    ("system: x strings", lambda: fd.ControlAffineSystem(["x1"], [0], [[1]], [u]), E.NotSympyError, "Symbols"),
    ("system: f with I", lambda: fd.ControlAffineSystem([x1], [sp.I * x1], [[1]], [u]), E.InvalidInputError, "contains I"),
    ("system: f with nan", lambda: fd.ControlAffineSystem([x1], [sp.nan], [[1]], [u]), E.InvalidInputError, "contains nan"),
    ("system: f with zoo", lambda: fd.ControlAffineSystem([x1], [1 / sp.Integer(0) * x1], [[1]], [u]), E.InvalidInputError, "zoo"),
    ("system: float nan in f", lambda: fd.ControlAffineSystem([x1], [NAN], [[1]], [u]), E.NonFiniteError, "non-finite"),
    ("system: g shape", lambda: fd.ControlAffineSystem([x1, x2], [0, 0], [[1]], [u]), E.DimensionError, "g must be 2×1"),
    ("system: foreign symbol", lambda: fd.ControlAffineSystem([x1], [sp.Symbol("q")], [[1]], [u], name="S"), E.ForeignSymbolError, "S: f"),
    ("system: name", lambda: fd.ControlAffineSystem([x1], [0], [[1]], [u], name=3), E.InvalidInputError, "name"),
    ("compensator: w None", lambda: fd.DynamicCompensator(None, [], [], [0], [[1]], [u]), E.NotSympyError, "w (compensator"),
    ("extend: swapped", lambda: fd.extend(EX.compensator, EX.system), E.InvalidInputError, "extend: the first argument"),
    ("static_fl_test: None", lambda: fd.static_fl_test(None), E.InvalidInputError, "static_fl_test"),
    ("static_fl_test: at nan", lambda: fd.static_fl_test(PEND, at=[NAN, 0]), E.NonFiniteError, "static_fl_test: at[0]"),
    ("static_fl_test: at length", lambda: fd.static_fl_test(PEND, at=[0.1]), E.DimensionError, "static_fl_test: at has 1"),
    ("static_fl_test: params", lambda: fd.static_fl_test(LANDER.system, params={"q": 1}), E.ParameterError, "'q' is not a parameter"),
    ("linearize: swapped", lambda: fd.linearize_by_outputs([x1], PEND), E.InvalidInputError, "linearize_by_outputs"),
    ("linearize: outputs count", lambda: fd.linearize_by_outputs(SYS, [SYS.x[0]]), E.DimensionError, "1 outputs given"),
    ("linearize: foreign output", lambda: fd.linearize_by_outputs(PEND, [sp.Symbol("q")]), E.ForeignSymbolError, "outputs"),
    ("linearize: low degrees", lambda: fd.linearize_by_outputs(PEND, [x2]), E.RelativeDegreeError, "add up to 1"),
    ("linearize: at nan", lambda: fd.linearize_by_outputs(PEND, [x1], at=[0, NAN]), E.NonFiniteError, "at[1]"),
    ("linearize: at singular", lambda: fd.linearize_by_outputs(SYS, list(EX.outputs), at=[0.5, 0.2, -1.0, 0.0, 3.0]), E.SingularPointError, "singular set"),
    ("relative_degree: string", lambda: fd.relative_degree(PEND, "x1"), E.NotSympyError, "output"),
    ("lie_derivative: strings", lambda: fd.lie_derivative(x1, [x2, 0], ["x1", "x2"]), E.NotSympyError, "lie_derivative"),
    ("lie_derivative: order", lambda: fd.lie_derivative(x1, [x2, 0], [x1, x2], order=1.5), E.InvalidInputError, "order"),
    ("lie_derivative: dims", lambda: fd.lie_derivative(x1, [x2], [x1, x2]), E.DimensionError, "lie_derivative"),
    ("lie_bracket: dims", lambda: fd.lie_bracket([1, 0], [0], [x1, x2]), E.DimensionError, "lie_bracket"),
    ("ad: negative k", lambda: fd.ad([1, 0], [0, 1], [x1, x2], k=-1), E.InvalidInputError, "ad: k"),
    ("Distribution: strings", lambda: fd.Distribution([[1, 0]], ["a", "b"]), E.NotSympyError, "Distribution"),
    ("brunovsky: negative", lambda: fd.brunovsky([-1, 3]), E.InvalidInputError, "brunovsky"),
    ("brunovsky: empty", lambda: fd.brunovsky([]), E.InvalidInputError, "brunovsky"),
    ("brunovsky: string", lambda: fd.brunovsky("12"), E.InvalidInputError, "brunovsky"),
    ("theta_map: 2", lambda: fd.theta_map(2), E.InvalidInputError, "outside [0, 1]"),
    ("discretization_map_test: 2.5", lambda: fd.discretization_map_test(fd.midpoint_map(), 2.5), E.InvalidInputError, "dimension n"),
    ("discretization_map_test: None", lambda: fd.discretization_map_test(None, 2), E.InvalidInputError, "discretization_map_test"),
    ("lift_map: None", lambda: fd.lift_map(fd.midpoint_map(), None), E.InvalidInputError, "lift_map"),
    ("euler: h 0", lambda: fd.euler_discretization(PEND, 0), E.StepSizeError, "h = 0"),
    ("euler: h nan", lambda: fd.euler_discretization(PEND, NAN), E.StepSizeError, "not a positive finite"),
    ("euler: h symbol", lambda: fd.euler_discretization(PEND, sp.Symbol("k")), E.StepSizeError, "positive=True"),
    ("euler: h clash", lambda: fd.euler_discretization(LANDER.system, sp.Symbol("h", positive=True)), E.SymbolClashError, "also a state"),
    ("euler: None", lambda: fd.euler_discretization(None, 0.1), E.InvalidInputError, "euler_discretization"),
    ("fl: lin None", lambda: fd.fl_discretization(None, fd.forward_euler_map(), h), E.InvalidInputError, "Linearization"),
    ("fl: map None", lambda: fd.fl_discretization(LIN, None, h), E.InvalidInputError, "DiscretizationMap"),
    ("induced: not a map", lambda: fd.induced_scheme(PEND, fd.AffineMap(0, 2, "bad"), h), E.NotADiscretizationMapError, "axiom"),
    ("step: shape", lambda: EUL.step([1, 2], [0, 0]), E.DimensionError, "Euler scheme"),
    ("step: nan", lambda: EUL.step([NAN, 0, 0, 0, 0], [0, 0]), E.NonFiniteError, "not finite"),
    ("step: h 0", lambda: EUL.step(EX.x0, [0, 0], h=0), E.StepSizeError, "h = 0"),
    ("step: params", lambda: fd.euler_discretization(LANDER.system, 0.1).step([1, 0], [0]), E.ParameterError, "g"),
    ("certificate: samples 0", lambda: FWD.verify(samples=0), E.InvalidInputError, "samples"),
    ("certificate: h_value 0", lambda: FWD.verify(h_value=0), E.StepSizeError, "certificate"),
    ("certificate: at nan", lambda: FWD.verify(at=[NAN, 0, 0, 0, 0]), E.NonFiniteError, "certificate at"),
    ("certificate: at length", lambda: FWD.verify(at=[0, 0]), E.DimensionError, "certificate at"),
    ("certificate: at singular", lambda: FWD.verify(at=[0.5, 0.2, -1.0, 0.0, 3.0]), E.SingularPointError, "singular set"),
    ("certificate: feedback", lambda: FWD.verify(feedback="ours"), E.InvalidInputError, "feedback must be"),
    ("feedback: shape", lambda: MID.feedback([0, 0], [0, 0]), E.DimensionError, "ξ of shape"),
    ("check_regular: nan", lambda: LIN.check_regular([NAN, 0, 0, 0, 0]), E.NonFiniteError, "not finite"),
    ("check_regular: singular", lambda: LIN.check_regular([0.5, 0.2, -1.0, 0.0, 3.0]), E.SingularPointError, "singular set"),
    ("inverse: no preimage", lambda: LIN.inverse([0, 0, 0, 1, 1], guess=EX.x0), E.ConvergenceError, "Φ⁻¹"),
    ("inverse: nan", lambda: LIN.inverse([NAN, 0, 0, 1, 1], guess=EX.x0), E.NonFiniteError, "z = [nan"),
    ("controller: K shape", lambda: LIN.controller([[1, 2]]), E.DimensionError, "K (gain)"),
    ("controller: K nan", lambda: LIN.controller([[NAN] * 5] * 2), E.NonFiniteError, "non-finite"),
    ("pole_placement: count", lambda: LIN.pole_placement([-1, -2]), E.InvalidInputError, "pole_placement"),
    ("LinearLaw: K nan", lambda: fd.LinearLaw([[NAN, 0]]), E.NonFiniteError, "LinearLaw"),
    ("LinearLaw: lin", lambda: fd.LinearLaw([[1, 0]], 3), E.InvalidInputError, "LinearLaw"),
    ("simulate: None", lambda: fd.simulate(None, EX.x0, EX.controller, 0.01, 1.0), E.InvalidInputError, "simulate"),
    ("simulate: h 0", lambda: fd.simulate(FWD, EX.x0, EX.controller, 0, 1.0), E.StepSizeError, "simulate"),
    ("simulate: T", lambda: fd.simulate(FWD, EX.x0, EX.controller, 0.3, 1.0), E.HorizonError, "not a multiple"),
    ("simulate: x0 nan", lambda: fd.simulate(FWD, [NAN, 0, 0, 0, 0], EX.controller, 0.01, 1.0), E.NonFiniteError, "x0[0]"),
    ("simulate: x0 shape", lambda: fd.simulate(FWD, [0, 0], EX.controller, 0.01, 1.0), E.DimensionError, "initial condition"),
    ("simulate: x0 singular", lambda: fd.simulate(FWD, [0.5, 0.2, -1.0, 0.0, 3.0], EX.controller, 0.01, 1.0), E.SingularPointError, "singular set"),
    ("simulate: method", lambda: fd.simulate(FWD, EX.x0, EX.controller, 0.01, 1.0, method="fast"), E.InvalidInputError, "method"),
    ("simulate: keep", lambda: fd.simulate(FWD, EX.x0, EX.controller, 0.01, 1.0, keep=0), E.InvalidInputError, "keep"),
    ("simulate: controller", lambda: fd.simulate(FWD, EX.x0, 3, 0.01, 1.0), E.InvalidInputError, "controller"),
    ("simulate: bound", lambda: fd.simulate(FWD, EX.x0, EX.controller, 0.01, 1.0, bound_factor=0.5), E.InvalidInputError, "bound_factor"),
    ("simulate: params", lambda: fd.simulate(LANDER.scheme("euler"), LANDER.x0, fd.LinearLaw([[-1, -2]], LANDER.linearization), T=0.1), E.ParameterError, "no value"),
    ("reference: loop", lambda: fd.reference_trajectory(SYS, EX.controller, EX.x0, TRAJ, loop="exact"), E.InvalidInputError, "loop must be"),
    ("reference: grid", lambda: fd.reference_trajectory(SYS, EX.controller, EX.x0, [0.0]), E.InvalidInputError, "increasing"),
    ("reference: replay", lambda: fd.reference_trajectory(SYS, EX.controller, EX.x0, TRAJ.t, loop="replay"), E.InvalidInputError, "replay"),
    ("global_error: None", lambda: fd.global_error(None, TRAJ), E.InvalidInputError, "global_error"),
    ("observed_order: one", lambda: fd.simulation.observed_order([1.0], [0.1]), E.InvalidInputError, "at least two"),
    ("observed_order: zero", lambda: fd.simulation.observed_order([0.0, 1.0], [0.1, 0.2]), E.InvalidInputError, "positive"),
    ("closed_loop_matrix: euler", lambda: fd.simulation.closed_loop_matrix(EUL, EX.controller.K, 0.01), E.InvalidInputError, "FL scheme"),
    ("initial_state: nan", lambda: fd.simulation.initial_state(LIN, [NAN] * 5, EX.x0), E.NonFiniteError, "initial_state"),
    ("initial_state: no preimage", lambda: fd.simulation.initial_state(LIN, [0, 0, 0, 1, 1], EX.x0), E.DomainError, "outside the domain"),
    ("Example.scheme", lambda: EX.scheme("rk4"), E.InvalidInputError, "scheme must be"),
    ("grizzle_test: None", lambda: fd.grizzle_test(None), E.InvalidInputError, "grizzle_test"),
    ("system: undefined function in f", lambda: fd.ControlAffineSystem([x1], [PHI(x1)], [[1]], [u], name="S"), E.NotEvaluableError, "S: f holds phi(x1)"),
    ("system: undefined function in g", lambda: fd.ControlAffineSystem([x1], [0], [[1 + PHI(x1)]], [u], name="S"), E.NotEvaluableError, "S: g holds phi(x1)"),
    ("system: derivative of an undefined function", lambda: fd.ControlAffineSystem([x1], [PHI(x1).diff(x1)], [[1]], [u]), E.NotEvaluableError, "Derivative(phi(x1), x1)"),
    ("NonlinearSystem: undefined function", lambda: fd.NonlinearSystem([x1], [PHI(u)], [u], name="N"), E.NotEvaluableError, "N: F holds phi(u)"),
    ("extend: undefined function", lambda: fd.extend(PEND, fd.DynamicCompensator([sp.Symbol("w")], [PHI(x1)], [[1]], [sp.Symbol("w")], [[0]], [sp.Symbol("mu")])), E.NotEvaluableError, "phi(x1)"),
    ("simulate: DiracDelta from sign", relay_run, E.NotEvaluableError, "DiracDelta(x1) has no numeric value: DiracDelta is the derivative of sign"),
    ("simulate: x0 outside the domain", lambda: fd.simulate(fd.euler_discretization(POLE, 0.1), [-0.6, 0], POLE_LAW, T=1.0), E.DomainError, "p1 > 0 fails (p1 is declared positive): p1 = -0.6"),
    ("simulate: batch row outside the domain", lambda: fd.simulate(fd.euler_discretization(POLE, 0.1), [[0.6, 0], [-0.6, 0]], POLE_LAW, T=1.0), E.DomainError, "(batch row 1)"),
    ("reference: x0 outside the domain", lambda: fd.reference_trajectory(POLE, POLE_LAW, [-0.6, 0], [0.0, 1.0]), E.DomainError, "p1 > 0 fails"),
    ("reference: replay outside the domain", lambda: fd.reference_trajectory(POLE, None, [-0.6, 0], [0.0, 1.0], loop="replay", controls=[[0.0]]), E.DomainError, "p1 > 0 fails"),
    ("exact_step: x0 outside the domain", lambda: fd.simulation.exact_step(POLE, [-0.6, 0], [0], 0.1), E.DomainError, "p1 > 0 fails"),
    ("exact_step: the flow leaves the domain", lambda: fd.simulation.exact_step(DRAIN, [0.1], [0], 0.5), E.DomainError, "reaches the boundary p1 = 0 of its declared domain p1 > 0 (p1 is declared positive) at t = 0.1"),
    ("digital_loop: x0 outside the domain", lambda: fd.simulation.digital_loop(POLE, [-0.6, 0], POLE_LAW, 0.1, 1.0), E.DomainError, "p1 > 0 fails"),
    ("domain_violation: shape", lambda: POLE.domain_violation([1.0]), E.DimensionError, "pole: the point"),
    ("simulate: the controller's own error", lambda: fd.simulate(EUL, EX.x0, divide_by_zero, T=0.05), ZeroDivisionError, "division by zero"),
    ("digital_loop: the controller's own error", lambda: fd.simulation.digital_loop(EUL, EX.x0, divide_by_zero, T=0.05), ZeroDivisionError, "division by zero"),
]


@pytest.mark.parametrize("call,exc,text", [r[1:] for r in ROWS], ids=[r[0] for r in ROWS])
def test_bad_input_is_named(call, exc, text):
    with pytest.raises(exc) as info:
        call()
    assert text in str(info.value), str(info.value)
    assert "rank -1" not in str(info.value)


# --- fuzz: the numeric entry points never return NaN or inf silently -----------------------------

wild = st.one_of(st.floats(-1e3, 1e3), st.sampled_from([0.0, 1e12, -1e12, NAN, float("inf")]))

FUZZED = [
    # (id, call(x, v, h), whether it reads v, the errors a finite input may meet, the object its
    # messages name). An argument it reads that holds NaN or inf must raise NonFiniteError.
    ("phi", lambda x, v, hv: LIN.phi_numeric(x), False, (), SYS.name),
    ("inverse", lambda x, v, hv: LIN.inverse(x, guess=EX.x0), False, (E.ConvergenceError,), SYS.name),
    ("controller", lambda x, v, hv: EX.controller(x), False, (E.SingularPointError,), SYS.name),
    ("Euler step", lambda x, v, hv: EUL.step(x, v, h=hv), True, (), SYS.name),
    ("FL step", lambda x, v, hv: FWD.step(x, v, h=hv), True, (E.ConvergenceError,), SYS.name),
    ("feedback", lambda x, v, hv: MID.feedback(x, v, h=hv), True,
     (E.ConvergenceError, E.SingularPointError), SYS.name),
    ("simulate", lambda x, v, hv: fd.simulate(FWD, x, EX.controller, hv, 10 * hv, on_failure="return"),
     False, (E.SingularPointError,), "simulate"),
    ("simulate, linear law", lambda x, v, hv: fd.simulate(MID, x, fd.LinearLaw(EX.controller.K), hv, 5 * hv,
                                                          on_failure="return"),
     False, (E.SingularPointError,), "simulate"),
]


def _assert_finite(out):
    if isinstance(out, fd.Trajectory):
        good = out.x if not out.batch else out.x[~np.isnan(out.x).any(axis=-1)]
        assert np.all(np.isfinite(good)) and (out.ok or out.failures)
    else:
        assert np.all(np.isfinite(out)), out


@settings(max_examples=2 * settings.default.max_examples)   # 40 under the ci profile
@pytest.mark.parametrize("call,reads_v,errors,name", [r[1:] for r in FUZZED], ids=[r[0] for r in FUZZED])
@given(st.lists(wild, min_size=5, max_size=5), st.lists(wild, min_size=2, max_size=2),
       st.sampled_from([1e-3, 0.05, 0.3, 2.0]))
def test_numeric_entry_points_never_return_nan(call, reads_v, errors, name, x, v, hv):
    nonfinite = not np.all(np.isfinite(x)) or (reads_v and not np.all(np.isfinite(v)))
    try:
        out = call(x, v, hv)
    except E.FldiscError as err:
        message = str(err)
        if nonfinite:
            assert type(err) is E.NonFiniteError, f"{type(err).__name__}: {message}"
            assert "nan" in message or "inf" in message, message
        else:
            assert type(err) in errors, f"{type(err).__name__}: {message}"
        assert name in message, message
        return
    assert not nonfinite, f"accepted x = {x}, v = {v} and returned {out}"
    _assert_finite(out)


MORE_ROWS = [
    ("Distribution.contains: length", lambda: fd.Distribution([[1, 0, 0]], sp.symbols("a b c")).contains([1, 0]),
     E.DimensionError, "Distribution.contains"),
    ("inverse: z length", lambda: LIN.inverse([0.1], guess=EX.x0), E.DimensionError, "z has shape"),
    ("relative_degree: foreign", lambda: fd.relative_degree(PEND, x1 + sp.Symbol("c")), E.ForeignSymbolError, "output"),
    ("is_symmetric: 0", lambda: fd.is_symmetric(fd.midpoint_map(), 0), E.InvalidInputError, "dimension n"),
    ("params: key type", lambda: LANDER.linearization.check_regular([1, 0], params={1: 2}), E.ParameterError,
     "parameter keys"),
]


@pytest.mark.parametrize("call,exc,text", [r[1:] for r in MORE_ROWS], ids=[r[0] for r in MORE_ROWS])
def test_more_bad_input_is_named(call, exc, text):
    with pytest.raises(exc) as info:
        call()
    assert text in str(info.value), str(info.value)


# --- the fast path never fails a call: each failure of generated C warns and runs Python -------

PEND_LIN = fd.linearize_by_outputs(PEND, [x1])
PEND_LAW = fd.LinearLaw([[-1.0, -2.0]], PEND_LIN)


def _script(path, body):
    path.write_text("#!/bin/sh\n" + body + "\n")
    path.chmod(0o755)
    return str(path)


def _home_dev_null(mp, tmp):
    mp.delenv("FLDISC_CACHE", raising=False)
    mp.setenv("HOME", "/dev/null")
    mp.setattr(tempfile, "tempdir", str(tmp))


def _shared_cache(mp, tmp):
    (tmp / "shared").mkdir()
    os.chmod(tmp / "shared", 0o777)
    mp.setenv("FLDISC_CACHE", str(tmp / "shared"))
    mp.setattr(tempfile, "tempdir", str(tmp))


def _no_folder(mp, tmp):
    (tmp / "file").write_text("")
    mp.setenv("FLDISC_CACHE", str(tmp / "file" / "cache"))
    mp.setattr(tempfile, "tempdir", str(tmp / "file"))


def _hanging(mp, tmp):
    mp.setenv("CC", _script(tmp / "hang", "sleep 60"))
    mp.setenv("FLDISC_COMPILE_TIMEOUT", "0.5")


FAST_PATH_ROWS = [
    # (id, set-up of the environment, text of the warning, the method that ran)
    ("HOME=/dev/null", _home_dev_null, "Not a directory: '/dev/null/.cache/fldisc'", "compiled"),
    ("cache folder writable by others", _shared_cache, "writable by group or others", "compiled"),
    ("no usable cache folder", _no_folder, "no usable cache folder", "step"),
    ("CC=/bin/false", lambda mp, tmp: mp.setenv("CC", "/bin/false"), "no message, exit status 1", "step"),
    ("CC not found", lambda mp, tmp: mp.setenv("CC", "/nonexistent/cc"), "CC='/nonexistent/cc' is not found", "step"),
    ("CC that fails with a message", lambda mp, tmp: mp.setenv("CC", _script(tmp / "cc", "echo broken >&2; exit 3")), "broken", "step"),
    ("compiler that hangs", _hanging, "did not finish in 0.5 s", "step"),
]
HONEST = fd.simulate(fd.euler_discretization(PEND, 0.01), [0.3, 0.0], PEND_LAW, T=1.0, method="step")


NEEDS_CC = pytest.mark.skipif(fd.numeric.ccode.compiler() is None, reason="no C compiler on this machine")


@NEEDS_CC
@pytest.mark.parametrize("setup,text,method", [r[1:] for r in FAST_PATH_ROWS], ids=[r[0] for r in FAST_PATH_ROWS])
def test_the_fast_path_degrades_with_one_warning(setup, text, method, tmp_path, monkeypatch):
    monkeypatch.setenv("FLDISC_CACHE", str(tmp_path / "cache"))
    setup(monkeypatch, tmp_path)
    scheme = fd.euler_discretization(PEND, 0.01)   # a fresh scheme: nothing compiled yet
    with pytest.warns(E.CompilationWarning, match=text):
        traj = fd.simulate(scheme, [0.3, 0.0], PEND_LAW, T=1.0)
    assert traj.method == method and traj.ok
    np.testing.assert_allclose(traj.x, HONEST.x, rtol=0, atol=1e-12)


def test_the_digital_loop_degrades_with_one_warning(tmp_path, monkeypatch):
    monkeypatch.setenv("CC", "/bin/false")
    monkeypatch.setenv("FLDISC_CACHE", str(tmp_path))
    with pytest.warns(E.CompilationWarning, match="exit status 1"):
        traj = fd.simulation.digital_loop(fd.euler_discretization(PEND, 0.01), [0.3, 0.0], PEND_LAW, T=0.2)
    assert traj.method == "digital, step" and traj.ok


@NEEDS_CC
def test_a_function_c_lacks_runs_in_python_with_scipy(tmp_path, monkeypatch):
    monkeypatch.setenv("FLDISC_CACHE", str(tmp_path))
    bessel = fd.ControlAffineSystem([x1, x2], [x2, sp.besselj(0, x1)], [[0], [1]], [u], name="Bessel")
    law = fd.LinearLaw([[-1.0, -2.0]], fd.linearize_by_outputs(bessel, [x1]))
    scheme = fd.euler_discretization(bessel, 0.01)
    with pytest.warns(E.CompilationWarning, match="besselj"):
        traj = fd.simulate(scheme, [0.3, 0.0], law, T=0.5)
    honest = fd.simulate(scheme, [0.3, 0.0], law, T=0.5, method="step")
    assert traj.method == honest.method == "step"
    np.testing.assert_allclose(traj.x, honest.x, rtol=0, atol=0)
    mu = law.K @ np.array([0.3, 0.0]) - j0(0.3)   # one Euler step by hand: u = Kz − J0(x1)
    np.testing.assert_allclose(traj.x[1], [0.3, 0.01 * (j0(0.3) + mu[0])], rtol=1e-12)
