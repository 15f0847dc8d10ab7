"""The answer type of every test in fldisc, and the records a verdict carries: :class:`Step`
(what one step of a test found) and :class:`Witness` (what makes a failing test fail)."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field, fields
from typing import Any


@dataclass(frozen=True)
class Verdict:
    """The outcome of a test: ``holds`` is the answer and ``bool(verdict)`` returns it.

    ``reason`` says in words what was decided and how (symbolically, or generically at sampled
    points); ``witness`` is what makes a failing test fail (a bracket, a pair, a point) or
    ``None``; ``steps`` records what was computed on the way, for a chapter to print.

    Parameters
    ----------
    holds : bool
        The answer.
    reason : str
        What was decided, and how.
    witness : Witness or object, optional
        What makes a failing test fail (default None): a :class:`Witness` for the static,
        Grizzle, forward-flatness and discretization-map tests.
    steps : tuple, optional
        What was computed on the way (default empty): :class:`Step` records for the static,
        Grizzle and forward-flatness tests.

    Attributes
    ----------
    holds, reason, witness, steps
        As given; the dataclass is frozen.

    See Also
    --------
    fldisc.static_fl_test : The continuous-time static feedback linearization test.
    fldisc.grizzle_test : Grizzle's discrete-time feedback-linearizability test.
    fldisc.forward_flatness_test : The forward-flatness test of a discrete-time system.
    fldisc.discretization_map_test : The axioms of a discretization map.
    fldisc.schemes.FLScheme.verify : Whether a lifted scheme is linear in the z coordinates.
    Step : What one step of a test found.
    Witness : What makes a failing test fail.

    Examples
    --------
    >>> import fldisc as fd
    >>> v = fd.discretization_map_test(fd.forward_euler_map(), 2)
    >>> bool(v), v.holds, v.witness
    (True, True, None)
    >>> fd.Verdict(False, "a reason", witness=fd.Witness("static", "rank", step=1, dim=1))
    Verdict(fails: a reason)
    """

    holds: bool
    reason: str
    witness: Any = None
    steps: tuple = field(default_factory=tuple)

    def __bool__(self) -> bool:
        return bool(self.holds)

    def __repr__(self) -> str:
        head = "holds" if self.holds else "fails"
        return f"Verdict({head}: {self.reason})"


def _shown(value) -> str:
    """A short text for a field of a record: a Verdict as holds/fails, the rest as repr."""
    if isinstance(value, Verdict):
        return "holds" if value else "fails"
    return repr(value)


def _lazy(record, name: str):
    """The symbolic object ``name`` of a Step or Witness, built on first access by its producer."""
    if name not in record.symbolic_names:
        raise AttributeError(f"{type(record).__name__} of {record.test!r} carries no {name!r} "
                             f"(it carries {', '.join(record.symbolic_names) or 'no symbolic objects'})")
    return record.build(name)


def _empty(value) -> bool:
    return value is None or (isinstance(value, (tuple, str)) and not value)


def _fields_text(record) -> str:
    shown = [f"{f.name}={_shown(getattr(record, f.name))}" for f in fields(record)
             if f.repr and not _empty(getattr(record, f.name))]
    return f"{type(record).__name__}({', '.join(shown)})"


def _yes_no(verdict) -> str:
    return "—" if verdict is None else ("yes" if verdict else "no")


def _step_text(st) -> str:
    """One line for a Step, in the notation of its test."""
    span = f" = span{{{', '.join(st.labels)}}}" if st.labels else ""
    if st.test == "static":
        return f"G_{st.i}{span}: rank {st.dim}, involutive: {_yes_no(st.involutive)}"
    if st.test == "grizzle":
        i = st.i
        return (f"Δ_{i}{span}: dim {st.dim}, dim(Δ_{i} + K) = {st.dim_sum}, dim(Δ_{i} ∩ K) = "
                f"{st.dim_intersection}, Δ_{i} + K involutive: {_yes_no(st.involutive)}, "
                f"dim D_{i + 1} = {st.dim_next}")
    if st.test == "flatness":
        k = st.i
        return (f"Δ_{k}: dim {st.dim}; E_{k} of dim {st.dim_projectable} in G_{k - 1} of dim "
                f"{st.dim_with_inputs} ({'' if st.projectable else 'not '}projectable)")
    return repr(st)


#: Where the distribution of a failing step lives, per test.
_WHERE = {"static": "G_{}", "grizzle": "Δ_{} + K", "flatness": "Δ_{}"}


def _witness_text(w) -> str:
    """One line for a Witness: what failed, where."""
    where = _WHERE.get(w.test, "step {}").format(w.step)
    if w.kind == "bracket":
        return f"[{w.pair[0]}, {w.pair[1]}] leaves {where}"
    if w.kind in ("rank", "stops growing", "rank drop"):
        at = " at the operating point" if w.kind == "rank drop" else ""
        return f"{w.kind}: {where} has dimension {w.dim}{at}"
    return repr(w)


@dataclass(frozen=True, repr=False)
class Step:
    """What one step of a test's recursion found: the record of ``Verdict.steps`` for the static
    feedback linearization test, Grizzle's test and the forward-flatness test.

    Every step has an index ``i`` and the dimension ``dim`` of the distribution it built; the
    other fields are those of the test that made it (None, ``()`` or ``""`` otherwise). The
    symbolic objects (sympy fields, a Distribution) are built on first access by the producer,
    so a verdict decided at points is fast and a chapter that prints them still gets them.

    Parameters
    ----------
    test : {"static", "grizzle", "flatness"}
        The test that made the step.
    i : int
        The index: G_i (static, from 0), Δ_i (Grizzle, from 0) or Δ_k (flatness, from 1).
    dim : int
        The generic rank of G_i, dim Δ_i or dim Δ_k.
    involutive : Verdict, optional
        Whether G_i (static, i ≤ n − 2) or Δ_i + K (Grizzle) is involutive; None when the step
        did not decide it.
    labels : tuple of str, optional
        Names of the spanning fields: g_k, ad_f^j g_k (static); ∂/∂u_j, D{i},{j} (Grizzle).
    dim_sum, dim_intersection : int, optional
        Grizzle: dim(Δ_i + K) and dim(Δ_i ∩ K), K = ker DF.
    dim_next : int, optional
        Grizzle: dim D_(i+1) (0 when the step failed before pushing forward).
    section : str, optional
        Grizzle: how D_(i+1) was carried to X.
    point : dict, optional
        Grizzle, pointwise path: the chain point {symbol: number} at which the step was decided.
    dim_projectable : int, optional
        Flatness: dim E_k, the largest F-projectable subdistribution of G_(k−1) on X × U.
    dim_with_inputs : int, optional
        Flatness: dim G_(k−1) = dim Δ_(k−1) + m.
    projectable : bool, optional
        Flatness: whether G_(k−1) is itself projectable (E_k = G_(k−1)).
    symbolic_names : tuple of str, optional
        The symbolic objects ``build`` makes: among "fields" (static: the fields spanning G_i),
        "Delta" (Grizzle: Δ_i as a Distribution on X × U), "D" and "D_next" (Grizzle: the fields
        of D_i and D_(i+1) on X).
    build : callable, optional
        ``build(name)`` returns the symbolic object ``name`` (not shown, not compared).

    Attributes
    ----------
    fields, Delta, D, D_next
        The symbolic objects, built by ``build`` when read; AttributeError when the test does
        not record them.

    See Also
    --------
    Witness : What makes a failing test fail.
    Verdict : The answer that carries the steps.

    Notes
    -----
    The repr lists the fields that are set; ``str`` is one line in the notation of the test.

    Examples
    --------
    >>> import fldisc as fd
    >>> st = fd.static_fl_test(fd.examples.paper_example().extended).steps[1]
    >>> st
    Step(test='static', i=1, dim=4, involutive=holds, labels=('g_1', 'g_2', 'ad_f g_1', 'ad_f g_2'))
    >>> st.i, st.dim, len(st.fields)
    (1, 4, 4)
    >>> print(st)
    G_1 = span{g_1, g_2, ad_f g_1, ad_f g_2}: rank 4, involutive: yes
    >>> st = fd.Step("flatness", 1, 2, dim_projectable=2, dim_with_inputs=2, projectable=True)
    >>> st
    Step(test='flatness', i=1, dim=2, dim_projectable=2, dim_with_inputs=2, projectable=True)
    >>> print(st)
    Δ_1: dim 2; E_1 of dim 2 in G_0 of dim 2 (projectable)
    """

    test: str
    i: int
    dim: int
    involutive: Verdict | None = None
    labels: tuple = ()
    dim_sum: int | None = None
    dim_intersection: int | None = None
    dim_next: int | None = None
    section: str = field(default="", repr=False)
    point: Any = field(default=None, repr=False, compare=False)
    dim_projectable: int | None = None
    dim_with_inputs: int | None = None
    projectable: bool | None = None
    symbolic_names: tuple = field(default=(), repr=False, compare=False)
    build: Callable[[str], Any] | None = field(default=None, repr=False, compare=False)

    @property
    def fields(self) -> tuple:
        """The fields spanning G_i, as sympy columns (the static test)."""
        return _lazy(self, "fields")

    @property
    def Delta(self):
        """Δ_i on X × U, a :class:`~fldisc.geometry.Distribution` (Grizzle's test)."""
        return _lazy(self, "Delta")

    @property
    def D(self) -> tuple:
        """The fields of D_i on X (Grizzle's test)."""
        return _lazy(self, "D")

    @property
    def D_next(self) -> tuple:
        """The fields of D_(i+1) on X, empty when the step failed before (Grizzle's test)."""
        return _lazy(self, "D_next")

    def __repr__(self) -> str:
        return _fields_text(self)

    def __str__(self) -> str:
        return _step_text(self)


@dataclass(frozen=True, repr=False)
class Witness:
    """What makes a failing test fail: the record of ``Verdict.witness`` for the static feedback
    linearization test, Grizzle's test, the forward-flatness test and the discretization-map test.

    Parameters
    ----------
    test : {"static", "grizzle", "flatness", "discretization map"}
        The test that failed.
    kind : str
        What failed: "bracket" (the bracket of two fields leaves the distribution), "rank drop"
        (a rank at the operating point differs from the generic one), "rank" (G_(n−1) has rank
        below n), "stops growing" (the sequence stops below n), "rank DF" (F is not a
        submersion), "not projectable" (a G_(k−1) is not F-projectable), "dimension", "axiom (i)"
        or "axiom (ii)" (the axioms of a discretization map).
    step : int, optional
        The index of the step that failed (G_i, Δ_i or Δ_k).
    pair : tuple of str, optional
        "bracket": the names of the two fields.
    point : dict, optional
        Where it was decided: a sampled point (its coordinates may lie in a prime field), a real
        point where the bracket leaves (Grizzle), or the operating point ("rank drop").
    dim : int, optional
        The rank or dimension found ("rank", "stops growing", "rank drop", "rank DF").
    value : object, optional
        Grizzle: the bracket at ``point``; the maps' axioms: the residual that is not zero.
    certificate : dict, optional
        Static, "bracket": an exact rational point where the bracket leaves G_i, or None.
    columns : tuple of int, optional
        Grizzle, "bracket": the two fields' positions in Δ_i + K.
    arithmetic : str, optional
        Grizzle, "bracket": how ``point`` and ``value`` were computed.
    symbolic_names : tuple of str, optional
        The symbolic objects ``build`` makes: "a", "b" (the two fields) and "bracket"
        ([a, b] = Db·a − Da·b), sympy.
    build : callable, optional
        ``build(name)`` returns the symbolic object ``name`` (not shown, not compared).

    Attributes
    ----------
    a, b, bracket
        The two fields and their bracket, built when read; AttributeError when the test does not
        record them.

    See Also
    --------
    Step : What a step of a test's recursion found.
    Verdict : The answer that carries the witness.

    Notes
    -----
    The repr lists the fields that are set; ``str`` says in one line what failed, where.

    Examples
    --------
    >>> import fldisc as fd
    >>> w = fd.static_fl_test(fd.examples.paper_example().system).witness
    >>> w.kind, w.step, w.pair, w.bracket.T
    ('bracket', 0, ('g_1', 'g_2'), Matrix([[0, 0, 0, 1]]))
    >>> print(w)
    [g_1, g_2] leaves G_0
    >>> w = fd.Witness("flatness", "stops growing", step=2, dim=3)
    >>> w
    Witness(test='flatness', kind='stops growing', step=2, dim=3)
    >>> print(w)
    stops growing: Δ_2 has dimension 3
    """

    test: str
    kind: str
    step: int | None = None
    pair: tuple = ()
    point: Any = field(default=None, compare=False)
    dim: int | None = None
    value: Any = field(default=None, repr=False)
    certificate: Any = field(default=None, compare=False)
    columns: tuple = field(default=(), repr=False)
    arithmetic: str = field(default="", repr=False)
    symbolic_names: tuple = field(default=(), repr=False, compare=False)
    build: Callable[[str], Any] | None = field(default=None, repr=False, compare=False)

    @property
    def a(self):
        """The first field of the failing bracket (sympy column)."""
        return _lazy(self, "a")

    @property
    def b(self):
        """The second field of the failing bracket (sympy column)."""
        return _lazy(self, "b")

    @property
    def bracket(self):
        """[a, b] = Db·a − Da·b (sympy column)."""
        return _lazy(self, "bracket")

    def __repr__(self) -> str:
        return _fields_text(self)

    def __str__(self) -> str:
        return _witness_text(self)
