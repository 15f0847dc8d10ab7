"""Where a factor of the singular set changes sign; error against step size; eigenvalues of the discrete loop."""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np
import sympy as sp
from matplotlib.lines import Line2D
from matplotlib.patches import Patch
from matplotlib.ticker import NullFormatter

from ..errors import InvalidInputError
from ..simulation import observed_order
from .figure import COLUMN_WIDTH, LINE_STYLES, MIN_FONT_SIZE, BookFigure, color, legend


#: The shades of :func:`sign_regions_plot`: where the expression is positive and negative.
POSITIVE_COLOR, NEGATIVE_COLOR = "#cce3f2", "#f7d9b8"


def sign_regions_plot(expr, xrange, yrange, fixed=None, points=None, title: str | None = None,
                      resolution: int = 401) -> BookFigure:
    """The sign of the scalar sympy expression ``expr`` over a plane: shaded blue where it is
    positive, hatched orange where it is negative, and its zero set as a black line, with a
    legend of the three below the axes (the two shades differ for every kind of colour vision,
    and in grey).

    ``xrange`` and ``yrange`` are (symbol, low, high); ``fixed`` maps the other symbols of
    ``expr`` to values; ``points`` maps a legend label to an (x, y) pair to mark.
    """
    (xs, x0, x1), (ys, y0, y1) = xrange, yrange
    expr = sp.sympify(expr).subs(fixed or {})
    if expr.free_symbols - {xs, ys}:
        raise InvalidInputError(f"sign_regions_plot: fix the symbols {expr.free_symbols - {xs, ys}}")
    X, Y = np.meshgrid(np.linspace(x0, x1, resolution), np.linspace(y0, y1, resolution))
    D = np.broadcast_to(sp.lambdify((xs, ys), expr, "numpy")(X, Y), X.shape)
    big = float(np.max(np.abs(D))) + 1.0
    fig = BookFigure(figsize=(6, 4), layout="constrained")
    ax = fig.subplots()
    ax.contourf(X, Y, D, levels=[-big, 0, big], colors=[NEGATIVE_COLOR, POSITIVE_COLOR], hatches=["//", None])
    ax.contour(X, Y, D, levels=[0], colors="k")
    for k, (label, (px, py)) in enumerate((points or {}).items()):
        ax.plot([px], [py], "os"[k % 2], color=color(6 if k % 2 else 1), label=label)
    ax.set(xlabel=f"${sp.latex(xs)}$", ylabel=f"${sp.latex(ys)}$", title=title)
    keys = [Patch(facecolor=POSITIVE_COLOR, label="> 0"), Patch(facecolor=NEGATIVE_COLOR, hatch="//", label="< 0"),
            Line2D([], [], color="k", label="= 0")]
    # Below the axes: a legend beside them would reach over a title wider than the axes.
    legend(fig, handles=keys, loc="outside lower center", ncol=3, fontsize=MIN_FONT_SIZE + 1)
    return fig


def _panel(ax, results: Mapping, ref_slopes: Sequence[float], colors: dict) -> dict:
    """One log–log panel of ``order_plot``; returns its fitted slopes, label → slope."""
    fitted = {}
    for label, (hs, errors) in results.items():
        hs, errors = np.asarray(hs, float), np.asarray(errors, float)
        fitted[label] = observed_order(errors, hs)
        k = colors.setdefault(label, len(colors))
        ax.loglog(hs, errors, color=color(k), marker="os^vDP"[k % 6], ls=LINE_STYLES[k % len(LINE_STYLES)], ms=4,
                  label=label)
    # A reference line h^p runs parallel to the curve whose slope is nearest p, a factor 3 above it
    # (and is left out of a panel where no curve has a slope within 1/2 of p).
    for p in ref_slopes:
        label = min(fitted, key=lambda k: abs(fitted[k] - p))
        if len(ref_slopes) > 1 and abs(fitted[label] - p) > 0.5:
            continue
        hs, errors = (np.asarray(a, float) for a in results[label])
        i = int(np.argmax(hs))
        ref = 3 * errors[i] * (hs / hs[i]) ** p
        ax.loglog(hs, ref, "--", color="0.5", lw=1)
        mid = np.sqrt(hs.min() * hs.max())
        ax.annotate(f"$h^{{{p:g}}}$", (mid, 3 * errors[i] * (mid / hs[i]) ** p),
                    textcoords="offset points", xytext=(0, 4), ha="right", va="bottom",
                    color="0.35", fontsize=MIN_FONT_SIZE + 1)
    ax.xaxis.set_minor_formatter(NullFormatter())
    ax.set_xlabel("step size $h$")
    ax.grid(True, which="major", alpha=0.3)
    return fitted


def _slope_labels(axes, slopes: Sequence[dict]) -> None:
    """Name each curve with its fitted slope, or its slopes in panel order when several panels
    draw it, so that one legend serves every panel."""
    for ax in axes:
        for line in ax.get_lines():
            label = line.get_label()
            found = [f"{s[label]:.2f}" for s in slopes if label in s]
            if found:
                line.set_label(f"{label}: slope{'s' * (len(found) > 1)} {', '.join(found)}")


def order_plot(results: Mapping, ref_slopes: Sequence[float] = (2, 3),
               ylabel: str = "local error of one step") -> BookFigure:
    """Log–log plot of error against step size, with the fitted slope of each curve.

    Parameters
    ----------
    results : mapping
        Label → ``(hs, errors)``: one panel, a curve per label. Or panel title → such a mapping:
        panels side by side with shared axes, where a label keeps its colour and marker.
    ref_slopes : sequence of float
        Slopes p of dashed reference lines h^p; for the local error of one step, a method of
        order p has slope p + 1, hence the default (2, 3) for orders 1 and 2. In a panel of
        several, a reference line is drawn only where some curve's slope is within 1/2 of p.
    ylabel : str
        The label of the error axis.

    Returns
    -------
    BookFigure
        One legend below the axes, shared by the panels, naming each curve with its slope
        fitted by :func:`fldisc.simulation.observed_order` (its slopes in panel order when
        several panels draw it); it covers no curve and no reference line's label.

    Examples
    --------
    >>> import numpy as np
    >>> hs = np.array([0.1, 0.05, 0.025])
    >>> fig = order_plot({"one": {"a": (hs, hs ** 2)}, "two": {"a": (hs, hs ** 3), "b": (hs, hs)}})
    >>> [t.get_text() for t in fig.legends[0].get_texts()], [ax.get_legend() for ax in fig.axes]
    (['a: slopes 2.00, 3.00', 'b: slope 1.00'], [None, None])
    """
    nested = bool(results) and all(isinstance(v, Mapping) for v in results.values())
    panels = results if nested else {"": results}
    fig = BookFigure(figsize=(min(COLUMN_WIDTH, 3.9 * len(panels)), 3.6 + 0.2 * len(panels)),
                     layout="constrained")
    axes = np.atleast_1d(fig.subplots(1, len(panels), sharex=True, sharey=True))
    colors: dict = {}
    slopes = [_panel(ax, res, ref_slopes, colors) for ax, res in zip(axes, panels.values())]
    for ax, title in zip(axes, panels):
        if title:
            ax.set_title(title, fontsize=10)
    axes[0].set_ylabel(ylabel)
    _slope_labels(axes, slopes)
    # Below the axes, where it covers neither a curve nor the label of a reference line.
    legend(fig, axes, loc="outside lower center", ncol=2)
    return fig


# ==============================================================================================


def eigenvalue_plot(hs, eigenvalues, bound: float | None = None, marked=(), symbol: str = r"\sigma") -> BookFigure:
    """The discrete closed loop's spectrum against h: left, the spectral radius ρ(A_h + B_hK)
    (log h) with the stability bound h* marked; right, the eigenvalues in the complex plane for
    the step sizes in ``marked`` (indices into ``hs``), with the unit circle.

    ``symbol`` is the LaTeX name of the eigenvalues drawn on the right, for the axis labels
    (e.g. ``1 + h\\lambda`` when the loop matrix is I + h(A + BK), whose eigenvalues are 1 + hλ
    for the eigenvalues λ of A + BK)."""
    hs = np.asarray(hs, float)
    ev = np.asarray(eigenvalues)
    fig = BookFigure(figsize=(COLUMN_WIDTH, 3.3), layout="constrained")
    left, right = fig.subplots(1, 2, gridspec_kw={"width_ratios": [1.15, 1]})
    left.semilogx(hs, np.max(np.abs(ev), axis=1), color=color(0), lw=1.5, label=r"$\rho(A_h + B_hK)$")
    left.axhline(1.0, color="0.4", lw=0.8, ls="--")
    if bound is not None and np.isfinite(bound):
        left.axvline(bound, color=color(1), lw=1.0, ls=":", label=f"$h^* = {bound:.4f}$")
    left.set_xlabel("step size $h$")
    left.set_ylabel("spectral radius")
    left.grid(True, which="major", alpha=0.3)
    legend(left)
    theta = np.linspace(0, 2 * np.pi, 400)
    right.plot(np.cos(theta), np.sin(theta), color="0.5", lw=0.8, label="unit circle")
    for j, i in enumerate(marked):
        right.plot(ev[i].real, ev[i].imag, "os^vD"[j % 5], ms=4.5, color=color(j + 1), label=f"$h = {hs[i]:g}$",
                   alpha=0.85)
    right.set_aspect("equal", adjustable="datalim")
    right.set_xlabel(rf"$\mathrm{{Re}}\,({symbol})$")
    right.set_ylabel(rf"$\mathrm{{Im}}\,({symbol})$")
    right.set_title(rf"eigenvalues ${symbol}$ of $A_h + B_hK$", fontsize=9)
    right.grid(True, alpha=0.3)
    legend(right, loc="best")
    return fig


# ==============================================================================================
