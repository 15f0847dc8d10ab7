"""Immutability for fldisc's objects, and the derived work they keep.

Attributes are set in ``__init__`` and never again. Derived work is kept by the object that owns
it: as :func:`functools.cached_property` values (those write to the instance dictionary directly
and still work), or, for work that takes arguments, in the object's :class:`Memo`, keyed by every
argument (:func:`memoized`, from any module). :func:`clear_caches` empties every memo and every
module-level cache of fldisc.
"""

from __future__ import annotations

import sys
import threading
import weakref

#: Every memo that holds a value (weakly: a memo goes with its owner).
_FILLED: weakref.WeakSet = weakref.WeakSet()
_FILLED_LOCK = threading.Lock()


class Memo:
    """Values computed once per key, for the one object that owns this memo; thread-safe.

    Two threads asking for the same missing key compute it once (the second waits for the
    first); different keys are computed concurrently.

    Examples
    --------
    >>> from fldisc._frozen import Memo
    >>> memo, calls = Memo(), []
    >>> memo.get("k", lambda: calls.append(1) or 42), memo.get("k", lambda: 0), len(calls)
    (42, 42, 1)
    >>> len(memo), memo.clear(), len(memo)
    (1, None, 0)

    With ``maxsize``, the oldest keys are forgotten beyond that many:

    >>> small = Memo(maxsize=2)
    >>> [small.get(k, lambda: k * k) for k in (1, 2, 3)], len(small)
    ([1, 4, 9], 2)
    """

    __slots__ = ("_values", "_key_locks", "_lock", "_maxsize", "__weakref__")

    def __init__(self, maxsize: int | None = None):
        self._maxsize = maxsize
        self._values: dict = {}
        self._key_locks: dict = {}
        self._lock = threading.Lock()

    def get(self, key, compute):
        """The value under ``key``, from ``compute()`` the first time it is asked for.

        Parameters
        ----------
        key : hashable
            Every input the value depends on.
        compute : callable
            Called without arguments; what it raises propagates and nothing is stored.

        Returns
        -------
        object
            The stored value.
        """
        try:
            return self._values[key]
        except KeyError:
            pass
        with self._lock:
            key_lock = self._key_locks.setdefault(key, threading.RLock())
        with key_lock:
            if key not in self._values:
                value = self._values[key] = compute()
                with _FILLED_LOCK:
                    _FILLED.add(self)
                self._evict()
                return value
            return self._values[key]

    def _evict(self) -> None:
        """Forget the oldest keys beyond ``maxsize``."""
        if self._maxsize is None:
            return
        with self._lock:
            while len(self._values) > self._maxsize:
                oldest = next(iter(self._values))
                del self._values[oldest]
                self._key_locks.pop(oldest, None)

    def clear(self) -> None:
        """Forget every value."""
        with self._lock:
            self._values.clear()
            self._key_locks.clear()

    def __len__(self) -> int:
        return len(self._values)


class Frozen:
    """A mixin: after ``_freeze()`` (called at the end of ``__init__``), setting or deleting an
    attribute raises AttributeError."""

    def __setattr__(self, name, value):
        if self.__dict__.get("_is_frozen", False):
            raise AttributeError(f"{type(self).__name__} objects are immutable: cannot set {name!r}")
        object.__setattr__(self, name, value)

    def __delattr__(self, name):
        if self.__dict__.get("_is_frozen", False):
            raise AttributeError(f"{type(self).__name__} objects are immutable: cannot delete {name!r}")
        object.__delattr__(self, name)

    def _freeze(self) -> None:
        object.__setattr__(self, "_memo", Memo())
        object.__setattr__(self, "_is_frozen", True)

    def _memoized(self, key, compute):
        """``compute()``, remembered on this object under ``key`` (see :class:`Memo`)."""
        return memoized(self, key, compute)


def memoized(owner, key, compute):
    """``compute()``, remembered in the :class:`Memo` of ``owner`` (a :class:`Frozen` object, or
    any object with a ``_memo``) under ``key``: how a module keeps derived work on an object of
    another module.

    Parameters
    ----------
    owner : Frozen
        The object whose inputs the value derives from.
    key : hashable
        Every other input the value depends on.
    compute : callable
        Called without arguments, once per key.

    Returns
    -------
    object

    Examples
    --------
    >>> import sympy as sp, fldisc as fd
    >>> from fldisc._frozen import memoized
    >>> x, u = sp.symbols("x u", real=True)
    >>> s = fd.ControlAffineSystem([x], [0], [[1]], [u])
    >>> memoized(s, ("answer",), lambda: 42), memoized(s, ("answer",), lambda: 0)
    (42, 42)
    """
    return owner.__dict__["_memo"].get(key, compute)


def _module_caches():
    """The functools caches (``lru_cache``, ``cache``) defined at the top of fldisc's modules."""
    for name, module in list(sys.modules.items()):
        if module is None or not (name == "fldisc" or name.startswith("fldisc.")):
            continue
        for value in list(vars(module).values()):
            if (callable(getattr(value, "cache_clear", None)) and callable(getattr(value, "cache_info", None))
                    and str(getattr(value, "__module__", "")).startswith("fldisc")):
                yield value


def clear_caches() -> None:
    """Forget every value fldisc keeps for reuse: the memos of its objects (linearizations per
    outputs and operating point, schemes of an Example, compiled kernels, ...) and its
    module-level caches (the gallery's Examples, the compiler found on the PATH, ...).

    Later calls compute again and return new objects; objects already returned stay valid (their
    cached properties, computed from their own immutable fields, are kept). Libraries of
    generated C stay in the disk cache (``fldisc.numeric.toolchain.cache_dir()``), which is
    keyed by their content.

    Examples
    --------
    >>> import fldisc as fd
    >>> ex = fd.examples.unicycle()
    >>> scheme = ex.scheme()
    >>> fd.clear_caches()
    >>> fd.examples.unicycle() is ex, ex.scheme() is scheme
    (False, False)
    """
    for cached in _module_caches():
        cached.cache_clear()
    with _FILLED_LOCK:
        memos = list(_FILLED)
        _FILLED.clear()
    for memo in memos:
        memo.clear()
