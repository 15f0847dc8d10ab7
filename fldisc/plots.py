"""Figures of the book.

Every function here builds a new :class:`matplotlib.figure.Figure` and returns it; nothing goes
through ``matplotlib.pyplot``, so no global figure state is created or left behind. The figures
are of the class :class:`BookFigure`, which renders itself as PNG in Jupyter (and hence in the
built book) when it is the value of a cell, without ``%matplotlib inline``.

- :func:`sign_regions_plot`: where a scalar function (a factor of the singular set) is positive,
  negative or zero, in a plane of two coordinates with the others fixed;
- :func:`order_plot`: local (or global) error against the step size, log–log, with the fitted
  slope of each curve in its legend entry and dashed reference slopes;
- the simulation figures of the paper (``fig:state_ex1``, ``fig:control_ex1``,
  ``fig:error_ex1``): :func:`states_plot`, :func:`controls_plot`, :func:`error_plot`, their small
  multiples over h, the explorer's figure and the eigenvalues of the discrete loop;
- the gallery's figures: :func:`path_plot` (paths in a plane and a tracking error) and
  :func:`comparison_plot` (outputs and errors of several runs);
- :func:`math_lines`: a long sympy sum as LaTeX broken over several aligned lines, for displays
  that have to fit the book's text column.

Every figure is at most :data:`COLUMN_WIDTH` inches wide: at :data:`DPI` it is then shown at its
natural size in the book's text column (about 680 px at a 1280 px window), so that its labels
keep the size they were drawn at. States, controls and errors have colours of their own
(:data:`STATE_COLORS`, :data:`CONTROL_COLORS`, :data:`ERROR_COLOR`), so that a figure that shows
several of them can be read from its legends.
"""

from __future__ import annotations

import io
from collections.abc import Mapping, Sequence

import numpy as np
from matplotlib.figure import Figure
from matplotlib.ticker import NullFormatter

from .errors import InvalidInputError
from .simulation import observed_order

#: Resolution of the PNG a figure shows in a notebook.
DPI = 110

#: Width in inches of the widest figure: COLUMN_WIDTH * DPI ≈ 670 px fits the rendered book's
#: text column (676 px at a 1280 px window with a visible scrollbar).
COLUMN_WIDTH = 6.0

#: Line colours of the state components ξ_1, ξ_2, …, of the controls μ_1, μ_2, … and of an error.
STATE_COLORS = ("C0", "C1", "C2", "C3", "C4")
CONTROL_COLORS = ("C5", "C9", "C6", "C8")
ERROR_COLOR = "0.2"


def _state_color(i: int) -> str:
    return STATE_COLORS[i] if i < len(STATE_COLORS) else f"C{i % 10}"


def _control_color(i: int) -> str:
    return CONTROL_COLORS[i % len(CONTROL_COLORS)]


class BookFigure(Figure):
    """A Figure that displays itself in Jupyter (``_repr_png_``), without pyplot."""

    def _repr_png_(self) -> bytes:
        buf = io.BytesIO()
        self.savefig(buf, format="png", dpi=DPI, bbox_inches="tight")
        return buf.getvalue()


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
# Trajectories (paper: fig:state_ex1, fig:control_ex1, fig:error_ex1), small multiples over h,
# the explorer's panels and the discrete closed loop's spectrum.
# ==============================================================================================

def symbol_labels(names) -> list[str]:
    """'$x_{1}$'-style labels for sympy symbols or names."""
    import sympy as sp

    out = []
    for s in names:
        sym = s if isinstance(s, sp.Basic) else sp.Symbol(str(s))
        out.append(f"${sp.latex(sym)}$")
    return out


def _state_labels(traj, labels):
    if labels is not None:
        return list(labels)
    return [f"$\\xi_{{{i + 1}}}$" for i in range(traj.x.shape[-1])]


def _draw_states(ax, traj, labels=None, lw=1.4):
    for i, lab in enumerate(_state_labels(traj, labels)):
        ax.plot(traj.t, traj.x[:, i], lw=lw, label=lab, color=_state_color(i))
    ax.set_xlabel("$t$ [s]")
    ax.grid(True, alpha=0.3)


def _draw_controls(ax, traj, labels=None, lw=1.4):
    labels = labels or [f"$\\mu_{{{i + 1}}}$" for i in range(traj.u.shape[-1])]
    for i, lab in enumerate(labels):
        ax.step(traj.t[:-1], traj.u[:, i], where="post", lw=lw, label=lab, color=_control_color(i))
    ax.set_xlabel("$t$ [s]")
    ax.grid(True, alpha=0.3)


def _draw_errors(ax, errors: Mapping, lw=1.4, styles=None):
    styles = styles or {}
    for j, (label, (t, e)) in enumerate(errors.items()):
        t, e = np.asarray(t, float), np.asarray(e, float)
        keep = e > 0
        ax.semilogy(t[keep], e[keep], lw=lw, label=label, **{"color": f"C{j}", **styles.get(label, {})})
    ax.set_xlabel("$t$ [s]")
    ax.grid(True, which="major", alpha=0.3)


def _panels(trajs):
    """A Trajectory, or a mapping title → Trajectory, as a dict."""
    if isinstance(trajs, Mapping):
        return dict(trajs)
    return {"": trajs}


def _panel_figure(trajs, draw, ylabel: str, height: float, labels, title) -> BookFigure:
    """One panel per trajectory, side by side with a shared y-axis, each drawn by ``draw``."""
    panels = _panels(trajs)
    fig = BookFigure(figsize=(min(COLUMN_WIDTH, 3.6 * len(panels) + 0.4), height), layout="constrained")
    axes = np.atleast_1d(fig.subplots(1, len(panels), sharey=True))
    for ax, (name, traj) in zip(axes, panels.items()):
        draw(ax, traj, labels)
        if name:
            ax.set_title(name, fontsize=9.5)
    axes[0].set_ylabel(ylabel)
    axes[-1].legend(fontsize=8, loc="upper right")
    if title:
        fig.suptitle(title, fontsize=10)
    return fig


def states_plot(trajs, labels=None, title: str | None = None) -> BookFigure:
    """The states ξ_k = (x_k, w_k) against t_k, one line per component (paper: ``fig:state_ex1``).

    ``trajs``: a :class:`fldisc.simulation.Trajectory`, or a mapping panel title → Trajectory for
    panels side by side with a shared y-axis (e.g. the lifted scheme beside the Euler scheme).
    ``labels`` default to ξ_1…ξ_n."""
    return _panel_figure(trajs, _draw_states, "state", 3.2, labels, title)


def controls_plot(trajs, labels=None, title: str | None = None) -> BookFigure:
    """The controls μ_k, held on [t_k, t_{k+1}) (paper: ``fig:control_ex1``); ``trajs`` as in
    :func:`states_plot`."""
    return _panel_figure(trajs, _draw_controls, "control", 2.9, labels, title)


def error_plot(errors: Mapping, title: str | None = None,
               ylabel: str = r"$\|\xi(t_k) - \xi_k\|_2$", styles: Mapping | None = None) -> BookFigure:
    """The global error against t_k on a log scale, one line per entry of ``errors`` (a mapping
    label → (t, e), e.g. from :func:`fldisc.simulation.global_error`; paper: ``fig:error_ex1``).
    ``styles`` maps a label to keyword arguments of its line (colour, line style)."""
    fig = BookFigure(figsize=(COLUMN_WIDTH, 3.2), layout="constrained")
    ax = fig.subplots()
    _draw_errors(ax, errors, styles=styles)
    ax.set_ylabel(ylabel)
    ax.legend(fontsize=8)
    if title:
        ax.set_title(title, fontsize=10)
    return fig


def small_multiples(runs: Sequence[Mapping], labels=None, control_labels=None, title: str | None = None,
                    error_label: str = r"error $\|\xi(t_k) - \xi_k\|_2$") -> BookFigure:
    """Small multiples over runs (e.g. over step sizes): one row per run, and the columns states,
    controls and error; sized for the book's text column.

    Each run is a mapping with ``title`` (shown at the left of its row, e.g. "h = 0.1") and either
    ``traj`` (a Trajectory) and ``error`` ((t, e), optional), or ``message`` (a readable sentence
    shown across the row in place of the three panels, for a run that diverged or left the
    domain). The panels of a column share their axes. States, controls and the error have
    different colours, and one legend above the grid names every line: ``labels`` (states,
    default ξ_1…ξ_n), ``control_labels`` (default μ_1…μ_m) and ``error_label``."""
    nrow = max(1, len(runs))
    heights = [0.45 if run.get("message") else 1.0 for run in runs] or [1.0]  # a sentence needs less room
    fig = BookFigure(figsize=(COLUMN_WIDTH, 1.25 * sum(heights) + 1.0), layout="constrained")
    axes = np.array(fig.subplots(nrow, 3, sharex=True, squeeze=False, gridspec_kw={"height_ratios": heights}))
    drawn = []
    for i, run in enumerate(runs):
        states_ax, controls_ax, error_ax = axes[i]
        states_ax.set_ylabel(run.get("title", ""), fontsize=9)
        if run.get("message"):
            _message_row(axes[i], ": ".join(filter(None, (run.get("title"), run["message"]))))
            continue
        drawn.append(i)
        traj = run["traj"]
        _draw_states(states_ax, traj, labels, lw=1.0)
        _draw_controls(controls_ax, traj, control_labels, lw=1.0)
        if run.get("error") is not None:
            _draw_errors(error_ax, {error_label: run["error"]}, lw=1.0, styles={error_label: {"color": ERROR_COLOR}})
        else:
            error_ax.set_axis_off()
    handles, labs = [], []
    for col in range(3):
        rows = [i for i in drawn if axes[i, col].axison]
        if not rows:
            continue
        lims = [axes[i, col].get_ylim() for i in rows]
        lo, hi = min(lim[0] for lim in lims), max(lim[1] for lim in lims)
        for i in rows:
            axes[i, col].set_ylim(lo, hi)
            axes[i, col].tick_params(labelsize=7.5)
            if i != rows[-1]:
                axes[i, col].set_xlabel("")
                axes[i, col].tick_params(labelbottom=False)
        axes[rows[0], col].set_title(("states", "controls", "global error")[col], fontsize=9)
        h, lab = axes[rows[0], col].get_legend_handles_labels()
        handles += h
        labs += lab
    if handles:  # one legend that names every line: the states, the controls and the error
        fig.legend(handles, labs, loc="outside lower center", ncol=len(labs), fontsize=8, frameon=False,
                   handlelength=1.2, columnspacing=0.9)
    if title:
        fig.suptitle(title, fontsize=10)
    return fig


def _message_row(row_axes, text: str):
    """A run that could not be drawn: its three panels give way to one sentence across the row."""
    import textwrap

    for ax in row_axes:
        ax.set_axis_off()
    note = row_axes[1].text(0.5, 0.5, textwrap.fill(text, 90), ha="center", va="center", fontsize=8,
                            transform=row_axes[1].transAxes, color="0.15",
                            bbox=dict(boxstyle="round", facecolor="#fff4e5", edgecolor="#e0a040"))
    note.set_in_layout(False)  # the sentence spans the row; it must not widen the middle column


def explorer_figure(labels=None, control_labels=None, n: int = 5, m: int = 2) -> BookFigure:
    """A three-panel figure (states, controls, error) for the explorer to update in place with
    :func:`draw_explorer` and encode with :func:`explorer_png`.

    A redraw must be cheap: the lines and the title are animated artists drawn over a cached
    background (axes, ticks, legends), and the axis limits are rounded outward to tick values and
    kept while the data fit them well, so most slider moves only redraw the lines."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.ticker import FuncFormatter, LogLocator, MaxNLocator, NullFormatter, NullLocator

    fig = BookFigure(figsize=(10.5, 3.0), dpi=72)
    FigureCanvasAgg(fig)
    fig.subplots_adjust(left=0.055, right=0.99, bottom=0.15, top=0.80, wspace=0.27)
    a, b, c = fig.subplots(1, 3)
    labels = labels or [f"ξ{i + 1}" for i in range(n)]
    control_labels = control_labels or [f"μ{i + 1}" for i in range(m)]
    states = [a.plot([], [], lw=1.1, color=_state_color(i), label=lab, animated=True)[0]
              for i, lab in enumerate(labels)]
    controls = [b.plot([], [], lw=1.1, color=_control_color(i), drawstyle="steps-post", label=lab, animated=True)[0]
                for i, lab in enumerate(control_labels)]
    (err,) = c.semilogy([1.0], [1.0], lw=1.1, color=ERROR_COLOR, animated=True)
    c.yaxis.set_major_locator(LogLocator(numticks=7))
    c.yaxis.set_major_formatter(FuncFormatter(lambda y, _: f"{y:.0e}"))
    c.yaxis.set_minor_locator(NullLocator())
    c.yaxis.set_minor_formatter(NullFormatter())
    for ax, name in ((a, "states"), (b, "controls"), (c, "global error ‖ξ(t_k) − ξ_k‖₂")):
        ax.set_title(name, fontsize=9)
        ax.set_xlabel("t [s]", fontsize=8)
        ax.tick_params(labelsize=7)
        ax.grid(True, alpha=0.3)
        ax.xaxis.set_major_locator(MaxNLocator(5))
    for ax in (a, b):
        ax.yaxis.set_major_locator(MaxNLocator(5))
    a.legend(fontsize=7, ncol=3, loc="upper right")
    b.legend(fontsize=7, loc="upper right")
    title = fig.suptitle("", fontsize=9, animated=True)
    fig._fldisc_artists = dict(states=states, controls=controls, error=err, axes=(a, b, c), title=title,
                               limits=None, background=None)
    return fig


def _nice_limits(lo: float, hi: float, log: bool = False) -> tuple[float, float]:
    from matplotlib.ticker import MaxNLocator

    if not (np.isfinite(lo) and np.isfinite(hi)):
        return (1e-8, 1.0) if log else (-1.0, 1.0)
    if log:
        top = 10.0 ** np.ceil(np.log10(hi))
        return top * 1e-5, top
    if hi - lo < 1e-12:
        lo, hi = lo - 0.5, hi + 0.5
    ticks = MaxNLocator(5).tick_values(lo, hi)
    return float(ticks[0]), float(ticks[-1])


def _keep(old, lo, hi) -> bool:
    """Keep the old limits while the data fit and fill at least 40% of them."""
    return old is not None and old[0] <= lo and hi <= old[1] and (hi - lo) >= 0.4 * (old[1] - old[0])


def draw_explorer(fig, traj, error, title: str = "") -> BookFigure:
    """Update an :func:`explorer_figure` in place with a run: states, controls and the error
    (``error`` = (t, e), or None). Redraws the background only when the limits change."""
    art = fig._fldisc_artists
    a, b, c = art["axes"]
    t = traj.t
    for i, line in enumerate(art["states"]):
        line.set_data(t, traj.x[:, i])
    for i, line in enumerate(art["controls"]):
        line.set_data(t[:-1], traj.u[:, i])
    emax = 1.0
    if error is not None:
        te, e = (np.asarray(v, float) for v in error)
        keep = e > 0
        art["error"].set_data(te[keep], e[keep])
        emax = float(e.max()) if keep.any() else 1.0
    else:
        art["error"].set_data([], [])
    art["title"].set_text(title)
    old = art["limits"] or (None, None, None, None)
    xs, us = traj.x, traj.u
    new = [(0.0, float(t[-1]))]
    for data, prev in ((xs, old[1]), (us, old[2])):
        lo, hi = float(np.nanmin(data)), float(np.nanmax(data))
        new.append(prev if _keep(prev, lo, hi) else _nice_limits(lo, hi))
    prev = old[3]
    keep_log = prev is not None and prev[1] * 1e-2 <= emax <= prev[1]  # within two decades below the top
    new.append(prev if keep_log else _nice_limits(0.0, emax, log=True))
    new = tuple(new)
    canvas = fig.canvas
    if new != art["limits"] or art["background"] is None:
        a.set_xlim(new[0]), b.set_xlim(new[0]), c.set_xlim(new[0])
        a.set_ylim(new[1]), b.set_ylim(new[2]), c.set_ylim(new[3])
        canvas.draw()  # the animated artists are left out of the background
        art["background"] = canvas.copy_from_bbox(fig.bbox)
        art["limits"] = new
    else:
        canvas.restore_region(art["background"])
    for ax, lines in ((a, art["states"]), (b, art["controls"]), (c, [art["error"]])):
        for line in lines:
            ax.draw_artist(line)
    fig.draw_artist(art["title"])
    return fig


def explorer_png(fig) -> bytes:
    """The explorer figure's current canvas (as drawn by :func:`draw_explorer`) as PNG bytes."""
    from PIL import Image

    buf = io.BytesIO()
    w, h = fig.canvas.get_width_height()
    Image.frombuffer("RGBA", (w, h), fig.canvas.buffer_rgba(), "raw", "RGBA", 0, 1).save(
        buf, format="png", compress_level=1)
    return buf.getvalue()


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


def _error_panel(ax, errors: Mapping, ylabel: str, offset: int = 1):
    """Errors on a log scale, one line per entry, in the run styles from ``offset`` on."""
    for j, (label, (t, e)) in enumerate(errors.items()):
        t, e = np.asarray(t, float), np.asarray(e, float)
        keep = e > 0
        ax.semilogy(t[keep], e[keep], label=label, **_run_style(j + offset, f"C{j}"))
    ax.set_xlabel("$t$ [s]")
    ax.set_ylabel(ylabel)
    ax.grid(True, which="major", alpha=0.3)
    ax.legend(fontsize=7.5)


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
        style = _run_style(j + 1, f"C{j}")
        (line,) = plane.plot(px, py, label=label, **style)
        plane.plot([px[0]], [py[0]], "o", ms=4, color=line.get_color())
    plane.set_aspect("equal", adjustable="datalim")
    plane.set(xlabel=labels[0], ylabel=labels[1])
    plane.grid(True, alpha=0.3)
    plane.legend(fontsize=7.5, loc="best")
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
    maps a label to (t, e), drawn in the styles of the runs after the first.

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
            style = _run_style(j, _state_color(i))
            if j == 0:  # the reference: thin, black, on top of the runs it is compared with
                style.update(color="0.15", zorder=3)
            left.plot(t, Y[:, i], label=f"{output_labels[i]}, {run}" if j > 0 else None, **style)
    left.plot([], [], label=next(iter(outputs)), **RUN_STYLES[0])
    left.set_xlabel("$t$ [s]")
    left.set_ylabel(ylabel)
    left.grid(True, alpha=0.3)
    left.legend(fontsize=7, loc="best")
    _error_panel(right, errors, error_label)
    if title:
        fig.suptitle(title, fontsize=10)
    return fig


# ==============================================================================================
# Long formulas for the text column
# ==============================================================================================

def _latex_width(tex: str) -> float:
    """A rough rendered width of a LaTeX string, in characters: fractions count their wider part,
    sub- and superscripts 0.7, a command one character (\\operatorname{…} and \\text{…} their
    text); enough to decide where a long sum must break."""
    pos = 0

    def group() -> float:  # the width of {…} or of one token at pos
        nonlocal pos
        if pos < len(tex) and tex[pos] == "{":
            pos += 1
            w = seq("}")
            pos += 1
            return w
        return token()

    def token() -> float:
        nonlocal pos
        if pos >= len(tex):
            return 0.0
        c = tex[pos]
        if c == "\\":
            j = pos + 1
            while j < len(tex) and tex[j].isalpha():
                j += 1
            name = tex[pos + 1:j] or tex[pos + 1:pos + 2]
            pos = max(j, pos + 2) if name and not name[0].isalpha() else j
            if name == "frac":
                return max(group(), group())
            if name in ("operatorname", "text", "mathrm", "mathbf"):
                return group()
            if name == "sqrt":
                return group() + 1.0
            if name in ("left", "right", "bigl", "bigr", "Bigl", "Bigr", "big", "Big"):
                return token()
            if name in (",", ";", "!", " ", "quad"):
                return 0.3
            return 1.0
        pos += 1
        if c in "^_":
            return 0.7 * group()
        if c in " {}":
            return 0.0
        if c in "+-=<>":  # a binary operator or relation, with its spaces
            return 1.8
        return 1.0

    def seq(stop: str | None = None) -> float:
        nonlocal pos
        w = 0.0
        while pos < len(tex) and (stop is None or tex[pos] != stop):
            w += group() if tex[pos] == "{" else token()
        return w

    return seq()


def math_lines(lhs: str, expr, width: float = 48, order: str | None = None, aligned: bool = True) -> str:
    """``lhs = expr`` as LaTeX, with a long sum broken into ``aligned`` lines.

    Parameters
    ----------
    lhs : str
        The LaTeX of the left-hand side; ``""`` for the right-hand side alone (e.g. inline in a
        table or list, where the lines are then aligned on their left).
    expr : sympy expression
        The right-hand side; if it is a sum whose LaTeX is wider than ``width`` characters (as
        :func:`_latex_width` estimates them), its terms are distributed over several lines,
        each continued with its sign.
    width : float
        The widest line, in characters (about 55 fit the book's column at 1280 px; the default
        leaves room for an equation number).
    order : str, optional
        The term order, passed to sympy's LaTeX printer (e.g. ``"rev-lex"``).
    aligned : bool
        False: return the rows only (``lhs &= …`` and its continuation rows), to be joined with
        the rows of other formulas by ``\\\\`` inside one ``aligned`` environment.

    Returns
    -------
    str
        LaTeX for ``IPython.display.Math`` or ``$…$``: ``lhs = …`` on one line when it fits,
        else an ``aligned`` environment (or its rows, with ``aligned=False``).

    Examples
    --------
    >>> import sympy as sp
    >>> x = sp.Symbol("x")
    >>> math_lines("y", x + 1)
    'y = x + 1'
    >>> print(math_lines("y", sum(x**k for k in range(12)), width=20))
    \\begin{aligned}y &= x^{11} + x^{10} + x^{9} + x^{8} + x^{7} \\\\ &\\quad + x^{6} + x^{5} + x^{4} + x^{3} + x^{2} \\\\ &\\quad + x + 1\\end{aligned}
    """
    import sympy as sp

    expr = sp.sympify(expr)
    whole = sp.latex(expr, order=order)
    first = f"{lhs} &= " if lhs else "&"
    if not isinstance(expr, sp.Add) or _latex_width(lhs + whole) <= width:
        if not aligned:
            return first + whole
        return f"{lhs} = {whole}" if lhs else whole
    lines: list[str] = []
    line, used = "", _latex_width(lhs) + 1
    for k, term in enumerate(expr.as_ordered_terms(order=order)):
        tex = sp.latex(term, order=order)
        sign, body = ("-", tex[1:].lstrip()) if tex.startswith("-") else ("+", tex)
        piece = (f"- {body}" if sign == "-" else body) if k == 0 else f" {sign} {body}"
        w = _latex_width(piece)
        if line and used + w > width:
            lines.append(line)
            line, used = f"{sign} {body}", 2 + w
        else:
            line, used = line + piece, used + w
    lines.append(line)
    rows = first + " \\\\ &\\quad ".join(lines)
    return "\\begin{aligned}" + rows + "\\end{aligned}" if aligned else rows


# ==============================================================================================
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
            color, marker = f"C{k % 10}", WORK_MARKERS[k % len(WORK_MARKERS)]
            t, e = np.asarray(st.times[label], float), np.asarray(st.errors[label], float)
            ax.loglog(t, e, "-", marker=marker, color=color, ms=3.5, lw=1.1, label=label)
            i = int(np.argmax(st.hs))
            ax.loglog(t[i], e[i], marker=marker, color=color, ms=6.5, ls="none")
        ax.set_title(st.system, fontsize=9)
        ax.set_xlabel("wall time [s]", fontsize=8.5)
        ax.tick_params(labelsize=7.5)
        ax.xaxis.set_minor_formatter(NullFormatter())
        ax.grid(True, which="major", alpha=0.3)
    axes[0].set_ylabel(r"$\max_k \|\xi_k - \xi(t_k)\|_2$", fontsize=8.5)
    handles, labels = axes[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="outside lower center", ncol=min(4, len(labels)), fontsize=7.5)
    if title:
        fig.suptitle(title, fontsize=10)
    return fig


# ==============================================================================================
# Basins of attraction (book/09_sampled_data)
# ==============================================================================================

#: Colours of the outcomes of :data:`fldisc.simulation.OUTCOMES`: converged, not converged at T,
#: diverged, left the domain.
OUTCOME_COLORS = ("#4c9a5b", "#f0c05a", "#c8463d", "#d9d9d9")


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
    from matplotlib.colors import ListedColormap
    from matplotlib.patches import Patch

    from .simulation import OUTCOMES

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
            ax.text(0.04, 0.94, f"{100 * b.area:.0f}%", transform=ax.transAxes, fontsize=7.5, va="top",
                    bbox=dict(boxstyle="round,pad=0.15", facecolor="white", edgecolor="none", alpha=0.8))
            ax.tick_params(labelsize=7)
            if i == 0:
                ax.set_title(f"$h = {b.h:g}$", fontsize=9)
            if i == nrow - 1:
                ax.set_xlabel(labels[0], fontsize=8)
        axes[i, 0].set_ylabel(f"{title}\n{labels[1]}", fontsize=7.5)
    handles = [Patch(facecolor=c, edgecolor="0.5", label=lab) for c, lab in zip(OUTCOME_COLORS, OUTCOMES)]
    fig.legend(handles=handles, loc="outside lower center", ncol=len(handles), fontsize=7.5, frameon=False)
    return fig


def _singular_lines(ax, lin, b, params):
    X, Y = np.meshgrid(np.linspace(b.xs[0], b.xs[-1], 200), np.linspace(b.ys[0], b.ys[-1], 200))
    P = np.tile(np.asarray(b.center, float), (X.size, 1))
    P[:, b.axes[0]], P[:, b.axes[1]] = X.ravel(), Y.ravel()
    with np.errstate(all="ignore"):
        S = lin._factors_batch(P, lin.system.param_values(params))[:, :len(lin.singular_set)]
    for k in range(S.shape[1]):
        F = S[:, k].reshape(X.shape)
        if np.nanmin(F) < 0 < np.nanmax(F):
            ax.contour(X, Y, F, levels=[0], colors="k", linewidths=0.9)
