"""Figures: they are built without pyplot and refuse under-specified input."""

import pytest

pytest.importorskip("matplotlib")

import fldisc as fd  # noqa: E402


def test_sign_regions_plot(paper):
    x1, x2, x3, x4, w = paper.extended.x
    fig = fd.plots.sign_regions_plot(paper.linearization.singular_set[0], (x3, -3, 3), (w, -10, 15),
                                     fixed={x4: 0.2}, points={"a": (0.1, 0.0), "b": (-1.0, 5.5)})
    ax = fig.axes[0]
    assert [line.get_label() for line in ax.get_lines()] == ["a", "b"]
    assert fig._repr_png_().startswith(b"\x89PNG")
    with pytest.raises(fd.errors.InvalidInputError, match="fix the symbols"):
        fd.plots.sign_regions_plot(paper.linearization.singular_set[0], (x3, -3, 3), (w, -10, 15))


# ---- Figures sized for the book's column, with legends that name what is drawn ---------------

import doctest  # noqa: E402
import io  # noqa: E402

import numpy as np  # noqa: E402
import sympy as sp  # noqa: E402
from matplotlib.backends.backend_agg import FigureCanvasAgg  # noqa: E402
from PIL import Image  # noqa: E402

from fldisc import plots  # noqa: E402
from fldisc.plots import mathtext  # noqa: E402
from fldisc.plots.review import plane_steps_plot  # noqa: E402
from fldisc.simulation import closed_loop_eigenvalues  # noqa: E402

#: The widest PNG that the rendered book shows at its natural size (its text column is 676 px
#: at a 1280 px window); tests/test_browser.py checks the same in the browser.
COLUMN_PX = 676


def _png_width(fig) -> int:
    """The CSS width at which the book shows a figure (the PNG holds PIXEL_RATIO times more)."""
    return _shown(fig)[0]


def _shown(fig) -> tuple[int, float]:
    """The CSS width of a displayed figure, and the height in CSS px of its smallest text there,
    as the PNG records it."""
    (data,), (size,) = (d.values() for d in fig._repr_mimebundle_())
    png = Image.open(io.BytesIO(data))
    assert png.size[0] == pytest.approx(plots.PIXEL_RATIO * size["width"], abs=1)
    return size["width"], float(png.info[plots.SMALLEST_TEXT_KEY]) / plots.PIXEL_RATIO


def _contrast(hex_color: str) -> float:
    """WCAG contrast ratio of a colour against white."""
    rgb = [int(hex_color.lstrip("#")[i:i + 2], 16) / 255 for i in (0, 2, 4)]
    lin = [c / 12.92 if c <= 0.03928 else ((c + 0.055) / 1.055) ** 2.4 for c in rgb]
    return 1.05 / (0.2126 * lin[0] + 0.7152 * lin[1] + 0.0722 * lin[2] + 0.05)


@pytest.fixture(scope="module")
def runs(paper):
    lifted = fd.fl_discretization(paper.linearization, fd.forward_euler_map(), sp.Symbol("h", positive=True))
    euler = fd.euler_discretization(paper.extended, sp.Symbol("h", positive=True))
    return {"lifted": fd.simulate(lifted, paper.x0, paper.controller, 0.05, 2.0),
            "Euler": fd.simulate(euler, paper.x0, paper.controller, 0.05, 2.0)}, lifted


def test_every_figure_fits_the_column(paper, runs):
    trajs, lifted = runs
    hs = np.geomspace(1e-3, 0.5, 40)
    errors = {"a": (trajs["lifted"].t, np.linspace(1e-3, 1e-2, trajs["lifted"].t.size))}
    figures = {
        "states": plots.states_plot(trajs), "controls": plots.controls_plot(trajs),
        "error": plots.error_plot(errors),
        "order, two panels": plots.order_plot({"left": {"a": (hs[:5], hs[:5])}, "right": {"a": (hs[:5], hs[:5] ** 2)}}),
        "eigenvalues": plots.eigenvalue_plot(hs, closed_loop_eigenvalues(lifted, paper.controller.K, hs), 0.22, marked=[0, 20]),
        "small multiples": plots.small_multiples([dict(title="h = 0.05", traj=trajs["lifted"], error=errors["a"]),
                                                  dict(title="h = 0.3", message="diverged")] * 3),
    }
    shown = {name: _shown(fig) for name, fig in figures.items()}
    assert all(w <= COLUMN_PX for w, _ in shown.values()), shown
    for fig in figures.values():
        fig.draw_without_rendering()
    fonts = {name: plots.smallest_font(fig) for name, fig in figures.items()}
    assert all(f >= plots.MIN_FONT_SIZE for f in fonts.values()), fonts
    # the recorded smallest text is the drawn one, and it stays readable on a phone and at 1280 px
    assert all(text == pytest.approx(fonts[name] * plots.DPI / 72, abs=0.01) for name, (_, text) in shown.items())
    on_phone = {name: text * min(1, plots.PHONE_COLUMN_PX / w) for name, (w, text) in shown.items()}
    assert all(px >= plots.PHONE_TEXT_PX - 0.01 for px in on_phone.values()), on_phone
    assert all(text >= 10 for _, text in shown.values()), shown


def test_a_figure_raises_its_small_text_to_a_size_readable_on_a_phone():
    wide, narrow = plots.BookFigure(figsize=(6, 2)), plots.BookFigure(figsize=(3, 2))
    for fig in (wide, narrow):
        ax = fig.subplots()
        ax.plot([0, 1], [0, 1], label="a line")
        ax.legend(fontsize=6)
        ax.set_title("a title", fontsize=20)
        fig.text(0.5, 0.5, "a note", fontsize=5)
    (w_wide, text_wide), (w_narrow, text_narrow) = _shown(wide), _shown(narrow)
    assert w_narrow <= plots.PHONE_COLUMN_PX < w_wide
    assert text_narrow == pytest.approx(plots.MIN_FONT_SIZE * plots.DPI / 72, abs=0.01)
    assert text_wide * plots.PHONE_COLUMN_PX / w_wide >= plots.PHONE_TEXT_PX - 0.01
    assert wide.axes[0].title.get_fontsize() == 20   # larger text keeps its size


def test_lines_keep_a_contrast_of_three_to_one_and_differ_in_style():
    for c in plots.STATE_COLORS + plots.CONTROL_COLORS + plots.PALETTE:
        assert _contrast(c) >= 3.0, c
    assert len(set(plots.STATE_COLORS)) == len(plots.STATE_COLORS)
    assert not set(plots.STATE_COLORS[:2]) & set(plots.CONTROL_COLORS[:2])
    assert len(set(map(str, plots.LINE_STYLES))) == len(plots.LINE_STYLES) >= len(plots.STATE_COLORS)


def test_coinciding_curves_share_one_legend_entry(runs):
    t = runs[0]["lifted"].t
    e = np.linspace(1e-3, 1e-2, t.size)
    fig = plots.error_plot({"a": (t, e), "b": (t, e * (1 + 1e-6)), "c": (t, 2 * e)})
    names = [x.get_text() for x in fig.legends[0].get_texts()]
    assert names == ["a = b (coincide)", "c"]


def test_sign_regions_tell_the_signs_apart_without_colour(paper):
    x1, x2, x3, x4, w = paper.extended.x
    fig = fd.plots.sign_regions_plot(paper.linearization.singular_set[0], (x3, -3, 3), (w, -10, 15),
                                     fixed={x4: 0.2})
    (key,) = fig.legends
    assert [t.get_text() for t in key.get_texts()] == ["> 0", "< 0", "= 0"]
    assert [p.get_hatch() for p in key.get_patches()] == [None, "//"]
    assert plots.smallest_font(fig) >= plots.MIN_FONT_SIZE


def test_small_multiples_name_states_controls_and_error_in_their_own_colours(runs):
    traj = runs[0]["lifted"]
    fig = plots.small_multiples([dict(title="h = 0.05", traj=traj, error=(traj.t, traj.t + 1e-3)),
                                 dict(title="h = 0.3", message="the loop diverged")],
                                labels=["a", "b", "c", "d", "e"])
    (legend,) = fig.legends
    names = [t.get_text() for t in legend.get_texts()]
    assert names[:7] == ["a", "b", "c", "d", "e", "$\\mu_{1}$", "$\\mu_{2}$"] and "error" in names[7]
    states_ax, controls_ax, error_ax = fig.axes[:3]
    state_colors = {line.get_color() for line in states_ax.get_lines()}
    control_colors = {line.get_color() for line in controls_ax.get_lines()}
    error_colors = {line.get_color() for line in error_ax.get_lines()}
    assert len(state_colors) == 5 and len(control_colors) == 2
    assert not (state_colors & control_colors) and not (error_colors & (state_colors | control_colors))
    assert [ax.get_title() for ax in fig.axes[:3]] == ["states", "controls", "global error"]
    assert any("the loop diverged" in t.get_text() for ax in fig.axes[3:] for t in ax.texts)


def test_the_eigenvalue_panel_is_labelled_with_what_it_shows(paper, runs):
    hs = np.array([0.01, 0.1])
    fig = plots.eigenvalue_plot(hs, closed_loop_eigenvalues(runs[1], paper.controller.K, hs), marked=[0, 1],
                                symbol=r"1 + h\lambda")
    right = fig.axes[1]
    assert right.get_xlabel() == r"$\mathrm{Re}\,(1 + h\lambda)$" and "1 + h\\lambda" in right.get_ylabel()
    assert "unit circle" in [t.get_text() for t in right.get_legend().get_texts()]


def test_math_lines_breaks_a_long_sum_and_keeps_a_short_one():
    x, y = sp.symbols("x y")
    assert plots.math_lines("z", x + y) == "z = x + y"
    long_sum = sum(sp.Symbol(f"a_{k}") * x**k for k in range(30))
    tex = plots.math_lines("z", long_sum, width=40)
    assert tex.startswith(r"\begin{aligned}z &= ") and tex.endswith(r"\end{aligned}")
    lines = tex[len(r"\begin{aligned}"):-len(r"\end{aligned}")].split(r" \\ ")
    assert len(lines) > 2 and all(mathtext._latex_width(line) <= 42 for line in lines)
    # the pieces, signs included, are the terms of the sum
    joined = "".join(line.replace("&= ", "").replace(r"&\quad ", "") for line in lines)
    assert all(sp.latex(sp.Symbol(f"a_{k}")) in joined for k in range(30))
    assert mathtext._latex_width(r"\frac{a + b + c}{d}") == pytest.approx(6.6)   # the wider part, two operators
    assert mathtext._latex_width(r"x^{2}") == pytest.approx(1.7)
    rows = plots.math_lines("z", long_sum, width=40, aligned=False)       # rows for a larger aligned block
    assert rows.startswith("z &= ") and "aligned" not in rows and rows.count(r" \\ ") == len(lines) - 1
    assert plots.math_lines("z", x + y, aligned=False) == "z &= x + y"


def test_the_docstring_examples_of_plots_run():
    result = doctest.testmod(mathtext)
    assert result.failed == 0 and result.attempted > 0


#: Errors on the plant of five digital controllers of the paper's example against the step (to
#: three digits, from the sampled-data chapter): under a legend in the axes, their h^1 label is hidden.
PLANT_ERRORS = {
    "emulation": [0.277, 0.0871, 0.0295, 0.0141, 0.00689],
    "poles, forward model": [0.193, 0.0840, 0.0388, 0.0148, 0.00728, 0.00360],
    "poles, midpoint model": [0.0640, 0.0272, 0.0120, 0.00454, 0.00223, 0.00111],
    "lqr, forward model": [0.208, 0.102, 0.0485, 0.0187, 0.00919, 0.00456],
    "lqr, midpoint model": [0.0703, 0.0272, 0.0112, 0.00407, 0.00199, 0.000985],
}


def _drawn_tick_labels(axis, coordinate: int) -> list:
    """The tick labels of an axis within its view limits (matplotlib keeps, but does not draw, others)."""
    lo, hi = sorted(axis.get_view_interval())
    return [t for t in axis.get_ticklabels() if lo <= t.get_position()[coordinate] <= hi]


def _texts_under_legends(fig) -> list[str]:
    """The titles, axis labels, tick labels and annotations that a legend of ``fig`` overlaps."""
    renderer = FigureCanvasAgg(fig).get_renderer()
    fig.draw(renderer)   # constrained layout places the axes and legends at draw time
    legends = fig.legends + [ax.get_legend() for ax in fig.axes if ax.get_legend()]
    boxes = [lg.get_window_extent(renderer) for lg in legends]
    texts = []
    for ax in fig.axes:
        texts += [ax.title, ax.xaxis.label, ax.yaxis.label, *ax.texts]
        texts += _drawn_tick_labels(ax.xaxis, 0) + _drawn_tick_labels(ax.yaxis, 1)
    return [t.get_text() for t in texts if t.get_visible() and t.get_text().strip()
            and any(t.get_window_extent(renderer).overlaps(b) for b in boxes)]


def _panels_under_legends(fig) -> list[int]:
    """The panels of ``fig`` that one of its legends reaches into."""
    renderer = FigureCanvasAgg(fig).get_renderer()
    fig.draw(renderer)
    legends = fig.legends + [ax.get_legend() for ax in fig.axes if ax.get_legend()]
    boxes = [lg.get_window_extent(renderer) for lg in legends]
    return [k for k, ax in enumerate(fig.axes) if any(ax.get_window_extent(renderer).overlaps(b) for b in boxes)]


def test_no_legend_covers_a_title_a_tick_label_or_a_reference_label(paper, runs):
    x1, x2, x3, x4, w = paper.extended.x
    hs = np.array([0.2, 0.1, 0.05, 0.02, 0.01, 0.005])
    long = "a label as long as the title of a figure in the book"
    t = runs[0]["lifted"].t
    Y = np.column_stack([0.5 * np.exp(-t), -0.5 * np.exp(-t)])
    plant = {label: (hs[-len(e):], e) for label, e in PLANT_ERRORS.items()}
    first, second = list(plant.items())[:3], list(plant.items())[3:]
    figures = {
        "sign regions": fd.plots.sign_regions_plot(
            paper.linearization.singular_set[0], (x3, -3, 3), (w, -10, 15), fixed={x4: 0.2},
            points={"a point": (0.1, 0.0), "the example's initial state": (-1.0, 5.5)}, title=long),
        "order": plots.order_plot(plant, ref_slopes=(1,)),
        "order, two panels": plots.order_plot({"order one": dict(first), "order two": dict(second)}),
        "order, a curve in both panels": plots.order_plot({"left": plant, "right": dict(second)}, ref_slopes=(1,)),
        "error": plots.error_plot({f"{long}, {k}": (t, (k + 1) * np.exp(-t)) for k in range(6)}),
        "comparison": plots.comparison_plot({"continuous loop": (t, Y), "lifted forward": (t, Y), "euler": (t, Y)},
                                            {"lifted forward": (t, 1e-3 + t), "euler": (t, 1e-3 + t)},
                                            ["$q_1$", "$q_2$"]),
    }
    covered = {name: _texts_under_legends(fig) for name, fig in figures.items()}
    assert not any(covered.values()), covered
    # the legend of an order plot, of one panel or of several, is below them: it covers no curve
    inside = {name: _panels_under_legends(fig) for name, fig in figures.items()
              if name.startswith(("order", "error"))}
    assert not any(inside.values()), inside


def test_a_shared_order_legend_names_each_curve_once_with_its_slope_in_every_panel():
    hs = np.array([0.1, 0.05, 0.025, 0.0125])
    fig = plots.order_plot({"A": {"a": (hs, hs ** 2), "b": (hs, hs ** 3)}, "B": {"a": (hs, 5 * hs ** 3)}})
    assert all(ax.get_legend() is None for ax in fig.axes)
    (shared,) = fig.legends
    assert [t.get_text() for t in shared.get_texts()] == ["a: slopes 2.00, 3.00", "b: slope 3.00"]
    colors = {ax.get_title(): {ln.get_label(): ln.get_color() for ln in ax.get_lines()} for ax in fig.axes}
    assert colors["A"]["a: slopes 2.00, 3.00"] == colors["B"]["a: slopes 2.00, 3.00"]


def _on_phone(fig) -> float:
    width, text = _shown(fig)
    return text * min(1, plots.PHONE_COLUMN_PX / width)


def test_a_legend_wider_than_its_axes_takes_more_rows_instead_of_widening_the_figure(runs):
    hs = np.array([0.1, 0.05, 0.02, 0.01])
    names = ["emulation", "poles, forward model", "poles, midpoint model", "lqr, forward model",
             "lqr, midpoint model"]
    ws = np.linspace(-12, 1, 2)
    trajs, _ = runs
    figures = {
        "order": plots.order_plot({n: (hs, (k + 1) * hs) for k, n in enumerate(names)}, ref_slopes=(1,)),
        "plane": plane_steps_plot({f"plant, h = {h:g}": (np.linspace(0.1, -1.3, 4), -h * np.arange(4))
                                   for h in (0.5, 0.7, 1.0)}, (0.2 * ws - 1, ws),
                                  targets={"model's target, origin's side": [(-1.3, -2)],
                                           "model's step, far side": [(-1.3, -8)]},
                                  curve_label=r"singular set $1 + x_3 - 0.2\,w = 0$", start=(0.1, 0),
                                  legend_loc="outside"),
        "small multiples": plots.small_multiples(
            [dict(title="h = 1", message="The loop left the domain of Φ at t = 5 s. " * 6),
             dict(title="h = 0.05", traj=trajs["lifted"])], labels=[f"the state x_{i}" for i in range(5)],
            control_labels=["the first control", "the second control"]),
    }
    for name, fig in figures.items():
        figure_px = (fig.get_size_inches()[0] + 2 * plots.figure.PAD) * plots.DPI
        assert _png_width(fig) <= figure_px + 1, name
        assert _on_phone(fig) >= plots.PHONE_TEXT_PX - 0.01, name
        for leg in fig.legends:
            assert leg.get_window_extent().width <= fig.bbox.width, name


def test_a_runs_sentence_stays_inside_its_row_of_small_multiples(runs):
    trajs, _ = runs
    fig = plots.small_multiples([dict(title="h = 1", message="The loop left the domain of Φ. " * 10),
                                 dict(title="h = 0.05", traj=trajs["lifted"])], title="a title")
    fig.draw_without_rendering()
    (note,) = [t for t in fig.axes[1].texts if "domain" in t.get_text()]
    box = note.get_bbox_patch().get_window_extent()
    below = fig.axes[3].get_tightbbox()    # the panels of the next row, their title included
    assert box.y0 > below.y1
    (title,) = [t for t in fig.texts if t.get_text() == "a title"]
    assert box.y1 < title.get_window_extent().y0
