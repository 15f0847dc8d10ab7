"""Gains of linear laws v = Kz, as read-only float arrays."""

from __future__ import annotations

import numpy as np

from ..errors import DimensionError, InvalidInputError, NonFiniteError
from ..linearization import FeedbackLaw


def gain_array(K, m: int | None = None, n: int | None = None, owner="LinearLaw") -> np.ndarray:
    """K as a read-only float array of shape (m, n), or a named error.

    Parameters
    ----------
    K : array-like, FeedbackLaw or LinearLaw
        The gain (a law gives its own).
    m, n : int, optional
        The required shape (any 2-D shape when omitted).
    owner : str, optional
        Named in messages (default "LinearLaw").

    Returns
    -------
    numpy.ndarray
        A read-only float copy.

    Raises
    ------
    InvalidInputError
        When K is not numeric.
    DimensionError
        When K is not 2-D or not m×n.
    NonFiniteError
        When an entry is NaN or infinite (the message gives its index).

    Examples
    --------
    >>> import fldisc as fd
    >>> K = fd.simulation.gain_array([[1, 2, 3]], 1, 3)
    >>> K.tolist(), K.flags.writeable
    ([[1.0, 2.0, 3.0]], False)
    >>> fd.simulation.gain_array([[1, float("nan")]])
    Traceback (most recent call last):
    ...
    fldisc.errors.NonFiniteError: LinearLaw: the gain K[0, 1] = nan is not finite
    """
    if isinstance(K, FeedbackLaw):
        K = K.gain
    elif isinstance(getattr(K, "K", None), np.ndarray):  # a LinearLaw or TrackingLaw: its gain
        K = K.K
    try:
        arr = np.array(np.asarray(K, dtype=object).tolist(), dtype=float)
    except (TypeError, ValueError):
        raise InvalidInputError(f"{owner}: the gain K must be a numeric m×n matrix, got {K!r}")
    if arr.ndim != 2 or (m is not None and arr.shape != (m, n)):
        want = "an m×n matrix" if m is None else f"{m}×{n}"
        raise DimensionError(f"{owner}: the gain K must be {want}, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        i, j = np.argwhere(~np.isfinite(arr))[0]
        raise NonFiniteError(f"{owner}: the gain K[{i}, {j}] = {arr[i, j]} is not finite")
    arr.flags.writeable = False
    return arr
