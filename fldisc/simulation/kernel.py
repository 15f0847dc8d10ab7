"""The generated-C closed loops of one scheme and one linearization (see ``runtime.c``).

A :class:`Kernel` holds the C functions Φ, DΦ, the factors of the singular set, the law
μ = α + βKΦ (the gain K is an argument, so one build serves every gain), the scheme's step (its
explicit right-hand side, or its image Φ(ξ_{k+1}) = Q(ξ_k, μ_k) in the chart), and the
feedback α(y) + β(y)v; the step h and the parameters are arguments too. It is built once per
(scheme, linearization) and remembered on the scheme.
"""

from __future__ import annotations

import ctypes
from importlib.resources import files

import numpy as np
import sympy as sp

from .._sym import domain_points
from ..errors import CompilationError
from ..numeric.ccode import c_function, generating, sparse_solve, static_pivot_order
from ..numeric.toolchain import CompilerUnavailable, build, compiler, compiler_problem

_LONG = np.dtype(f"i{ctypes.sizeof(ctypes.c_long)}")
_P, _L, _D, _I = ctypes.c_void_p, ctypes.c_long, ctypes.c_double, ctypes.c_int

#: What a status code of the C loops means (kernel.py and runtime.c share them).
STATUS = {1: "Newton's method for Φ⁻¹ did not converge", 2: "DΦ is singular along Newton's method",
          3: "Φ is not real and finite along Newton's method", 4: "diverged",
          5: "a factor of the singular set vanished or changed sign", 6: "the control is not finite",
          7: "Newton's root lies in another component of the regular set"}


def _ptr(a: np.ndarray) -> int:
    return a.ctypes.data


def chart_step(dsys):
    """("explicit", F) or ("chart", Q with Φ(ξ_{k+1}) = Q) for schemes explicit in a chart, else None.

    Parameters
    ----------
    dsys : DiscreteSystem

    Returns
    -------
    tuple or None
        ``("explicit", F)`` when the scheme has an explicit map, ``("chart", Q)`` when it has an
        ``image_form`` (the lifted forward scheme), None otherwise (implicit schemes).

    Examples
    --------
    >>> import fldisc as fd
    >>> from fldisc.simulation.kernel import chart_step
    >>> ex = fd.examples.paper_example()
    >>> [chart_step(ex.scheme(k)) and chart_step(ex.scheme(k))[0]
    ...  for k in ("euler", "lifted forward", "lifted midpoint")]
    ['explicit', 'chart', None]
    """
    if dsys.F is not None:
        return "explicit", sp.Matrix(dsys.F)
    image = getattr(dsys, "image_form", None)
    if image is not None:
        return "chart", sp.Matrix(image)
    return None


def chart_kind(dsys) -> str | None:
    """"explicit", "chart" or None: the kind of :func:`chart_step` (remembered on the scheme).

    Parameters
    ----------
    dsys : DiscreteSystem

    Returns
    -------
    str or None

    Examples
    --------
    >>> import fldisc as fd
    >>> from fldisc.simulation.kernel import chart_kind
    >>> ex = fd.examples.paper_example()
    >>> [chart_kind(ex.scheme(k)) for k in ("euler", "lifted forward", "lifted midpoint")]
    ['explicit', 'chart', None]
    """
    def kind():
        if dsys.F is not None:
            return "explicit"
        return "chart" if getattr(dsys, "image_form", None) is not None else None
    return dsys._memoized(("chart kind",), kind)


def _pivot_order(lin) -> list[int]:
    """The row order partial pivoting picks for DΦ at a generic point of its domain."""
    J, s = lin.jacobian, lin.system
    point = domain_points(J, s.x + s.params, 1, seed=3, what="DΦ")[0]
    return static_pivot_order([[float(e) for e in J.xreplace(point).row(i)] for i in range(J.rows)])


def _source(dsys, lin, step, explicit: bool, nf: int) -> str:
    """The C source of the kernel of (dsys, lin): its generated functions and the runtime. The
    C loops' factors are those of the singular set, then the expressions of the system's
    declared domain (each positive inside it): a state leaving the domain stops the C loop,
    and the Python check names it."""
    s = lin.system
    n, m = s.n, s.m
    target = step[1] if step is not None else sp.zeros(n, 1)
    gains = sp.Matrix(m, n, [sp.Dummy(f"k{i}") for i in range(m * n)])
    law = lin.alpha + lin.beta * gains * lin.phi
    x, u, p = s.x, dsys.u, s.params
    parts = [
        f"#define N {n}\n#define M {m}\n#define NF {nf}\n#define EXPLICIT {int(explicit)}\n"
        f"#define SPARSE_SOLVE sparse_dphi",
        sparse_solve("sparse_dphi", [("x", x), ("p", p)], lin.jacobian, _pivot_order(lin)),
        c_function("phi", [("x", x), ("p", p)], list(lin.phi)),
        c_function("dphi", [("x", x), ("p", p)], list(lin.jacobian)),
        c_function("factors", [("x", x), ("p", p)], factor_exprs(lin) or [0]),
        c_function("law", [("x", x), ("k", list(gains)), ("p", p)], list(law)),
        c_function("target", [("x", x), ("u", u), ("h", [dsys.h]), ("p", p)], list(target)),
        c_function("feedback", [("x", x), ("v", lin.v), ("p", p)], list(lin.feedback)),
        files("fldisc.simulation").joinpath("common.c").read_text(),
        files("fldisc.simulation").joinpath("runtime.c").read_text(),
    ]
    return "\n\n".join(parts)


def factor_exprs(lin) -> list:
    """The factors the C loops keep the sign of: the singular set of ``lin``, then the
    expressions of its system's declared domain.

    Parameters
    ----------
    lin : Linearization

    Returns
    -------
    list of sympy expressions

    Examples
    --------
    >>> import fldisc as fd
    >>> from fldisc.simulation.kernel import factor_exprs
    >>> factor_exprs(fd.examples.paper_example().linearization)
    [-w*x4 + x3 + 1]
    """
    return list(lin.singular_set) + [c.expr for c in lin.system.domain]


def kernel_signs(signs, nd: int) -> np.ndarray:
    """The signs the C loops keep: those of the singular-set factors (the last axis of
    ``signs``), then +1 for each of the ``nd`` domain conditions; one 1 when there are none.

    Parameters
    ----------
    signs : array-like, (nf,) or (R, nf)
    nd : int

    Returns
    -------
    numpy.ndarray, contiguous float

    Examples
    --------
    >>> from fldisc.simulation.kernel import kernel_signs
    >>> kernel_signs([-1.0], 2).tolist(), kernel_signs([[]], 0).tolist()
    ([-1.0, 1.0, 1.0], [[1.0]])
    """
    signs = np.asarray(signs, dtype=float)
    if not nd and signs.shape[-1]:
        return np.ascontiguousarray(signs)
    lead = signs.shape[:-1]
    if nd:
        signs = np.concatenate([signs, np.ones((*lead, nd))], axis=-1)
    return np.ascontiguousarray(signs if signs.shape[-1] else np.ones((*lead, 1)))


def remembered_build(owner, key, make):
    """``make()``, built once and remembered on ``owner`` under ``key`` and the compiler; a
    CompilationError is remembered too (a failed build is not retried with the same
    compiler) and raised again.

    Parameters
    ----------
    owner : object
        A frozen fldisc object (a scheme, a linearization) that remembers derived work.
    key : tuple
        What the kernel depends on besides its owner.
    make : callable
        Builds the kernel; may raise CompilationError.

    Returns
    -------
    object
        What ``make`` returned.

    Raises
    ------
    CompilationError
        When there is no compiler (checked first: nothing is generated then) or ``make``
        failed, now or on an earlier call.

    Examples
    --------
    >>> import fldisc as fd
    >>> from fldisc.errors import CompilationError
    >>> from fldisc.simulation.kernel import remembered_build
    >>> lin = fd.examples.paper_example().linearization
    >>> def fails():
    ...     raise CompilationError("no luck")
    >>> for attempt in range(2):   # the failure (or the missing compiler) is remembered
    ...     try:
    ...         remembered_build(lin, ("doctest",), fails)
    ...     except CompilationError as exc:
    ...         print(str(exc) in ("no luck", "no C compiler found (set CC, or install gcc)"))
    True
    True
    """
    cc = compiler()
    if cc is None:
        raise CompilerUnavailable(compiler_problem())

    def attempt():
        try:
            return make()
        except CompilationError as exc:
            return exc
    built = owner._memoized((*key, cc), attempt)
    if isinstance(built, CompilationError):
        raise type(built)(str(built))
    return built


class Kernel:
    """The compiled loops of ``dsys`` with the linearization ``lin`` (whose Φ, factors and law
    they use).

    Generates the C source of the module docstring, builds it (or loads the cached library, see
    :func:`fldisc.numeric.toolchain.build`) and declares the argument types of its entry points.
    :func:`~fldisc.simulate` builds one per (scheme, linearization) and remembers it on the
    scheme. The methods work on float arrays in place and return C status codes (see
    ``STATUS``); they do not validate their arguments.

    Parameters
    ----------
    dsys : DiscreteSystem
        The scheme; its step in C is its explicit map, or its image Φ(ξ_{k+1}) = Q(ξ_k, μ_k) for
        a scheme explicit in the chart Φ (otherwise only the linear loop is meaningful).
    lin : Linearization
        Gives Φ, DΦ, the factors of the singular set and the law α + βKΦ.

    Attributes
    ----------
    n, m : int
        Numbers of states and inputs.
    nf : int
        Number of factors of the singular set.
    nd : int
        Number of conditions of the system's declared domain (checked in C after the factors).
    explicit : bool
        Whether the step is an explicit map (else Φ⁻¹ is solved by Newton's method in C).
    lib : ctypes.CDLL
        The built library.

    Raises
    ------
    CompilerUnavailable
        When there is no C compiler.
    CompilationError
        When the C cannot be generated (a function C99 lacks; no point of the domain of DΦ to
        choose the pivot order), compiled or loaded; the message says why.

    Examples
    --------
    >>> import fldisc as fd
    >>> from fldisc.simulation.kernel import Kernel
    >>> ex = fd.examples.paper_example()
    >>> kernel = Kernel(ex.scheme("lifted forward"), ex.linearization)
    >>> kernel.n, kernel.m, kernel.nf, kernel.explicit
    (5, 2, 1, False)
    """

    def __init__(self, dsys, lin):
        s = lin.system
        n, m = s.n, s.m
        self.n, self.m, self.nf = n, m, len(lin.singular_set)
        self.nd = len(lin.system.domain)
        step = chart_step(dsys)
        self.explicit = step is not None and step[0] == "explicit"
        with generating(dsys.name):
            source = _source(dsys, lin, step, self.explicit, self.nf + self.nd)
        self.lib = lib = build(source, "loop")
        lib.closed_loop.restype = _L
        lib.closed_loop.argtypes = [_P, _L, _L, _L, _D, _P, _P, _P, _P, _D, _D, _P, _P, _P]
        lib.linear_loop.restype = _L
        lib.linear_loop.argtypes = [_P, _P, _L, _L, _L, _P, _P, _P, _P, _P, _I, _P, _P, _P, _P, _D, _D, _P, _P, _P]
        lib.closed_loop_batch.restype = None
        lib.closed_loop_batch.argtypes = [_L, _P, _L, _L, _D, _P, _P, _P, _P, _P, _D, _P, _P, _P, _P]
        lib.linear_loop_batch.restype = None
        lib.linear_loop_batch.argtypes = [_L, _P, _P, _L, _L, _P, _P, _P, _P, _P, _I, _P, _P, _P, _P, _P, _D, _P,
                                          _P, _P, _P]
        lib.inverse_path.restype = _L
        lib.inverse_path.argtypes = [_P, _P, _L, _P, _P, _P]

    @staticmethod
    def _f(a, shape=None) -> np.ndarray:
        out = np.ascontiguousarray(a, dtype=float)
        return out if shape is None else out.reshape(shape)

    def _signs(self, signs) -> np.ndarray:
        return kernel_signs(signs, self.nd)

    def closed_loop(self, xc, k0, K, every, h, kv, C, pv, signs, bound, stol, X, U):
        """Run the closed loop of one trajectory from step k0 (state ``xc``, updated in place);
        ``C`` the offsets c_k of a tracking law (or None). Returns (step reached, status).

        Parameters
        ----------
        xc : numpy.ndarray, (n,)
            ξ_{k0}, float64 and contiguous; on return the last state reached (or the bad one).
        k0, K : int
            First step and number of steps of the whole run.
        every : int
            The storage stride.
        h : float
            The step.
        kv : array-like, (m·n,)
            The gain K, row-major.
        C : array-like or None
            The offsets c_k, (K, m), of a tracking law.
        pv : sequence of float
            Parameter values.
        signs : array-like, (nf,)
            The signs of the singular-set factors at ξ_0 (the component to stay in).
        bound : float
            Divergence bound on max|ξ_k|.
        stol : float
            Tolerance of a vanishing factor (relative to 1 + max|ξ_k|).
        X, U : numpy.ndarray
            (L, n) and (L − 1, m): the kept states and controls, written in place from k0 on.

        Returns
        -------
        k : int
            The step reached (K when status is 0).
        status : int
            0, or a key of ``STATUS`` saying why the loop stopped at step k.

        Examples
        --------
        >>> import numpy as np, fldisc as fd
        >>> from fldisc.simulation.loops import kernel_for
        >>> ex = fd.examples.paper_example()
        >>> scheme = ex.scheme("lifted forward")
        >>> kernel = kernel_for(scheme, ex.linearization)   # a Kernel, remembered on the scheme
        >>> X, U = np.full((101, 5), np.nan), np.full((100, 2), np.nan)
        >>> X[0] = ex.x0
        >>> kernel.closed_loop(ex.x0.copy(), 0, 100, 1, 0.01, ex.controller.K.ravel(), None, (),
        ...                    [1.0], 1e6, 1e-10, X, U)
        (100, 0)
        >>> honest = fd.simulate(scheme, ex.x0, ex.controller, T=1.0, method="step")
        >>> bool(np.allclose(X, honest.x, rtol=0, atol=1e-12))
        True
        """
        st = np.zeros(1, dtype=np.intc)
        kv, pv, sg = self._f(kv), self._f(pv if len(pv) else [0.0]), self._signs(signs)
        Cp = None if C is None else self._f(C)
        k = self.lib.closed_loop(_ptr(xc), k0, K, every, h, _ptr(kv), None if Cp is None else _ptr(Cp), _ptr(pv),
                                 _ptr(sg), bound, stol, _ptr(X), _ptr(U), _ptr(st))
        return int(k), int(st[0])

    def linear_loop(self, xc, zc, k0, K, every, lin_parts, kv, C, pv, signs, bound, stol, X, U):
        """The loop linear in z for one trajectory (see ``runtime.c``); ``lin_parts`` is
        (A_h + B_hK, A_h, B_h, P, PB, with_base).

        z_{k+1} = (A_h + B_hK)z_k (+ B_h c_k), and ξ_{k+1} = Φ⁻¹(z_{k+1}) by Newton's method from
        ξ_k; the control is the scheme's feedback at the base point (P = (I − θhA)⁻¹,
        PB = θhPB give Φ(y_k) = P z_k + PB v_k when ``with_base``).

        Parameters
        ----------
        xc, zc : numpy.ndarray, (n,)
            ξ_{k0} and z_{k0} = Φ(ξ_{k0}), updated in place.
        k0, K, every : int
            First step, number of steps, storage stride.
        lin_parts : tuple
            (A_h + B_hK, A_h, B_h, P, PB, with_base).
        kv : array-like, (m, n)
            The gain K.
        C, pv, signs, bound, stol, X, U
            As for :meth:`closed_loop`.

        Returns
        -------
        k : int
            The step reached.
        status : int
            0, or a key of ``STATUS``.

        Examples
        --------
        >>> import numpy as np, fldisc as fd
        >>> from fldisc.simulation.loops import kernel_for
        >>> ex = fd.examples.paper_example()
        >>> scheme = ex.scheme("lifted forward")
        >>> kernel = kernel_for(scheme, ex.linearization)   # a Kernel, remembered on the scheme
        >>> K = ex.controller.K
        >>> Ah, Bh = scheme.linear_matrices()
        >>> parts = (Ah + Bh @ K, Ah, Bh, np.eye(5), np.zeros((5, 2)), False)   # θ = 0: y_k = ξ_k
        >>> X, U = np.full((101, 5), np.nan), np.full((100, 2), np.nan)
        >>> X[0] = ex.x0
        >>> kernel.linear_loop(ex.x0.copy(), ex.linearization.phi_numeric(ex.x0), 0, 100, 1, parts, K,
        ...                    None, (), [1.0], 1e6, 1e-10, X, U)
        (100, 0)
        >>> honest = fd.simulate(scheme, ex.x0, ex.controller, T=1.0, method="step")
        >>> bool(np.allclose(X, honest.x, rtol=0, atol=1e-12))
        True
        """
        st = np.zeros(1, dtype=np.intc)
        Mcl, Ah, Bh, P, PB, base = (self._f(a) if i < 5 else a for i, a in enumerate(lin_parts))
        kv, pv, sg = self._f(kv), self._f(pv if len(pv) else [0.0]), self._signs(signs)
        Cp = None if C is None else self._f(C)
        k = self.lib.linear_loop(_ptr(xc), _ptr(zc), k0, K, every, _ptr(Mcl), _ptr(kv), None if Cp is None else _ptr(Cp),
                                 _ptr(Ah), _ptr(Bh), int(base), _ptr(P), _ptr(PB), _ptr(pv), _ptr(sg), bound, stol,
                                 _ptr(X), _ptr(U), _ptr(st))
        return int(k), int(st[0])

    def batch(self, kind, XC, K, every, h, kv, C, pv, signs, bounds, stol, X, U, ZC=None, lin_parts=None):
        """Every row of a batch in C; returns (status per row, step reached per row). XC (R, n)
        holds the initial states and, on return, each row's last state (or its bad state).

        Parameters
        ----------
        kind : {"compiled", "linear"}
            Which loop (see :meth:`closed_loop`, :meth:`linear_loop`).
        XC : numpy.ndarray, (R, n)
            Initial states, updated in place.
        K, every, h, kv, C, pv, stol
            As for :meth:`closed_loop`.
        signs : numpy.ndarray, (R, nf)
            The signs of the factors at each row's ξ_0.
        bounds : array-like, (R,)
            Each row's divergence bound.
        X, U : numpy.ndarray
            (R, L, n) and (R, L − 1, m), written in place.
        ZC : numpy.ndarray, (R, n), optional
            z_0 of each row (``kind="linear"``).
        lin_parts : tuple, optional
            As for :meth:`linear_loop` (``kind="linear"``).

        Returns
        -------
        status : numpy.ndarray of int, (R,)
        kend : numpy.ndarray of int, (R,)

        Examples
        --------
        >>> import numpy as np, fldisc as fd
        >>> from fldisc.simulation.loops import kernel_for
        >>> ex = fd.examples.paper_example()
        >>> scheme = ex.scheme("lifted forward")
        >>> kernel = kernel_for(scheme, ex.linearization)   # a Kernel, remembered on the scheme
        >>> XC = np.array([ex.x0, 0.5 * ex.x0])
        >>> X, U = np.full((2, 101, 5), np.nan), np.full((2, 100, 2), np.nan)
        >>> X[:, 0] = XC
        >>> status, kend = kernel.batch("compiled", XC, 100, 1, 0.01, ex.controller.K.ravel(), None,
        ...                             (), np.ones((2, 1)), np.full(2, 1e6), 1e-10, X, U)
        >>> status.tolist(), kend.tolist()
        ([0, 0], [100, 100])
        """
        R = len(XC)
        status = np.zeros(R, dtype=np.intc)
        kend = np.zeros(R, dtype=_LONG)
        kv, pv = self._f(kv), self._f(pv if len(pv) else [0.0])
        sg = self._signs(signs)
        bounds = self._f(bounds)
        Cp = None if C is None else self._f(C)
        cp = None if Cp is None else _ptr(Cp)
        if kind == "compiled":
            self.lib.closed_loop_batch(R, _ptr(XC), K, every, h, _ptr(kv), cp, _ptr(pv), _ptr(sg), _ptr(bounds),
                                       stol, _ptr(X), _ptr(U), _ptr(status), _ptr(kend))
        else:
            Mcl, Ah, Bh, P, PB, base = (self._f(a) if i < 5 else a for i, a in enumerate(lin_parts))
            self.lib.linear_loop_batch(R, _ptr(XC), _ptr(ZC), K, every, _ptr(Mcl), _ptr(kv), cp, _ptr(Ah), _ptr(Bh),
                                       int(base), _ptr(P), _ptr(PB), _ptr(pv), _ptr(sg), _ptr(bounds), stol,
                                       _ptr(X), _ptr(U), _ptr(status), _ptr(kend))
        return status, kend

    def inverse_path(self, x0, Z, pv):
        """Φ⁻¹ along the rows of Z, each continued from the previous (the first from x0);
        returns (rows solved, status).

        Parameters
        ----------
        x0 : array-like, (n,)
            The start of Newton's method for the first row.
        Z : array-like, (L, n)
            Points in z.
        pv : sequence of float
            Parameter values.

        Returns
        -------
        Y : numpy.ndarray
            (k, n): the preimages of the first k rows.
        status : int
            0, or a key of ``STATUS`` for row k.

        Examples
        --------
        >>> import numpy as np, fldisc as fd
        >>> from fldisc.simulation.loops import kernel_for
        >>> ex = fd.examples.paper_example()
        >>> scheme = ex.scheme("lifted forward")
        >>> kernel = kernel_for(scheme, ex.linearization)   # a Kernel, remembered on the scheme
        >>> z0 = ex.linearization.phi_numeric(ex.x0)
        >>> Y, status = kernel.inverse_path(ex.x0, [0.9 * z0, 0.8 * z0], ())
        >>> status, bool(np.allclose(ex.linearization.phi_numeric(Y[1]), 0.8 * z0))
        (0, True)
        """
        Z = self._f(Z)
        Y = np.empty_like(Z)
        st = np.zeros(1, dtype=np.intc)
        pv = self._f(pv if len(pv) else [0.0])
        k = self.lib.inverse_path(_ptr(self._f(x0)), _ptr(Z), len(Z), _ptr(pv), _ptr(Y), _ptr(st))
        return Y[:k], int(st[0])
