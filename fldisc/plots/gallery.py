"""The gallery's figures: paths in a plane with a tracking error, and outputs of several runs."""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from .figure import COLUMN_WIDTH, BookFigure, color, legend, state_color


# The gallery: one figure per system (book/07_gallery)
# ==============================================================================================

#: Line styles of the runs a gallery figure compares, in order (e.g. the continuous loop, the
#: lifted scheme, plain Euler); a component keeps its colour across them.
RUN_STYLES = ({"color": "0.15", "lw": 1.0, "ls": "-"}, {"lw": 1.6, "ls": "-"}, {"lw": 1.4, "ls": "--"},
              {"lw": 1.2, "ls": ":"})


def _run_style(j: int, color=None) -> dict:
    style = dict(RUN_STYLES[j % len(RUN_STYLES)])
    if color is not None and "color" not in style:
        style["color"] = color
    return style


def _error_panel(ax, errors: Mapping, ylabel: str, offset: int = 1, named: bool = True):
    """Errors on a log scale, one line per entry, in the run styles from ``offset`` on; with
    ``named``, a legend inside the panel names them."""
    for j, (label, (t, e)) in enumerate(errors.items()):
        t, e = np.asarray(t, float), np.asarray(e, float)
        keep = e > 0
        ax.semilogy(t[keep], e[keep], label=label, **_run_style(j + offset, color(j)))
    ax.set_xlabel("$t$ [s]")
    ax.set_ylabel(ylabel)
    ax.grid(True, which="major", alpha=0.3)
    if named:
        legend(ax)


def path_plot(paths: Mapping, reference=None, errors: Mapping | None = None, labels=("$x$", "$y$"),
              error_label: str = r"$\|y_k - y^*(t_k)\|_2$", title: str | None = None) -> BookFigure:
    """Paths in a plane (left, equal axes) and, when ``errors`` is given, an error against t
    (right, log scale): e.g. a vehicle's position tracking a reference path.

    ``paths`` maps a label to (x, y) arrays, drawn in :data:`RUN_STYLES` from the second on, with
    the start marked; ``reference`` is the desired path (x, y), drawn thin and black; ``errors``
    maps a label to (t, e), in the styles of the paths with the same position. ``labels`` name
    the two axes of the plane.

    Examples
    --------
    >>> import numpy as np
    >>> from fldisc import plots
    >>> s = np.linspace(0, 2 * np.pi, 50)
    >>> fig = plots.path_plot({"run": (np.sin(s), np.sin(2 * s) / 2)}, reference=(np.sin(s), np.sin(2 * s) / 2),
    ...                       errors={"run": (s, 1e-3 + 0 * s)})
    >>> len(fig.axes), fig.get_size_inches().tolist() == [COLUMN_WIDTH, 3.1]
    (2, True)
    """
    fig = BookFigure(figsize=(COLUMN_WIDTH, 3.1), layout="constrained")
    axes = fig.subplots(1, 2 if errors else 1, gridspec_kw={"width_ratios": [1.0, 1.0]} if errors else None)
    plane = axes[0] if errors else axes
    if reference is not None:
        plane.plot(*map(np.asarray, reference), label="reference path", **RUN_STYLES[0])
    for j, (label, (px, py)) in enumerate(paths.items()):
        style = _run_style(j + 1, color(j))
        (line,) = plane.plot(px, py, label=label, **style)
        plane.plot([px[0]], [py[0]], "o", ms=4, color=line.get_color())
    plane.set_aspect("equal", adjustable="datalim")
    plane.set(xlabel=labels[0], ylabel=labels[1])
    plane.grid(True, alpha=0.3)
    legend(plane, loc="best")
    if errors:
        _error_panel(axes[1], errors, error_label)
    if title:
        fig.suptitle(title, fontsize=10)
    return fig


def comparison_plot(outputs: Mapping, errors: Mapping, output_labels, ylabel: str = "output",
                    error_label: str = r"$\|\xi(t_k) - \xi_k\|_2$", title: str | None = None) -> BookFigure:
    """Runs side by side: their outputs against t (left; a colour per output component, a line
    style per run in :data:`RUN_STYLES`) and their errors against t (right, log scale).

    ``outputs`` maps a run's label to (t, Y) with Y of shape (len(t), p) (the first run is usually
    the reference, drawn thin and black); ``output_labels`` names the p components; ``errors``
    maps a label to (t, e), drawn in the styles of the runs after the first. One legend below the
    panels names the outputs and the errors.

    Examples
    --------
    >>> import numpy as np
    >>> from fldisc import plots
    >>> t = np.linspace(0, 1, 11)
    >>> Y = np.column_stack([np.exp(-t), np.cos(t)])
    >>> fig = plots.comparison_plot({"exact": (t, Y), "scheme": (t, Y + 1e-3)}, {"scheme": (t, 1e-3 + 0 * t)},
    ...                             ["$y_1$", "$y_2$"])
    >>> [len(ax.get_lines()) for ax in fig.axes]
    [5, 1]
    """
    fig = BookFigure(figsize=(COLUMN_WIDTH, 3.1), layout="constrained")
    left, right = fig.subplots(1, 2)
    for j, (run, (t, Y)) in enumerate(outputs.items()):
        Y = np.asarray(Y, float).reshape(len(t), -1)
        for i in range(Y.shape[1]):
            style = _run_style(j, state_color(i))
            if j == 0:  # the reference: thin, black, on top of the runs it is compared with
                style.update(color="0.15", zorder=3)
            left.plot(t, Y[:, i], label=f"{output_labels[i]}, {run}" if j > 0 else None, **style)
    left.plot([], [], label=next(iter(outputs)), **RUN_STYLES[0])
    left.set_xlabel("$t$ [s]")
    left.set_ylabel(ylabel)
    left.grid(True, alpha=0.3)
    _error_panel(right, errors, error_label, named=False)
    # Below the panels, for the outputs and the errors: inside, at the size a phone needs, it
    # would cover the curves and the tick labels. The figure grows by its height.
    below = legend(fig, [left, right], loc="outside lower center", ncol=2)
    fig.draw_without_rendering()
    fig.set_size_inches(COLUMN_WIDTH, 2.4 + below.get_window_extent().height / fig.dpi)
    if title:
        fig.suptitle(title, fontsize=10)
    return fig


# ==============================================================================================
