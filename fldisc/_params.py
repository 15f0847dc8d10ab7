"""Values of a system's physical parameters, as every numeric entry point takes them.

A system declares its constants as symbols (``params=[eps, L]``); symbolic work keeps them
symbolic, and numeric work needs a value for each, given as ``params={eps: 0.1, "L": 2.5}``: a
mapping from the symbol, or its name, to a finite real number that respects the symbol's
assumptions. :func:`param_values` turns such a mapping into the tuple of floats, in the order of
the declaration, that compiled functions take.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Mapping, Sequence

import sympy as sp

from .errors import ParameterError


def _key_name(key, owner: str) -> str:
    if isinstance(key, sp.Symbol):
        return key.name
    if isinstance(key, str):
        return key
    raise ParameterError(f"{owner}: parameter keys must be sympy Symbols or their names, got {key!r}")


def _value(sym: sp.Symbol, value, owner: str) -> float:
    if isinstance(value, sp.Basic):
        if not value.is_number:
            raise ParameterError(f"{owner}: the value of the parameter {sym} must be a number, got {value}")
        value = complex(value)
        if value.imag:
            raise ParameterError(f"{owner}: the value of the parameter {sym} is not real: {value}")
        value = value.real
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise ParameterError(f"{owner}: the value of the parameter {sym} must be a real number, got {value!r}")
    v = float(value)
    if not math.isfinite(v):
        raise ParameterError(f"{owner}: the value of the parameter {sym} is not finite: {v}")
    for test, word in ((sym.is_positive, "positive"), (sym.is_nonnegative, "nonnegative"),
                       (sym.is_negative, "negative"), (sym.is_nonzero, "nonzero")):
        ok = {"positive": v > 0, "nonnegative": v >= 0, "negative": v < 0, "nonzero": v != 0}[word]
        if test and not ok:
            raise ParameterError(f"{owner}: the parameter {sym} is declared {word}, got {v}")
    return v


def param_values(declared: Sequence[sp.Symbol], given, owner: str) -> tuple[float, ...]:
    """The values of the ``declared`` parameters, in order, from the mapping ``given``.

    ``given`` maps symbols or names to numbers; None or an empty mapping is accepted only when
    nothing is declared. A missing value, a key that names no declared parameter, or a value that
    is not a finite real number (or breaks the symbol's sign assumption) raises ParameterError
    naming the parameter and ``owner``.

    Parameters
    ----------
    declared : sequence of sympy Symbol
        The system's parameters, in order.
    given : mapping or None
        {symbol or name: value}; a value may be a Python or sympy real number.
    owner : str
        Named in the messages.

    Returns
    -------
    tuple of float
        One value per declared parameter, in the declared order.

    Raises
    ------
    ParameterError
        When ``given`` is not a mapping, a key is neither a Symbol nor a str or names no declared
        parameter, a parameter is given twice (by symbol and by name), a value is missing, or a
        value is not a finite real number or breaks the symbol's sign assumption (positive,
        nonnegative, negative, nonzero).

    Examples
    --------
    >>> import sympy as sp
    >>> from fldisc._params import param_values
    >>> eps, L = sp.Symbol("epsilon", positive=True), sp.Symbol("L")
    >>> param_values([eps, L], {eps: 0.1, "L": 2.5}, "doc")
    (0.1, 2.5)
    >>> param_values([eps, L], {eps: 0.1}, "doc")
    Traceback (most recent call last):
    ...
    fldisc.errors.ParameterError: doc: no value for the parameter(s) L; pass params={'L': …}
    >>> param_values([eps, L], {eps: 0, "L": 1}, "doc")
    Traceback (most recent call last):
    ...
    fldisc.errors.ParameterError: doc: the parameter epsilon is declared positive, got 0.0
    """
    declared = tuple(declared)
    if given is None:
        given = {}
    if not isinstance(given, Mapping):
        raise ParameterError(f"{owner}: params must be a mapping {{symbol or name: value}}, got "
                             f"{type(given).__name__} {given!r}")
    by_name = {s.name: s for s in declared}
    values: dict[sp.Symbol, float] = {}
    for key, value in given.items():
        name = _key_name(key, owner)
        sym = by_name.get(name)
        if sym is None:
            known = ", ".join(by_name) or "none"
            raise ParameterError(f"{owner}: {name!r} is not a parameter (declared parameters: {known})")
        if sym in values:
            raise ParameterError(f"{owner}: the parameter {name} is given twice")
        values[sym] = _value(sym, value, owner)
    missing = [s.name for s in declared if s not in values]
    if missing:
        raise ParameterError(f"{owner}: no value for the parameter(s) {', '.join(missing)}; pass "
                             f"params={{{', '.join(f'{m!r}: …' for m in missing)}}}")
    return tuple(values[s] for s in declared)


def param_point(declared: Sequence[sp.Symbol], given, owner: str) -> dict:
    """The parameter values as an exact substitution {symbol: rational} (empty when ``given`` is
    None: the parameters stay generic).

    Parameters
    ----------
    declared : sequence of sympy Symbol
    given : mapping or None
        As for :func:`param_values`.
    owner : str
        Named in the messages.

    Returns
    -------
    dict
        {symbol: sympy Rational} (floats made rational with ``nsimplify``), or {} for None.

    Raises
    ------
    ParameterError
        As :func:`param_values`, when ``given`` is not None.

    Examples
    --------
    >>> import sympy as sp
    >>> from fldisc._params import param_point
    >>> eps = sp.Symbol("epsilon", positive=True)
    >>> param_point([eps], {"epsilon": 0.1}, "doc"), param_point([eps], None, "doc")
    ({epsilon: 1/10}, {})
    """
    if given is None:
        return {}
    vals = param_values(declared, given, owner)
    return {s: sp.nsimplify(v, rational=True) for s, v in zip(declared, vals)}


class ParameterValues(tuple):
    """The values of a system's parameters, in the order of the declaration, with their names.

    A tuple of floats (what compiled functions take, hashable as a cache key) that also knows
    which parameter each value belongs to.

    Parameters
    ----------
    declared : sequence of sympy Symbol
        The system's parameters, in order.
    values : sequence of float
        One value per declared parameter (from :func:`param_values`, which checks them).

    Attributes
    ----------
    names : tuple of str
        The parameters' names, in order.

    Raises
    ------
    ParameterError
        When there is not one value per declared parameter.

    Examples
    --------
    >>> import sympy as sp
    >>> from fldisc._params import ParameterValues
    >>> pv = ParameterValues([sp.Symbol("L")], (2.5,))
    >>> pv, pv.names, pv.as_dict(), pv == (2.5,)
    (ParameterValues(L=2.5), ('L',), {'L': 2.5}, True)
    """

    def __new__(cls, declared: Sequence[sp.Symbol], values: Sequence[float]):
        values = tuple(float(v) for v in values)
        names = tuple(s.name for s in declared)
        if len(names) != len(values):
            raise ParameterError(f"ParameterValues: {len(values)} values for the parameters {names}")
        new = super().__new__(cls, values)
        new.names = names
        return new

    def as_dict(self) -> dict[str, float]:
        """{name: value}, in the declared order.

        Returns
        -------
        dict

        Examples
        --------
        >>> import sympy as sp
        >>> from fldisc._params import ParameterValues
        >>> ParameterValues(sp.symbols("a b"), (1, 2)).as_dict()
        {'a': 1.0, 'b': 2.0}
        """
        return dict(zip(self.names, self))

    def __repr__(self) -> str:
        return f"ParameterValues({', '.join(f'{k}={v!r}' for k, v in zip(self.names, self))})"

    def __reduce__(self):
        return ParameterValues, ([sp.Symbol(n) for n in self.names], tuple(self))
