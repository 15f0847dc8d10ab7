"""fldisc.widgets: the explorer's pure update over a grid of values (stable, unstable, singular),
the ipywidgets UI driven as a frontend would drive it, and the static small multiples."""

import math

import numpy as np
import pytest

pytest.importorskip("matplotlib")
ipywidgets = pytest.importorskip("ipywidgets")

import fldisc as fd  # noqa: E402
from fldisc.widgets import SCHEMES, Explorer, View, explorer, gain_matrix, small_multiples  # noqa: E402


@pytest.fixture(scope="module")
def ex():
    return explorer(fd.examples.paper_example())


GRID_H = [1e-3, 1e-2, 0.05, 0.1, 0.5]


@pytest.mark.parametrize("scheme", SCHEMES)
@pytest.mark.parametrize("h", GRID_H)
def test_update_over_a_grid_of_steps(ex, scheme, h):
    view = ex.update(h=h, scheme=scheme)
    assert isinstance(view, View) and view.h == pytest.approx(h)
    if h <= 0.1:
        assert view.ok and view.message is None
        assert view.figure is not None and view.traj.steps == round(10 / h)
        assert view.error.shape == view.traj.t.shape and view.error[0] == 0
        # the error against the continuous loop is of first order in h
        assert 0.05 * h < view.error.max() < 6 * h
        png, html = ex.render(view)
        assert png.startswith(b"\x89PNG") and html is None
    else:  # h = 0.5 is above every scheme's stability bound: a sentence, not a plot
        assert not view.ok and view.figure is None
        assert ("diverged" in view.message) or ("left the domain" in view.message)
        assert "t = " in view.message
        png, html = ex.render(view)
        assert png is None and view.message in html


@pytest.mark.parametrize("scheme", SCHEMES)
@pytest.mark.parametrize("ic", [dict(x3=-1.0, w=0.0), dict(x3=-0.5, x4=0.5, w=1.0)])
def test_singular_initial_conditions_give_a_message(ex, scheme, ic):
    view = ex.update(scheme=scheme, **ic)
    assert not view.ok and "singular set" in view.message and "1 + x3 − w·x4 = 0" in view.message


def test_the_initial_condition_and_gains_change_the_run(ex):
    base = ex.compute()
    moved = ex.compute(x1=-0.3, x2=0.4, x3=0.2, x4=-0.1, w=0.5)
    faster = ex.compute(k1=20, k2=20)
    assert base.ok and moved.ok and faster.ok
    np.testing.assert_array_equal(moved.traj.x[0], [-0.3, 0.4, 0.2, -0.1, 0.5])
    assert not np.allclose(base.traj.u, faster.traj.u)
    # the explorer runs exactly fd.simulate with the law v = Kz
    direct = fd.simulate(ex.schemes["lifted forward"], base.traj.x[0],
                         fd.LinearLaw(gain_matrix(10, 10), ex.example.linearization), 0.01, 10.0)
    np.testing.assert_allclose(base.traj.x, direct.x, atol=1e-14)


def test_unstable_gains_are_explained(ex):
    view = ex.update(k1=0.5, k2=0.5)
    assert not view.ok and "unstable for every h" in view.message


def test_h_is_snapped_to_divide_T(ex):
    view = ex.compute(h=0.0123)
    assert view.h == pytest.approx(10 / round(10 / 0.0123)) and view.ok
    assert math.isclose(view.traj.t[-1], 10.0, rel_tol=0, abs_tol=1e-9)


@pytest.mark.parametrize("values,text", [(dict(h=0.0), "not a positive number"),
                                         (dict(h=float("nan")), "not a positive number"),
                                         (dict(scheme="rk4"), "Unknown scheme"),
                                         (dict(T=3), "Unknown setting"),
                                         (dict(x1=float("nan")), "not finite")])
def test_bad_values_give_messages(ex, values, text):
    view = ex.update(**values)
    assert not view.ok and text in view.message


def test_the_widget_driven_like_a_frontend(ex):
    box = ex.widget()
    assert isinstance(box, ipywidgets.VBox)
    ui = ex._ui
    controls = ui["controls"]
    assert set(controls) == {"scheme", "h", "k1", "k2", "x1", "x2", "x3", "x4", "w"}
    assert isinstance(controls["h"], ipywidgets.FloatLogSlider)
    assert isinstance(controls["scheme"], ipywidgets.ToggleButtons)
    for name, w in controls.items():
        if name != "scheme":
            assert w.continuous_update is False and w.step > 0
    assert ui["display"].children == (ui["image"],) and bytes(ui["image"].value).startswith(b"\x89PNG")
    controls["h"].value = 0.5
    assert ui["display"].children == (ui["message"],) and "diverged" in ui["message"].value
    controls["h"].value = 0.01
    assert ui["display"].children == (ui["image"],)
    controls["x3"].value = -1.0
    controls["w"].value = 0.0
    assert "singular set" in ui["message"].value and ex.current.message
    controls["x3"].value = 0.1
    for scheme in SCHEMES:
        controls["scheme"].value = scheme
        assert ex.current.ok and ex.current.values["scheme"] == scheme
    assert ex.values()["scheme"] == SCHEMES[-1]
    bundle = ex._repr_mimebundle_()
    assert "text/plain" in bundle and "application/vnd.jupyter.widget-view+json" in bundle


def test_the_static_small_multiples(ex):
    fig, views = small_multiples(ex.example, hs=(0.3, 0.1, 0.01))
    assert [v.ok for v in views] == [False, True, True]
    assert "diverged" in views[0].message
    assert len(fig.axes) == 9
    assert fig._repr_png_().startswith(b"\x89PNG")


def test_a_fresh_explorer_has_the_papers_defaults():
    e = Explorer(fd.examples.paper_example(), draw=False)
    assert e.defaults["k1"] == 10 and e.defaults["k2"] == 10 and e.defaults["h"] == 0.01
    view = e.update()
    assert view.ok and view.figure is None  # draw=False: data only
    assert 1e-3 < view.info["max_error"] < 1e-1
