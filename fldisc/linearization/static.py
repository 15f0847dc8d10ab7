"""The continuous-time static feedback linearizability test (Jakubczyk–Respondek;
Hunt–Su–Meyer) on G_i = span{ad_f^j g_k : j ≤ i}, and the Brunovsky form (A, B).

Two paths decide it: ``method="pointwise"`` (the default; :mod:`.static_points`: every rank and
bracket at random points, from Taylor series of the flow) and ``method="symbolic"`` (the
reference: the fields as sympy expressions, generic ranks at random rational points).
"""

from __future__ import annotations

from collections.abc import Sequence

import sympy as sp

from .._params import param_point
from .._sym import GENERIC_POINTS, as_count, as_point, generic_rank, rank_at
from ..budget import Budget
from ..errors import InvalidInputError
from ..geometry import Distribution, ad
from ..pointwise.series import Unsupported
from ..systems import ControlAffineSystem
from ..verdict import Step, Verdict, Witness
from .static_points import (POINTS, Ledger, Points, SymbolicFields, bracket_failure, certify, combine,
                            degree_bounds, label, rank_at_operating_point, static_step)


def require_system(system, owner: str) -> ControlAffineSystem:
    """``system`` if it is a ControlAffineSystem, else InvalidInputError naming ``owner``.

    Parameters
    ----------
    system : object
        What a caller was given as the system.
    owner : str
        The caller's name, for the message.

    Returns
    -------
    ControlAffineSystem
        ``system`` itself.

    Raises
    ------
    InvalidInputError
        When ``system`` is not a ControlAffineSystem.

    Examples
    --------
    >>> from fldisc.linearization import require_system
    >>> require_system("pendulum", "static_fl_test")
    Traceback (most recent call last):
    ...
    fldisc.errors.InvalidInputError: static_fl_test: expected a ControlAffineSystem as the system, got str 'pendulum'
    """
    if not isinstance(system, ControlAffineSystem):
        raise InvalidInputError(f"{owner}: expected a ControlAffineSystem as the system, got "
                                f"{type(system).__name__} {system!r:.80}")
    return system


def _substituted(system, params, owner):
    """(f, g, rational parameter point) with the given parameter values substituted."""
    given = param_point(system.params, params, owner)
    return sp.Matrix(system.f).xreplace(given), sp.Matrix(system.g).xreplace(given), given


#: The methods of :func:`static_fl_test`.
METHODS = ("pointwise", "symbolic")


def _hint(system) -> str:
    if system.m == 1:
        return ("a single-input system is dynamically feedback linearizable only if it is statically "
                "so (Charlet, Lévine & Marino 1989): no dynamic compensator can help")
    return "a dynamic compensator (integrators on some inputs) may still linearize it"


def static_fl_test(system: ControlAffineSystem, at=None, params=None, method: str = "pointwise",
                   progress=None, timeout=None) -> Verdict:
    """Whether ``system`` is locally static feedback linearizable (generically, or near ``at``).

    Conditions (Jakubczyk & Respondek 1980; Hunt, Su & Meyer 1983): each G_i has constant rank,
    G_{n−1} has rank n, and G_i is involutive for i ≤ n − 2. Once some G_i has rank n, every
    G_j with j ≥ i is the whole tangent space (involutive, of constant rank n): no further
    brackets are computed, and the steps j > i repeat the fields of G_i.

    Parameters
    ----------
    system : ControlAffineSystem
    at : sequence of n numbers, optional
        An operating point: generic ranks are then decided at random points near it (inside the
        domain of the fields), and the rank of every G_i must equal its generic rank at ``at``
        itself, which makes the ranks constant near ``at``.
    params : mapping, optional
        Values of the system's parameters; without them the parameters stay generic.
    method : {"pointwise", "symbolic"}, optional
        "pointwise" (default): every rank and bracket decided at random points from Taylor
        series of the flow of f (:mod:`fldisc.linearization.static_points`), exactly modulo a
        prime for rational data (the reason states the probability bound), in 60-digit floating
        point otherwise (no bound). A system with a function the series cannot carry is decided
        symbolically, and the reason says so. "symbolic": the reference, with the fields
        ad_f^j g_k built as sympy expressions and generic ranks at random rational points.
    progress : None, True, callable or Budget, optional
        Reports after each G_i (see :class:`fldisc.budget.Budget`); a callable may raise to stop.
    timeout : float, optional
        Seconds allowed; TimeLimitError names the G_i reached.

    Returns
    -------
    Verdict
        ``steps`` holds, for each i, a :class:`~fldisc.verdict.Step` (``test="static"``): its
        rank ``dim``, the involutivity verdict ``involutive`` (i ≤ n − 2), the ``labels`` and
        ``fields`` spanning G_i (sympy; built when read on the pointwise path). A failure's
        witness is a :class:`~fldisc.verdict.Witness`: the first bracket that leaves its G_i
        (kind "bracket": ``step``, ``pair``, ``a``, ``b``, ``bracket``), a rank drop at ``at``
        (kind "rank drop") or a G_(n−1) of rank below n (kind "rank").

    Raises
    ------
    InvalidInputError
        When ``system`` is not a ControlAffineSystem, ``at`` holds a non-number, ``method`` is
        unknown, or ``progress``/``timeout`` are not valid.
    DimensionError
        When ``at`` does not have n coordinates.
    NonFiniteError
        When ``at`` is not finite.
    ParameterError
        When ``params`` is missing a value, names an unknown parameter or holds a bad value.
    DomainError
        When the fields are not real and finite at ``at``.
    UndecidedError
        When no sampled point lies in the domain of the fields (give ``at``).
    TimeLimitError
        When ``timeout`` runs out.

    See Also
    --------
    fldisc.grizzle_test : Feedback linearizability of a discrete-time system (Grizzle).
    fldisc.forward_flatness_test : Forward flatness of a discrete-time system.
    fldisc.linearize_by_outputs : The linearization Φ, α, β from linearizing outputs.
    fldisc.Verdict : The answer, with its Step records and Witness.

    Examples
    --------
    Example 1 of the paper is not static feedback linearizable (G_0 = span{g_1, g_2} is not
    involutive); its extension by one integrator on u2 is:

    >>> import fldisc as fd
    >>> ex = fd.examples.paper_example()
    >>> v = fd.static_fl_test(ex.system)
    >>> bool(v), v.witness.step, v.witness.pair
    (False, 0, ('g_1', 'g_2'))
    >>> bool(fd.static_fl_test(ex.extended))
    True
    >>> bool(fd.static_fl_test(ex.extended, method="symbolic"))
    True
    """
    system = require_system(system, "static_fl_test")
    if method not in METHODS:
        raise InvalidInputError(f"static_fl_test: method must be one of {METHODS}, got {method!r}")
    f, g, given_params = _substituted(system, params, "static_fl_test")
    point = None if at is None else as_point(system.x, at, "at", "static_fl_test")
    with Budget(f"static_fl_test({system.name})", progress, timeout, total=system.n) as budget:
        if method == "pointwise":
            try:
                return _pointwise(system, f, g, given_params, point, budget)
            except Unsupported as exc:
                note = f"decided symbolically: the pointwise path cannot carry {exc}"
        else:
            note = ""
        v = _symbolic(system, f, g, given_params, point, budget)
    return v if not note else Verdict(v.holds, f"{v.reason}; {note}", v.witness, v.steps)


def _full_step(i: int, n: int, m: int, full: int, fields) -> Step:
    """Step i ≥ full, where G_full = TX: rank n, involutive, the same fields."""
    involutive = Verdict(True, f"G_{i} ⊇ G_{full} = TX (rank n)") if i <= n - 2 else None
    return static_step(i, n, m, fields, full, involutive)


def _symbolic(system, f, g, given_params, point, budget) -> Verdict:
    x, n, m = system.x, system.n, system.m
    near = None if point is None else {**point, **given_params}
    generic = [p for p in system.params if p not in given_params]
    where = "generically" if point is None else f"near {tuple(point.values())}"
    last = [sp.ImmutableMatrix(g[:, k]) for k in range(m)]  # ad_f^i g_k
    fields = list(last)
    steps = []
    full = None  # the first i with rank G_i = n: every G_j, j ≥ i, is then TX
    for i in range(n):
        budget.step(f"G_{i}")
        if full is not None:
            steps.append(_full_step(i, n, m, full, steps[full].fields))
            continue
        if i > 0:
            last = [sp.ImmutableMatrix(ad(f, gk, x)) for gk in last]
            fields += last
        G = Distribution(fields, x, generic, near=near, method="symbolic")  # the reference path
        rank = G.rank()
        if point is not None:
            at_point = G.matrix.xreplace(point)
            r_op = generic_rank(at_point, generic, what=f"G_{i} at the operating point") if generic \
                else rank_at(at_point, {}, f"G_{i} at the operating point")
            if r_op != rank:
                steps.append(static_step(i, rank, m, tuple(fields), i))
                return _rank_drop(i, rank, r_op, point, steps)
        if rank == n:
            full = i
            steps.append(static_step(i, rank, m, tuple(fields), i,
                                     Verdict(True, f"G_{i} = TX (rank n)") if i <= n - 2 else None))
            continue
        inv = G.is_involutive() if i <= n - 2 else None
        steps.append(static_step(i, rank, m, tuple(fields), i, inv))
        if inv is not None and not inv:
            w = inv.witness
            chosen = G.basis_indices()
            pair = (label(chosen[w.i], m), label(chosen[w.j], m))
            return Verdict(False, f"G_{i} is not involutive: [{pair[0]}, {pair[1]}] leaves it "
                                  f"(generic rank, {GENERIC_POINTS} random rational points); "
                                  f"{_hint(system)}",
                           witness=_symbolic_bracket(i, pair, w, chosen), steps=tuple(steps))
    if steps[-1].dim < n:
        return _no_full_rank(system, steps)
    return Verdict(True, f"G_0..G_{n - 2} involutive, G_{n - 1} of rank {n} ({where}; generic ranks "
                         f"at {GENERIC_POINTS} random rational points)", steps=tuple(steps))


def _symbolic_bracket(i: int, pair, w, chosen) -> Witness:
    objects = {"a": w.a, "b": w.b, "bracket": w.bracket}
    return Witness("static", "bracket", step=i, pair=pair, columns=(chosen[w.i], chosen[w.j]),
                   symbolic_names=tuple(objects), build=objects.__getitem__)


def _rank_drop(i, rank, r_op, point, steps) -> Verdict:
    return Verdict(False, f"G_{i} has generic rank {rank} but rank {r_op} at "
                          f"{tuple(point.values())}: its rank is not constant there",
                   witness=Witness("static", "rank drop", step=i, point=point, dim=r_op),
                   steps=tuple(steps))


def _no_full_rank(system, steps) -> Verdict:
    n = system.n
    rank = steps[-1].dim
    return Verdict(False, f"G_{n - 1} has rank {rank} < n = {n}: not controllable "
                          f"in the sense of the test", witness=Witness("static", "rank", step=n - 1, dim=rank),
                   steps=tuple(steps))


def _pointwise(system, f, g, given_params, point, budget) -> Verdict:
    x, n, m = system.x, system.n, system.m
    generic = [p for p in system.params if p not in given_params]
    where = "generically" if point is None else f"near {tuple(point.values())}"
    budget.step("the program of f and g at random points", done=0)
    pts = Points(f, g, x, generic, point)
    symbolic = SymbolicFields(f, g, x)
    exact = pts.B.kind == "mod"
    ledger = Ledger(degree_bounds(f, g, list(x) + generic) if exact else None, m, n)
    steps = []
    full = None
    for i in range(n):
        budget.step(f"G_{i}")
        if full is not None:
            steps.append(_full_step(i, n, m, full, symbolic))
            continue
        involution = i <= n - 2
        res, where_k, agree = combine(pts.steps(i, involution))
        ledger.rank(i, POINTS)
        if point is not None:
            r_op = rank_at_operating_point(pts, point, i)
            if r_op != res.rank:
                steps.append(static_step(i, res.rank, m, symbolic, i))
                return _rank_drop(i, res.rank, r_op, point, steps)
        if res.rank == n:
            full = i
            steps.append(static_step(i, n, m, symbolic, i,
                                     Verdict(True, f"G_{i} = TX (rank n)") if involution else None))
            continue
        if not involution:
            steps.append(static_step(i, res.rank, m, symbolic, i))
            continue
        if res.failing is not None:
            steps.append(static_step(i, res.rank, m, symbolic, i, Verdict(False, f"a bracket leaves G_{i}")))
            return _bracket_failure(system, pts, symbolic, ledger, res, where_k, steps)
        r = res.rank
        ledger.brackets(i, r, r * (r - 1) // 2, agree)
        steps.append(static_step(i, r, m, symbolic, i, Verdict(
            True, f"all {r * (r - 1) // 2} brackets of a basis of {r} fields lie in G_{i} at the points")))
    if steps[-1].dim < n:
        return _no_full_rank_points(system, steps, pts, ledger)
    return Verdict(True, f"G_0..G_{n - 2} involutive, G_{n - 1} of rank {n} ({where}; {_how(pts, ledger)})",
                   steps=tuple(steps))


def _how(pts, ledger) -> str:
    if pts.B.kind == "mod":
        return (f"decided at {POINTS} random points in exact arithmetic modulo p = 2^26 − 5; "
                f"{ledger.text()}")
    return (f"decided at {POINTS} random points in 60-digit floating point; no probability bound is "
            f"claimed: in floating point a rank is a comparison of residuals with a tolerance (10⁻³⁰)")


def _no_full_rank_points(system, steps, pts, ledger) -> Verdict:
    v = _no_full_rank(system, steps)
    return Verdict(False, f"{v.reason} ({_how(pts, ledger)})", v.witness, v.steps)


def _bracket_failure(system, pts, symbolic, ledger, res, k, steps) -> Verdict:
    i, m = res.i, system.m
    a, b = res.failing[:2]
    cert = certify(pts, i, (a, b))
    witness = bracket_failure(i, (a, b), m, symbolic, pts.point_of(k), cert)
    pair = witness.pair
    if cert is not None:
        how = (f"exact certificate: at the rational point {tuple(cert.values())} the bracket lies "
               f"outside G_{i} (exact rational arithmetic), so G_{i} is not involutive near it or "
               f"not of constant rank there")
    else:
        how = _how(pts, ledger)
    return Verdict(False, f"G_{i} is not involutive: [{pair[0]}, {pair[1]}] leaves it ({how}); "
                          f"{_hint(system)}", witness=witness, steps=tuple(steps))


def brunovsky(degrees: Sequence[int]) -> tuple[sp.ImmutableMatrix, sp.ImmutableMatrix]:
    """(A, B) of the Brunovsky form with chains of the given lengths, in the order of Φ.

    Chain j of length r_j contributes ż_i = z_{i+1} within the chain and ż_last = v_j.

    Parameters
    ----------
    degrees : sequence of int
        The chain lengths (relative degrees) r_1, …, r_m, each ≥ 1.

    Returns
    -------
    A, B : sympy ImmutableMatrix
        n×n and n×m, n = Σ r_j.

    Raises
    ------
    InvalidInputError
        When ``degrees`` is empty, not a sequence, or holds a non-positive or non-integer entry.

    Examples
    --------
    >>> import fldisc as fd
    >>> A, B = fd.brunovsky([2, 1])
    >>> A.tolist(), B.tolist()
    ([[0, 1, 0], [0, 0, 0], [0, 0, 0]], [[0, 0], [1, 0], [0, 1]])
    """
    if isinstance(degrees, (str, bytes)) or not isinstance(degrees, Sequence) or not degrees:
        raise InvalidInputError(f"brunovsky: degrees must be a non-empty sequence of positive integers, "
                                f"got {degrees!r}")
    degrees = [as_count(r, "each chain length", "brunovsky") for r in degrees]
    n, m = sum(degrees), len(degrees)
    A, B = sp.zeros(n, n), sp.zeros(n, m)
    row = 0
    for j, r in enumerate(degrees):
        for k in range(r - 1):
            A[row + k, row + k + 1] = 1
        B[row + r - 1, j] = 1
        row += r
    return sp.ImmutableMatrix(A), sp.ImmutableMatrix(B)
