"""fldisc.widgets: the explorer of every feedback-linearizable system of the gallery.

For each system, ``update`` is driven over a grid — step sizes from the slider's smallest (tiny)
to its largest (above the stability bound), each control at both ends of its slider, an initial
state on the singular set, one outside the domain where there is a boundary, gains that
stabilize nothing, all three schemes — and every view must be a figure of finite data or a
readable sentence, never an exception. Then: the explorer runs exactly ``fd.simulate``; the
messages name what went wrong; the ipywidgets UI is driven as a frontend would drive it; the
static small multiples; and systems that are not feedback linearizable are refused with a reason.
"""

import math
import re

import numpy as np
import pytest

pytest.importorskip("matplotlib")
ipywidgets = pytest.importorskip("ipywidgets")

import fldisc as fd  # noqa: E402
from fldisc.errors import InvalidInputError  # noqa: E402
from fldisc.widgets import SCHEMES, Explorer, View, explorer, gain_matrix, messages, small_multiples  # noqa: E402
from fldisc.widgets.points import singular_point  # noqa: E402

FL_SYSTEMS = [name for name, make in fd.examples.GALLERY.items() if make().is_linearizable]
NOT_FL = [name for name in fd.examples.GALLERY if name not in FL_SYSTEMS]

_EXPLORERS: dict = {}


def get(name) -> Explorer:
    """One drawing explorer per system for the whole module (building one compiles its loops)."""
    if name not in _EXPLORERS:
        _EXPLORERS[name] = explorer(fd.examples.GALLERY[name]())
    return _EXPLORERS[name]


def check_view(E: Explorer, view: View, **values):
    """A figure of finite data, or a readable sentence."""
    assert isinstance(view, View)
    if view.ok:
        assert view.message is None and view.figure is not None
        traj = view.traj
        assert np.all(np.isfinite(traj.x)) and np.all(np.isfinite(traj.u)), values
        assert traj.steps == round(E.T / view.h) and math.isclose(traj.t[-1], E.T, abs_tol=1e-9)
        if view.error is not None:
            assert np.all(np.isfinite(view.error)) and view.error[0] == 0
            assert view.info["max_error"] == view.error.max()
        else:
            assert "no solution" in view.info["note"]
        png, html = E.render(view)
        assert png.startswith(b"\x89PNG") and html is None
    else:
        assert view.figure is None
        check_message(E, view)
        png, html = E.render(view)
        assert png is None and html.startswith("<div")
    return view


def check_message(E: Explorer, view: View):
    """The message of a failed view names its object and the point: the loop, t, the step and h of
    a run that failed; the initial state, and the singular set or the domain, of a state that cannot
    start; the gain and its value of a gain that is not positive; h when it takes too many steps."""
    msg, v, h = view.message, view.values, view.h
    assert isinstance(msg, str) and not re.search(r"\bnan\b", msg, re.IGNORECASE), msg
    run = (rf"The {re.escape(v['scheme'])} loop (diverged|left the domain of Φ) at t = \S+ s "
           rf"\(step \d+ of {round(E.T / h)}\), with h = {h:.4g}[:.]")
    state = f"The initial state ({messages.state_text(E.example, [v[k] for k in E.state_keys])})"
    gain = next((k for k in E.gain_keys if not v[k] > 0), None)
    if re.match(run, msg):
        return
    if msg.startswith(state):
        lin = E.example.linearization
        sset = messages.singular_set_text(lin) if lin.singular_set else "(a parameter factor vanishes)"
        assert f"lies on the singular set {sset}" in msg or "is outside the domain" in msg, msg
        return
    if gain is not None:
        assert msg.startswith(f"The gain {gain} = {v[gain]:g} must be positive"), msg
        return
    assert msg.startswith(f"The step h = {h:.3g} would take {round(E.T / h)} steps"), msg


def steps_of(E: Explorer) -> list[float]:
    """The slider's ends, the example's step, and steps just below and above the bound h*."""
    c = E.controls["h"]
    hstar = E.stability_bound("lifted forward", E.gain(E.defaults))
    hs = [10 ** c.low, E.example.h, 10 ** c.high]
    if 0 < hstar < E.T / 2:
        hs += [0.8 * hstar, 1.5 * hstar]
    return hs


@pytest.mark.parametrize("name", FL_SYSTEMS)
def test_update_over_a_grid_of_steps_and_schemes(name):
    E = get(name)
    views = {}
    for scheme in SCHEMES:
        for h in steps_of(E):
            views[scheme, h] = check_view(E, E.update(h=h, scheme=scheme), h=h, scheme=scheme)
    # the example's own run works with every scheme; far above the bound every FL loop fails
    assert all(views[s, E.example.h].ok for s in SCHEMES)
    hstar = E.stability_bound("lifted forward", E.gain(E.defaults))
    if 0 < hstar < E.T / 30:  # enough steps above h* for the loop to grow a thousandfold
        view = views["lifted forward", 1.5 * hstar]
        assert not view.ok and f"above the largest stable step h* = {hstar:.4g}" in view.message
        assert "diverged" in view.message or "left the domain" in view.message
        assert views["lifted forward", 0.8 * hstar].h < hstar


@pytest.mark.parametrize("name", FL_SYSTEMS)
def test_every_control_at_both_ends_of_its_slider(name):
    E = get(name)
    for key, c in E.controls.items():
        if c.kind == "scheme":
            continue
        for end in (c.low, c.high):
            value = 10 ** end if c.log else end
            for scheme in (SCHEMES if c.kind == "gain" else SCHEMES[:1]):
                check_view(E, E.update(**{key: value, "scheme": scheme}), key=key, value=value, scheme=scheme)


@pytest.mark.parametrize("name", FL_SYSTEMS)
def test_initial_states_on_the_singular_set_and_outside_the_domain(name):
    E = get(name)
    ex = E.example
    on = singular_point(ex, 1.0)
    if ex.linearization.singular_set:
        assert on is not None, "a nonempty singular set must be reachable from x0"
        point = dict(zip(E.state_keys, on[0].tolist()))
        for scheme in SCHEMES:
            view = check_view(E, E.update(scheme=scheme, **point))
            assert not view.ok and "lies on the singular set" in view.message
            assert fd.widgets.messages.singular_set_text(ex.linearization) in view.message
    else:
        assert on is None
    positive = [i for i, s in enumerate(ex.extended.x) if s.is_positive]
    for i in positive:  # a domain boundary: the state declared positive at 0 and below
        for value in (0.0, -0.1):
            view = check_view(E, E.update(**{E.state_keys[i]: value}))
            assert not view.ok and "outside the domain" in view.message and "declared positive" in view.message
    if name == "two tanks":
        assert positive == [0, 1]


@pytest.mark.parametrize("name", FL_SYSTEMS)
def test_gains_that_stabilize_nothing_are_explained(name):
    E = get(name)
    # scaling every chain's row down by 20 keeps the pole-placed chains of length ≤ 2 stable, but
    # not the paper's chain (s³ + k s² + k s + k needs k > 1); a zero gain is refused outright
    low = {k: 10 ** E.controls[k].low for k in E.gain_keys}
    check_view(E, E.update(**low))
    view = check_view(E, E.update(**{E.gain_keys[0]: 0.0}))
    assert not view.ok and "must be positive" in view.message


def test_the_papers_unstable_gains_and_singular_set():
    E = get("paper Example 1")
    view = E.update(k1=0.5, k2=0.5)
    assert not view.ok and "unstable for every h" in view.message and "chain 1" in view.message
    view = E.update(x3=-1.0, w=0.0)
    assert not view.ok and "{−w·x₄ + x₃ + 1 = 0}" in view.message
    view = E.update(h=0.3, scheme="plain Euler")
    assert "left the domain of Φ" in view.message and "crossed the singular set" in view.message
    assert "near the equilibrium Φ = 0 it is stable for h < h* = 0.2219" in view.message
    view = E.update(h=0.3, scheme="lifted midpoint")
    assert "above the largest stable step h* = 0.2 " in view.message


def test_the_explorer_runs_exactly_simulate():
    E = get("paper Example 1")
    base = E.compute()
    moved = E.compute(x1=-0.3, x2=0.4, x3=0.2, x4=-0.1, w=0.5)
    faster = E.compute(k1=20, k2=20)
    assert base.ok and moved.ok and faster.ok
    np.testing.assert_array_equal(moved.traj.x[0], [-0.3, 0.4, 0.2, -0.1, 0.5])
    assert not np.allclose(base.traj.u, faster.traj.u)
    np.testing.assert_array_equal(E.gain(dict(k1=10, k2=10)), fd.examples.paper_example().controller.K)
    direct = fd.simulate(E.schemes["lifted forward"], base.traj.x[0],
                         fd.LinearLaw(gain_matrix(E.example, (10, 10)), E.example.linearization), 0.01, 10.0)
    np.testing.assert_allclose(base.traj.x, direct.x, atol=1e-14)
    # with parameters: the flexible joint's law and scheme use the example's values
    F = get("flexible joint")
    view = F.compute(h=0.02, scheme="lifted midpoint")
    ex = F.example
    direct = fd.simulate(F.schemes["lifted midpoint"], ex.x0, fd.LinearLaw(ex.controller.K, ex.linearization,
                                                                         ex.params), 0.02, ex.T)
    np.testing.assert_allclose(view.traj.x, direct.x, atol=1e-12)
    # and the error is measured against the continuous loop under the same law
    ref = fd.reference_trajectory(ex.extended, ex.controller, ex.x0, direct, loop="continuous")
    np.testing.assert_allclose(view.error, fd.global_error(direct, ref), atol=1e-7)


def test_update_is_pure():
    E = get("unicycle")
    a, b = E.compute(h=0.02, theta=0.3), E.compute(h=0.02, theta=0.3)
    np.testing.assert_array_equal(a.traj.x, b.traj.x)
    np.testing.assert_array_equal(a.error, b.error)
    assert E.compute(h=0.02).traj.x[0][2] == 0.0  # the previous call left nothing behind


def test_h_is_snapped_to_divide_T():
    E = get("paper Example 1")
    view = E.compute(h=0.0123)
    assert view.h == pytest.approx(10 / round(10 / 0.0123)) and view.ok
    assert math.isclose(view.traj.t[-1], 10.0, rel_tol=0, abs_tol=1e-9)
    assert E.compute(h=50.0).h == 10.0  # one step over the whole horizon


@pytest.mark.parametrize("values,text", [(dict(h=0.0), "not a positive number"),
                                         (dict(h=float("nan")), "not a positive number"),
                                         (dict(h="0.1"), "not a positive number"),
                                         (dict(h=1e-7), "at most 20000"),
                                         (dict(scheme="rk4"), "Unknown scheme"),
                                         (dict(T=3), "Unknown setting"),
                                         (dict(x1=float("nan")), "not finite"),
                                         (dict(k2=float("inf")), "not finite"),
                                         (dict(k1=-1.0), "must be positive")])
def test_bad_values_give_messages(values, text):
    E = get("paper Example 1")
    view = E.update(**values)
    assert not view.ok and text in view.message


def test_names_come_from_the_system():
    E = get("lander")  # its altitude is a state named h, like the step
    assert list(E.controls) == ["h", "scheme", "k1", "h_0", "v"]
    assert E.compute(h_0=5.0).traj.x[0][0] == 5.0 and E.compute(h=0.05).h == 0.05
    P = get("PVTOL")
    assert P.state_keys == ["x", "z", "theta", "xdot", "zdot", "thetadot", "zeta1", "zeta2"]
    assert P.gain_keys == ["k1", "k2"] and P.controls["thetadot"].label == "θ̇"
    assert P.defaults["zeta1"] == 1.0 and P.defaults["k1"] == pytest.approx(7.5)  # (1·1.5·2·2.5)
    for E in map(get, FL_SYSTEMS):
        for c in E.controls.values():
            if c.kind != "scheme":
                assert c.step > 0 and c.low < (math.log10(c.default) if c.log else c.default) < c.high


@pytest.mark.parametrize("name", NOT_FL)
def test_systems_that_are_not_feedback_linearizable_are_refused(name):
    ex = fd.examples.GALLERY[name]()
    with pytest.raises(InvalidInputError, match="is not feedback linearizable") as info:
        explorer(ex)
    assert ex.notes[:40] in str(info.value)
    with pytest.raises(InvalidInputError, match="is not feedback linearizable"):
        fd.widgets.static_explorer(ex)
    with pytest.raises(InvalidInputError, match="expected an fldisc.examples.Example"):
        explorer(ex.system)


def test_the_widget_driven_like_a_frontend():
    E = explorer(fd.examples.paper_example())
    box = E.widget()
    assert isinstance(box, ipywidgets.VBox)
    ui = E._ui
    controls = ui["controls"]
    assert set(controls) == {"scheme", "h", "k1", "k2", "x1", "x2", "x3", "x4", "w"}
    assert isinstance(controls["h"], ipywidgets.FloatLogSlider)
    assert isinstance(controls["k1"], ipywidgets.FloatLogSlider)
    assert isinstance(controls["scheme"], ipywidgets.ToggleButtons)
    for name, w in controls.items():
        if name != "scheme":
            assert w.continuous_update is False and w.step > 0
    assert controls["k1"].value == pytest.approx(10) and controls["h"].value == pytest.approx(0.01)
    assert ui["display"].children == (ui["image"],) and bytes(ui["image"].value).startswith(b"\x89PNG")
    controls["h"].value = 0.4
    assert ui["display"].children == (ui["message"],) and "diverged" in ui["message"].value
    # the h slider is fine (neighbouring positions 2.3 % apart), and beside it the step used
    assert 10 ** controls["h"].step - 1 < 0.025
    assert ui["used"].value == "runs with h = 0.4 (25 steps)"
    controls["h"].value = 0.447
    assert ui["used"].value == "runs with h = 0.4545 (22 steps)"
    controls["h"].value = 0.01
    assert ui["display"].children == (ui["image"],)
    controls["x3"].value = -0.9
    controls["w"].value = 1.0
    controls["x4"].value = 0.1
    assert "singular set" in ui["message"].value and E.current.message
    controls["x3"].value = 0.1
    for scheme in SCHEMES:
        controls["scheme"].value = scheme
        assert E.current.ok and E.current.values["scheme"] == scheme
    assert E.values()["scheme"] == SCHEMES[-1]
    bundle = E._repr_mimebundle_()
    assert "text/plain" in bundle and "application/vnd.jupyter.widget-view+json" in bundle


def test_a_widget_for_a_system_with_parameters_and_a_domain_boundary():
    E = explorer(fd.examples.two_tanks())
    E.widget()
    controls, ui = E._ui["controls"], E._ui
    assert list(controls) == ["h", "scheme", "k1", "x1", "x2"]
    controls["x1"].value = controls["x1"].min  # −0.5: below the empty tank
    assert ui["display"].children == (ui["message"],) and "outside the domain" in ui["message"].value
    controls["x1"].value = 0.5
    assert ui["display"].children == (ui["image"],)


def test_the_static_small_multiples():
    fig, views = small_multiples(fd.examples.paper_example(), hs=(0.3, 0.1, 0.01))
    assert [v.ok for v in views] == [False, True, True]
    assert "diverged" in views[0].message
    assert len(fig.axes) == 9
    assert fig._repr_png_().startswith(b"\x89PNG")
    fig, views = small_multiples(get("PVTOL"), hs=(0.05, 2.0), scheme="lifted midpoint")
    assert [v.ok for v in views] == [True, False]


def test_a_fresh_explorer_has_the_papers_defaults():
    e = Explorer(fd.examples.paper_example(), draw=False)
    assert e.defaults["k1"] == 10 and e.defaults["k2"] == 10 and e.defaults["h"] == 0.01
    view = e.update()
    assert view.ok and view.figure is None  # draw=False: data only
    assert 1e-3 < view.info["max_error"] < 1e-1
