"""The explorer of any feedback-linearizable Example: its pure update and its ipywidgets UI.

:class:`Explorer` runs the closed loop of an Example for a step size h, an initial state ξ(0)
of the extended system, one gain per chain of the linearization and a scheme — the lifted
forward scheme, the lifted midpoint scheme (driven by its own discrete linearizing feedback
through :class:`fldisc.LinearLaw`) or the plain Euler scheme (driven by the continuous-time law
α + βKΦ) — and shows the states, the controls and the global error against the continuous
closed loop under the same law. The controls are described in :mod:`fldisc.widgets.controls`.

``Explorer.update(**values)`` is pure: it returns a :class:`View` holding either the figure or a
readable message (ξ(0) on the singular set or outside the domain, a loop that diverged or left
the domain, with the largest stable step h*, gains that stabilize no step, a value that is not a
number), and the data behind it. The widget (``Explorer.widget()``, or displaying the explorer)
wires the sliders to it. ipywidgets is imported only when a widget is built.

A run counts as diverged once its state exceeds WIDGET_BOUND·max(1, ‖ξ(0)‖∞).
"""

from __future__ import annotations

import math
import numbers
from collections import OrderedDict
from dataclasses import dataclass, field

import numpy as np

from .. import plots
from ..errors import DivergenceError, DomainError, FldiscError, InvalidInputError, SingularPointError
from ..simulation import LinearLaw, largest_stable_step, simulate
from . import messages
from .controls import (MAX_STEPS, SCHEME_KINDS, SCHEMES, controls_for, forward_bound, gain_matrix,
                       step_symbol)

#: Tolerances of the explorer's reference (the continuous loop): far below the errors it shows.
WIDGET_RTOL, WIDGET_ATOL = 1e-10, 1e-12
#: A run whose state exceeds WIDGET_BOUND·max(1, ‖ξ(0)‖∞) has diverged: a stabilization run that
#: has grown a thousandfold would only show the blow-up.
WIDGET_BOUND = 1e3


@dataclass
class View:
    """What the explorer displays for one set of values: ``figure`` (a BookFigure) when the run
    succeeded, else ``message``; plus ``values`` (as given, completed by the defaults), ``h``
    (the step used), the trajectory and the error when there are any, and ``info`` (the largest
    error, a note when the continuous reference could not be computed, the failure)."""

    values: dict
    h: float | None = None
    traj: object = None
    error: np.ndarray | None = None
    message: str | None = None
    figure: object = None
    info: dict = field(default_factory=dict)

    @property
    def ok(self) -> bool:
        return self.message is None


def require_linearizable(example, owner: str = "explorer"):
    """InvalidInputError, saying why, for an Example without a linearization (or not an Example)."""
    from ..examples import Example

    if not isinstance(example, Example):
        raise InvalidInputError(f"{owner}: expected an fldisc.examples.Example, got {type(example).__name__}")
    if not example.is_linearizable:
        why = f" {example.notes}" if example.notes else ""
        raise InvalidInputError(
            f"{owner}: {example.name} is not feedback linearizable, so it has no linearizing coordinates z = Φ(ξ), "
            f"no law v = Kz and no lifted scheme to explore.{why}")


class Explorer:
    """States, controls and error of an Example's closed loop as functions of h, ξ(0), the gains
    and the scheme; ``update(**values)`` is the pure entry point (see the module docstring).

    Parameters
    ----------
    example : Example
        A feedback-linearizable example (``example.linearization`` is not None).
    T : float, optional
        The horizon (default ``example.T``).
    draw : bool
        Whether ``update`` draws the figure (False: data only, for tests and batch use).

    Raises
    ------
    InvalidInputError
        ``example`` is not an Example, or is not feedback linearizable (the message says why).

    Examples
    --------
    >>> import fldisc as fd
    >>> E = fd.widgets.Explorer(fd.examples.unicycle(), draw=False)
    >>> list(E.controls)
    ['h', 'scheme', 'k1', 'k2', 'x', 'y', 'theta', 'v']
    >>> E.update(h=0.1, v=0.0).message.split(":")[0]
    'The initial state (x = −1, y = 1, θ = 0, v = 0) lies on the singular set {v = 0}, where DΦ or the decoupling matrix is not invertible'
    >>> view = E.update(h=0.1)
    >>> view.ok, view.traj.steps, bool(view.error.max() < 0.2)
    (True, 50, True)
    """

    def __init__(self, example, T: float | None = None, draw: bool = True):
        require_linearizable(example, "Explorer")
        self.example = example
        self.T = float(example.T if T is None else T)
        if not (math.isfinite(self.T) and self.T > 0):
            raise InvalidInputError(f"Explorer: the horizon T = {T!r} is not a positive number")
        ext = example.extended
        self.H = step_symbol(ext)
        self.schemes = {name: example.scheme(kind, self.H) for name, kind in SCHEME_KINDS.items()}
        self.controls = controls_for(example, self.T)
        self.defaults = {key: c.default for key, c in self.controls.items()}
        self.state_keys = [key for key, c in self.controls.items() if c.kind == "state"]
        self.gain_keys = [key for key, c in self.controls.items() if c.kind == "gain"]
        self.params = dict(example.params) or None
        self.pv = ext.param_values(self.params, "Explorer")
        self.draw = draw
        self._refs: OrderedDict = OrderedDict()
        self._bounds: dict = {}
        self._fig = None
        self._ui = None
        self.current: View | None = None

    # --- the pure part --------------------------------------------------------------------------
    def snap(self, h) -> float:
        """The step actually used: T/round(T/h), so that T is a multiple of it (NaN for a value
        that is not a positive number)."""
        if isinstance(h, bool) or not (isinstance(h, numbers.Real) and math.isfinite(h) and h > 0):
            return float("nan")
        return self.T / max(1, round(self.T / h))

    def gain(self, values: dict) -> np.ndarray:
        """K of v = Kz for the gains in ``values`` (see :func:`fldisc.widgets.controls.gain_matrix`)."""
        return gain_matrix(self.example, [values[k] for k in self.gain_keys])

    def _reference(self, x0: tuple, K: np.ndarray, t: np.ndarray):
        """The continuous closed loop under v = Kz from x0 at the times t, or None (not defined on
        [0, T]: it diverged, reached the singular set or left the domain). Cached by (x0, K)."""
        key = (x0, K.tobytes())
        sol = self._refs.get(key)
        if sol is None:
            from scipy.integrate import solve_ivp

            rhs = self.example.linearization._closed_rhs
            kv, pv = tuple(K.ravel().tolist()), self.pv

            def f(_, y):
                return rhs(y.tolist(), kv, pv)

            try:
                with np.errstate(all="ignore"):
                    sol = solve_ivp(f, (0.0, self.T), np.array(x0), method="DOP853", rtol=WIDGET_RTOL,
                                    atol=WIDGET_ATOL, dense_output=True)
                if not sol.success or not np.all(np.isfinite(sol.y)):
                    sol = False
            except (ArithmeticError, ValueError):
                sol = False
            self._refs[key] = sol
            while len(self._refs) > 32:
                self._refs.popitem(last=False)
        if sol is False or sol.t[-1] < t[-1] - 1e-12:
            return None
        return sol.sol(t).T

    def stability_bound(self, scheme: str, K) -> float:
        """The largest stable h of the scheme's loop in z under v = Kz (for the plain Euler loop,
        the lifted forward loop's: the bound of its linearization at the equilibrium Φ = 0)."""
        K = np.asarray(K, dtype=float)
        key = (scheme, K.tobytes())
        if key not in self._bounds:
            if scheme in ("lifted forward", "plain Euler"):
                self._bounds[key] = forward_bound(self.example, K)
            else:
                # the grid of the search reaches 4× beyond the slider's largest h; the bisection
                # then refines the first crossing to 1e-12
                top = 4 * 10 ** self.controls["h"].high
                self._bounds[key] = largest_stable_step(self.schemes[scheme], K, h_max=top, samples=100)
        return self._bounds[key]

    def compute(self, **values) -> View:
        """Simulate for ``values`` (any of the keys of ``self.controls``; the rest default) and
        return the View without a figure."""
        v = {**self.defaults, **values}
        unknown = set(values) - set(self.defaults)
        if unknown:
            return View(v, message=f"Unknown setting(s): {', '.join(sorted(unknown))}; the explorer of "
                                   f"{self.example.name} has {', '.join(self.defaults)}.")
        scheme = v["scheme"]
        if scheme not in self.schemes:
            return View(v, message=f"Unknown scheme {scheme!r}; choose one of {', '.join(SCHEMES)}.")
        h = self.snap(v["h"])
        if not math.isfinite(h):
            return View(v, message=f"The step h = {v['h']!r} is not a positive number.")
        steps = round(self.T / h)
        if steps > MAX_STEPS:
            return View(v, h, message=f"The step h = {h:.3g} would take {steps} steps to reach T = {self.T:g}; "
                                      f"the explorer runs at most {MAX_STEPS} (h ≥ {self.T / MAX_STEPS:.3g}).")
        for key in self.state_keys + self.gain_keys:
            val = v[key]
            if isinstance(val, bool) or not isinstance(val, numbers.Real) or not math.isfinite(val):
                return View(v, h, message=f"The value {key} = {val!r} is not finite.")
        bad = [k for k in self.gain_keys if not v[k] > 0]
        if bad:
            return View(v, h, message=f"The gain {bad[0]} = {v[bad[0]]:g} must be positive: it is the coefficient "
                                      f"−{bad[0]} of the output in the law of its chain.")
        x0 = tuple(float(v[k]) for k in self.state_keys)
        if messages.positivity_violations(self.example, x0):
            return View(v, h, message=messages.domain_message(self.example, x0))
        K = self.gain(v)
        law = LinearLaw(K, self.example.linearization, self.params)
        try:
            with np.errstate(all="ignore"):
                traj = simulate(self.schemes[scheme], x0, law, h, self.T, bound_factor=WIDGET_BOUND)
        except SingularPointError:
            return View(v, h, message=messages.singular_message(self.example, x0, self.pv))
        except DomainError:
            return View(v, h, message=messages.domain_message(self.example, x0))
        except DivergenceError as exc:
            f = exc.failure
            msg = messages.failure_message(self.example, scheme, f, h, steps, self.stability_bound(scheme, K), K,
                                           self.gain_keys)
            return View(v, h, traj=getattr(exc, "partial", None), message=msg, info={"failure": f})
        except FldiscError as exc:
            return View(v, h, message=f"The {scheme} loop could not be run: {exc}")
        info = {}
        ref = self._reference(x0, K, traj.t)
        error = None
        if ref is None:
            info["note"] = "no error: the continuous loop has no solution on [0, T] from this state"
        else:
            error = np.linalg.norm(traj.x - ref, axis=1)
            info["max_error"] = float(error.max())
        return View(v, h, traj=traj, error=error, info=info)

    def title(self, view: View) -> str:
        """The figure's title: scheme, the step used, the gains and the largest error."""
        gains = ", ".join(f"{k} = {view.values[k]:.3g}" for k in self.gain_keys)
        text = f"{view.values['scheme']}, h = {view.h:.4g}, {gains}"
        if view.error is not None:
            text += f"; max error {view.error.max():.2e}"
        elif view.info.get("note"):
            text += f"; {view.info['note']}"
        return text

    def update(self, **values) -> View:
        """Simulate and redraw: the View, with its figure drawn (when the run succeeded)."""
        view = self.compute(**values)
        if view.ok and self.draw:
            if self._fig is None:
                ext = self.example.extended
                self._fig = plots.explorer_figure(plots.symbol_labels(ext.x), plots.symbol_labels(ext.u))
            err = None if view.error is None else (view.traj.t, view.error)
            view.figure = plots.draw_explorer(self._fig, view.traj, err, self.title(view))
        self.current = view
        return view

    def render(self, view: View) -> tuple[bytes | None, str | None]:
        """(PNG bytes, None) for a figure, (None, HTML) for a message."""
        if view.ok and view.figure is not None:
            return plots.explorer_png(view.figure), None
        import html

        return None, ("<div style='padding:1em;background:#fff4e5;border:1px solid #e0a040'>"
                      f"{html.escape(view.message or 'no figure (draw=False)')}</div>")

    # --- the widget -----------------------------------------------------------------------------
    def widget(self):
        """The ipywidgets UI (built once): sliders, the scheme buttons and the display."""
        if self._ui is None:
            from .ui import build_ui

            self._ui = build_ui(self)
            self.refresh()
        return self._ui["box"]

    def values(self) -> dict:
        """The current values of the controls."""
        return {name: w.value for name, w in self._ui["controls"].items()}

    def refresh(self) -> View:
        """Re-run with the controls' values and show the result (the callback of every control)."""
        try:
            view = self.update(**self.values())
        except Exception as exc:  # a control must never leave the display stale or raise in the frontend
            view = View(self.values(), message=f"Internal error ({type(exc).__name__}): {exc}")
            self.current = view
        png, html = self.render(view)
        ui = self._ui
        if png is not None:
            ui["image"].value = png
            ui["display"].children = (ui["image"],)
        else:
            ui["message"].value = html
            ui["display"].children = (ui["message"],)
        return view

    def _repr_mimebundle_(self, include=None, exclude=None):
        bundle = self.widget()._repr_mimebundle_(include=include, exclude=exclude)
        if isinstance(bundle, tuple):
            bundle = bundle[0]
        bundle = dict(bundle or {})
        bundle["text/plain"] = (f"Interactive explorer of {self.example.name} (run the notebook in Jupyter to "
                                f"use the sliders).")
        return bundle

    def __repr__(self) -> str:
        return f"Explorer({self.example.name!r}, controls {list(self.controls)})"


def explorer(example=None, T: float | None = None) -> Explorer:
    """The explorer of ``example`` (default: the paper's Example 1); display it to get the sliders.

    Parameters
    ----------
    example : Example, optional
        Any feedback-linearizable example of :mod:`fldisc.examples` (or one built alike).
    T : float, optional
        The horizon (default ``example.T``).

    Returns
    -------
    Explorer

    Raises
    ------
    InvalidInputError
        For an example that is not feedback linearizable (cart-pole, ball and beam): the message
        says why, from the example's notes.

    Examples
    --------
    >>> import fldisc as fd
    >>> E = fd.widgets.explorer(fd.examples.paper_example())
    >>> view = E.update(h=0.3)
    >>> view.ok, "largest stable step h* = 0.2219" in view.message
    (False, True)
    >>> fd.widgets.explorer(fd.examples.cart_pole())  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    fldisc.errors.InvalidInputError: Explorer: cart-pole is not feedback linearizable, ...
    """
    if example is None:
        from ..examples import paper_example

        example = paper_example()
    return Explorer(example, T)


__all__ = ["Explorer", "View", "WIDGET_ATOL", "WIDGET_BOUND", "WIDGET_RTOL", "explorer", "require_linearizable"]
