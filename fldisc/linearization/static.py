"""The continuous-time static feedback linearizability test (Jakubczyk–Respondek;
Hunt–Su–Meyer) on G_i = span{ad_f^j g_k : j ≤ i}, and the Brunovsky form (A, B)."""

from __future__ import annotations

from collections.abc import Sequence

import sympy as sp

from .._params import param_point
from .._sym import GENERIC_POINTS, as_count, as_point, generic_rank, rank_at
from ..errors import InvalidInputError
from ..geometry import Distribution, ad
from ..systems import ControlAffineSystem
from ..verdict import Verdict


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
    pp = param_point(system.params, params, owner)
    return sp.Matrix(system.f).xreplace(pp), sp.Matrix(system.g).xreplace(pp), pp


def static_fl_test(system: ControlAffineSystem, at=None, params=None) -> Verdict:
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

    Returns
    -------
    Verdict
        ``steps`` holds, for each i, the fields spanning G_i, its rank and the involutivity
        verdict; a failure's witness is the first bracket that leaves its G_i (a dict with i, a,
        b, bracket), or a rank drop.

    Raises
    ------
    InvalidInputError
        When ``system`` is not a ControlAffineSystem, or ``at`` holds a non-number.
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

    Examples
    --------
    Example 1 of the paper is not static feedback linearizable (G_0 = span{g_1, g_2} is not
    involutive); its extension by one integrator on u2 is:

    >>> import fldisc as fd
    >>> ex = fd.examples.paper_example()
    >>> v = fd.static_fl_test(ex.system)
    >>> bool(v), v.witness["i"]
    (False, 0)
    >>> bool(fd.static_fl_test(ex.extended))
    True
    """
    system = require_system(system, "static_fl_test")
    x, n = system.x, system.n
    f, g, pp = _substituted(system, params, "static_fl_test")
    point = None if at is None else as_point(x, at, "at", "static_fl_test")
    near = None if point is None else {**point, **pp}
    generic = [p for p in system.params if p not in pp]
    where = "generically" if point is None else f"near {tuple(point.values())}"
    last = [sp.ImmutableMatrix(g[:, k]) for k in range(system.m)]  # ad_f^i g_k
    fields = list(last)
    steps = []
    full = None  # the first i with rank G_i = n: every G_j, j ≥ i, is then TX
    for i in range(n):
        if full is not None:  # G_j ⊇ G_full = TX: rank n and involutive, no bracket needed
            steps.append({"i": i, "fields": steps[full]["fields"], "rank": n,
                          **({"involutive": Verdict(True, f"G_{i} ⊇ G_{full} = TX (rank n)")} if i <= n - 2 else {})})
            continue
        if i > 0:
            last = [sp.ImmutableMatrix(ad(f, gk, x)) for gk in last]
            fields += last
        G = Distribution(fields, x, generic, near=near)
        rank = G.rank()
        step = {"i": i, "fields": tuple(fields), "rank": rank}
        steps.append(step)
        if point is not None:
            at_point = G.matrix.xreplace(point)
            r_op = generic_rank(at_point, generic, what=f"G_{i} at the operating point") if generic \
                else rank_at(at_point, {}, f"G_{i} at the operating point")
            if r_op != rank:
                return Verdict(False, f"G_{i} has generic rank {rank} but rank {r_op} at "
                                      f"{tuple(point.values())}: its rank is not constant there",
                               witness=("rank drop", i, point), steps=tuple(steps))
        if rank == n:
            full = i
            if i <= n - 2:
                step["involutive"] = Verdict(True, f"G_{i} = TX (rank n)")
            continue
        if i <= n - 2:
            inv = G.is_involutive()
            step["involutive"] = inv
            if not inv:
                w = inv.witness
                return Verdict(False, f"G_{i} is not involutive: the bracket of two of its fields "
                                      f"leaves it (generic rank, {GENERIC_POINTS} random rational points)",
                               witness={"i": i, "a": w.a, "b": w.b, "bracket": w.bracket},
                               steps=tuple(steps))
    if steps[-1]["rank"] < n:
        return Verdict(False, f"G_{n - 1} has rank {steps[-1]['rank']} < n = {n}: not controllable "
                              f"in the sense of the test", witness=("rank", n - 1), steps=tuple(steps))
    return Verdict(True, f"G_0..G_{n - 2} involutive, G_{n - 1} of rank {n} ({where}; generic ranks "
                         f"at {GENERIC_POINTS} random rational points)", steps=tuple(steps))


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
