"""The answer for every scheme of the book: Grizzle's verdict beside the forward-flatness
verdict, the dimensions of the sequence and a flat output (:func:`flatness_table` over
:func:`book_schemes`).

A study over the whole gallery, so it lives with the examples, above the tests it runs
(:mod:`fldisc.grizzle`, :mod:`fldisc.flatness`)."""

from __future__ import annotations

from dataclasses import dataclass, field

import sympy as sp

from ..budget import Budget
from ..errors import UndecidedError
from ..flatness import find_flat_output, forward_flatness_test, zoh_model
from ..grizzle import grizzle_test
from ..schemes import euler_discretization
from ..systems import ControlAffineSystem
from .catalog import gallery

__all__ = ["FlatnessRow", "FlatnessTable", "book_schemes", "flatness_table"]


@dataclass(frozen=True)
class FlatnessRow:
    """One line of :func:`flatness_table`.

    Parameters
    ----------
    scheme, n, m, grizzle, forward_flat, static, dims, flat_output, degrees, verdicts
        The attributes below, in this order.

    Attributes
    ----------
    scheme : str
    n, m : int
    grizzle : bool
        Grizzle's test (static feedback linearizability).
    forward_flat : bool
        The forward-flatness test.
    static : bool
        The forward-flatness test's static verdict (every G_k projectable).
    dims : tuple of int
        dim Δ_1, dim Δ_2, … of the test.
    flat_output : tuple or None
        A flat output (checked by :func:`~fldisc.flatness.check_flat_output` for
        explicit schemes; the linearizing output, certified with the scheme, for a lifted one).
    degrees : tuple or None
        The shifts each component needs (explicit schemes).
    verdicts : tuple
        (Grizzle's verdict, the forward-flatness verdict), not compared.

    Examples
    --------
    >>> from fldisc.examples import FlatnessRow
    >>> FlatnessRow("s", 1, 1, True, True, True, (1,), None, None).forward_flat
    True
    """

    scheme: str
    n: int
    m: int
    grizzle: bool
    forward_flat: bool
    static: bool
    dims: tuple
    flat_output: tuple | None
    degrees: tuple | None
    verdicts: tuple = field(default=(), compare=False, repr=False)


def _without(system, values, suffix):
    """``system`` with some parameters fixed (ε = 0 makes a different system, not a value)."""
    keep = [p for p in system.params if p not in values]
    return ControlAffineSystem(system.x, system.f.subs(values), system.g.subs(values), system.u,
                               params=keep, name=f"{system.name} {suffix}")


def book_schemes():
    """The schemes of the book, as (label, scheme, parameter values, candidate outputs, state).

    For each system of the gallery: the Euler scheme of the plant, of the extended system (when
    there is a compensator) and the lifted forward scheme (when there is a linearization); the
    PVTOL also with ε = 0; and the exact zero-order-hold model of Example 1's digital loop. The
    state is the example's initial one (its plant part for a plant): where the test finds no
    usable random point, :func:`flatness_table` draws them near it.

    Returns
    -------
    list of tuple

    Examples
    --------
    >>> import fldisc as fd
    >>> [label for label, *_ in fd.examples.book_schemes()][:3]
    ['paper Example 1: Euler, plant', 'paper Example 1: Euler, extended', 'paper Example 1: lifted forward']
    """
    rows = []
    for name, ex in gallery().items():
        values, out = dict(ex.params), [ex.outputs] if ex.outputs else []
        known = set(ex.system.x) | set(ex.system.params)
        plant_out = [y for y in out if sp.Matrix(y).free_symbols <= known]
        x0, n = tuple(ex.x0), ex.system.n
        rows.append((f"{name}: Euler, plant", euler_discretization(ex.system, ex.h), values, plant_out,
                     x0[:n]))
        if ex.compensator is not None:
            rows.append((f"{name}: Euler, extended", ex.scheme("euler"), values, out, x0))
        if ex.is_linearizable:
            rows.append((f"{name}: lifted forward", ex.scheme("lifted forward"), values, out, x0))
        if name == "PVTOL":
            eps = ex.system.params[0]
            rest = {k: v for k, v in values.items() if k != eps}
            y0 = [tuple(sp.Matrix(y).subs(eps, 0)) for y in out]
            for label, sysm in (("plant", ex.system), ("extended", ex.extended)):
                rows.append((f"PVTOL, ε = 0: Euler, {label}",
                             euler_discretization(_without(sysm, {eps: 0}, "(ε = 0)"), ex.h),
                             rest, y0, x0[:sysm.n]))
        if name == "paper Example 1":
            model = zoh_model(ex.extended)[0]
            rows.append(("paper Example 1: exact ZOH model (digital loop)", model, values, out, x0))
    return rows


def flatness_table(schemes=None, progress=None, timeout=None) -> FlatnessTable:
    """Grizzle's verdict, the forward-flatness verdict, the dimensions and a flat output, for
    each scheme of ``schemes`` (default :func:`book_schemes`).

    A flat output is looked for only where the test says forward-flat: the candidates of the
    row first, then the subsets of the states, then (when Grizzle's test holds) the first
    integrals of its distributions D_i (:func:`~fldisc.flatness.find_flat_output`);
    for a lifted scheme (explicit only in a chart) the row's linearizing output is reported, as
    certified with the scheme in the chapter of the main theorem.

    Parameters
    ----------
    schemes : list of (label, DiscreteSystem, params, candidates[, state]), optional
        The state, when given, is where random points are drawn if the test finds none
        without it (UndecidedError).
    progress, timeout
        See :class:`fldisc.budget.Budget` (one step per row).

    Returns
    -------
    FlatnessTable

    Examples
    --------
    >>> import fldisc as fd
    >>> ex = fd.examples.unicycle()
    >>> t = fd.examples.flatness_table([("unicycle plant", fd.euler_discretization(ex.system, ex.h), {}, [])])
    >>> r = t.rows[0]
    >>> r.grizzle, r.forward_flat, r.dims, r.flat_output, r.degrees
    (False, True, (1, 3), (x, y), (2, 2))
    """
    schemes = book_schemes() if schemes is None else schemes
    rows = []
    with Budget("flatness_table", progress, timeout, total=len(schemes)) as budget:
        for label, d, values, candidates, *at in schemes:
            budget.step(label)
            rows.append(_row(label, d, values or None, candidates, (at or [None])[0], budget))
    return FlatnessTable(tuple(rows))


def _row(label, d, values, candidates, at, budget):
    g = grizzle_test(d, params=values)
    try:
        v = forward_flatness_test(d, params=values, progress=budget)
    except UndecidedError:
        if at is None:
            raise
        v = forward_flatness_test(d, at=at, params=values, progress=budget)
    y = degrees = None
    if v and d.F is not None:
        found = find_flat_output(d, candidates=candidates, params=values, progress=budget)
        if not found and g:
            deltas = [sp.Matrix.hstack(*s.D) for s in g.steps if s.D]
            found = find_flat_output(d, deltas=deltas, params=values, progress=budget)
        y, degrees = (found.output, found.degrees) if found else (None, None)
    elif v and candidates:
        y = tuple(candidates[0])
    return FlatnessRow(label, d.n, d.m, bool(g), bool(v), bool(v.static),
                       tuple(s.dim for s in v.steps), y, degrees, (g, v))


@dataclass(frozen=True)
class FlatnessTable:
    """The rows of :func:`flatness_table`, shown as an HTML table in a notebook.

    Parameters
    ----------
    rows : tuple of FlatnessRow

    Attributes
    ----------
    rows : tuple of FlatnessRow

    Examples
    --------
    >>> from fldisc.examples import FlatnessRow, FlatnessTable
    >>> t = FlatnessTable((FlatnessRow("s", 1, 1, True, True, True, (1,), None, None),))
    >>> t["s"].dims, "<table" in t._repr_html_()
    ((1,), True)
    """

    rows: tuple

    def __getitem__(self, scheme: str) -> FlatnessRow:
        for r in self.rows:
            if r.scheme == scheme:
                return r
        raise KeyError(scheme)

    def _cells(self, r):
        yes = {True: "yes", False: "no"}
        out = "—" if r.flat_output is None else ", ".join(map(str, r.flat_output))
        deg = "" if r.degrees is None else " (" + ", ".join(map(str, r.degrees)) + ")"
        return [r.scheme, f"{r.n}, {r.m}", yes[r.grizzle], yes[r.forward_flat], yes[r.static],
                ", ".join(map(str, r.dims)), out + deg]

    HEAD = ("scheme", "n, m", "Grizzle", "forward-flat", "static", "dim Δ_k",
            "flat output (shifts)")

    def _repr_html_(self) -> str:
        head = "".join(f"<th>{c}</th>" for c in self.HEAD)
        # the short columns (n, m and the verdicts) never wrap; the scheme, the dims and the
        # flat output may, so that the table fits the book's column
        cells = ['<td style="white-space: nowrap">{}</td>' if 1 <= k <= 4 else "<td>{}</td>"
                 for k in range(len(self.HEAD))]
        body = "".join("<tr>" + "".join(c.format(v) for c, v in zip(cells, self._cells(r)))
                       + "</tr>" for r in self.rows)
        return f"<table><thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>"

    def __str__(self) -> str:
        lines = [self.HEAD] + [tuple(self._cells(r)) for r in self.rows]
        widths = [max(len(str(line[i])) for line in lines) for i in range(len(self.HEAD))]
        return "\n".join("  ".join(str(c).ljust(w) for c, w in zip(line, widths)) for line in lines)
