"""The records of a verdict: one frozen Step per step and one frozen Witness per failure, the same
types for the static, Grizzle, forward-flatness and discretization-map tests, on several systems."""

import dataclasses

import pytest
import sympy as sp

import fldisc as fd

h = sp.Symbol("h", positive=True)

#: A system with parameters and an angle (kinematic car), angles alone (unicycle), symbols named
#: like ours (lander: h, v; two masses: v1; curved chain: z1..z4), and the paper's example.
STATIC = ("paper_example", "kinematic_car", "unicycle", "lander", "two_masses", "curved_chain")


def _shape(step):
    return step.i, step.dim, step.labels, None if step.involutive is None else bool(step.involutive)


@pytest.mark.parametrize("name", STATIC)
def test_static_steps_are_steps_and_both_paths_agree(name):
    ex = getattr(fd.examples, name)()
    for system in (ex.system, ex.extended) if name == "paper_example" else (ex.system,):
        fast, ref = fd.static_fl_test(system), fd.static_fl_test(system, method="symbolic")
        assert bool(fast) == bool(ref)
        for v in (fast, ref):
            assert all(type(s) is fd.Step and s.test == "static" for s in v.steps)
            assert [s.i for s in v.steps] == list(range(len(v.steps)))
            assert all(len(s.fields) == len(s.labels) for s in v.steps)
        assert [_shape(s) for s in fast.steps] == [_shape(s) for s in ref.steps]
        assert [s.fields for s in fast.steps] == [s.fields for s in ref.steps]
        if not fast:
            _check_static_witness(system, fast)


def _check_static_witness(system, v):
    w = v.witness
    assert type(w) is fd.Witness and w.test == "static" and w.kind == "bracket"
    step = v.steps[w.step]
    assert set(w.pair) <= set(step.labels) and not step.involutive
    assert sp.simplify(w.bracket - fd.lie_bracket(w.a, w.b, system.x)) == sp.zeros(system.n, 1)
    G = fd.Distribution(list(step.fields), system.x)
    assert fd.Distribution(list(step.fields) + [w.bracket], system.x).rank() > G.rank()


def test_static_rank_witnesses_are_witnesses():
    x1, x2, v1 = sp.symbols("x1 x2 v1", real=True)
    uncontrollable = fd.ControlAffineSystem([x1, x2], [0, 0], [[1], [0]], [v1])
    for method in ("pointwise", "symbolic"):
        v = fd.static_fl_test(uncontrollable, method=method)
        assert not v and v.witness == fd.Witness("static", "rank", step=1, dim=1)
    singular = fd.ControlAffineSystem([x1, x2], [x2, 0], [[0], [x1]], [v1])
    drop = fd.static_fl_test(singular, at=[0, 0])
    assert not drop and drop.witness.kind == "rank drop" and drop.witness.step == 0
    assert drop.witness.point == {x1: 0, x2: 0}


@pytest.mark.parametrize("method", ["pointwise", "symbolic"])
def test_grizzle_steps_and_witness(method):
    ex = fd.examples.paper_example()
    euler = fd.grizzle_test(fd.euler_discretization(ex.extended, h), method=method)
    assert all(type(s) is fd.Step and s.test == "grizzle" for s in euler.steps)
    assert [len(s.D_next) for s in euler.steps] == [s.dim_next for s in euler.steps] == [2, 0]
    assert all(s.Delta.rank() == s.dim for s in euler.steps)
    w = euler.witness
    assert type(w) is fd.Witness and (w.test, w.kind, w.step, w.pair) == ("grizzle", "bracket", 1, ("D1,1", "K1"))
    assert not euler.steps[1].involutive and w.bracket.shape == (7, 1)   # on X × U
    assert str(w) == "[D1,1, K1] leaves Δ_1 + K" and "Δ_1 + K involutive: no" in str(euler.steps[1])


def test_grizzle_steps_of_a_linearizable_scheme():
    ex = fd.examples.paper_example()
    lifted = fd.grizzle_test(fd.fl_discretization(ex.linearization, fd.forward_euler_map(), h))
    assert lifted and all(type(s) is fd.Step and s.test == "grizzle" for s in lifted.steps)
    assert [len(s.D_next) for s in lifted.steps] == [s.dim_next for s in lifted.steps] == [2, 4, 5]
    assert all(s.involutive for s in lifted.steps) and lifted.witness is None


def test_flatness_steps_and_witness():
    x1, x2, u = sp.symbols("x1 x2 u", real=True)
    flat = fd.forward_flatness_test(fd.discrete_system([x1, x2], [u], [x2, u]))
    assert flat.steps == (fd.Step("flatness", 1, 1, dim_projectable=1, dim_with_inputs=1, projectable=True),
                          fd.Step("flatness", 2, 2, dim_projectable=2, dim_with_inputs=2, projectable=True))
    stuck = fd.forward_flatness_test(fd.discrete_system([x1, x2], [u], [x1 + u, x2 + u]))
    assert not stuck and stuck.witness == fd.Witness("flatness", "stops growing", step=2, dim=1)
    assert fd.forward_flatness_test(fd.discrete_system([x1, x2], [u], [x1 + u, x2 + u]), method="dual").witness \
        == stuck.witness


def test_discretization_map_witness():
    v = fd.discretization_map_test(fd.AffineMap(0, 2, "x + 2v"), 1)
    assert not v and v.witness.kind == "axiom (ii)" and v.witness.value == sp.Matrix([[2]])


def test_records_are_frozen_readable_and_name_what_they_lack():
    v = fd.static_fl_test(fd.examples.paper_example().system)
    step, w = v.steps[0], v.witness
    for record, name in ((step, "dim"), (w, "step")):
        with pytest.raises(dataclasses.FrozenInstanceError):
            setattr(record, name, 3)
    assert repr(step) == "Step(test='static', i=0, dim=2, involutive=fails, labels=('g_1', 'g_2'))"
    assert repr(w).startswith("Witness(test='static', kind='bracket', step=0, pair=('g_1', 'g_2')")
    with pytest.raises(AttributeError, match="'D_next'"):
        step.D_next
    with pytest.raises(AttributeError, match="'bracket'"):
        fd.Witness("flatness", "stops growing", step=2, dim=1).bracket
