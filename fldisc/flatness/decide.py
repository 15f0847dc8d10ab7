"""The forward-flatness test: both paths, from their dimensions to the verdict.

The pointwise path runs here as independent runs from random points (the standing assumptions
checked at the first one, the runs compared, the dimensions confirmed at the operating point);
the dual path hands over its dimensions and codistributions. Either way the per-step dimensions
become the same records and verdicts (forward-flat, static, the failing step), so that the two
say the same thing in the same words.
"""

from __future__ import annotations

import random

import numpy as np

from ..budget import Budget
from ..errors import (ConvergenceError, InvalidInputError, SingularPointError,
                      StandingAssumptionError, UndecidedError)
from ..grizzle.problem import prepare
from ..verdict import Step, Verdict, Witness
from .dual import dual_sequence
from .linalg import CLEAR, GAP, ZERO
from .pointwise import FIBRE_TOL, STARTS, CompiledMap, DistributionSequence, MapAtPoints
from .records import FlatnessVerdict

#: What a verdict decided in floating point is worth.
FLOAT_GUARANTEE = (f"decided at random points in double precision: ranks from singular values "
                   f"relative to max(σ_1, 1) (at least {CLEAR:g} counts, at most {ZERO:g} is "
                   f"zero, in between the rank is cut at the widest gap, which must be at least "
                   f"{GAP:g}, else another point is drawn), fibre points by Gauss–Newton to a "
                   f"relative residual of {FIBRE_TOL:g}; no probabilistic bound (rounding, not "
                   f"only an unlucky point, could change a rank)")
#: What a verdict of the symbolic dual path is worth.
SYMBOLIC_GUARANTEE = ("decided symbolically: ranks over the field of rational functions of the "
                      "states, inputs and generic symbols (no random-point decision)")


def records(dims: list[dict]) -> tuple[Step, ...]:
    """The Step records (``test="flatness"``) of the per-step dimensions (k = 1, 2, …): the
    dicts hold dim_delta = dim Δ_k, dim_e = dim E_k, dim_g = dim G_(k−1) and projectable."""
    return tuple(Step("flatness", k, d["dim_delta"], dim_projectable=d["dim_e"], dim_with_inputs=d["dim_g"],
                      projectable=d["projectable"]) for k, d in enumerate(dims, start=1))


def verdict(pb, steps: tuple, how: str, guarantee: str, method: str,
            witness_point=None, codistributions=None) -> FlatnessVerdict:
    """The FlatnessVerdict of a finished sequence (``witness_point``: the operating point and
    step where a dimension dropped, if one did; ``codistributions``: P_1, P_2, … when the
    path computed them)."""
    more = {"guarantee": guarantee, "method": method, "system": pb.dsys, "problem": pb,
            "known_codistributions": codistributions}
    n = pb.n
    dims = [s.dim for s in steps]
    last = steps[-1]
    static = _static(pb, steps, how)
    if witness_point is not None:
        k, point, d = witness_point
        return FlatnessVerdict(
            False, f"{pb.name}: dim Δ_{k} = {d} at the operating point, below its generic value "
                   f"{steps[k - 1].dim}: the distributions do not have constant dimension "
                   f"there ({how})", witness=Witness("flatness", "rank drop", step=k, point=point, dim=d),
            steps=steps, static=static, **more)
    if last.dim == n:
        return FlatnessVerdict(
            True, f"{pb.name} is forward-flat: dim Δ_k = {dims} reaches n = {n} at step "
                  f"{last.i} ({how})", steps=steps, static=static, **more)
    return FlatnessVerdict(
        False, f"{pb.name} is not forward-flat: the sequence stops growing at step {last.i} "
               f"with dim Δ_{last.i} = {last.dim} < n = {n} (dim Δ_k = {dims}; {how})",
        witness=Witness("flatness", "stops growing", step=last.i, dim=last.dim), steps=steps,
        static=static, **more)


def _static(pb, steps: tuple, how: str) -> Verdict:
    """Static feedback linearizability: every G_(k−1) projectable and dim Δ_k reaching n."""
    bad = next((s for s in steps if not s.projectable), None)
    if bad is not None:
        return Verdict(False, f"{pb.name} is not static feedback linearizable: G_{bad.i - 1} is "
                              f"not projectable (dim E_{bad.i} = {bad.dim_projectable} < dim G_{bad.i - 1} = "
                              f"{bad.dim_with_inputs}; {how})",
                       witness=Witness("flatness", "not projectable", step=bad.i, dim=bad.dim_projectable),
                       steps=steps)
    last = steps[-1]
    if last.dim < pb.n:
        return Verdict(False, f"{pb.name} is not static feedback linearizable: the sequence "
                              f"stops at dim Δ_{last.i} = {last.dim} < n = {pb.n} ({how})",
                       witness=Witness("flatness", "stops growing", step=last.i, dim=last.dim), steps=steps)
    return Verdict(True, f"{pb.name} is static feedback linearizable: every G_k is projectable "
                         f"and the sequence reaches n = {pb.n} ({how})", steps=steps)


def _value(rng: random.Random, s, center=None) -> float:
    if center is not None:
        return float(center) + rng.uniform(-0.1, 0.1)
    if s.is_positive or s.is_nonnegative:
        return rng.uniform(0.3, 1.5)
    return rng.uniform(-1.0, 1.0)


def _generic(pb, rng: random.Random) -> list:
    h = pb.dsys.h
    return [rng.uniform(0.15, 0.5) if s == h else rng.uniform(0.5, 1.5) for s in pb.generic]


def _top_point(pb, maps: MapAtPoints, rng: random.Random) -> tuple[np.ndarray, np.ndarray]:
    """A random point p* (near the operating point, if any) and θ* = F(p*): the standing
    assumptions are checked at the first point where F is defined, and p* is the first one
    where F_* is also well conditioned."""
    op = pb.op or {}
    checked = False
    for _ in range(STARTS):
        p = np.array([_value(rng, s, op.get(s)) for s in pb.coords])
        try:
            J, theta = maps.push(p), maps.image(p)
        except (ConvergenceError, SingularPointError, np.linalg.LinAlgError):
            continue
        if not (np.all(np.isfinite(J)) and np.all(np.isfinite(theta))):
            continue
        if not checked:
            _check_assumptions(pb, J, p)
            checked = True
        if maps.regular(p):
            return p, theta
    raise UndecidedError(f"forward_flatness_test({pb.name}): none of {STARTS} random points is in "
                         f"the domain of the map with a well-conditioned F_*; give an operating "
                         f"point `at` inside it")


def _check_assumptions(pb, J: np.ndarray, p: np.ndarray) -> None:
    n = pb.n
    where = "(" + ", ".join(f"{s} = {v:.4g}" for s, v in zip(pb.coords, p)) + ")"
    ru = np.linalg.matrix_rank(J[:, n:])
    if ru < pb.m:
        raise StandingAssumptionError(f"forward_flatness_test({pb.name}): rank ∂F/∂u = {ru} < "
                                      f"m = {pb.m} at the random point {where}: the inputs are "
                                      f"not independent")
    rf = np.linalg.matrix_rank(J)
    if rf < n:
        raise StandingAssumptionError(f"forward_flatness_test({pb.name}): rank ∂F/∂(x, u) = "
                                      f"{rf} < n = {n} at the random point {where}: F is not a "
                                      f"submersion")


#: Independent runs of the pointwise path (a third breaks a disagreement).
RUNS = 2


def _run(compiled: CompiledMap, budget, seed: int):
    """One run of the distribution sequence from its own random point: (records, sequence)."""
    pb = compiled.pb
    rng = random.Random(seed)
    maps = MapAtPoints(compiled, _generic(pb, rng), rng)
    p, theta = _top_point(pb, maps, rng)
    seq = DistributionSequence(maps, budget)
    dims, prev = [], 0
    for k in range(pb.n + 1):
        budget.step(f"run {seed + 1}, step {k + 1}: Δ_{k + 1} from G_{k}")
        d = seq.decide(k, theta, p)
        dims.append(d)
        if d["dim_delta"] in (pb.n, prev):
            break
        prev = d["dim_delta"]
    return records(dims), seq


def pointwise_test(pb, budget, seed: int = 0) -> FlatnessVerdict:
    """The distribution sequence at random points (see :mod:`~fldisc.flatness.pointwise`):
    RUNS independent runs that must agree (a further run decides by majority, else
    UndecidedError)."""
    compiled = CompiledMap(pb)
    runs = [_run(compiled, budget, seed + r) for r in range(RUNS)]
    agreeing = RUNS
    if any(r[0] != runs[0][0] for r in runs):
        runs.append(_run(compiled, budget, seed + RUNS))
        votes = [sum(r[0] == q[0] for q in runs) for r in runs]
        if max(votes) * 2 <= len(runs):
            raise UndecidedError(f"forward_flatness_test({pb.name}): independent runs at random "
                                 f"points disagree on the dimensions "
                                 f"({[[s.dim_delta for s in r[0]] for r in runs]}); "
                                 f"use method='dual'")
        agreeing = max(votes)
        runs = [runs[votes.index(max(votes))]]
    steps, seq = runs[0]
    vote = "" if agreeing == RUNS else f" of {RUNS + 1}, a majority after a disagreement"
    how = (f"the distribution sequence, {agreeing} independent runs{vote} agreeing, with "
           f"{seq.samples} fibre points per intersection; {FLOAT_GUARANTEE}")
    drop = _operating_drop(pb, seq, steps)
    return verdict(pb, steps, how, FLOAT_GUARANTEE, "pointwise", drop)


def _operating_drop(pb, seq: DistributionSequence, steps: tuple):
    """(k, point, dim) for the first Δ_k whose dimension at the operating state is below the
    generic one, or None (also None without an operating point)."""
    if pb.op is None:
        return None
    x = np.array([float(pb.op[s]) for s in pb.x])
    near = np.array([float(pb.op[s]) for s in pb.coords])
    for s in steps:
        d = seq.delta(s.i, x, near).dim
        if d < s.dim:
            return s.i, {sym: pb.op[sym] for sym in pb.x}, d
    return None


def dual_test(pb, budget) -> FlatnessVerdict:
    """The dual codistribution sequence, symbolically (see :mod:`~fldisc.flatness.dual`)."""
    dims, codistributions = dual_sequence(pb, budget)
    return verdict(pb, records(dims), "the dual codistribution sequence, symbolically",
                   SYMBOLIC_GUARANTEE, "dual", codistributions=codistributions)


#: The methods of :func:`forward_flatness_test`.
METHODS = ("pointwise", "dual")


def forward_flatness_test(dsys, at=None, method: str = "pointwise", progress=None, timeout=None,
                          u0=None, params=None) -> FlatnessVerdict:
    """Whether the discrete-time system ``dsys`` is forward-flat (linearizable by an endogenous
    dynamic feedback in discrete time), and whether it is static feedback linearizable.

    Parameters
    ----------
    dsys : DiscreteSystem
        An explicit system x⁺ = F(x, u) (a scheme, or :func:`fldisc.discrete_system`), or one
        explicit in a chart, ψ(x⁺) = Q(x, u) (the lifted schemes).
    at : sequence of n numbers, optional
        An operating state: the random points are drawn near it, and the dimension of every Δ_k
        is confirmed there (the "constant dimension" requirement near it).
    method : {"pointwise", "dual"}
        "pointwise" (default): the distribution sequence at random points, in double
        precision (the verdict carries no probabilistic bound);
        "dual": the dual codistribution sequence, symbolically (the reference; slower).
    progress : None, True, callable or Budget, optional
        Progress reports, one per step of the sequence (see :mod:`fldisc.budget`).
    timeout : float, optional
        Seconds the test may take (TimeLimitError beyond).
    u0 : sequence of m numbers, optional
        The operating input with ``at`` (default 0).
    params : mapping, optional
        Values {symbol or name: number} of the system's parameters; by default they stay
        generic, like the step h.

    Returns
    -------
    FlatnessVerdict
        ``bool(verdict)``: forward-flat. ``steps``: one :class:`~fldisc.verdict.Step` per
        k = 1, 2, … (``test="flatness"``, ``i`` = k, ``dim`` = dim Δ_k, ``dim_projectable`` =
        dim E_k, ``dim_with_inputs`` = dim G_(k−1), ``projectable``: whether G_(k−1) was
        projectable). ``static``: the static feedback linearizability verdict. ``witness`` on
        failure: a :class:`~fldisc.verdict.Witness` of kind "stops growing" (``step`` = k,
        ``dim`` = d: the sequence stopped growing below n) or "rank drop" (``point``: the
        operating state, where dim Δ_k is d, below its generic value).
        ``guarantee``: what the random-point decision is worth. ``flat_output``: a flat output,
        or None.

    Raises
    ------
    InvalidInputError
        ``dsys`` is not an explicit DiscreteSystem, or ``method``, ``progress`` or ``timeout``
        is not of the kinds above.
    StandingAssumptionError
        rank ∂F/∂u < m or rank ∂F/∂(x, u) < n at the random point.
    DimensionError, NonFiniteError, ParameterError
        A malformed ``at``, ``u0`` or ``params``.
    UndecidedError
        No usable random point (give ``at`` inside the domain of the map).
    TimeLimitError
        The time limit ran out.

    See Also
    --------
    fldisc.grizzle_test : Feedback linearizability of a discrete-time system (Grizzle).
    fldisc.static_fl_test : Static feedback linearizability of a continuous-time system.
    fldisc.Verdict : The answer, with its Step records and Witness.

    Examples
    --------
    The Euler scheme of the paper's Example 1 (on the extended system) is not static feedback
    linearizable, as Grizzle's test says:

    >>> import sympy as sp, fldisc as fd
    >>> ex = fd.examples.paper_example()
    >>> euler = fd.euler_discretization(ex.extended, sp.Symbol("h", positive=True))
    >>> v = fd.forward_flatness_test(euler)
    >>> bool(v.static), bool(fd.grizzle_test(euler))
    (False, False)

    A system that is forward-flat without being static feedback linearizable: y = (x1, x2) is a
    flat output of x1⁺ = x1 + u1, x2⁺ = x2 + x3·u1, x3⁺ = x3 + u2, since u1 = y1⁺ − y1,
    x3 = (y2⁺ − y2)/(y1⁺ − y1) and u2 = x3⁺ − x3; but ∩ im ∂F/∂u over a fibre is only
    span{∂/∂x3}, so G_0 is not projectable:

    >>> x1, x2, x3, u1, u2 = sp.symbols("x1 x2 x3 u1 u2", real=True)
    >>> d = fd.discrete_system([x1, x2, x3], [u1, u2], [x1 + u1, x2 + x3 * u1, x3 + u2])
    >>> v = fd.forward_flatness_test(d)
    >>> bool(v), bool(v.static), v.steps[0]
    (True, False, Step(test='flatness', i=1, dim=1, dim_projectable=1, dim_with_inputs=2, projectable=False))
    """
    if method not in METHODS:
        raise InvalidInputError(f"forward_flatness_test: method must be one of {METHODS}, "
                                f"got {method!r}")
    pb = prepare(dsys, at, u0, params, owner="forward_flatness_test")
    with Budget(f"forward_flatness_test({pb.name})", progress, timeout, total=pb.n + 1) as budget:
        if method == "dual":
            return dual_test(pb, budget)
        return pointwise_test(pb, budget)
