"""States, controls and errors of runs (paper: fig:state_ex1, fig:control_ex1, fig:error_ex1), small multiples over h, and the explorer's figure."""

from __future__ import annotations

import io
import textwrap
from collections.abc import Mapping, Sequence

import numpy as np
import sympy as sp
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.ticker import FuncFormatter, LogLocator, MaxNLocator, NullFormatter, NullLocator
from PIL import Image

from .figure import (COLUMN_WIDTH, DPI, ERROR_COLOR, MIN_FONT_SIZE, BookFigure, color, control_color, legend,
                     line_style, readable_font_size, state_color)


# Trajectories (paper: fig:state_ex1, fig:control_ex1, fig:error_ex1), small multiples over h,
# the explorer's panels and the discrete closed loop's spectrum.
# ==============================================================================================

#: Height in inches of a row of panels of :func:`small_multiples`.
ROW_HEIGHT = 1.25


def symbol_labels(names) -> list[str]:
    """``'$x_{1}$'``-style labels for sympy symbols or names."""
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
        ax.plot(traj.t, traj.x[:, i], lw=lw, label=lab, color=state_color(i), ls=line_style(i))
    ax.set_xlabel("$t$ [s]")
    ax.grid(True, alpha=0.3)


def _draw_controls(ax, traj, labels=None, lw=1.4):
    labels = labels or [f"$\\mu_{{{i + 1}}}$" for i in range(traj.u.shape[-1])]
    for i, lab in enumerate(labels):
        ax.step(traj.t[:-1], traj.u[:, i], where="post", lw=lw, label=lab, color=control_color(i),
                ls=line_style(i))
    ax.set_xlabel("$t$ [s]")
    ax.grid(True, alpha=0.3)


def _draw_errors(ax, errors: Mapping, lw=1.4, styles=None):
    styles = styles or {}
    for j, (label, (t, e)) in enumerate(errors.items()):
        t, e = np.asarray(t, float), np.asarray(e, float)
        keep = e > 0
        ax.semilogy(t[keep], e[keep], lw=lw, label=label, **{"color": color(j), "ls": line_style(j), **styles.get(label, {})})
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
    legend(fig, axes[-1:], loc="outside right upper")  # beside the panels: it never covers a curve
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
    ``styles`` maps a label to keyword arguments of its line (colour, line style). The legend is
    below the axes, in as many columns as fit: it covers no curve, however many there are."""
    fig = BookFigure(figsize=(COLUMN_WIDTH, 3.2), layout="constrained")
    ax = fig.subplots()
    _draw_errors(ax, errors, styles=styles)
    ax.set_ylabel(ylabel)
    below = legend(fig, loc="outside lower center", ncol=2)
    if below is not None:  # the figure grows by the legend's height: the axes keep theirs
        fig.draw_without_rendering()
        fig.set_size_inches(COLUMN_WIDTH, 3.2 + below.get_window_extent().height / fig.dpi)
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
    notes = {i: _message_text(": ".join(filter(None, (run.get("title"), run["message"]))))
             for i, run in enumerate(runs) if run.get("message")}
    # a sentence takes the height of its lines, a row of panels ROW_HEIGHT inches
    heights = [notes[i][1] / ROW_HEIGHT if i in notes else 1.0 for i in range(len(runs))] or [1.0]
    fig = BookFigure(figsize=(COLUMN_WIDTH, ROW_HEIGHT * sum(heights) + 1.0), layout="constrained")
    axes = np.array(fig.subplots(nrow, 3, sharex=True, squeeze=False, gridspec_kw={"height_ratios": heights}))
    drawn = []
    for i, run in enumerate(runs):
        states_ax, controls_ax, error_ax = axes[i]
        states_ax.set_ylabel(run.get("title", ""), fontsize=9)
        if i in notes:
            _message_row(axes[i], notes[i][0])
            continue
        drawn.append(i)
        traj = run["traj"]
        _draw_states(states_ax, traj, labels, lw=1.0)
        _draw_controls(controls_ax, traj, control_labels, lw=1.0)
        if run.get("error") is not None:
            _draw_errors(error_ax, {error_label: run["error"]}, lw=1.0, styles={error_label: {"color": ERROR_COLOR}})
        else:
            error_ax.set_axis_off()
    handles = []  # the first drawn Axes of each column
    for col in range(3):
        rows = [i for i in drawn if axes[i, col].axison]
        if not rows:
            continue
        lims = [axes[i, col].get_ylim() for i in rows]
        lo, hi = min(lim[0] for lim in lims), max(lim[1] for lim in lims)
        for i in rows:
            axes[i, col].set_ylim(lo, hi)
            axes[i, col].tick_params(labelsize=MIN_FONT_SIZE)
            if i != rows[-1]:
                axes[i, col].set_xlabel("")
                axes[i, col].tick_params(labelbottom=False)
        axes[rows[0], col].set_title(("states", "controls", "global error")[col], fontsize=9)
        handles.append(axes[rows[0], col])
    if handles:  # one legend that names every line: the states, the controls and the error
        # one row holds eight entries at the size a phone needs; more go in rows of equal length
        n = sum(len(ax.get_legend_handles_labels()[1]) for ax in handles)
        ncol = -(-n // -(-n // 8))
        legend(fig, handles, loc="outside lower center", ncol=ncol, frameon=False, handlelength=1.6,
               columnspacing=0.9)
    if title:
        fig.suptitle(title, fontsize=10)
    return fig


def _message_text(text: str) -> tuple[str, float]:
    """A sentence wrapped to as many characters a line as a row of a figure COLUMN_WIDTH wide
    holds at the size the figure will show it in (an average character is about half as wide
    as the font size), and the height in inches its lines and box take."""
    size = readable_font_size(COLUMN_WIDTH * DPI)
    wrapped = textwrap.fill(text, int(0.9 * COLUMN_WIDTH * 72 / (0.55 * size)))
    return wrapped, (wrapped.count("\n") + 1) * 1.3 * size / 72 + 0.25


def _message_row(row_axes, text: str):
    """A run that could not be drawn: its three panels give way to one sentence across the row."""
    for ax in row_axes:
        ax.set_axis_off()
    size = readable_font_size(row_axes[0].figure.get_size_inches()[0] * DPI)
    note = row_axes[1].text(0.5, 0.5, text, ha="center", va="center", fontsize=size,
                            transform=row_axes[1].transAxes, color="0.15",
                            bbox=dict(boxstyle="round", facecolor="#fff4e5", edgecolor="#e0a040"))
    note.set_in_layout(False)  # the sentence spans the row; it must not widen the middle column


def explorer_figure(labels=None, control_labels=None, n: int = 5, m: int = 2) -> BookFigure:
    """A three-panel figure (states, controls, error) for the explorer to update in place with
    :func:`draw_explorer` and encode with :func:`explorer_png`.

    A redraw must be cheap: the lines and the title are animated artists drawn over a cached
    background (axes, ticks, legends), and the axis limits are rounded outward to tick values and
    kept while the data fit them well, so most slider moves only redraw the lines."""
    fig = BookFigure(figsize=(10.5, 3.0), dpi=72)
    FigureCanvasAgg(fig)
    fig.subplots_adjust(left=0.055, right=0.99, bottom=0.15, top=0.80, wspace=0.27)
    a, b, c = fig.subplots(1, 3)
    labels = labels or [f"ξ{i + 1}" for i in range(n)]
    control_labels = control_labels or [f"μ{i + 1}" for i in range(m)]
    states = [a.plot([], [], lw=1.1, color=state_color(i), label=lab, animated=True)[0]
              for i, lab in enumerate(labels)]
    controls = [b.plot([], [], lw=1.1, color=control_color(i), drawstyle="steps-post", label=lab, animated=True)[0]
                for i, lab in enumerate(control_labels)]
    (err,) = c.semilogy([1.0], [1.0], lw=1.1, color=ERROR_COLOR, animated=True)
    c.yaxis.set_major_locator(LogLocator(numticks=7))
    c.yaxis.set_major_formatter(FuncFormatter(lambda y, _: f"{y:.0e}"))
    c.yaxis.set_minor_locator(NullLocator())
    c.yaxis.set_minor_formatter(NullFormatter())
    for ax, name in ((a, "states"), (b, "controls"), (c, "global error ‖ξ(t_k) − ξ_k‖₂")):
        ax.set_title(name, fontsize=9)
        ax.set_xlabel("t [s]", fontsize=8)
        ax.tick_params(labelsize=MIN_FONT_SIZE)
        ax.grid(True, alpha=0.3)
        ax.xaxis.set_major_locator(MaxNLocator(5))
    for ax in (a, b):
        ax.yaxis.set_major_locator(MaxNLocator(5))
    a.legend(fontsize=MIN_FONT_SIZE, ncol=3, loc="upper right")
    b.legend(fontsize=MIN_FONT_SIZE, loc="upper right")
    title = fig.suptitle("", fontsize=9, animated=True)
    fig._fldisc_artists = dict(states=states, controls=controls, error=err, axes=(a, b, c), title=title,
                               limits=None, background=None)
    return fig


def _nice_limits(lo: float, hi: float, log: bool = False) -> tuple[float, float]:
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
    buf = io.BytesIO()
    w, h = fig.canvas.get_width_height()
    Image.frombuffer("RGBA", (w, h), fig.canvas.buffer_rgba(), "raw", "RGBA", 0, 1).save(
        buf, format="png", compress_level=1)
    return buf.getvalue()
