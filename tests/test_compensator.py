"""The linearizing discrete compensator of a flat output: construction, verification, loops."""

import numpy as np
import pytest
import sympy as sp

import fldisc as fd
from fldisc.errors import InvalidInputError, ParameterError, RelativeDegreeError
from fldisc.examples import flatness_table
from fldisc.flatness import FlatCompensator, check_flat_output, flat_compensator, prolong, zoh_model


def _unicycle():
    ex = fd.examples.unicycle()
    return ex, fd.euler_discretization(ex.system, ex.h)


def test_unicycle_plant_needs_one_delay_on_the_speed():
    ex, d = _unicycle()
    c = flat_compensator(d, ex.system.x[:2])
    assert isinstance(c, FlatCompensator) and c.delays == (1, 0) and c.kappa == (2, 2)
    assert c.verify() and c.verify("symbolic")


def test_the_closed_loop_is_a_chain_of_delays_at_random_points():
    ex, d = _unicycle()
    c = flat_compensator(d, ex.system.x[:2])
    A, B = np.array(c.A, float), np.array(c.B, float)
    rng = np.random.default_rng(3)
    for _ in range(5):
        xi = rng.uniform(0.3, 1.3, 4)
        v = c.coordinates(xi)[[1, 3]] + rng.uniform(-0.05, 0.05, 2)
        assert np.allclose(c.coordinates(c.step(xi, v)), A @ c.coordinates(xi) + B @ v, atol=1e-12)


def test_car_with_its_parameter():
    ex = fd.examples.kinematic_car()
    d = fd.euler_discretization(ex.system, ex.h)
    c = flat_compensator(d, ex.system.x[:2], params=dict(ex.params))
    assert sum(c.kappa) == d.n + sum(c.delays)
    assert c.verify(params=dict(ex.params))
    assert c.verify()  # L generic: drawn at each point
    with pytest.raises(ParameterError, match="L"):
        c.coordinates(np.ones(d.n + sum(c.delays)))
    assert c.coordinates(np.ones(d.n + sum(c.delays)), params={"L": 2.0}).shape == (6,)


def test_single_input_chain_needs_no_delay():
    h, v1, z1, u = sp.symbols("h v1 z1 u", real=True)
    sys = fd.ControlAffineSystem([h, v1, z1], [v1, z1, 0], [[0], [0], [1]], [u], name="ours")
    d = fd.euler_discretization(sys, 0.1)
    c = flat_compensator(d, [h])
    assert c.delays == (0,) and c.kappa == (3,) and c.verify("symbolic")


def test_the_discrete_system_of_the_core_example():
    x1, x2, x3, u1, u2 = sp.symbols("x1 x2 x3 u1 u2", real=True)
    d = fd.discrete_system([x1, x2, x3], [u1, u2], [x1 + u1, x2 + x3 * u1, x3 + u2])
    c = flat_compensator(d, [x1, x2])
    assert sum(c.delays) >= 1 and c.verify() and c.verify("symbolic")


def test_closed_loop_on_the_plant_equals_the_lifted_scheme():
    """On the unicycle the compensator's loop under ν = Kζ is the lifted forward scheme's loop."""
    ex, d = _unicycle()
    c = flat_compensator(d, ex.system.x[:2])
    mine = c.simulate(ex.x0, ex.controller.K, T=1.0)
    lifted = fd.simulate(ex.scheme(), ex.x0, ex.controller, T=1.0)
    assert np.max(np.abs(mine.x - lifted.x)) < 1e-10
    assert np.allclose(c.differences(ex.x0), np.array(ex.linearization.phi.subs(
        dict(zip(ex.extended.x, ex.x0))), float)[:, 0])


def test_digital_loop_stays_close_to_the_discrete_loop():
    ex, d = _unicycle()
    c = flat_compensator(d, ex.system.x[:2])
    mine = c.simulate(ex.x0, ex.controller.K, T=1.0)
    digital = c.digital_loop(ex.system, ex.x0, ex.controller.K, T=1.0)
    err = fd.global_error(mine, digital)
    assert err[0] == 0 and 0 < err.max() < 0.05


def test_bad_input():
    ex, d = _unicycle()
    x, y, th = ex.system.x
    with pytest.raises(InvalidInputError, match="not a flat output"):
        flat_compensator(d, [x, th])
    with pytest.raises(InvalidInputError, match="of x alone"):
        flat_compensator(d, [x, ex.system.u[0]])
    with pytest.raises(RelativeDegreeError):
        flat_compensator(d, [x, y], max_delay=0)
    with pytest.raises(InvalidInputError):
        prolong(d, (1,))
    c = flat_compensator(d, [x, y])
    with pytest.raises(InvalidInputError):
        c.verify("magic")


def test_prolongation_shifts_the_held_inputs():
    ex, d = _unicycle()
    P = prolong(d, (2, 1))
    assert len(P.x) == 3 + 3 and P.F[3] == P.x[4] and P.F[4] == P.u[0] and P.F[5] == P.u[1]
    assert P.plant_input[0] == P.x[3] and P.plant_input[1] == P.x[5]


def test_operating_state_of_the_plant_is_accepted():
    ex, d = _unicycle()
    c = flat_compensator(d, ex.system.x[:2], at=[0.0, 0.0, 0.3])
    assert c.delays == (1, 0) and c.verify(at=[0.0, 0.0, 0.3])


def test_zoh_model_is_exact_for_example_1_and_truncated_when_asked():
    ex = fd.examples.paper_example()
    model, degree, exact = zoh_model(ex.extended)
    assert exact and degree == 6 and model.n == 5 and "exact" in model.name
    xi, mu, h = np.array([0.5, 0.2, 0.1, 0.2, 0.3]), np.array([0.4, -0.2]), 0.05
    F = model.F.subs(dict(zip(model.x + model.u, [*xi, *mu]))).subs(model.params[-1], h)
    step = fd.simulation.zoh_step(ex.extended, xi, mu, h)
    assert np.max(np.abs(np.array(F, dtype=float)[:, 0] - step)) < 1e-12
    short, degree, exact = zoh_model(ex.extended, order=2)
    assert not exact and degree == 2 and "truncated" in short.name
    pend = fd.examples.flexible_joint().system          # sin: the series never ends
    with pytest.raises(InvalidInputError, match="does not terminate"):
        zoh_model(pend, max_order=3)


def test_table_rows_on_a_few_schemes():
    """Grizzle and the static verdict agree; a forward-flat explicit row carries a checked output."""
    ex = fd.examples.kinematic_car()
    rows = [("car plant", fd.euler_discretization(ex.system, ex.h), dict(ex.params), []),
            ("car extended", ex.scheme("euler"), dict(ex.params), [ex.outputs]),
            ("cart-pole", fd.euler_discretization(fd.examples.cart_pole().system, 0.01),
             dict(fd.examples.cart_pole().params), [])]
    t = flatness_table(rows)
    plant, ext, cp = t["car plant"], t["car extended"], t["cart-pole"]
    assert (plant.grizzle, plant.forward_flat, plant.static) == (False, True, False)
    assert (ext.grizzle, ext.forward_flat, ext.static) == (True, True, True)
    assert not cp.forward_flat and cp.flat_output is None
    assert check_flat_output(rows[0][1], plant.flat_output) and plant.degrees == (3, 3)
    assert "<table" in t._repr_html_() and "car plant" in str(t)
    with pytest.raises(KeyError):
        t["nothing"]


def test_the_compensator_is_immutable():
    ex, d = _unicycle()
    c = flat_compensator(d, ex.system.x[:2])
    with pytest.raises(AttributeError, match="immutable"):
        c.kappa = (1, 1)
    assert "relative degrees [2, 2]" in repr(c)


def test_verify_reports_progress():
    ex, d = _unicycle()
    c = flat_compensator(d, ex.system.x[:2])
    seen = []
    assert c.verify(points=3, progress=lambda done, total, msg: seen.append(msg))
    assert len(seen) >= 3 and "random point" in seen[0]
    seen.clear()
    assert c.verify("symbolic", progress=lambda done, total, msg: seen.append(msg))
    assert seen and "shift" in seen[0]
