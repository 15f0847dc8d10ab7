"""Accuracy per cost (book/10_higher_order) and basins of attraction (book/09_sampled_data)."""

from __future__ import annotations

import textwrap
from collections.abc import Mapping, Sequence

import numpy as np
from matplotlib.colors import ListedColormap
from matplotlib.patches import Patch
from matplotlib.ticker import MaxNLocator, NullFormatter

from ..errors import InvalidInputError
from ..simulation import OUTCOMES
from .figure import COLUMN_WIDTH, MIN_FONT_SIZE, BookFigure, color, legend


# Accuracy per cost (book/10_higher_order): error against wall time, one panel per system.
# ==============================================================================================

#: Markers of the schemes of a work–precision figure, in the order they are given.
WORK_MARKERS = ("o", "s", "^", "v", "D", "P", "X", "*")


def work_precision_plot(studies: Sequence, title: str | None = None) -> BookFigure:
    """Error against wall time, log–log, one panel per :class:`~fldisc.simulation.WorkPrecision`
    (its ``system`` as the title); in each, one curve per scheme through its step sizes (the
    largest step marked by a larger symbol). A scheme keeps its colour and marker across panels,
    and the legend, below the panels, is shared.
    """
    studies = list(studies)
    if not studies:
        raise InvalidInputError("work_precision_plot: give at least one WorkPrecision")
    fig = BookFigure(figsize=(COLUMN_WIDTH, 3.5), layout="constrained")
    axes = np.atleast_1d(fig.subplots(1, len(studies)))
    style: dict = {}
    for ax, st in zip(axes, studies):
        for label in st.errors:
            k = style.setdefault(label, len(style))
            c, marker = color(k), WORK_MARKERS[k % len(WORK_MARKERS)]
            t, e = np.asarray(st.times[label], float), np.asarray(st.errors[label], float)
            ax.loglog(t, e, "-", marker=marker, color=c, ms=3.5, lw=1.1, label=label)
            i = int(np.argmax(st.hs))
            ax.loglog(t[i], e[i], marker=marker, color=c, ms=6.5, ls="none")
        ax.set_title(st.system, fontsize=9)
        ax.set_xlabel("wall time [s]", fontsize=8.5)
        ax.tick_params(labelsize=MIN_FONT_SIZE)
        ax.xaxis.set_minor_formatter(NullFormatter())
        ax.grid(True, which="major", alpha=0.3)
    axes[0].set_ylabel(r"$\max_k \|\xi_k - \xi(t_k)\|_2$", fontsize=8.5)
    legend(fig, axes[:1], loc="outside lower center", ncol=min(4, len(style)))
    if title:
        fig.suptitle(title, fontsize=10)
    return fig


# ==============================================================================================
# Basins of attraction (book/09_sampled_data)
# ==============================================================================================

#: Colours of the outcomes of :data:`fldisc.simulation.OUTCOMES`: converged (sky blue), not
#: converged at T (yellow), diverged (vermillion), left the domain (grey); Okabe–Ito colours,
#: distinct for every kind of colour vision.
OUTCOME_COLORS = ("#56B4E9", "#F0E442", "#D55E00", "#d9d9d9")


#: The most characters a line of a row's label of :func:`basin_plot` holds.
ROW_LABEL_CHARS = 10


def basin_plot(rows: Mapping, lin=None, labels=(r"$x_3$", r"$w$"), params=None) -> BookFigure:
    """Slices of basins of attraction as images, one row per controller and one column per step.

    Parameters
    ----------
    rows : mapping
        Row title (one or two lines) → sequence of :class:`fldisc.simulation.Basin`, one per
        column (e.g. one per step size), all on the same grid.
    lin : Linearization, optional
        With it, the zero set of each factor of its singular set is drawn as a black line.
    labels : pair of str
        The axis labels of the two coordinates.
    params : mapping, optional
        Parameter values for ``lin``.

    Returns
    -------
    BookFigure
        Each pixel coloured by its outcome (:data:`OUTCOME_COLORS`), each panel with its
        converged fraction, the centre state marked with a cross; at most :data:`COLUMN_WIDTH`
        inches wide, with one legend of the outcomes below.

    Examples
    --------
    >>> import numpy as np
    >>> from fldisc.simulation import Basin
    >>> b = Basin(np.linspace(-1, 1, 3), np.linspace(-1, 1, 3), (0, 1), np.zeros(2),
    ...           np.array([[0, 0, 1], [0, 2, 3], [3, 3, 3]]), 0.1, 1.0)
    >>> fig = basin_plot({"a law": [b, b]})
    >>> len(fig.axes), bool(fig.get_size_inches()[0] <= COLUMN_WIDTH)
    (2, True)
    """
    rows = dict(rows)
    nrow, ncol = len(rows), max(len(v) for v in rows.values())
    fig = BookFigure(figsize=(COLUMN_WIDTH, 1.2 * nrow + 1.1), layout="constrained")
    axes = np.array(fig.subplots(nrow, ncol, sharex=True, sharey=True, squeeze=False))
    cmap = ListedColormap(OUTCOME_COLORS)
    for i, (title, basins) in enumerate(rows.items()):
        for j, b in enumerate(basins):
            ax = axes[i, j]
            ext = (b.xs[0], b.xs[-1], b.ys[0], b.ys[-1])
            ax.imshow(b.outcome, origin="lower", extent=ext, cmap=cmap, vmin=-0.5, vmax=len(OUTCOMES) - 0.5,
                      aspect="auto", interpolation="nearest")
            if lin is not None and lin.singular_set:
                _singular_lines(ax, lin, b, params)
            ax.plot([b.center[b.axes[0]]], [b.center[b.axes[1]]], "+", color="k", ms=6, mew=1.2)
            ax.text(0.04, 0.94, f"{100 * b.area:.0f}%", transform=ax.transAxes, fontsize=MIN_FONT_SIZE + 1, va="top",
                    bbox=dict(boxstyle="round,pad=0.15", facecolor="white", edgecolor="none", alpha=0.8))
            ax.tick_params(labelsize=MIN_FONT_SIZE)
            if i == 0:
                ax.set_title(f"$h = {b.h:g}$", fontsize=9)
            if i == nrow - 1:
                ax.set_xlabel(labels[0], fontsize=MIN_FONT_SIZE + 1)
        # lines of at most ROW_LABEL_CHARS characters: a longer one, at the size a phone needs,
        # reaches past its row into the next row's label
        short = "\n".join(textwrap.fill(line, ROW_LABEL_CHARS) for line in title.split("\n"))
        axes[i, 0].set_ylabel(f"{short}\n{labels[1]}", fontsize=MIN_FONT_SIZE + 0.5)
    # three tick labels at most, the last left out where panels stand side by side, so that the
    # labels of neighbouring panels never touch
    axes[0, 0].xaxis.set_major_locator(MaxNLocator(2, prune="upper" if ncol > 1 else None))
    axes[0, 0].yaxis.set_major_locator(MaxNLocator(2))
    handles = [Patch(facecolor=c, edgecolor="0.5", label=lab) for c, lab in zip(OUTCOME_COLORS, OUTCOMES)]
    legend(fig, [], handles, loc="outside lower center", ncol=2, fontsize=MIN_FONT_SIZE + 0.5, frameon=False)
    return fig


def _singular_lines(ax, lin, b, params):
    X, Y = np.meshgrid(np.linspace(b.xs[0], b.xs[-1], 200), np.linspace(b.ys[0], b.ys[-1], 200))
    P = np.tile(np.asarray(b.center, float), (X.size, 1))
    P[:, b.axes[0]], P[:, b.axes[1]] = X.ravel(), Y.ravel()
    with np.errstate(all="ignore"):
        S = lin.numeric(params).factors(P)
    for k in range(S.shape[1]):
        F = S[:, k].reshape(X.shape)
        if np.nanmin(F) < 0 < np.nanmax(F):
            ax.contour(X, Y, F, levels=[0], colors="k", linewidths=0.9)
