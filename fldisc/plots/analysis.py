"""Where a factor of the singular set changes sign; error against step size; eigenvalues of the discrete loop."""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np
from matplotlib.ticker import NullFormatter

from ..errors import InvalidInputError
from ..simulation import observed_order
from .figure import (COLUMN_WIDTH, BookFigure)


def sign_regions_plot(expr, xrange, yrange, fixed=None, points=None, title: str | None = None,
                      resolution: int = 401) -> BookFigure:
    """The sign of the scalar sympy expression ``expr`` over a plane: green where it is positive,
    red where it is negative, and its zero set as a black line.

    ``xrange`` and ``yrange`` are (symbol, low, high); ``fixed`` maps the other symbols of
    ``expr`` to values; ``points`` maps a legend label to an (x, y) pair to mark.
    """
    import sympy as sp

    (xs, x0, x1), (ys, y0, y1) = xrange, yrange
    expr = sp.sympify(expr).subs(fixed or {})
    if expr.free_symbols - {xs, ys}:
        raise InvalidInputError(f"sign_regions_plot: fix the symbols {expr.free_symbols - {xs, ys}}")
    X, Y = np.meshgrid(np.linspace(x0, x1, resolution), np.linspace(y0, y1, resolution))
    D = np.broadcast_to(sp.lambdify((xs, ys), expr, "numpy")(X, Y), X.shape)
    big = float(np.max(np.abs(D))) + 1.0
    fig = BookFigure(figsize=(6, 4), layout="constrained")
    ax = fig.subplots()
    ax.contourf(X, Y, D, levels=[-big, 0, big], colors=["#f6d5d5", "#d8ecd8"])
    ax.contour(X, Y, D, levels=[0], colors="k")
    for k, (label, (px, py)) in enumerate((points or {}).items()):
        ax.plot([px], [py], "os"[k % 2], color=f"C{3 * k}", label=label)
    ax.set(xlabel=f"${sp.latex(xs)}$", ylabel=f"${sp.latex(ys)}$", title=title)
    if points:
        ax.legend(loc="upper left")
    return fig


def _panel(ax, results: Mapping, ref_slopes: Sequence[float], colors: dict) -> None:
    fitted = {}
    for label, (hs, errors) in results.items():
        hs, errors = np.asarray(hs, float), np.asarray(errors, float)
        fitted[label] = slope = observed_order(errors, hs)
        color = colors.setdefault(label, f"C{len(colors) % 10}")
        ax.loglog(hs, errors, "o-", color=color, ms=4, label=f"{label}: slope {slope:.2f}")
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
                    color="0.35", fontsize=9)
    ax.xaxis.set_minor_formatter(NullFormatter())
    ax.set_xlabel("step size $h$")
    ax.grid(True, which="major", alpha=0.3)
    ax.legend(fontsize=7.5)


def order_plot(results: Mapping, ref_slopes: Sequence[float] = (2, 3),
               ylabel: str = "local error of one step") -> BookFigure:
    """Log–log plot of error against step size, with the fitted slope of each curve.

    ``results`` maps a label to ``(hs, errors)``; each curve's slope is fitted by
    :func:`fldisc.simulation.observed_order` and printed in the legend. Alternatively it maps a
    panel title to such a mapping, and then the panels are drawn side by side with shared axes
    (a label keeps its colour across panels). ``ref_slopes`` are drawn as dashed lines h^p; for
    the local error of one step, a method of order p has slope p + 1, hence the default (2, 3)
    for orders 1 and 2.
    """
    nested = bool(results) and all(isinstance(v, Mapping) for v in results.values())
    panels = results if nested else {"": results}
    fig = BookFigure(figsize=(min(COLUMN_WIDTH, 3.9 * len(panels)), 3.6 + 0.2 * len(panels)),
                     layout="constrained")
    axes = np.atleast_1d(fig.subplots(1, len(panels), sharex=True, sharey=True))
    colors: dict = {}
    for ax, (title, res) in zip(axes, panels.items()):
        _panel(ax, res, ref_slopes, colors)
        if title:
            ax.set_title(title, fontsize=10)
    axes[0].set_ylabel(ylabel)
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
    left.semilogx(hs, np.max(np.abs(ev), axis=1), color="C0", lw=1.5, label=r"$\rho(A_h + B_hK)$")
    left.axhline(1.0, color="0.4", lw=0.8, ls="--")
    if bound is not None and np.isfinite(bound):
        left.axvline(bound, color="C3", lw=1.0, ls=":", label=f"$h^* = {bound:.4f}$")
    left.set_xlabel("step size $h$")
    left.set_ylabel("spectral radius")
    left.grid(True, which="major", alpha=0.3)
    left.legend(fontsize=7.5)
    theta = np.linspace(0, 2 * np.pi, 400)
    right.plot(np.cos(theta), np.sin(theta), color="0.5", lw=0.8, label="unit circle")
    for j, i in enumerate(marked):
        right.plot(ev[i].real, ev[i].imag, "o", ms=4.5, color=f"C{j + 1}", label=f"$h = {hs[i]:g}$",
                   alpha=0.85)
    right.set_aspect("equal", adjustable="datalim")
    right.set_xlabel(rf"$\mathrm{{Re}}\,({symbol})$")
    right.set_ylabel(rf"$\mathrm{{Im}}\,({symbol})$")
    right.set_title(rf"eigenvalues ${symbol}$ of $A_h + B_hK$", fontsize=9)
    right.grid(True, alpha=0.3)
    right.legend(fontsize=7, loc="best")
    return fig


# ==============================================================================================
