"""The kernel-free explorer of the rendered HTML: runs precomputed over a grid, replayed in the
browser by a small self-contained script.

:func:`static_explorer` runs an Example's closed loop (the gains of its own law) over a grid of
step sizes (a log grid, snapped so that T is a multiple of each, reaching beyond the largest
stable step), initial states (the example's, one near the singular set, variations) and the
three schemes of :data:`fldisc.widgets.SCHEMES`, with the batch simulator; a run that fails is
recorded with the explorer's sentence for it and its trajectory up to the failure. The returned :class:`StaticExplorer` displays
itself (``_repr_html_``) as one HTML fragment: the data as compact JSON, and a vanilla-JS + SVG
renderer (``static_explorer.js``, inlined, with its styles) with a slider for h and buttons for
the scheme and the initial state. It draws the states, the controls and the global error
against the continuous closed loop, with axes and legends; for a failed run, its sentence above
the trajectory up to the failure. The lines have the colours and dashes of :mod:`fldisc.plots`,
each with a contrast of at least 3:1 against the white panel. No library, no CDN, no file
under ``_static/``: the fragment is the whole explorer.

Compact JSON: each series (one state component, one control) is quantized to integers i_k with
an exponent e, value ≈ i_k·10^e with 4 significant digits of the series' largest value, and
stored as ``[e, i_0, i_1 − i_0, i_2 − i_1, …]`` (differences are short numbers for a smooth
curve); the error, 0 at t = 0 by construction, is quantized as q_k = round(1000·log10(e_k)) for
k ≥ 1 and stored as ``[q_1, q_2 − q_1, …]``. A run keeps at most ``points`` + 1 of its steps,
chosen by :func:`kept_points` (where the curves bend), stored as differences of their step
indices ``k``; time is t = k·h.
"""

from __future__ import annotations

import hashlib
import heapq
import html
import json
import math
import warnings
from functools import cache, cached_property
from pathlib import Path

import numpy as np

from ..errors import InvalidInputError, StabilityWarning
from ..examples import paper_example
from ..plots import CONTROL_COLORS, ERROR_COLOR, STATE_COLORS
from ..simulation import LinearLaw, simulate
from . import messages
from .controls import SCHEMES, pretty_name
from .explorer import WIDGET_BOUND, Explorer, require_linearizable
from .points import initial_states, is_regular

HERE = Path(__file__).parent

#: SVG dash patterns of the state lines, in the order of :data:`fldisc.plots.LINE_STYLES`.
_DASHES = ("", "6 3", "6 2 1.5 2", "1.5 2", "5 1.5 1.5 1.5 1.5 1.5")


@cache
def _asset(name: str) -> str:
    """The text of one of the renderer's files (static_explorer.js, static_explorer.css)."""
    return (HERE / name).read_text(encoding="utf-8")


def default_steps(example, T: float, per_decade: int = 4, bound: float | None = None) -> list[float]:
    """A log grid of step sizes for the static explorer.

    Parameters
    ----------
    example : Example
        Its step ``example.h`` is on the grid.
    T : float
        The horizon: every step is snapped to T/round(T/h), and none exceeds T/2.
    per_decade : int
    bound : float, optional
        The largest stable step: the grid reaches 4 times it (default, or when it is not a
        positive finite number: T/2).

    Returns
    -------
    list of float
        From a tenth of ``example.h`` up, sorted, without repeats.

    Examples
    --------
    >>> import fldisc as fd
    >>> hs = default_steps(fd.examples.paper_example(), 10.0, bound=0.2219)
    >>> len(hs), hs[0], hs[4], hs[-1]
    (13, 0.001, 0.01, 1.0)
    """
    h0 = float(example.h)
    top = T / 2 if bound is None or not math.isfinite(bound) or bound <= 0 else min(T / 2, 4 * bound)
    top = max(top, 3 * h0)
    j_lo, j_hi = -per_decade, math.ceil(per_decade * math.log10(top / h0) - 1e-9)
    raw = [h0 * 10 ** (j / per_decade) for j in range(j_lo, j_hi + 1)]
    return sorted({T / max(1, round(T / h)) for h in raw})


#: An error below this (after the first point, where it is 0) is stored as this.
ERROR_FLOOR = 1e-17


def kept_points(columns: np.ndarray, points: int, tol: float = 2.5e-3) -> np.ndarray:
    """The rows of a set of curves to keep for a plot: where they bend.

    All of them when there are at most points + 1; else, top down, the row farthest from the
    piecewise-linear interpolation of the rows kept so far (each column scaled to its range),
    until every curve is within ``tol`` of its range or points + 1 rows are kept. A transient
    gets its points, a flat tail few.

    Parameters
    ----------
    columns : array-like, L × c
        One curve per column, over a uniform grid.
    points : int
        At most points + 1 rows are kept.
    tol : float
        The largest deviation left, as a fraction of each curve's range.

    Returns
    -------
    numpy.ndarray
        The indices 0 = k_0 < k_1 < … < L − 1 of the kept rows.

    Examples
    --------
    >>> import numpy as np
    >>> t = np.linspace(0, 10, 1001)
    >>> k = kept_points(np.exp(-3 * t)[:, None], 150)
    >>> len(k) <= 151, int(k[0]), int(k[-1]), bool(np.mean(k < 200) > 0.5)
    (True, 0, 1000, True)
    """
    Y = np.asarray(columns, float)
    L = len(Y)
    if L <= points + 1:
        return np.arange(L)
    lo, span = Y.min(axis=0), np.ptp(Y, axis=0)
    Y = (Y - lo) / np.where(span > 0, span, 1.0)
    heap: list = []

    def split(a: int, b: int):
        if b - a < 2:
            return
        frac = (np.arange(a + 1, b) - a)[:, None] / (b - a)
        dev = np.max(np.abs(Y[a + 1:b] - (Y[a] + frac * (Y[b] - Y[a]))), axis=1)
        j = int(np.argmax(dev))
        heapq.heappush(heap, (-float(dev[j]), a, b, a + 1 + j))

    keep = {0, L - 1}
    split(0, L - 1)
    while heap and len(keep) < points + 1:
        d, a, b, k = heapq.heappop(heap)
        if -d <= tol:
            break
        keep.add(k)
        split(a, k)
        split(k, b)
    return np.array(sorted(keep))


def _deltas(ints: np.ndarray) -> list:
    return [] if not ints.size else [int(ints[0])] + np.diff(ints).tolist()


def _series(values, digits: int) -> list:
    """[e, i_0, i_1 − i_0, …]: values ≈ i_k·10^e with ``digits`` significant digits of the largest."""
    v = np.asarray(values, float)
    big = float(np.max(np.abs(v))) if v.size else 0.0
    e = 0 if big == 0 else math.floor(math.log10(big)) - (digits - 1)
    return [e] + _deltas(np.rint(v / 10.0 ** e).astype(np.int64))


def _log_series(values) -> list:
    """[q_1, q_2 − q_1, …], q_k = round(1000·log10(e_k)) for the errors after the first."""
    v = np.maximum(np.asarray(values, float)[1:], ERROR_FLOOR)
    return _deltas(np.rint(1000 * np.log10(v)).astype(np.int64))


class StaticExplorer:
    """Runs of an Example precomputed over (scheme, initial state, h), and their HTML explorer.

    Built by :func:`static_explorer`, which documents the parameters. Immutable once built.

    Parameters
    ----------
    example, hs, x0s, schemes, T, points
        See :func:`static_explorer`.
    digits : int
        Significant digits kept of each series.

    Attributes
    ----------
    example : Example
    explorer : Explorer
        The explorer whose sentences, references and bounds the runs use.
    T : float
    schemes : tuple of str
    hs : list of float
        The step sizes (snapped).
    x0s : dict of str to numpy.ndarray
        The labelled initial states.
    K : numpy.ndarray
        The gain of the example's law.
    bounds : dict of str to float
        The largest stable step of each scheme's loop in z.
    runs : list
        ``runs[s][i][j]``: the run of scheme s from initial state i with step ``hs[j]``, a dict
        with the trajectory at full resolution (``t``, ``x``, ``u``, ``error``); a failed run
        has its sentence (``message``) and, when it took at least one step, its trajectory up
        to the last good state.

    Raises
    ------
    InvalidInputError
        See :func:`static_explorer`.

    Examples
    --------
    >>> import fldisc as fd
    >>> S = StaticExplorer(fd.examples.lander(), hs=(0.05, 0.5), x0s={"start": [2.0, -0.5]})
    >>> S.hs, list(S.x0s), S.runs[0][0][1]["x"].shape
    ([0.05, 0.5], ['start'], (11, 2))
    """

    def __init__(self, example, hs=None, x0s=None, schemes=SCHEMES, T: float | None = None, points: int = 150,
                 digits: int = 4):
        require_linearizable(example, "static_explorer")
        self.example = example
        self.explorer = E = Explorer(example, T, draw=False)
        self.T = E.T
        self.schemes = tuple(schemes)
        for s in self.schemes:
            if s not in SCHEMES:
                raise InvalidInputError(f"static_explorer: unknown scheme {s!r}; choose from {SCHEMES}")
        if not isinstance(points, int) or points < 10:
            raise InvalidInputError(f"static_explorer: points must be an integer ≥ 10, got {points!r}")
        self.points, self.digits = points, digits
        self.K = E.gain(E.defaults)
        self.bounds = {s: E.stability_bound(s, self.K) for s in self.schemes}
        fl_bounds = [b for s, b in self.bounds.items() if s != "plain Euler" and math.isfinite(b) and b > 0]
        self.hs = self._steps(hs, max(fl_bounds) if fl_bounds else None)
        self.x0s = self._states(x0s)
        self.runs = [[[None] * len(self.hs) for _ in self.x0s] for _ in self.schemes]
        for si, scheme in enumerate(self.schemes):
            for hi, h in enumerate(self.hs):
                self._batch(si, scheme, hi, h)

    # --- the grid -------------------------------------------------------------------------------
    def _steps(self, hs, bound) -> list[float]:
        if hs is None:
            return default_steps(self.example, self.T, bound=bound)
        out = []
        for h in np.atleast_1d(np.asarray(hs, dtype=float)):
            snapped = self.explorer.snap(float(h))
            if not math.isfinite(snapped):
                raise InvalidInputError(f"static_explorer: the step {h!r} is not a positive number")
            out.append(snapped)
        return sorted(set(out))

    def _states(self, x0s) -> dict[str, np.ndarray]:
        if x0s is None:
            return initial_states(self.example)
        if not hasattr(x0s, "items"):
            x0s = {f"ξ(0) #{i + 1}": x for i, x in enumerate(x0s)}
        n = self.example.extended.n
        out = {}
        for label, x in x0s.items():
            arr = np.array(x, dtype=float)
            if arr.shape != (n,) or not np.all(np.isfinite(arr)):
                raise InvalidInputError(f"static_explorer: the initial state {label!r} must be {n} finite numbers, "
                                        f"got {x!r}")
            out[str(label)] = arr
        if not out:
            raise InvalidInputError("static_explorer: give at least one initial state")
        return out

    def _batch(self, si: int, scheme: str, hi: int, h: float):
        E, ex = self.explorer, self.example
        steps = round(self.T / h)
        rows = []
        for i, x0 in enumerate(self.x0s.values()):
            if messages.positivity_violations(ex, x0) or not is_regular(ex, x0):
                view = E.compute(h=h, scheme=scheme, **dict(zip(E.state_keys, x0.tolist())))
                self.runs[si][i][hi] = {"message": view.message}
            else:
                rows.append(i)
        if not rows:
            return
        X0 = np.array([list(self.x0s.values())[i] for i in rows])
        law = LinearLaw(self.K, ex.linearization, E.params)
        with np.errstate(all="ignore"), warnings.catch_warnings():
            warnings.simplefilter("ignore", StabilityWarning)  # each run's message says it
            traj = simulate(E.schemes[scheme], X0, law, h, self.T, bound_factor=WIDGET_BOUND, on_failure="return")
        failed = {f.row: f for f in traj.failures}
        for r, i in enumerate(rows):
            f = failed.get(r)
            keep = len(traj.t) if f is None else f.last_good + 1
            run = {}
            if f is not None:
                run["message"] = messages.failure_message(ex, scheme, f, h, steps, self.bounds[scheme], self.K,
                                                          E.gain_keys)
            if keep >= 2:  # a trajectory to draw: the whole run, or the part before the failure
                t, x, u = traj.t[:keep], traj.x[r, :keep], traj.u[r, :keep - 1]
                ref = E.reference(tuple(X0[r].tolist()), self.K, traj.t)
                err = None if ref is None else np.linalg.norm(x - ref[:keep], axis=1)
                run.update(t=t, x=x, u=u, error=err)
            self.runs[si][i][hi] = run

    # --- the page -------------------------------------------------------------------------------
    def _encode(self, run: dict) -> dict:
        out = {"msg": run["message"]} if "message" in run else {}
        if "x" in run:
            out.update(self._encode_series(run))
        return out

    def _encode_series(self, run: dict) -> dict:
        x, u, err = run["x"], run["u"], run["error"]
        cols = [x, np.vstack([u, u[-1:]])]  # u_k holds on [t_k, t_{k+1}); the last one until T
        if err is not None:
            logs = np.log10(np.maximum(err, ERROR_FLOOR))
            logs[0] = logs[1] if len(logs) > 1 else 0.0  # the error is 0 at t = 0
            cols.append(logs[:, None])
        idx = kept_points(np.hstack(cols), self.points)
        out = {"k": _deltas(idx), "x": [_series(x[idx, i], self.digits) for i in range(x.shape[1])],
               "u": [_series(u[idx[:-1], j], self.digits) for j in range(u.shape[1])]}
        if run["error"] is not None:
            out["err"] = _log_series(run["error"][idx])
            out["maxErr"] = float(f"{run['error'].max():.4g}")
        return out

    @property
    def data(self) -> dict:
        """The JSON-ready description of the explorer and its runs (see the module docstring):
        a new dict on each access."""
        return json.loads(self._payload)

    @cached_property
    def _payload(self) -> str:
        """The data as compact JSON (computed once)."""
        return json.dumps(self._data(), ensure_ascii=False, separators=(",", ":"), allow_nan=False)

    def _data(self) -> dict:
        ex, E = self.example, self.explorer
        ext = ex.extended
        gains = ", ".join(f"{k} = {v:.3g}" for k, v in zip(E.gain_keys, (E.defaults[k] for k in E.gain_keys)))
        default_h = min(range(len(self.hs)), key=lambda j: abs(math.log(self.hs[j] / float(ex.h))))
        return {
            "version": 1,
            "name": ex.name,
            "T": self.T,
            "law": f"v = Kz with the gains of the example's law ({gains})",
            "states": [pretty_name(s) for s in ext.x],
            "controls": [pretty_name(s) for s in ext.u],
            "stateColors": [STATE_COLORS[i % len(STATE_COLORS)] for i in range(ext.n)],
            "stateDashes": [_DASHES[i % len(_DASHES)] for i in range(ext.n)],
            "controlColors": [CONTROL_COLORS[j % len(CONTROL_COLORS)] for j in range(ext.m)],
            "controlDashes": [_DASHES[j % len(_DASHES)] for j in range(ext.m)],
            "errorColor": ERROR_COLOR,
            "hs": [float(f"{h:.6g}") for h in self.hs],
            "steps": [round(self.T / h) for h in self.hs],
            "hDefault": default_h,
            "schemes": list(self.schemes),
            "bounds": [None if not math.isfinite(b) else float(f"{b:.4g}") for b in self.bounds.values()],
            "x0s": [{"label": label, "text": messages.state_text(ex, x)} for label, x in self.x0s.items()],
            "runs": [[[self._encode(run) for run in by_h] for by_h in by_x0] for by_x0 in self.runs],
        }

    def html(self) -> str:
        """The self-contained HTML fragment of the explorer.

        Returns
        -------
        str
            A ``<div>`` holding the styles, the data (``<script type="application/json">``) and
            the renderer (an inline ``<script>``); it loads no file. Its id is a hash of the data,
            so the same runs give the same page.

        Examples
        --------
        >>> import fldisc as fd
        >>> S = StaticExplorer(fd.examples.lander(), hs=(0.05,), x0s={"start": [2.0, -0.5]})
        >>> html = S.html()
        >>> html.startswith('<div class="fldisc-sx" id="fldisc-sx-'), html.count("</script>"), "src=" in html
        (True, 2, False)
        """
        return self._html

    @cached_property
    def _html(self) -> str:
        payload = self._payload.replace("</", "<\\/")  # never close the <script> early
        uid = "fldisc-sx-" + hashlib.sha1(payload.encode("utf-8")).hexdigest()[:12]
        title = html.escape(f"Explorer of {self.example.name}: precomputed runs")
        return (f'<div class="fldisc-sx" id="{uid}" role="group" aria-label="{title}">'
                f"<style>{_asset('static_explorer.css')}</style>"
                f'<noscript><p class="fldisc-sx-message">This explorer needs JavaScript in the browser.</p>'
                f"</noscript>"
                f'<script type="application/json" class="fldisc-sx-data">{payload}</script>'
                f"<script>{_asset('static_explorer.js')}\nfldiscStaticExplorer(document.getElementById('{uid}'));"
                f"</script></div>")

    def _repr_html_(self) -> str:
        return self.html()

    def __repr__(self) -> str:
        ok = sum("message" not in run for by_x0 in self.runs for by_h in by_x0 for run in by_h)
        total = len(self.schemes) * len(self.x0s) * len(self.hs)
        return (f"StaticExplorer({self.example.name!r}: {len(self.schemes)} schemes × {len(self.x0s)} initial "
                f"states × {len(self.hs)} step sizes, {ok} of {total} runs drawn, {self.size / 1e6:.2f} MB)")

    @property
    def size(self) -> int:
        """Bytes of the HTML fragment."""
        return len(self.html().encode("utf-8"))


def static_explorer(example=None, hs=None, x0s=None, schemes=SCHEMES, T: float | None = None,
                    points: int = 150) -> StaticExplorer:
    """Precompute an Example's runs over a grid and return the kernel-free HTML explorer.

    Parameters
    ----------
    example : Example, optional
        A feedback-linearizable example (default: the paper's Example 1).
    hs : sequence of float, optional
        The step sizes (each snapped to T/round(T/h)); default :func:`default_steps`: four per
        decade from a tenth of ``example.h`` to 4 times the largest stable step.
    x0s : mapping label → state, or sequence of states, optional
        The initial states of the extended system; default
        :func:`fldisc.widgets.points.initial_states` (six, one near the singular set).
    schemes : sequence of str
        A subset of :data:`fldisc.widgets.SCHEMES`.
    T : float, optional
        The horizon (default ``example.T``).
    points : int
        The most points drawn per run (longer runs are subsampled in time).

    Returns
    -------
    StaticExplorer
        Display it (``_repr_html_``) to get the explorer.

    Raises
    ------
    InvalidInputError
        A system that is not feedback linearizable, an unknown scheme, a step that is not a
        positive number, an initial state of the wrong length.

    See Also
    --------
    fldisc.widgets.explorer : The live explorer of an example.
    fldisc.examples.make_example : An Example of one's own system.

    Examples
    --------
    >>> import fldisc as fd
    >>> S = fd.widgets.static_explorer(fd.examples.paper_example(), hs=(0.01, 0.1, 0.5))
    >>> S  # doctest: +ELLIPSIS
    StaticExplorer('paper Example 1': 3 schemes × 6 initial states × 3 step sizes, 35 of 54 runs drawn, ...)
    >>> S.runs[0][0][2]["message"][:36]
    'The lifted forward loop diverged at '
    >>> html = S.html()
    >>> "<script>" in html and "<script src" not in html and "<link" not in html
    True
    """
    if example is None:
        example = paper_example()
    return StaticExplorer(example, hs, x0s, schemes, T, points)


__all__ = ["StaticExplorer", "default_steps", "kept_points", "static_explorer"]
