"""What an explorer lets the reader vary, for any feedback-linearizable Example.

:func:`controls_for` returns the controls of an Example, in display order:

- ``h``: the step size, on a log scale (exponents of 10); the run uses T/round(T/h), so that the
  horizon T is a multiple of it;
- ``scheme``: one of :data:`SCHEMES`;
- one gain per chain of the linearization, ``k1``, ``k2``, …: row j of the gain K of v = Kz is
  the example's row scaled so that the coefficient of the chain's first coordinate (the
  linearizing output y_j itself) is −k_j. For the paper's law v = (−10(z1 + z2 + z3),
  −10(z4 + z5)) that is v = (−k1(z1 + z2 + z3), −k2(z4 + z5)) at k1 = k2 = 10; for a law by pole
  placement, k_j is the product of the chain's pole magnitudes and moving it scales the whole
  row. Log scale, from 1/20 of the example's value to about three times it;
- one slider per component of the initial state ξ(0) of the extended system, named after it
  (``x1``, ``theta``, ``zeta1``, …), centred on ``example.x0``.

A state whose name is already taken by one of the other controls (the lander's altitude is
called ``h``) gets the key ``h_0``. Every control has an explicit step; the widgets add
``continuous_update=False``.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass

import numpy as np
import sympy as sp

from ..errors import InvalidInputError

#: The explorer's schemes: the lifted forward scheme (the paper's), the lifted midpoint scheme
#: driven by its own discrete linearizing feedback, and the plain explicit Euler scheme driven
#: by the continuous-time law.
SCHEMES = ("lifted forward", "lifted midpoint", "plain Euler")

#: Example.scheme's name of each explorer scheme.
SCHEME_KINDS = {"lifted forward": "lifted forward", "lifted midpoint": "lifted midpoint", "plain Euler": "euler"}

#: A run of more steps than this is refused with a message (h too small for an interactive run).
MAX_STEPS = 20_000


@dataclass(frozen=True)
class Control:
    """One thing the reader can vary (one slider or one set of buttons).

    Parameters
    ----------
    key, label, kind, default, low, high, step, log, index, options, help
        See Attributes.

    Attributes
    ----------
    key : str
        The keyword of ``Explorer.update(**values)``.
    label : str
        What the reader sees (Unicode: x₁, θ̇).
    kind : {"step", "scheme", "gain", "state"}
    default : float or str
        The example's value.
    low, high, step : float or None
        The slider's range and increment; for a ``log`` control, exponents of 10.
    log : bool
        A log-scale slider (h and the gains).
    index : int or None
        The state component or the chain.
    options : tuple
        The choices of the scheme control.
    help : str
        One sentence on what it does.

    Examples
    --------
    >>> import fldisc as fd
    >>> c = controls_for(fd.examples.paper_example())["x3"]
    >>> c.label, c.default, c.low, c.high, c.step
    ('x₃', 0.1, -0.9, 1.1, 0.05)
    """

    key: str
    label: str
    kind: str
    default: object
    low: float | None = None
    high: float | None = None
    step: float | None = None
    log: bool = False
    index: int | None = None
    options: tuple = ()
    help: str = ""

    def grid(self) -> np.ndarray:
        """The values the slider can take.

        Returns
        -------
        numpy.ndarray
            low, low + step, …, high (as powers of 10 for a log control).

        Examples
        --------
        >>> import fldisc as fd
        >>> h = controls_for(fd.examples.paper_example())["h"]
        >>> g = h.grid()
        >>> len(g), float(g[0]), bool(abs(g[100] - 0.01) < 1e-15)
        (266, 0.001, True)
        """
        count = int(round((self.high - self.low) / self.step)) + 1
        values = self.low + self.step * np.arange(count)
        return 10.0 ** values if self.log else values


_SUPERSCRIPTS = str.maketrans("0123456789-", "⁰¹²³⁴⁵⁶⁷⁸⁹⁻")


def pretty_name(symbol) -> str:
    """A one-line Unicode name of a symbol, for labels and sentences.

    Parameters
    ----------
    symbol : sympy.Symbol or str

    Returns
    -------
    str
        sympy's Unicode rendering when it fits one line, else the plain name.

    Examples
    --------
    >>> [pretty_name(n) for n in ("x1", "thetadot", "omega_c", "zeta2")]
    ['x₁', 'θ̇', 'ω_c', 'ζ₂']
    """
    text = sp.pretty(sp.Symbol(str(symbol)), use_unicode=True)
    return text if "\n" not in text else str(symbol)


def pretty_expr(expr) -> str:
    """A one-line Unicode rendering of a sympy expression: −w·x₄ + x₃ + 1, x₁ − x₂².

    Parameters
    ----------
    expr : sympy expression (or anything sympify accepts)

    Returns
    -------
    str
        sympy's one-line form with Unicode names, superscript powers, · and −.

    Examples
    --------
    >>> import sympy as sp
    >>> x1, x2 = sp.symbols("x1 x2")
    >>> pretty_expr(x1 - x2**2)
    'x₁ − x₂²'
    """
    expr = sp.sympify(expr)
    text = sp.sstr(expr)
    names = sorted({s.name for s in expr.free_symbols}, key=len, reverse=True)
    if names:
        pattern = re.compile(r"\b(" + "|".join(map(re.escape, names)) + r")\b")
        text = pattern.sub(lambda m: pretty_name(m.group(1)), text)
    text = re.sub(r"\*\*\(?(-?\d+)\)?", lambda m: m.group(1).translate(_SUPERSCRIPTS), text)
    text = text.replace("*", "·")
    text = re.sub(r"(^|[\s(])-", lambda m: m.group(1) + "−", text)
    return text


def step_symbol(system) -> sp.Symbol:
    """A positive symbol for the symbolic step that is not one of ``system``'s symbols.

    Parameters
    ----------
    system : ControlAffineSystem
        The system whose states, inputs and parameters the step must not collide with.

    Returns
    -------
    sympy.Symbol
        The first free name of h, h_, h_step and dt (a Dummy when all four are taken).

    Examples
    --------
    >>> import fldisc as fd
    >>> from fldisc.widgets.controls import step_symbol
    >>> step_symbol(fd.examples.unicycle().system), step_symbol(fd.examples.lander().system)
    (h, h_)
    """
    taken = {str(s) for s in (*system.x, *system.u, *system.params)}
    for name in ("h", "h_", "h_step", "dt"):
        if name not in taken:
            return sp.Symbol(name, positive=True)
    return sp.Dummy("h", positive=True)  # pragma: no cover - a system using all four names


def _unique(name: str, taken: set[str], suffix: str) -> str:
    while name in taken:
        name += suffix
    taken.add(name)
    return name


def _nice_up(x: float) -> float:
    """The smallest of 1, 2, 2.5, 5 times a power of ten that is ≥ x (x > 0)."""
    e = math.floor(math.log10(x))
    for m in (1, 2, 2.5, 5, 10):
        if m * 10.0 ** e >= x * (1 - 1e-12):
            return m * 10.0 ** e
    return 10.0 ** (e + 1)  # pragma: no cover


def chains(lin) -> list[tuple[int, int]]:
    """(start, length) of each chain of the linearization, in the order of Φ.

    Parameters
    ----------
    lin : Linearization
        A linearization, with one relative degree per chain.

    Returns
    -------
    list of (int, int)
        For chain j, the index of its first coordinate in z = Φ(ξ) and its length r_j.

    Examples
    --------
    >>> import fldisc as fd
    >>> from fldisc.widgets.controls import chains
    >>> chains(fd.examples.pvtol().linearization)
    [(0, 4), (4, 4)]
    """
    out, start = [], 0
    for r in lin.relative_degrees:
        out.append((start, r))
        start += r
    return out


def _base_gain(example) -> tuple[np.ndarray, np.ndarray]:
    """(K0, k0): the example's gain with each row normalised so that the coefficient of its
    chain's first coordinate is −1, and the example's value k0_j of that coefficient's magnitude.
    A row that is zero on that coordinate is taken as it is, with k0_j = 1."""
    lin = example.linearization
    K = np.array(example.controller.K, dtype=float)
    base, k0 = K.copy(), np.ones(len(K))
    for j, (start, _) in enumerate(chains(lin)):
        lead = -K[j, start]
        if lead > 0:
            base[j] = K[j] / lead
            k0[j] = lead
    return base, k0


def gain_matrix(example, gains) -> np.ndarray:
    """The gain K of v = Kz for the chain gains (k1, k2, …) (see the module docstring).

    Parameters
    ----------
    example : Example
        A feedback-linearizable example (its law gives the rows that the gains scale).
    gains : sequence of float
        One gain per chain of the linearization.

    Returns
    -------
    numpy.ndarray
        K, m × n: row j of the example's gain scaled so that the coefficient of the chain's
        first coordinate is −k_j.

    Raises
    ------
    InvalidInputError
        When the number of gains is not the number of chains.

    Examples
    --------
    >>> import fldisc as fd
    >>> gain_matrix(fd.examples.paper_example(), (10, 5)).tolist()
    [[-10.0, -10.0, -10.0, 0.0, 0.0], [0.0, 0.0, 0.0, -5.0, -5.0]]
    """
    base, _ = _base_gain(example)
    gains = np.asarray(gains, dtype=float).ravel()
    if gains.shape != (len(base),):
        raise InvalidInputError(f"gain_matrix: {example.name} has {len(base)} chains, got {len(gains)} gains")
    return base * gains[:, None]


def forward_bound(example, K) -> float:
    """The largest stable step h* of the lifted forward loop z_{k+1} = (I + h(A + BK))z_k, in
    closed form: the minimum over the eigenvalues λ of A + BK of 2|Re λ|/|λ|².

    Parameters
    ----------
    example : Example
        A feedback-linearizable example (A, B of its linearization).
    K : array-like, m × n
        The gain of v = Kz.

    Returns
    -------
    float
        h*; 0 when some eigenvalue has Re λ ≥ 0 (no step is stable).

    Examples
    --------
    >>> import fldisc as fd
    >>> ex = fd.examples.paper_example()
    >>> round(forward_bound(ex, ex.controller.K), 6), forward_bound(ex, -ex.controller.K)
    (0.221886, 0.0)
    """
    lin = example.linearization
    lam = np.linalg.eigvals(np.array(lin.A, float) + np.array(lin.B, float) @ np.asarray(K, float))
    if np.any(lam.real >= 0):
        return 0.0
    return float(np.min(2 * np.abs(lam.real) / np.abs(lam) ** 2))


#: Increment of the h slider, in decades: 100 positions per decade, so that a drag of a few
#: pixels moves h by a few per cent (the run then uses T/round(T/h)).
H_STEP = 0.01


def controls_for(example, T: float | None = None) -> dict[str, Control]:
    """The controls of ``example``'s explorer, by key, in display order (see the module docstring).

    Parameters
    ----------
    example : Example
        A feedback-linearizable example.
    T : float, optional
        The horizon (default ``example.T``): it bounds the range of h.

    Returns
    -------
    dict of str to Control

    Examples
    --------
    >>> import fldisc as fd
    >>> c = controls_for(fd.examples.paper_example())
    >>> list(c)
    ['h', 'scheme', 'k1', 'k2', 'x1', 'x2', 'x3', 'x4', 'w']
    >>> round(10 ** c["h"].low, 6), round(10 ** c["h"].high, 3), c["k1"].default
    (0.001, 0.447, 10.0)
    """
    T = float(example.T if T is None else T)
    ext = example.extended
    out: dict[str, Control] = {}
    # h: from a tenth of the example's step to beyond the lifted forward loop's bound h*
    K = np.array(example.controller.K, dtype=float)
    hstar = forward_bound(example, K)
    top = max(2.0 * hstar if math.isfinite(hstar) and hstar > 0 else 0.0, 10.0 * example.h)
    lo = math.floor(math.log10(example.h) + 1e-9) - 1
    lo = max(lo, math.ceil(math.log10(T / MAX_STEPS) - 1e-9))
    steps = math.ceil((math.log10(min(top, T / 2)) - lo) / 0.05 - 1e-9)
    hi = round(lo + 0.05 * max(steps, 20), 10)
    out["h"] = Control("h", "h", "step", float(example.h), float(lo), float(hi), H_STEP, log=True,
                       help="the step size (log scale); T/h is rounded to an integer")
    out["scheme"] = Control("scheme", "scheme", "scheme", SCHEMES[0], options=SCHEMES,
                            help="the discrete loop: " + ", ".join(SCHEMES))
    taken = {"h", "scheme"}
    state_names = [str(s) for s in ext.x]
    _, k0 = _base_gain(example)
    gain_keys = []
    for j in range(len(k0)):
        key = _unique(f"k{j + 1}", taken | set(state_names), "_gain")
        taken.add(key)
        gain_keys.append(key)
    for j, (key, y) in enumerate(zip(gain_keys, example.outputs)):
        e = math.log10(k0[j])
        out[key] = Control(key, key, "gain", float(k0[j]), e - 1.3, e + 0.5, 0.05, log=True, index=j,
                           help=f"gain of chain {j + 1} (output y{j + 1} = {pretty_expr(y)}): "
                                f"the coefficient of y{j + 1} in v{j + 1} is −{key}")
    for i, (sym, x0) in enumerate(zip(ext.x, example.x0)):
        key = _unique(str(sym), taken, "_0")
        width = _nice_up(max(1.0, abs(float(x0))))
        out[key] = Control(key, pretty_name(sym), "state", float(x0), float(x0) - width, float(x0) + width,
                           width / 20, index=i, help=f"initial value of {pretty_name(sym)}")
    return out


__all__ = ["Control", "H_STEP", "MAX_STEPS", "SCHEMES", "SCHEME_KINDS", "chains", "controls_for", "forward_bound", "gain_matrix",
           "pretty_expr", "pretty_name", "step_symbol"]
