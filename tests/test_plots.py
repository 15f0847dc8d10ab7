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
