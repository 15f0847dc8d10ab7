"""Trust on any system: parameters, symbol hygiene, angles, ranks inside the domain, the singular
set, immutability and the derived work each object keeps, and answers that are never vacuous,
each shown on a small system with its correct answer."""

import subprocess
import sys
import threading
import time
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pytest
import sympy as sp

import fldisc as fd
from fldisc._frozen import Memo
from fldisc.errors import (DomainError, LeftDomainError, ParameterError, SingularPointError, SymbolClashError,
                           UndecidedError)

h = sp.Symbol("h", positive=True)
x1, x2, u = sp.symbols("x1 x2 u", real=True)
b = sp.Symbol("b", positive=True)


@pytest.fixture(scope="module")
def pendulum_b():
    """The issue's P: dx/dt = (x2, −sin x1) + (0, b)u with a declared parameter b."""
    return fd.ControlAffineSystem([x1, x2], [x2, -sp.sin(x1)], [[0], [b]], [u], params=[b], name="P")


# --- parameters -------------------------------------------------------------------------------

def test_parameters_reach_every_numeric_path(pendulum_b):
    P = pendulum_b
    lin = fd.linearize_by_outputs(P, [x1])
    scheme = fd.fl_discretization(lin, fd.forward_euler_map(), h)
    assert scheme.verify(params={b: 2.0})
    assert scheme.verify(params={"b": 0.5}, at=[0.3, -0.1])
    assert fd.linearize_by_outputs(P, [x1], at=[0.1, 0.0]) is lin          # generic b
    assert fd.linearize_by_outputs(P, [x1], at=[0.1, 0.0], params={b: 2}) is lin
    K = [[-1.0, -2.0]]
    law = fd.LinearLaw(K, lin, params={b: 2.0})
    mu = law([0.3, 0.1])
    expected = (np.sin(0.3) + (-1.0 * 0.3 - 2.0 * 0.1)) / 2.0   # u = (v + sin x1)/b
    np.testing.assert_allclose(mu, [expected], rtol=1e-14)
    np.testing.assert_allclose(lin.controller(K, params={b: 2.0})([0.3, 0.1]), [expected], rtol=1e-14)
    lin.check_regular([0.3, 0.1], params={b: 2.0})
    traj = fd.simulate(scheme, [0.3, 0.1], law, 0.01, 1.0)
    assert traj.ok and traj.pv == (2.0,)
    np.testing.assert_allclose(traj.z(lin), traj.x, rtol=0, atol=0)    # Φ is the identity here
    assert fd.static_fl_test(P, at=[0.1, 0.0])
    assert fd.static_fl_test(P, at=[0.1, 0.0], params={b: 3})


def test_a_missing_parameter_is_named(pendulum_b):
    P = pendulum_b
    lin = fd.linearize_by_outputs(P, [x1])
    scheme = fd.fl_discretization(lin, fd.forward_euler_map(), h)
    for call in (lambda: scheme.verify(), lambda: lin.check_regular([0.1, 0.0]),
                 lambda: fd.simulate(scheme, [0.3, 0.1], fd.LinearLaw([[-1, -2]], lin), 0.01, 1.0),
                 lambda: lin.controller([[-1, -2]]), lambda: lin.phi_numeric([0.1, 0.2])):
        with pytest.raises(ParameterError, match="parameter.*b"):
            call()
    with pytest.raises(ParameterError, match="'c' is not a parameter"):
        lin.check_regular([0.1, 0.0], params={"c": 1.0})
    with pytest.raises(ParameterError, match="declared positive"):
        lin.check_regular([0.1, 0.0], params={b: -1.0})
    with pytest.raises(ParameterError, match="not finite"):
        lin.check_regular([0.1, 0.0], params={b: float("nan")})
    law = fd.LinearLaw([[-1, -2]], lin, params={b: 1.0})
    with pytest.raises(ParameterError, match="differ"):
        fd.simulate(scheme, [0.3, 0.1], law, 0.01, 1.0, params={b: 2.0})


# --- symbol hygiene ---------------------------------------------------------------------------

def test_a_state_named_h_is_not_the_step():
    ex = fd.examples.lander()
    hs = ex.system.x[0]
    assert hs.name == "h"
    euler = fd.euler_discretization(ex.system, 0.01)
    assert euler.h != hs and euler.h.name != "h"
    g, H = 1.6, 10.0
    step = euler.step([100.0, 0.0], [1.0], params=ex.params)
    np.testing.assert_allclose(step, [100.0, 0.01 * (np.exp(-100 / H) - g)], rtol=1e-14)
    with pytest.raises(SymbolClashError, match="also a state"):
        fd.euler_discretization(ex.system, sp.Symbol("h", positive=True))


def test_a_positive_state_named_h_leaves_its_domain_by_name():
    h = sp.Symbol("h", positive=True)
    v1, z1, u = sp.symbols("v1 z1 u", real=True)
    drop = fd.ControlAffineSystem([h, v1, z1], [v1, -1, sp.sqrt(h)], [[0], [1], [0]], [u], name="drop")
    assert [c.text for c in drop.domain] == ["h > 0"]   # sqrt(h) ≥ 0 follows from h > 0
    scheme = fd.euler_discretization(drop, 0.5)   # the step is not the state h
    with pytest.raises(LeftDomainError, match=r"h > 0 fails \(h is declared positive\): h = -0.5") as info:
        fd.simulate(scheme, [0.5, -2.0, 0.0], lambda xi: [0.0], T=5.0)
    assert info.value.k == 1 and info.value.state.tolist() == [-0.5, -2.5, 0.5 * np.sqrt(0.5)]
    with pytest.raises(DomainError, match="h > 0 fails"):
        fd.simulate(scheme, [-0.5, 0.0, 0.0], lambda xi: [0.0], T=5.0)


def test_the_users_step_symbol_is_kept(paper):
    dt = sp.Symbol("dt", positive=True)
    euler = fd.euler_discretization(paper.extended, dt)
    assert euler.h is dt and dt in euler.F.free_symbols
    assert fd.fl_discretization(paper.linearization, fd.midpoint_map(), dt).h is dt


def test_states_named_like_the_new_inputs():
    ex = fd.examples.two_masses()
    lin = ex.linearization
    names = {s.name for s in ex.system.x}
    assert {"p1", "v1"} <= names and not {s.name for s in lin.v} & names
    assert lin.verify()
    # the feedback is α(x) + β(x)v in the new input v, kept apart from the state v1
    fb, v = lin.feedback[0], lin.v[0]
    assert sp.simplify(sp.diff(fb, v) - lin.beta[0, 0]) == 0
    assert sp.simplify(fb.subs(v, 0) - lin.alpha[0]) == 0
    law = ex.controller
    point = np.array([0.3, -0.2, -0.1, 0.4])
    z = lin.phi_numeric(point, params=ex.params)
    a = float(lin.alpha[0].subs({**dict(zip(ex.system.x, point)), **ex.params}))
    beta = float(lin.beta[0, 0].subs({**dict(zip(ex.system.x, point)), **ex.params}))
    np.testing.assert_allclose(law(point), [a + beta * (law.K @ z)[0]], rtol=1e-12)


def test_states_named_like_the_linear_coordinates():
    ex = fd.examples.curved_chain(3)
    lin = ex.linearization
    assert [s.name for s in ex.system.x] == ["z1", "z2", "z3"] and [s.name for s in lin.z] == ["z_1", "z_2", "z_3"]
    inv = lin.inverse_expr([0.2, 0.1, -0.3])
    z0 = lin.phi_numeric([0.2, 0.1, -0.3])
    back = [float(e.subs(dict(zip(lin.z, z0)))) for e in inv]
    np.testing.assert_allclose(back, [0.2, 0.1, -0.3], atol=1e-13)


# --- angles never wrap -----------------------------------------------------------------------

def test_the_unicycle_angle_is_continuous_and_all_methods_agree():
    ex = fd.examples.unicycle()
    scheme = ex.scheme("lifted forward", 0.05)
    law = ex.linearization.controller([[-1, -0.5, 0, 0], [0, 0, -1, -0.5]])
    runs = {m: fd.simulate(scheme, ex.x0, law, 0.05, 20.0, method=m) for m in fd.simulation.methods_for(scheme, law)}
    assert set(runs) == {"compiled", "linear", "step"}
    for traj in runs.values():
        np.testing.assert_allclose(traj.x, runs["step"].x, rtol=0, atol=1e-9)
        assert np.max(np.abs(np.diff(traj.x[:, 2]))) < 0.5                     # no 2π jump
    ref = fd.reference_trajectory(ex.extended, law, ex.x0, runs["compiled"])
    assert np.max(fd.global_error(runs["compiled"], ref)) < 1.0


def test_simulate_never_calls_sympy_solve(monkeypatch):
    ex = fd.examples.pvtol()
    scheme = fd.fl_discretization(ex.linearization, fd.forward_euler_map(), 0.01)

    def forbidden(*args, **kwargs):
        raise AssertionError("sympy.solve on the hot path")

    monkeypatch.setattr(sp, "solve", forbidden)
    monkeypatch.setattr(sp.solvers, "solve", forbidden)
    for method in fd.simulation.methods_for(scheme, ex.controller):
        assert fd.simulate(scheme, ex.x0, ex.controller, 0.01, 0.5, params=ex.params, method=method).ok


@pytest.mark.parametrize("name", [n for n, make in fd.examples.GALLERY.items() if make().is_linearizable])
def test_every_method_gives_the_same_trajectory(name):
    ex = fd.examples.GALLERY[name]()
    T = min(ex.T, 100 * ex.h)
    for kind in ("euler", "lifted forward", "lifted midpoint"):
        scheme = ex.scheme(kind)
        law = fd.LinearLaw(ex.controller.K) if kind == "lifted midpoint" else ex.controller
        runs = [fd.simulate(scheme, ex.x0, law, T=T, params=ex.params or None, method=m)
                for m in fd.simulation.methods_for(scheme, law)]
        for traj in runs:
            assert traj.ok
            np.testing.assert_allclose(traj.x, runs[-1].x, rtol=0, atol=1e-9, err_msg=f"{name}, {kind}, {traj.method}")


# --- ranks inside the domain -------------------------------------------------------------------

def test_ranks_are_decided_inside_the_domain():
    s = fd.ControlAffineSystem([x1, x2], [sp.sqrt(x1 - 20) * x2, 0], [[0], [1]], [u], name="root")
    v = fd.static_fl_test(s)
    assert v and "rank -1" not in v.reason
    assert fd.static_fl_test(s, at=[25, 1])
    lin = fd.linearize_by_outputs(s, [x1], at=[25, 1])
    assert lin.relative_degrees == (2,)
    with pytest.raises(DomainError, match=r"outside the system's declared domain: x1 - 20 ≥ 0 fails"):
        lin.check_regular([10, 1])
    nowhere = fd.ControlAffineSystem([x1, x2], [sp.asin(2 + x1**2) * x2, 0], [[0], [1]], [u], name="nowhere")
    with pytest.raises(UndecidedError, match="domain"):
        fd.static_fl_test(nowhere)


def test_positive_states_are_sampled_positive():
    ex = fd.examples.two_tanks()
    assert fd.static_fl_test(ex.system)
    assert ex.linearization.singular_set == ()
    with pytest.raises(DomainError, match=r"outside the system's declared domain: x1 > 0 fails"):
        ex.linearization.check_regular([0.0, 0.5], params=ex.params)   # the boundary of the domain


# --- the singular set -------------------------------------------------------------------------

def test_the_singular_set_lists_only_factors_that_can_vanish():
    assert fd.examples.exp_sqrt_chain().linearization.singular_set == ()
    assert [str(f) for f in fd.examples.pvtol().linearization.singular_set] == ["zeta1"]
    assert [str(f) for f in fd.examples.unicycle().linearization.singular_set] == ["v"]
    assert [str(f) for f in fd.examples.kinematic_car().linearization.singular_set] == ["v"]
    assert fd.examples.two_masses().linearization.singular_set == ()       # k + 3k3(p1 − p2)² > 0
    lin = fd.examples.paper_example().linearization
    assert len(lin.singular_set) == 1 and sp.expand(lin.singular_set[0] - (1 + lin.system.x[2] - lin.system.x[3] * lin.system.x[4])) == 0


def test_parameter_factors_are_reported_apart():
    c = sp.Symbol("c", real=True)
    s = fd.ControlAffineSystem([x1, x2], [x2, 0], [[0], [c]], [u], params=[c], name="gain c")
    lin = fd.linearize_by_outputs(s, [x1])
    assert lin.singular_set == () and lin.singular_parameters == (c,)
    with pytest.raises(SingularPointError, match="parameter factor c"):
        lin.check_regular([0.1, 0.2], params={c: 0.0})
    lin.check_regular([0.1, 0.2], params={c: 2.0})


def test_a_point_on_the_singular_set_is_named_for_every_gallery_system():
    cases = {"paper Example 1": [0.5, 0.2, -1.0, 0.0, 3.0], "PVTOL": [0, 0, 0.1, 0, 0, 0, 0.0, 0],
             "unicycle": [1.0, 0.0, 0.3, 0.0], "kinematic car": [0, 0, 0, 0, 0.0, 0]}
    for name, point in cases.items():
        ex = fd.examples.GALLERY[name]()
        with pytest.raises(SingularPointError, match="singular set"):
            fd.simulate(ex.scheme("lifted forward"), point, ex.controller, T=ex.h, params=ex.params or None)


# --- immutability, and derived work kept by its owner -----------------------------------------

def test_examples_and_results_are_immutable(paper):
    with pytest.raises(ValueError):
        paper.x0[0] = 99
    with pytest.raises(AttributeError):
        paper.h = 0.5
    with pytest.raises(TypeError):
        fd.examples.pvtol().params["epsilon"] = 1
    assert fd.examples.paper_example().x0[0] == 0.5
    with pytest.raises(AttributeError):
        paper.linearization.phi = None
    with pytest.raises(AttributeError):
        paper.extended.f = None
    traj = fd.simulate(paper.scheme("euler"), paper.x0, paper.controller, T=0.1)
    with pytest.raises(ValueError):
        traj.x[0, 0] = 1.0
    with pytest.raises(ValueError):
        paper.controller.K[0, 0] = 1.0


def test_an_examples_schemes_are_kept_by_the_example(paper):
    assert paper.scheme() is paper.scheme("lifted forward", paper.h)
    assert paper.scheme("euler", 0.02) is not paper.scheme("euler", 0.01)
    P = fd.ControlAffineSystem([x1, x2], [x2, -sp.sin(x1)], [[0], [b]], [u], params=[b], name="P")
    first = fd.examples.make_example(P, [x1], [0.3, 0.0], params={b: 2.0}, h=0.05, T=1.0, poles=[-1, -2])
    second = fd.examples.make_example(P, [x1], [0.3, 0.0], params={b: 3.0}, h=0.05, T=1.0, poles=[-1, -2])
    assert first.linearization is second.linearization                  # same outputs, same degrees
    assert first.scheme() is not second.scheme() and first.scheme() is first.scheme()


def test_the_gallery_remembers_a_bounded_number_of_examples():
    for name, factory in fd.examples.GALLERY.items():
        assert factory.cache_info().maxsize == fd.examples.FACTORY_CACHE, name


def test_relative_degrees_are_decided_for_each_operating_point():
    """The relative degrees are decided near ``at`` for every new (at, params); the
    linearization, which depends only on the outputs and the degrees, is shared."""
    P = fd.ControlAffineSystem([x1, x2], [x2, -sp.sin(x1)], [[0], [b]], [u], params=[b], name="P")
    reports = []

    def record(done, total, message):
        reports.append(message)

    def decided(**where):
        reports.clear()
        lin = fd.linearize_by_outputs(P, [x1], progress=record, **where)
        return lin, any("relative degree" in m for m in reports)

    generic, fresh = decided()
    assert fresh
    assert decided() == (generic, False)
    assert decided(at=[0.1, 0.0]) == (generic, True)
    assert decided(at=[0.1, 0.0]) == (generic, False)
    assert decided(at=[0.1, 0.0], params={b: 2.0}) == (generic, True)
    assert decided(at=[0.2, 0.0], params={b: 2.0}) == (generic, True)


def test_a_memo_computes_each_key_once_across_threads():
    memo, calls, barrier = Memo(), [], threading.Barrier(8)

    def slow():
        calls.append(1)
        time.sleep(0.05)
        return object()

    def ask():
        barrier.wait()
        return memo.get("key", slow)

    with ThreadPoolExecutor(8) as pool:
        values = list(pool.map(lambda _: ask(), range(8)))
    assert len(calls) == 1 and all(v is values[0] for v in values)
    with pytest.raises(ZeroDivisionError):
        memo.get("bad", lambda: 1 / 0)
    assert len(memo) == 1 and memo.get("bad", lambda: 2) == 2      # a failure is not stored


#: Run in a child process: clearing the caches of this one would make every later test rebuild
#: the gallery.
CLEAR_CACHES = """
import sys
import sympy as sp
import fldisc as fd

x1, x2, u = sp.symbols("x1 x2 u", real=True)
b = sp.Symbol("b", positive=True)
P = fd.ControlAffineSystem([x1, x2], [x2, -sp.sin(x1)], [[0], [b]], [u], params=[b], name="P")
lin = fd.linearize_by_outputs(P, [x1], at=[0.1, 0.0])
ex = fd.examples.kinematic_car()
scheme = ex.scheme("euler")
fd.clear_caches()
assert fd.examples.kinematic_car() is not ex
assert ex.scheme("euler") is not scheme and ex.scheme("euler") is ex.scheme("euler")
assert fd.linearize_by_outputs(P, [x1], at=[0.1, 0.0]) is not lin
fd.clear_caches()
kept = [(name, value.__name__) for name, module in list(sys.modules.items())
        if name.startswith("fldisc") and module is not None
        for value in vars(module).values()
        if hasattr(value, "cache_info") and str(getattr(value, "__module__", "")).startswith("fldisc")
        and value.cache_info().currsize]
assert not kept, kept
print("cleared")
"""


def test_clear_caches_forgets_every_kept_value():
    done = subprocess.run([sys.executable, "-c", CLEAR_CACHES], capture_output=True, text=True, timeout=600)
    assert done.returncode == 0 and done.stdout.strip() == "cleared", done.stderr[-3000:]


# --- no vacuous answers -----------------------------------------------------------------------

def test_a_certificate_is_never_vacuous(paper):
    scheme = paper.scheme("lifted forward", h)
    with pytest.raises(fd.errors.InvalidInputError, match="samples"):
        scheme.verify(samples=0)
    zero = scheme.verify(feedback=lambda xi, v: np.zeros(2), at=paper.x0)
    assert not zero and zero.witness is not None
    assert scheme.verify(at=paper.x0, samples=1)
