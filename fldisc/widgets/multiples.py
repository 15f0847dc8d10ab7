"""The static counterpart of the explorer: small multiples over a few step sizes."""

from __future__ import annotations

import math

from .. import plots
from .explorer import Explorer, explorer


def small_multiples(example=None, hs=(0.3, 0.1, 0.03, 0.01), scheme: str = "lifted forward",
                    T: float | None = None, **values):
    """One row per h (states, controls, error against the continuous loop), a sentence in place
    of a run that fails, for the explorer's ``scheme`` and ``values`` (any other control).

    Parameters
    ----------
    example : Example or Explorer, optional
        Default: the paper's Example 1.
    hs : sequence of float
        The step sizes, one row each (each snapped to T/round(T/h)).
    scheme : str
        One of :data:`fldisc.widgets.SCHEMES`.
    T : float, optional
        The horizon (default ``example.T``).
    **values
        Other controls of the explorer (initial state, gains).

    Returns
    -------
    (BookFigure, list of View)

    Examples
    --------
    >>> import fldisc as fd
    >>> fig, views = fd.widgets.small_multiples(fd.examples.paper_example(), hs=(0.3, 0.1))
    >>> [v.ok for v in views], len(fig.axes)
    ([False, True], 6)
    """
    ex = example if isinstance(example, Explorer) else explorer(example, T)
    views = [ex.compute(h=h, scheme=scheme, **values) for h in hs]
    cols = []
    for view in views:
        title = f"h = {view.h:.3g}" if view.h is not None and math.isfinite(view.h) else "h = ?"
        if view.ok:
            err = None if view.error is None else (view.traj.t, view.error)
            cols.append(dict(title=title, traj=view.traj, error=err))
        else:
            cols.append(dict(title=title, message=view.message))
    ext = ex.example.extended
    fig = plots.small_multiples(cols, labels=plots.symbol_labels(ext.x), control_labels=plots.symbol_labels(ext.u),
                                title=f"{scheme} scheme under the law v = Kz")
    return fig, views


__all__ = ["small_multiples"]
