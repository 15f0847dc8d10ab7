"""Figures of the book.

Every function here builds a new :class:`matplotlib.figure.Figure` and returns it; nothing goes
through ``matplotlib.pyplot``, so no global figure state is created or left behind. The figures
are of the class :class:`BookFigure`, which renders itself as PNG in Jupyter (and hence in the
built book) when it is the value of a cell, without ``%matplotlib inline``: drawn at
:data:`PIXEL_RATIO` times its size, so that it is sharp on high-density screens.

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
keep the size they were drawn at, no text smaller than :data:`MIN_FONT_SIZE`. On a phone the
column is :data:`PHONE_COLUMN_PX` wide and a wider figure is shrunk to it; a figure raises its
smaller text to :func:`readable_font_size` of its width when it is displayed, so that no label
is smaller than :data:`PHONE_TEXT_PX` there. Colours come from
:data:`PALETTE` (Okabe–Ito, readable with any colour vision) together with line styles or
markers; states, controls and errors have colours of their own (:data:`STATE_COLORS`,
:data:`CONTROL_COLORS`, :data:`ERROR_COLOR`), and a legend (:func:`legend`) names curves that
lie on one another in one entry.
"""

from .analysis import eigenvalue_plot, order_plot, sign_regions_plot
from .figure import (COLUMN_WIDTH, CONTROL_COLORS, DPI, ERROR_COLOR, LINE_STYLES, MIN_FONT_SIZE, PALETTE,
                     PHONE_COLUMN_PX, PHONE_TEXT_PX, PIXEL_RATIO, SMALLEST_TEXT_KEY, STATE_COLORS, BookFigure, color,
                     control_color, legend, line_style, merge_coincident, raise_small_text, readable_font_size,
                     smallest_font, state_color)
from .gallery import RUN_STYLES, comparison_plot, path_plot
from .mathtext import math_lines
from .studies import OUTCOME_COLORS, WORK_MARKERS, basin_plot, work_precision_plot
from .trajectories import (controls_plot, draw_explorer, error_plot, explorer_figure, explorer_png, small_multiples,
                           states_plot, symbol_labels)

__all__ = ["COLUMN_WIDTH", "CONTROL_COLORS", "DPI", "ERROR_COLOR", "LINE_STYLES", "MIN_FONT_SIZE", "OUTCOME_COLORS",
           "PALETTE", "PHONE_COLUMN_PX", "PHONE_TEXT_PX", "PIXEL_RATIO", "RUN_STYLES", "SMALLEST_TEXT_KEY",
           "STATE_COLORS", "WORK_MARKERS", "BookFigure", "basin_plot", "color", "comparison_plot", "control_color",
           "controls_plot", "draw_explorer", "eigenvalue_plot", "error_plot", "explorer_figure", "explorer_png",
           "legend", "line_style", "math_lines", "merge_coincident", "order_plot", "path_plot", "raise_small_text",
           "readable_font_size", "sign_regions_plot", "small_multiples", "smallest_font", "state_color",
           "states_plot", "symbol_labels", "work_precision_plot"]
