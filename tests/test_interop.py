"""fldisc.interop: schemes, systems and laws as python-control NonlinearIOSystems.

The round trip: ``control.input_output_response`` on the closed loop reproduces ``fd.simulate``
to 1e-10 on several gallery systems (with and without parameters, explicit and implicit
schemes, gain and tracking laws). Skipped, with the install command, where python-control is
missing; ``make test`` installs it (the ``test`` extra)."""

import sys

import numpy as np
import pytest
import sympy as sp

import fldisc as fd
from fldisc import errors as E

SKIP_WHY = "python-control is not installed: pip install -e '.[test]' (or pip install control)"
TOL = 1e-10


@pytest.fixture(scope="module")
def ct():
    return pytest.importorskip("control", reason=SKIP_WHY)


def _law(ex, kind):
    """The example's law as fd.simulate takes it on the scheme ``kind``."""
    return fd.LinearLaw(ex.controller.K) if kind == "lifted midpoint" else ex.controller


CASES = [("paper Example 1", "euler"), ("paper Example 1", "lifted forward"), ("paper Example 1", "lifted midpoint"),
         ("flexible joint", "euler"), ("flexible joint", "lifted forward"), ("flexible joint", "lifted midpoint"),
         ("two tanks", "lifted forward"), ("unicycle", "lifted midpoint"), ("PVTOL", "lifted forward"),
         ("kinematic car", "euler")]


@pytest.mark.parametrize("name,kind", CASES, ids=[f"{n}, {k}" for n, k in CASES])
def test_closed_loop_reproduces_simulate(ct, name, kind):
    ex = fd.examples.GALLERY[name]()
    scheme, law = ex.scheme(kind), _law(ex, kind)
    params = dict(ex.params) or None
    traj = fd.simulate(scheme, ex.x0, law, T=40 * ex.h, params=params)
    loop = fd.interop.closed_loop(scheme, law, params=params)
    assert loop.dt == ex.h and loop.ninputs == 0 and loop.nstates == scheme.n
    resp = ct.input_output_response(loop, traj.t, 0, initial_state=ex.x0)
    assert np.max(np.abs(resp.states.T - traj.x)) < TOL
    assert np.max(np.abs(resp.outputs.T - traj.x)) < TOL


def test_the_scheme_and_the_law_interconnected(ct):
    """The same loop by control.interconnect of discrete_to_control and law_to_control (signals
    connected by name), on a system with parameters and on one without."""
    for name in ("flexible joint", "paper Example 1"):
        ex = fd.examples.GALLERY[name]()
        scheme = ex.scheme("lifted forward")
        params = dict(ex.params) or None
        plant = fd.interop.to_control(scheme, params=params)
        law = fd.interop.law_to_control(scheme, ex.controller, params=params)
        assert plant.dt == law.dt == ex.h
        assert plant.input_labels == law.output_labels == [s.name for s in scheme.u]
        assert plant.output_labels == law.input_labels == plant.state_labels == [s.name for s in scheme.x]
        loop = ct.interconnect([plant, law], inputs=[], outputs=plant.output_labels)
        traj = fd.simulate(scheme, ex.x0, ex.controller, T=40 * ex.h, params=params)
        resp = ct.input_output_response(loop, traj.t, 0, initial_state=ex.x0)
        assert np.max(np.abs(resp.states.T - traj.x)) < TOL


def test_a_tracking_law_reads_the_time(ct):
    """The unicycle tracking a figure eight: the law's offsets come from the time python-control
    passes, t_k = kh."""
    ex = fd.examples.unicycle()
    lin, t = ex.linearization, sp.Symbol("t", real=True)
    law = fd.simulation.TrackingLaw(ex.controller.K, [sp.sin(t / 2), sp.sin(t) / 2], t, linearization=lin)
    x0 = fd.simulation.initial_state(lin, law.z_reference(lin, [0.0])[0] + 0.05, ex.x0)
    for kind in ("lifted forward", "euler"):
        scheme = ex.scheme(kind)
        traj = fd.simulate(scheme, x0, law, T=2.0)
        resp = ct.input_output_response(fd.interop.closed_loop(scheme, law), traj.t, 0, initial_state=x0)
        assert np.max(np.abs(resp.states.T - traj.x)) < TOL


def test_one_step_is_the_schemes_step(ct):
    ex = fd.examples.pvtol()
    for kind in ("euler", "lifted forward", "lifted midpoint"):
        scheme = ex.scheme(kind)
        io = fd.interop.to_control(scheme, params=ex.params)
        mu = np.array([0.3, -0.2])
        np.testing.assert_array_equal(io.updfcn(0.0, ex.x0, mu, io.params), scheme.step(ex.x0, mu, params=ex.params))


def test_parameters_are_python_controls_params(ct):
    """Parameter values become the system's params by name: input_output_response(params=…)
    changes them, like fd.simulate(params=…); a missing value is a ParameterError."""
    ex = fd.examples.flexible_joint()
    scheme = ex.scheme("euler")
    io = fd.interop.to_control(scheme, params=ex.params)
    assert io.params == {s.name: v for s, v in ex.params.items()}
    other = {**{s.name: v for s, v in ex.params.items()}, "k": 5.0}
    traj = fd.simulate(scheme, ex.x0, fd.examples.flexible_joint(k=5.0).controller, T=0.2, params=other)
    loop = fd.interop.closed_loop(scheme, fd.examples.flexible_joint(k=5.0).controller, params=other)
    resp = ct.input_output_response(loop, traj.t, 0, initial_state=ex.x0)
    assert np.max(np.abs(resp.states.T - traj.x)) < TOL
    law = fd.LinearLaw(ex.controller.K, ex.linearization)
    base = fd.interop.closed_loop(scheme, law, params=ex.params)
    again = ct.input_output_response(base, traj.t, 0, initial_state=ex.x0, params={"k": 5.0})
    moved = fd.simulate(scheme, ex.x0, law, T=0.2, params=other)
    assert np.max(np.abs(again.states.T - moved.x)) < TOL
    with pytest.raises(E.ParameterError, match="parameter"):
        fd.interop.to_control(scheme)


def test_the_continuous_system(ct):
    """to_control of a ControlAffineSystem gives dt = 0 and f + gu; its continuous closed loop under
    the linearizing law agrees with the continuous reference of fldisc."""
    ex = fd.examples.flexible_joint()
    io = fd.interop.to_control(ex.system, params=ex.params)
    assert io.dt == 0 and io.state_labels == [s.name for s in ex.system.x]
    assert io.input_labels == ["u"]
    x, u = np.array([0.3, -0.1, 0.2, 0.4]), np.array([0.7])
    expected = np.array(ex.system.rhs.subs({**dict(zip(ex.system.x, x)), ex.system.u[0]: u[0], **ex.params}),
                        dtype=float)[:, 0]
    np.testing.assert_allclose(io.updfcn(0.0, x, u, io.params), expected, rtol=1e-14)
    law = ex.controller
    fb = ct.nlsys(None, lambda t, x_, u_, p: law(u_), inputs=io.state_labels, outputs=io.input_labels)
    loop = ct.interconnect([io, fb], inputs=[], outputs=io.state_labels)
    t = np.linspace(0.0, 1.0, 21)
    resp = ct.input_output_response(loop, t, 0, initial_state=ex.x0, solve_ivp_method="DOP853",
                                    solve_ivp_kwargs={"rtol": 1e-12, "atol": 1e-14})
    ref = fd.reference_trajectory(ex.system, law, ex.x0, t)
    assert np.max(np.abs(resp.states.T - ref.x)) < 1e-9


def test_bad_input_is_named(ct):
    h = sp.Symbol("h", positive=True)
    ex = fd.examples.paper_example()
    symbolic = fd.euler_discretization(ex.extended, h)
    with pytest.raises(E.StepSizeError, match="symbolic step"):
        fd.interop.to_control(symbolic)
    assert fd.interop.to_control(symbolic, h=0.05).dt == 0.05
    with pytest.raises(E.InvalidInputError, match="to_control: expected a ControlAffineSystem or a DiscreteSystem"):
        fd.interop.to_control(ex.controller)
    with pytest.raises(E.InvalidInputError, match="Example 1.*scheme only"):
        fd.interop.to_control(ex.system, h=0.05)
    with pytest.raises(E.InvalidInputError, match="discrete_to_control"):
        fd.interop.discrete_to_control(ex.extended)
    with pytest.raises(E.InvalidInputError, match="continuous_to_control"):
        fd.interop.continuous_to_control(symbolic)
    with pytest.raises(E.InvalidInputError, match="controller"):
        fd.interop.closed_loop(ex.scheme("euler"), 3)


def test_without_python_control_the_error_says_what_to_install(monkeypatch):
    monkeypatch.setitem(sys.modules, "control", None)      # import control now raises ImportError
    ex = fd.examples.paper_example()
    for call in (lambda: fd.interop.to_control(ex.scheme("euler")), lambda: fd.interop.to_control(ex.extended),
                 lambda: fd.interop.closed_loop(ex.scheme("euler"), ex.controller)):
        with pytest.raises(E.MissingDependencyError, match="pip install") as info:
            call()
        assert isinstance(info.value, ImportError) and isinstance(info.value, E.FldiscError)
