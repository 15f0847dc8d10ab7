"""The book's explorers, for any feedback-linearizable Example.

- :func:`explorer` (:mod:`.explorer`): the ipywidgets explorer, recomputing each run in the
  kernel; its pure ``update(**values)`` returns a :class:`View` (a figure or a message);
- :func:`static_explorer` (:mod:`.static`): the kernel-free explorer of the rendered HTML, which
  replays runs precomputed over a grid of step sizes, initial states and schemes, drawn by a
  small self-contained script (no library, no CDN);
- :func:`small_multiples` (:mod:`.multiples`): a static figure over a few step sizes;
- :mod:`.controls`: what the reader can vary (names from the system, one gain per chain);
  :mod:`.messages`: the sentences shown instead of a figure.
"""

from .controls import MAX_STEPS, SCHEMES, Control, controls_for, gain_matrix
from .explorer import WIDGET_ATOL, WIDGET_BOUND, WIDGET_RTOL, Explorer, View, explorer
from .multiples import small_multiples
from .static import StaticExplorer, static_explorer

__all__ = ["Control", "Explorer", "MAX_STEPS", "SCHEMES", "StaticExplorer", "View", "WIDGET_ATOL", "WIDGET_BOUND",
           "WIDGET_RTOL", "controls_for", "explorer", "gain_matrix", "small_multiples", "static_explorer"]
