"""The checks of a loop's input: the grid t_k = kh (T a multiple of h), the initial states
(finite, regular, off the singular set), and which states a run keeps."""

from __future__ import annotations

import math

import numpy as np

from .._singular import SINGULAR_TOL
from ..errors import (DimensionError, DomainError, HorizonError, InvalidInputError, NonFiniteError, SingularPointError,
                      StepSizeError)
from ..flows import check_domain
from ..schemes import step_value


def grid(h, T, owner="simulate") -> tuple[float, int, np.ndarray]:
    """(h, K, t) for a horizon T that is a multiple of h (HorizonError otherwise)."""
    hv = step_value(h, owner)
    if isinstance(T, bool) or not isinstance(T, (int, float, np.floating, np.integer)):
        raise HorizonError(f"{owner}: the horizon T must be a positive number, got {T!r}")
    T = float(T)
    if not math.isfinite(T) or T <= 0:
        raise HorizonError(f"{owner}: the horizon T = {T} is not a positive finite number")
    K = int(round(T / hv))
    if K < 1 or abs(K * hv - T) > 1e-9 * max(T, hv):
        lo, hi = math.floor(T / hv), math.ceil(T / hv)
        raise HorizonError(f"{owner}: T = {T:g} is not a multiple of h = {hv:g} (T/h = {T / hv:.12g}); "
                           f"use T = {lo * hv:g} or {hi * hv:g}, or h = T/{max(lo, 1)}")
    return hv, K, np.arange(K + 1) * hv


def run_options(owner: str, method, methods, on_failure, bound_factor) -> None:
    """Check the options every simulation loop takes: ``method`` among ``methods``,
    ``on_failure`` "raise" or "return", ``bound_factor`` a finite number > 1 (InvalidInputError)."""
    if method not in methods:
        raise InvalidInputError(f"{owner}: method must be one of {methods}, got {method!r}")
    if on_failure not in ("raise", "return"):
        raise InvalidInputError(f"{owner}: on_failure must be 'raise' or 'return', got {on_failure!r}")
    if isinstance(bound_factor, bool) or not (isinstance(bound_factor, (int, float)) and bound_factor > 1
                                              and math.isfinite(bound_factor)):
        raise InvalidInputError(f"{owner}: bound_factor must be a finite number > 1, got {bound_factor!r}")


def step_and_horizon(dsys, h, T, owner="simulate") -> tuple[float, int, np.ndarray]:
    """(h, K, t) of a run of ``dsys``: h defaults to the scheme's numeric step (StepSizeError when
    it has none), T must be given (HorizonError) and be a multiple of h (see :func:`grid`)."""
    if h is None:
        if dsys.h_value is None:
            raise StepSizeError(f"{owner}: {dsys.name} has a symbolic step; pass h")
        h = dsys.h_value
    if T is None:
        raise HorizonError(f"{owner}: give the horizon T")
    return grid(h, T, owner)


def initial(x0, n, owner="simulate") -> np.ndarray:
    """x0 as a float array (n,) or (N, n), finite."""
    try:
        arr = np.array(x0, dtype=float)
    except (TypeError, ValueError):
        raise InvalidInputError(f"{owner}: the initial condition must be numbers, got {x0!r}")
    if arr.ndim not in (1, 2) or arr.shape[-1] != n or arr.size == 0:
        raise DimensionError(f"{owner}: the initial condition has shape {arr.shape}; expected ({n},) "
                             f"or (N, {n})")
    bad = np.argwhere(~np.isfinite(arr))
    if bad.size:
        idx = tuple(int(i) for i in bad[0])
        where = f"x0[{idx[0]}]" if arr.ndim == 1 else f"x0[{idx[0]}, {idx[1]}]"
        raise NonFiniteError(f"{owner}: {where} = {arr[idx]} is not finite")
    return arr


def check_initial(system, lin, X0: np.ndarray, pv, owner) -> np.ndarray:
    """Every row of X0 in the declared domain of ``system`` (DomainError naming the condition)
    and regular for ``lin`` (vectorized; the first bad row gets the precise error of
    ``check_regular``). Returns the signs of the singular-set factors, (N, f)."""
    check_domain(system, X0, pv, owner)
    if lin is None:
        return np.ones((len(X0), 0))
    num = lin.numeric(dict(zip(lin.system.params, pv)))
    with np.errstate(all="ignore"):
        Z = num.phi_batch(X0)
        S = num.factors(X0)
    scale = 1.0 + np.max(np.abs(X0), axis=1)
    bad = ~np.all(np.isfinite(Z), axis=1) | np.any(~(np.abs(S) > SINGULAR_TOL * scale[:, None]), axis=1)
    rows = np.flatnonzero(bad) if bad.any() else [0]
    for r in rows[:1]:
        try:
            num.check_regular(X0[r])
        except (SingularPointError, DomainError) as exc:
            where = "" if len(X0) == 1 else f" (batch row {r})"
            raise type(exc)(f"{owner}: the initial condition{where}: {exc}") from None
    return np.sign(S)


def stride_of(keep, K: int) -> int:
    """The storage stride: "all" → 1, "final" → K, a positive int s → s."""
    if isinstance(keep, str):
        if keep == "all":
            return 1
        if keep == "final":
            return K
    elif isinstance(keep, (int, np.integer)) and not isinstance(keep, bool) and keep >= 1:
        return int(min(keep, K))
    raise InvalidInputError(f"simulate: keep must be 'all', 'final' or a positive stride, got {keep!r}")


def kept_steps(K: int, s: int) -> np.ndarray:
    """The step indices stored with stride s: 0, s, 2s, …, and K."""
    idx = np.arange(0, K + 1, s)
    return idx if idx[-1] == K else np.append(idx, K)
