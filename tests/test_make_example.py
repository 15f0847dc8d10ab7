"""fd.examples.make_example: an Example of a user's own system, with named errors."""

import numpy as np
import pytest
import sympy as sp

import fldisc as fd
from fldisc.errors import (DimensionError, DomainError, HorizonError, InvalidInputError, NonFiniteError,
                           ParameterError, RelativeDegreeError, SingularPointError, StepSizeError)

x1, x2, u = sp.symbols("x1 x2 u", real=True)
a, b = sp.symbols("a b", positive=True)
PEND = fd.ControlAffineSystem([x1, x2], [x2, -a * sp.sin(x1)], [[0], [b]], [u], params=[a, b],
                              name="pendulum")
VALUES = {"a": 1.0, "b": 2.0}


def pendulum(**kw):
    args = dict(params=VALUES, h=0.05, T=5.0, poles=[-1, -2])
    args.update(kw)
    return fd.examples.make_example(PEND, [x1], [0.3, 0.0], **args)


def maglev():
    gap = sp.Symbol("x1", positive=True)
    speed, current, volt = sp.symbols("x2 x3 u", real=True)
    g, c, R, L, r = sp.symbols("g c R L r", positive=True)
    system = fd.ControlAffineSystem([gap, speed, current], [speed, g - c * current**2 / gap**2, -R * current / L],
                                    [[0], [0], [1 / L]], [volt], params=[g, c, R, L, r], name="maglev")
    return system, gap - r, {g: 9.81, c: 1.0, R: 1.0, L: 0.1, r: 0.5}


def test_pendulum_with_a_parameter():
    ex = pendulum(angles=[x1])
    assert isinstance(ex, fd.examples.Example) and ex.is_linearizable
    assert ex.system is PEND and ex.extended is PEND and ex.compensator is None
    assert dict(ex.params) == {a: 1.0, b: 2.0} and ex.poles == (-1, -2) and ex.angles == (x1,)
    np.testing.assert_allclose(ex.controller.K, [[-2.0, -3.0]])
    assert ex.x0.tolist() == [0.3, 0.0] and not ex.x0.flags.writeable
    assert ex.name == "pendulum" and "x1" in ex.description
    traj = fd.simulate(ex.scheme(), ex.x0, ex.controller, T=ex.T, params=ex.params)
    assert traj.ok and abs(traj.x[-1, 0]) < 0.05        # poles −1, −2: settled after 5 s
    single = fd.examples.make_example(PEND, x1, [0.3, 0.0], params=VALUES, poles=[-1, -2])
    assert single.outputs == (x1,) and single.linearization is ex.linearization


def test_the_explorer_runs_on_a_users_example():
    system, y, values = maglev()
    ex = fd.examples.make_example(system, [y], [0.6, 0.0, 1.8], params=values, h=0.01, T=3.0,
                                  poles=[-3, -4, -5])
    E = fd.widgets.Explorer(ex, draw=False)
    assert [k for k in E.controls][:3] == ["h", "scheme", "k1"] and "x3" in E.controls
    view = E.update(h=0.02)
    assert view.ok and view.traj.steps == 150 and view.error.max() < 0.05
    on_singular_set = E.update(h=0.02, x3=0.0)
    assert not on_singular_set.ok and "singular set" in on_singular_set.message
    live = fd.widgets.explorer(ex)
    assert type(live.widget()).__name__ == "VBox" and live.current.ok
    assert sorted(live.values()) == sorted(live.controls)


def test_a_gain_instead_of_poles_and_the_gallery_built_the_same_way():
    ex = fd.examples.unicycle()
    mine = fd.examples.make_example(ex.extended, ex.outputs, ex.x0, h=ex.h, T=ex.T,
                                    gain=ex.controller.K, angles=ex.angles)
    assert mine.system is ex.system and mine.compensator is ex.compensator
    assert mine.linearization is ex.linearization and mine.poles == ()
    np.testing.assert_array_equal(mine.controller.K, ex.controller.K)
    with_comp = fd.examples.make_example(ex.system, ex.outputs, ex.x0, compensator=ex.compensator,
                                         h=ex.h, T=ex.T, poles=ex.poles)
    assert with_comp.extended == ex.extended and with_comp.poles == ex.poles
    np.testing.assert_allclose(with_comp.controller.K, ex.controller.K)


def test_symbols_named_like_ours():
    h, v1, z1 = sp.symbols("h v1 z1", real=True)
    k = sp.Symbol("k", positive=True)
    system = fd.ControlAffineSystem([h, v1, z1], [v1, z1, -k * sp.sin(h)], [[0], [0], [1]], [u], params=[k],
                                    name="named like ours")
    found = fd.find_linearizing_output(system)
    ex = fd.examples.make_example(system, [found.output], [0.2, 0.0, 0.0], params={k: 1.0}, h=0.02, T=4.0,
                                  poles=-2)
    assert found.output == h and ex.linearization.relative_degrees == (3,)
    assert ex.scheme().h != h                       # the scheme's step is a fresh symbol
    view = fd.widgets.Explorer(ex, draw=False).update(h=0.05)
    assert view.ok


@pytest.mark.parametrize("kw, error, words", [
    (dict(params={"a": 1.0}), ParameterError, "b"),
    (dict(params=None), ParameterError, "a, b"),
    (dict(params={**VALUES, "c": 1.0}), ParameterError, "'c' is not a parameter"),
    (dict(params={"a": 1.0, "b": -2.0}), ParameterError, "declared positive"),
    (dict(h=0.0), StepSizeError, "h = 0.0"),
    (dict(h=-0.1), StepSizeError, "positive"),
    (dict(h="0.1"), StepSizeError, "positive number"),
    (dict(T=float("inf")), HorizonError, "T = inf"),
    (dict(T=1.01), HorizonError, "not a multiple"),
    (dict(poles=None), InvalidInputError, "exactly one of poles= "),
    (dict(gain=[[-1.0, -2.0]]), InvalidInputError, "exactly one of poles= "),
    (dict(poles=[-1, -2, -3]), InvalidInputError, "give 2 finite poles"),
    (dict(poles=None, gain=[[-1.0, -2.0, -3.0]]), DimensionError, "K"),
    (dict(poles=None, gain=[[-1.0, np.nan]]), NonFiniteError, "non-finite"),
    (dict(angles=[u]), InvalidInputError, "the angle u is not a state"),
])
def test_bad_input_gets_a_named_error(kw, error, words):
    with pytest.raises(error) as info:
        pendulum(**kw)
    assert words in str(info.value)


def test_bad_states_and_outputs():
    with pytest.raises(DimensionError, match="x0 has 3 coordinates, pendulum has 2 states"):
        fd.examples.make_example(PEND, [x1], [0.3, 0.0, 1.0], params=VALUES, poles=-1)
    with pytest.raises(NonFiniteError):
        fd.examples.make_example(PEND, [x1], [np.nan, 0.0], params=VALUES, poles=-1)
    with pytest.raises(RelativeDegreeError, match="relative degrees \\[1\\]"):
        fd.examples.make_example(PEND, [x2], [0.3, 0.0], params=VALUES, poles=-1)
    with pytest.raises(InvalidInputError, match="ControlAffineSystem"):
        fd.examples.make_example("pendulum", [x1], [0.3, 0.0], poles=-1)
    ex = fd.examples.unicycle()
    with pytest.raises(InvalidInputError, match="already extended"):
        fd.examples.make_example(ex.extended, ex.outputs, ex.x0, compensator=fd.examples.kinematic_car().compensator,
                                 poles=-1)


def test_x0_on_the_singular_set_or_outside_the_declared_domain():
    system, y, values = maglev()
    with pytest.raises(SingularPointError, match="x3 = 0"):
        fd.examples.make_example(system, [y], [0.6, 0.0, 0.0], params=values, poles=-3)
    with pytest.raises(DomainError, match="x1 the value -0.6, but x1 is declared positive"):
        fd.examples.make_example(system, [y], [-0.6, 0.0, 1.8], params=values, poles=-3)
