"""The figure class of the book, its size and its colours."""

from __future__ import annotations

import io

from matplotlib.figure import Figure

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
