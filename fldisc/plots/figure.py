"""The figure class of the book, its size, its colours and its legends."""

from __future__ import annotations

import io

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.text import Text

#: CSS pixels per inch of a figure: a figure shows at ``DPI`` px per inch of its size.
DPI = 110

#: The PNG holds this many device pixels per CSS pixel, so that it stays sharp on high-density
#: screens (phones, most laptops); the page is told its CSS size (``width``, ``height``).
PIXEL_RATIO = 2

#: Width in inches of the widest figure: COLUMN_WIDTH * DPI ≈ 670 px fits the rendered book's
#: text column (676 px at a 1280 px window with a visible scrollbar).
COLUMN_WIDTH = 6.0

#: The smallest text of a figure, in points: 8 pt is 12 CSS px at its natural size, and still
#: 9 px when the figure is shrunk to 75 % of it.
MIN_FONT_SIZE = 8.0

#: Width in CSS px of the book's text column at a 390 px window (a phone; the page's scrollbar and
#: margins take the rest), measured in Chromium (tests/test_browser.py prints it): a figure of a
#: cell output, which may use the whole column (book/_css/book.css), is shrunk to it there when
#: it is wider.
PHONE_COLUMN_PX = 343

#: The smallest text a figure may show on a phone, in CSS px: a wide figure's fonts are raised
#: so that they keep this size when it is shrunk to :data:`PHONE_COLUMN_PX`
#: (:func:`readable_font_size`).
PHONE_TEXT_PX = 9.0

#: The margin in inches around the drawn content of a saved figure.
PAD = 0.05

#: Key of the PNG text chunk that records the height of a figure's smallest text in PNG pixels,
#: for the browser test to compute the size at which a page shows it.
SMALLEST_TEXT_KEY = "fldisc smallest text px"

#: The Okabe–Ito colours that keep a contrast of at least 3:1 against white (blue, vermillion,
#: bluish green, reddish purple), then its orange and sky blue darkened to 3:1, black and grey:
#: distinguishable with any of the common colour-vision deficiencies. ``color(k)`` cycles them.
PALETTE = ("#0072B2", "#D55E00", "#009E73", "#CC79A7", "#C17D00", "#3A8DC4", "#000000", "#666666")

#: Line styles that go with the colours, so that lines stay apart in grey or for any reader.
LINE_STYLES = ("-", "--", "-.", ":", (0, (5, 1, 1, 1, 1, 1)), (0, (1, 1)))

#: Line colours of the state components ξ_1, ξ_2, …, of the controls μ_1, μ_2, … and of an error.
STATE_COLORS = PALETTE[:4] + PALETTE[6:7]
CONTROL_COLORS = (PALETTE[4], PALETTE[5], PALETTE[3], PALETTE[7])
ERROR_COLOR = "#333333"


def color(k: int) -> str:
    """The k-th colour of :data:`PALETTE`, cyclically.

    Parameters
    ----------
    k : int

    Returns
    -------
    str
        A hex colour.

    Examples
    --------
    >>> color(0), color(len(PALETTE))
    ('#0072B2', '#0072B2')
    """
    return PALETTE[k % len(PALETTE)]


def state_color(i: int) -> str:
    """The colour of the i-th state component: :data:`STATE_COLORS`, then :func:`color`.

    Parameters
    ----------
    i : int
        The component's index, from 0.

    Returns
    -------
    str
        A hex colour.

    Examples
    --------
    >>> state_color(0) == STATE_COLORS[0], state_color(len(STATE_COLORS)) == color(len(STATE_COLORS))
    (True, True)
    """
    return STATE_COLORS[i] if i < len(STATE_COLORS) else color(i)


def control_color(i: int) -> str:
    """The colour of the i-th control component, cycling through :data:`CONTROL_COLORS`.

    Parameters
    ----------
    i : int
        The component's index, from 0.

    Returns
    -------
    str
        A hex colour, none of the first two :data:`STATE_COLORS`.

    Examples
    --------
    >>> control_color(0) == control_color(len(CONTROL_COLORS)) == CONTROL_COLORS[0]
    True
    """
    return CONTROL_COLORS[i % len(CONTROL_COLORS)]


def line_style(i: int):
    """The line style of the i-th line of a group, cycling through :data:`LINE_STYLES`.

    Parameters
    ----------
    i : int
        The line's index, from 0.

    Returns
    -------
    str or tuple
        A matplotlib line style.

    Examples
    --------
    >>> line_style(0), line_style(1), line_style(len(LINE_STYLES))
    ('-', '--', '-')
    """
    return LINE_STYLES[i % len(LINE_STYLES)]


def _same_curve(a: Line2D, b: Line2D, rtol: float = 1e-3) -> bool:
    xa, ya = (np.asarray(v, float) for v in a.get_data())
    xb, yb = (np.asarray(v, float) for v in b.get_data())
    return (xa.shape == xb.shape and ya.shape == yb.shape and ya.size > 1
            and np.allclose(xa, xb, rtol=rtol, equal_nan=True) and np.allclose(ya, yb, rtol=rtol, equal_nan=True))


def merge_coincident(handles, labels):
    """Legend entries of curves that lie on one another, merged into one entry.

    Two lines with the same data (to 0.1 %) are drawn as one on the page; instead of two legend
    entries of which one has no visible line, they get one, "a = b (coincide)".

    Parameters
    ----------
    handles : sequence of Artist
    labels : sequence of str

    Returns
    -------
    handles, labels : list
        The first handle of each group of coinciding lines, with the group's labels joined.

    Examples
    --------
    >>> from matplotlib.figure import Figure
    >>> ax = Figure().subplots()
    >>> a, = ax.plot([0, 1], [1, 2], label="a"); b, = ax.plot([0, 1], [1, 2], label="b")
    >>> c, = ax.plot([0, 1], [2, 1], label="c")
    >>> merge_coincident([a, b, c], ["a", "b", "c"])[1]
    ['a = b (coincide)', 'c']
    """
    groups: list[list[int]] = []
    for i, h in enumerate(handles):
        for g in groups:
            first = handles[g[0]]
            if isinstance(h, Line2D) and isinstance(first, Line2D) and _same_curve(first, h):
                g.append(i)
                break
        else:
            groups.append([i])
    out_h = [handles[g[0]] for g in groups]
    out_l = [labels[g[0]] if len(g) == 1 else " = ".join(labels[i] for i in g) + " (coincide)" for g in groups]
    return out_h, out_l


def legend(target, axes=None, handles=None, **kwargs):
    """A legend of the labelled lines of ``axes`` on ``target`` (an Axes or the Figure), with
    coinciding curves under one entry (:func:`merge_coincident`).

    Parameters
    ----------
    target : Axes or Figure
        Where the legend goes (a Figure takes e.g. ``loc="outside lower center"``).
    axes : sequence of Axes, optional
        Whose lines are named (default: ``target`` itself, or every Axes of a Figure); a label
        met twice is named once.
    handles : sequence of Artist, optional
        Entries named by their own labels, before those of ``axes`` (e.g. patches that explain
        the shades of a figure; pass ``axes=[]`` for these alone).
    **kwargs
        Passed to ``legend``. The font size defaults to :data:`MIN_FONT_SIZE` and is raised to
        the size the figure shows its text at (:func:`readable_font_size` of its width); ``ncol``
        is an upper bound: a legend that would be wider than the figure gets fewer columns, in
        rows of equal length (with one column it may still be wider).

    Returns
    -------
    matplotlib.legend.Legend or None
        None when nothing is labelled.

    Examples
    --------
    >>> from matplotlib.figure import Figure
    >>> ax = Figure().subplots()
    >>> _ = ax.plot([0, 1], [1, 2], label="a"); _ = ax.plot([0, 1], [1, 2], label="b")
    >>> [t.get_text() for t in legend(ax).get_texts()]
    ['a = b (coincide)']

    A legend that would be wider than its figure gets fewer columns:

    >>> fig = Figure(figsize=(3, 2), layout="constrained")
    >>> ax = fig.subplots()
    >>> for k in range(6):
    ...     _ = ax.plot([0, 1], [k, k + 1], label=f"a rather long label {k}")
    >>> leg = legend(fig, loc="outside lower center", ncol=6)
    >>> fig.draw_without_rendering()
    >>> bool(leg.get_window_extent().width <= fig.bbox.width)
    True
    """
    if axes is None:
        axes = target.axes if isinstance(target, Figure) else [target]
    handles = list(handles or ())
    labels = [h.get_label() for h in handles]
    for ax in axes:
        for h, lab in zip(*ax.get_legend_handles_labels()):
            if lab not in labels:
                handles.append(h)
                labels.append(lab)
    if not handles:
        return None
    handles, labels = merge_coincident(handles, labels)
    fig = target if isinstance(target, Figure) else target.figure
    shown = readable_font_size((fig.get_size_inches()[0] + 2 * PAD) * DPI)
    kwargs["fontsize"] = max(kwargs.get("fontsize", MIN_FONT_SIZE), shown)
    ncol = kwargs.pop("ncol", kwargs.pop("ncols", 1))
    while True:
        leg = target.legend(handles, labels, ncols=ncol, **kwargs)
        if ncol == 1:
            return leg
        fig.draw_without_rendering()
        if leg.get_window_extent().width <= fig.bbox.width:
            return leg
        leg.remove()
        ncol = -(-len(labels) // -(-len(labels) // (ncol - 1)))  # ≤ ncol - 1, equal rows


def smallest_font(fig: Figure) -> float:
    """The size in points of the smallest visible text of a figure (tick labels get their text
    when the figure is drawn: call ``fig.draw_without_rendering()`` first to count them).

    Parameters
    ----------
    fig : Figure

    Returns
    -------
    float
        ``inf`` for a figure without text.

    Examples
    --------
    >>> fig = BookFigure()
    >>> _ = fig.text(0.5, 0.5, "small", fontsize=6)
    >>> smallest_font(fig)
    6.0
    """
    sizes = [t.get_fontsize() for t in _visible_texts(fig)]
    return float(min(sizes, default=float("inf")))


def readable_font_size(width_px: float) -> float:
    """The smallest font size, in points, that a figure ``width_px`` CSS px wide may use.

    At its natural size such a figure shows a font of ``s`` pt at ``s * DPI / 72`` CSS px; on a
    phone it is shrunk to :data:`PHONE_COLUMN_PX` when it is wider, and its text with it. The
    size returned keeps every text at least :data:`PHONE_TEXT_PX` there, and never goes below
    :data:`MIN_FONT_SIZE`.

    Parameters
    ----------
    width_px : float
        The figure's width in CSS px (its width in inches times :data:`DPI`).

    Returns
    -------
    float
        A font size in points.

    Examples
    --------
    >>> readable_font_size(300) == MIN_FONT_SIZE
    True
    >>> size = readable_font_size(2 * PHONE_COLUMN_PX)
    >>> round(size * DPI / 72 * PHONE_COLUMN_PX / (2 * PHONE_COLUMN_PX), 6) == PHONE_TEXT_PX
    True
    """
    shrink = min(1.0, PHONE_COLUMN_PX / width_px)
    return max(MIN_FONT_SIZE, PHONE_TEXT_PX * 72 / DPI / shrink)


def _visible_texts(fig: Figure) -> list[Text]:
    return [t for t in fig.findobj(Text) if t.get_visible() and t.get_text().strip()]


def raise_small_text(fig: Figure, size: float) -> None:
    """Draw every text of ``fig`` smaller than ``size`` points at ``size``, tick labels included
    (also those matplotlib creates at the next draw); larger text keeps its size.

    Parameters
    ----------
    fig : Figure
    size : float
        The smallest font size, in points.

    Returns
    -------
    None

    Examples
    --------
    >>> fig = BookFigure()
    >>> ax = fig.subplots()
    >>> ax.tick_params(labelsize=6); _ = ax.set_title("title", fontsize=12)
    >>> raise_small_text(fig, 9)
    >>> ax.xaxis.get_major_ticks()[0].label1.get_fontsize(), ax.title.get_fontsize()
    (9.0, 12.0)
    """
    for ax in fig.findobj(Axes):
        for name, axis in (("x", ax.xaxis), ("y", ax.yaxis)):
            for which, ticks in (("major", axis.get_major_ticks()), ("minor", axis.get_minor_ticks())):
                if ticks and ticks[0].label1.get_fontsize() < size:
                    ax.tick_params(axis=name, which=which, labelsize=size)
    for t in _visible_texts(fig):
        if t.get_fontsize() < size:
            t.set_fontsize(size)


class BookFigure(Figure):
    """A Figure that displays itself in Jupyter, without pyplot: a PNG at :data:`PIXEL_RATIO`
    times its CSS size, with that size as metadata, so it is sharp on any screen.

    When it is displayed, text smaller than :func:`readable_font_size` of its width is raised
    to that size (:func:`raise_small_text`), so that no label is smaller than
    :data:`PHONE_TEXT_PX` on a phone; the PNG records the height of its smallest text in a
    text chunk under :data:`SMALLEST_TEXT_KEY`.
    """

    def _png(self) -> tuple[bytes, dict]:
        # bbox_inches="tight" crops to the drawn content and pads it by PAD inches on each side
        width = (self.get_size_inches()[0] + 2 * PAD) * DPI
        # again while the content reaches beyond that width (a legend wider than the axes grows
        # with its font); the width converges in a few rounds
        for _ in range(4):
            raise_small_text(self, readable_font_size(width))
            data = self._save_png()
            # The width in the PNG's IHDR chunk (big-endian, bytes 16-20), in CSS px.
            saved = int.from_bytes(data[16:20], "big") / PIXEL_RATIO
            if saved <= width + 1:
                break
            width = saved
        # The CSS width only: with a fixed height too, a narrow screen would shrink the width and
        # distort the image.
        return data, {"width": round(saved)}

    def _save_png(self) -> bytes:
        buf = io.BytesIO()
        self.draw_without_rendering()  # gives the tick labels their text
        text_px = smallest_font(self) * DPI * PIXEL_RATIO / 72
        self.savefig(buf, format="png", dpi=DPI * PIXEL_RATIO, bbox_inches="tight", pad_inches=PAD,
                     metadata={SMALLEST_TEXT_KEY: f"{text_px:.2f}"})
        return buf.getvalue()

    def _repr_png_(self) -> bytes:
        return self._png()[0]

    def _repr_mimebundle_(self, include=None, exclude=None):
        data, size = self._png()
        return {"image/png": data}, {"image/png": size}
