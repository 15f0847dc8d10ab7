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
import warnings
from collections import OrderedDict
from dataclasses import dataclass, field
from html import escape

import numpy as np
from scipy.integrate import solve_ivp

from .. import plots
from ..examples import Example, paper_example
from ..errors import (DivergenceError, DomainError, FldiscError, InvalidInputError, SingularPointError,
                      StabilityWarning)
from ..simulation import LinearLaw, largest_stable_step, simulate
from . import messages
from .controls import MAX_STEPS, SCHEME_KINDS, SCHEMES, controls_for, forward_bound, gain_matrix, step_symbol
from .ui import build_ui

#: Tolerances of the explorer's reference (the continuous loop): far below the errors it shows.
WIDGET_RTOL, WIDGET_ATOL = 1e-10, 1e-12
#: A run whose state exceeds WIDGET_BOUND·max(1, ‖ξ(0)‖∞) has diverged: a stabilization run that
#: has grown a thousandfold would only show the blow-up.
WIDGET_BOUND = 1e3


@dataclass
class View:
    """What the explorer displays for one set of values: a figure, or a message.

    Parameters
    ----------
    values, h, traj, error, message, figure, info
        See Attributes.

    Attributes
    ----------
    values : dict
        The values asked for, completed by the defaults.
    h : float or None
        The step used (T/round(T/h)).
    traj : Trajectory or None
        The run (for a failed run, the part before the failure, when there is one).
    error : numpy.ndarray or None
        ‖ξ(t_k) − ξ_k‖₂ against the continuous closed loop.
    message : str or None
        The sentence shown instead of a figure; None when the run succeeded.
    figure : BookFigure or None
        The drawn figure (``Explorer.update`` with ``draw=True``).
    info : dict
        "max_error"; "note" when the continuous loop has no solution; "failure".

    Examples
    --------
    >>> import fldisc as fd
    >>> view = fd.widgets.Explorer(fd.examples.lander(), draw=False).compute(h=0.1)
    >>> view.ok, view.h, view.traj.steps
    (True, 0.1, 50)
    """

    values: dict
    h: float | None = None
    traj: object = None
    error: np.ndarray | None = None
    message: str | None = None
    figure: object = None
    info: dict = field(default_factory=dict)

    @property
    def ok(self) -> bool:
        """Whether the run succeeded (there is no message)."""
        return self.message is None


def require_linearizable(example, owner: str = "explorer") -> None:
    """Check that ``example`` is an Example with a linearization, for an explorer to show.

    Parameters
    ----------
    example : object
        What the caller was given.
    owner : str, optional
        The name of the caller, which the message starts with.

    Raises
    ------
    InvalidInputError
        For an object that is not an :class:`fldisc.examples.Example`, or an Example that is not
        feedback linearizable (the message says why, from the example's notes).

    Examples
    --------
    >>> import fldisc as fd
    >>> from fldisc.widgets.explorer import require_linearizable
    >>> require_linearizable(fd.examples.unicycle())
    >>> require_linearizable("unicycle", "demo")
    Traceback (most recent call last):
    ...
    fldisc.errors.InvalidInputError: demo: expected an fldisc.examples.Example, got str
    """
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

    Attributes
    ----------
    example : Example
    T : float
        The horizon.
    schemes : dict
        The three schemes of :data:`SCHEMES`, with a symbolic step.
    controls : dict of str to Control
        What the reader varies (:func:`fldisc.widgets.controls_for`).
    defaults : dict
        The example's value of every control.
    state_keys, gain_keys : list of str
        The keys of the initial-state and gain controls.
    params : dict or None
        The example's parameter values; ``pv`` the same as a tuple.
    current : View or None
        The last view computed by ``update``.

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
        """The step actually used for ``h``: T/round(T/h), so that T is a multiple of it.

        Parameters
        ----------
        h : float

        Returns
        -------
        float
            The snapped step; NaN for a value that is not a positive number.

        Examples
        --------
        >>> import fldisc as fd
        >>> E = fd.widgets.Explorer(fd.examples.paper_example(), draw=False)
        >>> E.snap(0.3), E.snap(0.0123) == 10 / 813, E.snap(-1)
        (0.30303030303030304, True, nan)
        """
        if isinstance(h, bool) or not (isinstance(h, numbers.Real) and math.isfinite(h) and h > 0):
            return float("nan")
        return self.T / max(1, round(self.T / h))

    def gain(self, values: dict) -> np.ndarray:
        """The gain K of v = Kz for the chain gains in ``values``.

        Parameters
        ----------
        values : dict
            Holds every key of ``gain_keys`` (e.g. ``defaults``).

        Returns
        -------
        numpy.ndarray
            See :func:`fldisc.widgets.gain_matrix`.

        Examples
        --------
        >>> import fldisc as fd
        >>> E = fd.widgets.Explorer(fd.examples.paper_example(), draw=False)
        >>> E.gain({**E.defaults, "k2": 2.0}).tolist()
        [[-10.0, -10.0, -10.0, 0.0, 0.0], [0.0, 0.0, 0.0, -2.0, -2.0]]
        """
        return gain_matrix(self.example, [values[k] for k in self.gain_keys])

    def reference(self, x0: tuple, K: np.ndarray, t: np.ndarray):
        """The continuous closed loop under v = Kz from x0 at the times t, or None (not defined on
        [0, T]: it diverged, reached the singular set or left the domain). Cached by (x0, K).

        Parameters
        ----------
        x0 : tuple of float
            The initial state ξ(0) of the extended system.
        K : numpy.ndarray
            The gain of the law v = Kz.
        t : numpy.ndarray
            Increasing times in [0, T].

        Returns
        -------
        numpy.ndarray or None
            ξ(t), one row per time (None when the loop is not defined up to t[-1]).

        Examples
        --------
        >>> import numpy as np
        >>> import fldisc as fd
        >>> E = fd.widgets.explorer(fd.examples.paper_example())
        >>> x0, K = tuple(E.example.x0), E.gain(E.defaults)
        >>> bool(np.allclose(E.reference(x0, K, np.array([0.0, 1.0]))[0], x0))
        True
        """
        key = (x0, K.tobytes())
        sol = self._refs.get(key)
        if sol is None:
            rhs = self.example.linearization.numeric(self.params).closed_rhs
            kv = tuple(K.ravel().tolist())

            def f(_, y):
                return rhs(y.tolist(), kv)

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
        """The largest stable h of the scheme's loop in z under v = Kz, remembered per (scheme, K).

        Parameters
        ----------
        scheme : str
            One of :data:`SCHEMES`.
        K : array-like, m × n

        Returns
        -------
        float
            By :func:`fldisc.simulation.largest_stable_step` for the lifted midpoint loop, in
            closed form (:func:`fldisc.widgets.forward_bound`) for the lifted forward loop; for
            the plain Euler loop, the lifted forward loop's, which is the bound of its
            linearization at the equilibrium Φ = 0. 0 when no step is stable.

        Examples
        --------
        >>> import fldisc as fd
        >>> E = fd.widgets.Explorer(fd.examples.paper_example(), draw=False)
        >>> K = E.gain(E.defaults)
        >>> round(E.stability_bound("lifted forward", K), 4), round(E.stability_bound("lifted midpoint", K), 4)
        (0.2219, 0.2)
        """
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
        """Simulate for ``values`` and return the View, without drawing.

        Parameters
        ----------
        **values
            Any of the keys of ``controls`` (h, scheme, the gains, the initial state); the others
            take their defaults. Bad values give a View with a message, not an exception.

        Returns
        -------
        View

        Examples
        --------
        >>> import fldisc as fd
        >>> E = fd.widgets.Explorer(fd.examples.two_tanks(), draw=False)
        >>> E.compute(x1=-0.2).message[:61]
        'The initial state (x₁ = −0.2, x₂ = 0.3) is outside the domain'
        >>> view = E.compute(h=0.1, scheme="lifted midpoint")
        >>> view.ok, round(view.info["max_error"], 3)
        (True, 0.035)
        """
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
            with np.errstate(all="ignore"), warnings.catch_warnings():
                # the view's own message says when h is past the stable step
                warnings.simplefilter("ignore", StabilityWarning)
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
        ref = self.reference(x0, K, traj.t)
        error = None
        if ref is None:
            info["note"] = "no error: the continuous loop has no solution on [0, T] from this state"
        else:
            error = np.linalg.norm(traj.x - ref, axis=1)
            info["max_error"] = float(error.max())
        return View(v, h, traj=traj, error=error, info=info)

    def title(self, view: View) -> str:
        """The figure's title for a successful view.

        Parameters
        ----------
        view : View

        Returns
        -------
        str
            The scheme, the step used, the gains and the largest error.

        Examples
        --------
        >>> import fldisc as fd
        >>> E = fd.widgets.Explorer(fd.examples.paper_example(), draw=False)
        >>> E.title(E.compute())
        'lifted forward, h = 0.01, k1 = 10, k2 = 10; max error 1.81e-02'
        """
        gains = ", ".join(f"{k} = {view.values[k]:.3g}" for k in self.gain_keys)
        text = f"{view.values['scheme']}, h = {view.h:.4g}, {gains}"
        if view.error is not None:
            text += f"; max error {view.error.max():.2e}"
        elif view.info.get("note"):
            text += f"; {view.info['note']}"
        return text

    def update(self, **values) -> View:
        """Simulate and redraw: the pure entry point of every control.

        Parameters
        ----------
        **values
            As for :meth:`compute`.

        Returns
        -------
        View
            With its figure drawn when the run succeeded (and ``draw`` is on); also kept as
            ``current``.

        Examples
        --------
        >>> import fldisc as fd
        >>> E = fd.widgets.explorer(fd.examples.paper_example())
        >>> view = E.update(h=0.05, scheme="plain Euler")
        >>> view.ok, view.figure is not None, E.current is view
        (True, True, True)
        """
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
        """What the widget shows for a view.

        Parameters
        ----------
        view : View

        Returns
        -------
        (bytes or None, str or None)
            (PNG bytes, None) for a figure, (None, HTML) for a message.

        Examples
        --------
        >>> import fldisc as fd
        >>> E = fd.widgets.explorer(fd.examples.paper_example())
        >>> png, html = E.render(E.update())
        >>> png[:4], html
        (b'\\x89PNG', None)
        >>> E.render(E.update(h=0.5))[1][:50]
        "<div style='padding:1em;background:#fff4e5;border:"
        """
        if view.ok and view.figure is not None:
            return plots.explorer_png(view.figure), None
        return None, ("<div style='padding:1em;background:#fff4e5;border:1px solid #e0a040'>"
                      f"{escape(view.message or 'no figure (draw=False)')}</div>")

    # --- the widget -----------------------------------------------------------------------------
    def widget(self):
        """The ipywidgets UI, built once: sliders, the scheme buttons and the display.

        Returns
        -------
        ipywidgets.VBox

        Examples
        --------
        >>> import fldisc as fd
        >>> E = fd.widgets.explorer(fd.examples.lander())
        >>> type(E.widget()).__name__, sorted(E._ui["controls"])
        ('VBox', ['h', 'h_0', 'k1', 'scheme', 'v'])
        """
        if self._ui is None:
            self._ui = build_ui(self)
            self.refresh()
        return self._ui["box"]

    def values(self) -> dict:
        """The current values of the widget's controls.

        Returns
        -------
        dict

        Examples
        --------
        >>> import fldisc as fd
        >>> E = fd.widgets.explorer(fd.examples.lander())
        >>> _ = E.widget()
        >>> E.values()["scheme"], E.values()["h_0"]
        ('lifted forward', 2.0)
        """
        return {name: w.value for name, w in self._ui["controls"].items()}

    def refresh(self) -> View:
        """Re-run with the controls' values and show the result: the callback of every control.
        An unexpected exception is shown as a message, so that a control never leaves the
        display stale.

        Returns
        -------
        View

        Examples
        --------
        >>> import fldisc as fd
        >>> E = fd.widgets.explorer(fd.examples.lander())
        >>> _ = E.widget()
        >>> E._ui["controls"]["h"].value = 2.5   # what a slider move does: refresh() runs
        >>> E.current.h, E.current.ok
        (2.5, True)
        """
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

    See Also
    --------
    fldisc.widgets.static_explorer : The kernel-free explorer of an example.
    fldisc.examples.make_example : An Example of one's own system.
    fldisc.examples.gallery : The gallery of example systems.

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
        example = paper_example()
    return Explorer(example, T)


__all__ = ["Explorer", "View", "WIDGET_ATOL", "WIDGET_BOUND", "WIDGET_RTOL", "explorer", "require_linearizable"]
