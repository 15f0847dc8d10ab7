"""Figures of single steps: paths in a plane against a curve, and plain curves on linear axes."""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from .figure import COLUMN_WIDTH, ERROR_COLOR, STATE_COLORS, BookFigure, legend

#: Markers of the target points, one per entry of ``targets``.
TARGET_MARKERS = ("o", "s", "^", "D")


def plane_steps_plot(paths: Mapping, curve, targets: Mapping | None = None,
                     labels=(r"$x_3$", r"$w$"), curve_label: str = "singular set",
                     start=None, legend_loc: str = "best", title: str | None = None) -> BookFigure:
    """Paths of single steps and their target points in a plane, against a curve.

    Parameters
    ----------
    paths : mapping
        ``{label: (a, b)}``: the two coordinates of one path (arrays of equal length), drawn as
        a line from its first point to its last, which gets a dot.
    curve : tuple of two arrays
        The coordinates of a curve of the plane (e.g. a singular set), drawn in black.
    targets : mapping, optional
        ``{label: [(a, b), ...]}``: points drawn with one hollow marker per label.
    labels : tuple of two str
        Axis labels.
    curve_label : str
        The curve's legend entry.
    start : tuple of two numbers, optional
        A common starting point, drawn as a cross.
    legend_loc : str
        Where the legend goes: a matplotlib ``loc`` inside the axes, or "outside" (below the
        axes, in as many columns as fit the figure's width).
    title : str, optional
        A title above the axes.

    Returns
    -------
    BookFigure

    Raises
    ------
    ValueError
        If a path's two coordinate arrays differ in length or are empty.

    Examples
    --------
    >>> import numpy as np
    >>> fig = plane_steps_plot({"h = 1": (np.linspace(0.1, -1.2, 5), np.zeros(5))},
    ...                        (np.array([-1.0, -1.0]), np.array([-1.0, 1.0])),
    ...                        targets={"target": [(-0.9, -1.8)]}, start=(0.1, 0.0))
    >>> len(fig.axes)
    1
    """
    fig = BookFigure(figsize=(COLUMN_WIDTH, 0.62 * COLUMN_WIDTH), layout="constrained")
    ax = fig.add_subplot()
    ax.plot(*curve, color="black", lw=1.6, label=curve_label)
    for j, (label, (a, b)) in enumerate(paths.items()):
        a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
        if a.shape != b.shape or a.size == 0:
            raise ValueError(f"path {label!r}: its coordinates have shapes {a.shape} and {b.shape}")
        color = STATE_COLORS[j % len(STATE_COLORS)]
        ax.plot(a, b, color=color, lw=1.6, label=label)
        ax.plot(a[-1], b[-1], "o", color=color, ms=5)
    for j, (label, points) in enumerate((targets or {}).items()):
        pts = np.asarray(points, dtype=float).reshape(-1, 2)
        ax.plot(pts[:, 0], pts[:, 1], TARGET_MARKERS[j % len(TARGET_MARKERS)], mfc="none",
                mec=ERROR_COLOR, ms=8, mew=1.4, ls="none", label=label)
    if start is not None:
        ax.plot(*start, "x", color=ERROR_COLOR, ms=8, mew=1.6, label="start")
    ax.set_xlabel(labels[0])
    ax.set_ylabel(labels[1])
    ax.grid(alpha=0.3)
    if title:
        ax.set_title(title)
    if legend_loc == "outside":
        legend(fig, [ax], loc="outside lower center", ncol=3)
    else:
        ax.legend(fontsize="small", loc=legend_loc)
    return fig


def curves_plot(curves: Mapping, xlabel: str, ylabel: str, title: str | None = None) -> BookFigure:
    """Curves y(x) on linear axes, one colour each.

    Parameters
    ----------
    curves : mapping
        ``{label: (x, y)}`` with two arrays of equal length.
    xlabel, ylabel : str
        Axis labels.
    title : str, optional
        A title above the axes.

    Returns
    -------
    BookFigure

    Raises
    ------
    ValueError
        If a curve's two arrays differ in length or are empty.

    Examples
    --------
    >>> import numpy as np
    >>> s = np.linspace(-1, 1, 5)
    >>> fig = curves_plot({"h = 0.1": (s, 0.01 * s)}, r"$\\mu_2$", "turn")
    >>> len(fig.axes[0].lines)
    1
    """
    fig = BookFigure(figsize=(COLUMN_WIDTH, 0.55 * COLUMN_WIDTH))
    ax = fig.add_subplot()
    for j, (label, (x, y)) in enumerate(curves.items()):
        x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
        if x.shape != y.shape or x.size == 0:
            raise ValueError(f"curve {label!r}: its arrays have shapes {x.shape} and {y.shape}")
        ax.plot(x, y, color=STATE_COLORS[j % len(STATE_COLORS)], lw=1.6, label=label)
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.grid(alpha=0.3)
    ax.legend(fontsize="small")
    if title:
        ax.set_title(title)
    fig.tight_layout()
    return fig
