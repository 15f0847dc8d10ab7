"""The generated-C closed loops of one scheme and one linearization (see ``runtime.c``).

A :class:`Kernel` holds the C functions Φ, DΦ, the factors of the singular set, the law
μ = α + βKΦ (the gain K is an argument, so one build serves every gain), the scheme's step (its
explicit right-hand side, or its image Φ(ξ_{k+1}) = Q(ξ_k, μ_k) in the chart), and the
feedback α(y) + β(y)v; the step h and the parameters are arguments too. It is built once per
(scheme, linearization) and remembered on the scheme.

The functions both C loops share (Φ, DΦ and its sparse solver, the factors, the feedback) come
from one generator, :func:`shared_functions`; the generated source is cached on disk under a
hash of its sympy inputs (:func:`fldisc.numeric.ccode.cached_source`), so a warm cache skips
code generation. The entry points take one typed struct each (:mod:`fldisc.simulation.cabi`),
whose arrays are checked before C sees them.
"""

from __future__ import annotations

import ctypes
from importlib.resources import files

import numpy as np
import sympy as sp

from .._frozen import memoized
from .._sym import domain_points
from ..errors import CompilationError, InvalidInputError
from ..numeric.ccode import c_function, cached_source, generating, sparse_solve, static_pivot_order
from ..numeric.toolchain import CompilerUnavailable, build, compiler, compiler_problem
from .cabi import INT, LONG, LoopArgs, PathArgs, Status, fill, header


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
    return memoized(dsys, ("chart kind",), kind)


def _pivot_order(lin) -> list[int]:
    """The row order partial pivoting picks for DΦ at a generic point of its domain."""
    J, s = lin.jacobian, lin.system
    point = domain_points(J, s.x + s.params, 1, seed=3, what="DΦ")[0]
    return static_pivot_order([[float(e) for e in J.xreplace(point).row(i)] for i in range(J.rows)])


def shared_inputs(lin) -> tuple:
    """The sympy inputs of :func:`shared_functions` (what its cache key hashes).

    Parameters
    ----------
    lin : Linearization

    Returns
    -------
    tuple
        The states, parameters and new inputs v, Φ, α, β, and the factors the C loops watch.

    Examples
    --------
    >>> import fldisc as fd
    >>> from fldisc.simulation.kernel import shared_inputs
    >>> len(shared_inputs(fd.examples.paper_example().linearization))
    7
    """
    s = lin.system
    return (tuple(s.x), tuple(s.params), tuple(lin.v), lin.phi, lin.alpha, lin.beta, tuple(factor_exprs(lin)))


def shared_functions(lin) -> str:
    """The C functions both generated loops use: ``phi``, ``dphi``, ``sparse_dphi`` (DΦ solved
    with a static pivot order on its structural nonzeros), ``factors`` (see
    :func:`factor_exprs`) and ``feedback`` (α(x) + β(x)v), with the macros N, M, NF and
    SPARSE_SOLVE.

    Parameters
    ----------
    lin : Linearization

    Returns
    -------
    str
        C99 source.

    Raises
    ------
    CompilationError
        No point of the domain of DΦ to choose the pivot order.

    Examples
    --------
    >>> import fldisc as fd
    >>> from fldisc.simulation.kernel import shared_functions
    >>> src = shared_functions(fd.examples.paper_example().linearization)
    >>> [name in src for name in ("static void phi(", "static int sparse_dphi(", "#define NF 1")]
    [True, True, True]
    """
    s = lin.system
    x, p = s.x, s.params
    factors = factor_exprs(lin)
    return "\n\n".join([
        f"#define N {s.n}\n#define M {s.m}\n#define NF {len(factors)}\n#define SPARSE_SOLVE sparse_dphi",
        sparse_solve("sparse_dphi", [("x", x), ("p", p)], lin.jacobian, _pivot_order(lin)),
        c_function("phi", [("x", x), ("p", p)], list(lin.phi)),
        c_function("dphi", [("x", x), ("p", p)], list(lin.jacobian)),
        c_function("factors", [("x", x), ("p", p)], factors or [0]),
        c_function("feedback", [("x", x), ("v", lin.v), ("p", p)], list(lin.feedback)),
    ])


def _gain_symbols(m: int, n: int) -> sp.Matrix:
    """The entries of the gain K as symbols of the C law (fixed, so that cache keys repeat)."""
    return sp.Matrix(m, n, [sp.Dummy(f"k{i}", dummy_index=4_000_000_000 + i) for i in range(m * n)])


def _loop_functions(dsys, lin, step) -> str:
    """The law α + βKΦ and the scheme's step (its explicit map or its image in the chart)."""
    s = lin.system
    target = step[1] if step is not None else sp.zeros(s.n, 1)
    gains = _gain_symbols(s.m, s.n)
    law = lin.alpha + lin.beta * gains * lin.phi
    x, p = s.x, s.params
    return "\n\n".join([
        c_function("law", [("x", x), ("k", list(gains)), ("p", p)], list(law)),
        c_function("target", [("x", x), ("u", dsys.u), ("h", [dsys.h]), ("p", p)], list(target)),
    ])


def _source(dsys, lin, step, explicit: bool) -> str:
    """The C source of the kernel of (dsys, lin): the header, the generated functions (cached
    under a hash of their inputs) and the runtime. The C loops' factors are those of the
    singular set, then the expressions of the system's declared domain (each positive inside
    it): a state leaving the domain stops the C loop, and the Python check names it."""
    inputs = ("loop", *shared_inputs(lin), tuple(dsys.u), dsys.h, explicit, None if step is None else step[1])
    generated = cached_source("loop", inputs, lambda: "\n\n".join(
        [f"#define EXPLICIT {int(explicit)}", shared_functions(lin), _loop_functions(dsys, lin, step)]))
    runtime = [files("fldisc.simulation").joinpath(f).read_text() for f in ("common.c", "runtime.c")]
    return "\n\n".join([header(), generated, *runtime])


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
    built = memoized(owner, (*key, cc), attempt)
    if isinstance(built, CompilationError):
        raise type(built)(str(built))
    return built


class LoopLibrary:
    """A built library of generated C loops: its sizes, its typed entry points and the checked
    construction of their arguments (see :mod:`fldisc.simulation.cabi`).

    Attributes
    ----------
    lib : ctypes.CDLL
        The library (set by the subclass).
    n, m : int
        Numbers of states and inputs.
    nd : int
        Conditions of the declared domain, checked in C after the factors.
    nb : int
        Signs per row.
    n_params : int
        Entries of the parameter array, max(number of parameters, 1).
    ENTRIES : dict
        kind → (C function, the optional arrays that kind needs).
    owner : str
        The loop's name in messages.

    Examples
    --------
    >>> import fldisc as fd
    >>> from fldisc.simulation.loops import kernel_for
    >>> ex = fd.examples.paper_example()
    >>> kernel = kernel_for(ex.scheme("lifted forward"), ex.linearization)
    >>> isinstance(kernel, LoopLibrary), sorted(kernel.ENTRIES)
    (True, ['compiled', 'linear'])
    """

    ENTRIES: dict = {}
    owner = "the compiled loop"

    def _declare(self, lib) -> None:
        for name, _ in self.ENTRIES.values():
            getattr(lib, name).restype = ctypes.c_long
            getattr(lib, name).argtypes = [ctypes.POINTER(LoopArgs)]

    def arguments(self, kind: str, **values) -> LoopArgs:
        """The checked arguments of the loop ``kind`` for the rows of ``values["xc"]``.

        Parameters
        ----------
        kind : str
            A key of ``ENTRIES``.
        **values
            The fields of :class:`~fldisc.simulation.cabi.LoopArgs` (``rows``, ``status`` and
            ``kend`` are made here; ``k0`` defaults to 0, ``substeps`` to 1, ``with_base`` to
            False, optional arrays to None). ``signs`` are those of the singular-set factors,
            (R, nf): the domain conditions' signs are appended here.

        Returns
        -------
        LoopArgs
            Its ``.arrays`` hold the arrays (``status`` and ``kend`` are read after the run).

        Raises
        ------
        InvalidInputError, DimensionError
            An unknown kind, or an argument that does not fit (see
            :func:`~fldisc.simulation.cabi.fill`).

        Examples
        --------
        >>> import numpy as np, fldisc as fd
        >>> from fldisc.simulation.loops import kernel_for
        >>> ex = fd.examples.paper_example()
        >>> kernel = kernel_for(ex.scheme("lifted forward"), ex.linearization)
        >>> args = kernel.arguments("compiled", xc=np.array([ex.x0]), x_out=np.empty((1, 2, 5)),
        ...                         u_out=np.empty((1, 1, 2)), steps=10, every=10, h=0.01,
        ...                         gain=ex.controller.K, params=np.zeros(1), signs=np.ones((1, 1)),
        ...                         bounds=np.array([1e6]), stol=1e-10)
        >>> args.rows, args.steps, sorted(args.arrays)[:3]
        (1, 10, ['bounds', 'gain', 'kend'])
        """
        if kind not in self.ENTRIES:
            raise InvalidInputError(f"{self.owner}: no loop {kind!r}; the loops are {sorted(self.ENTRIES)}")
        made = sorted({"rows", "status", "kend"} & set(values))
        if made:
            raise InvalidInputError(f"{self.owner}: the fields {made} are made here, not given")
        rows = len(values["xc"])
        fields = dict(k0=0, substeps=1, with_base=False, offsets=None, closed=None, ah=None, bh=None, base_p=None,
                      base_pb=None, zc=None)
        fields.update(values, rows=rows, status=np.zeros(rows, dtype=INT), kend=np.zeros(rows, dtype=LONG))
        fields["with_base"] = int(fields["with_base"])
        fields["signs"] = kernel_signs(fields["signs"], self.nd)
        K, every = fields["steps"], fields["every"]
        dims = {"N": self.n, "M": self.m, "NB": self.nb, "R": rows, "K": K, "L": (K + every - 1) // every + 1,
                "P": self.n_params}
        args = fill(LoopArgs, self.owner, dims, fields, self.ENTRIES[kind][1])
        args.kind = kind
        return args

    def run(self, args: LoopArgs) -> int:
        """Run the loop ``args`` was made for; returns the number of rows that stopped early
        (their status in ``args.arrays["status"]``, a :class:`~fldisc.simulation.cabi.Status`,
        and the step reached in ``args.arrays["kend"]``).

        Parameters
        ----------
        args : LoopArgs
            From :meth:`arguments`.

        Returns
        -------
        int

        Examples
        --------
        >>> import numpy as np, fldisc as fd
        >>> from fldisc.simulation.loops import kernel_for
        >>> ex = fd.examples.paper_example()
        >>> kernel = kernel_for(ex.scheme("lifted forward"), ex.linearization)
        >>> far = np.array([[0.5, 0.2, 0.1, 0.2, 0.0]]) * 1e3       # beyond the divergence bound
        >>> args = kernel.arguments("compiled", xc=far, x_out=np.empty((1, 2, 5)), u_out=np.empty((1, 1, 2)),
        ...                         steps=10, every=10, h=0.01, gain=ex.controller.K, params=np.zeros(1),
        ...                         signs=np.ones((1, 1)), bounds=np.array([10.0]), stol=1e-10)
        >>> kernel.run(args), [Status(s).name for s in args.arrays["status"]]
        (1, ['DIVERGED'])
        """
        return int(getattr(self.lib, self.ENTRIES[args.kind][0])(ctypes.byref(args)))


class Kernel(LoopLibrary):
    """The compiled loops of ``dsys`` with the linearization ``lin`` (whose Φ, factors and law
    they use).

    Generates the C source of the module docstring, builds it (or loads the cached library, see
    :func:`fldisc.numeric.toolchain.build`) and declares its entry points. :func:`~fldisc.simulate`
    builds one per (scheme, linearization) and remembers it on the scheme. The loops are
    ``"compiled"`` (the closed loop μ = α + βKΦ, or a tracking law, through the scheme's step in
    C) and ``"linear"`` (the loop linear in z, Φ⁻¹ by Newton's method in C); their arguments
    are made and checked by :meth:`arguments` and run by :meth:`run`.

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
    nb : int
        Signs per row, max(nf + nd, 1).
    n_params : int
        Entries of the parameter array, max(number of parameters, 1).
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
    >>> import numpy as np, fldisc as fd
    >>> from fldisc.simulation.loops import kernel_for
    >>> ex = fd.examples.paper_example()
    >>> scheme = ex.scheme("lifted forward")
    >>> kernel = kernel_for(scheme, ex.linearization)   # a Kernel, remembered on the scheme
    >>> kernel.n, kernel.m, kernel.nf, kernel.explicit
    (5, 2, 1, False)

    One trajectory of 100 steps of the closed loop, in C:

    >>> X, U = np.full((1, 101, 5), np.nan), np.full((1, 100, 2), np.nan)
    >>> args = kernel.arguments("compiled", xc=np.array([ex.x0]), x_out=X, u_out=U, steps=100,
    ...                         every=1, h=0.01, gain=ex.controller.K, params=np.zeros(1),
    ...                         signs=np.ones((1, 1)), bounds=np.array([1e6]), stol=1e-10)
    >>> kernel.run(args), args.arrays["kend"].tolist()
    (0, [100])
    >>> honest = fd.simulate(scheme, ex.x0, ex.controller, T=1.0, method="step")
    >>> bool(np.allclose(X[0], honest.x, rtol=0, atol=1e-12))
    True

    A wrong array is refused before C sees it:

    >>> kernel.arguments("compiled", xc=np.array([ex.x0]), x_out=X[:, :50], u_out=U, steps=100,
    ...                  every=1, h=0.01, gain=ex.controller.K, params=np.zeros(1),
    ...                  signs=np.ones((1, 1)), bounds=np.array([1e6]), stol=1e-10)
    Traceback (most recent call last):
    ...
    fldisc.errors.DimensionError: the compiled loop: the array x_out has shape (1, 50, 5), expected (1, 101, 5) (R, L, N)
    """

    ENTRIES = {"compiled": ("closed_loop_rows", ()),
               "linear": ("linear_loop_rows", ("closed", "ah", "bh", "base_p", "base_pb", "zc"))}

    def __init__(self, dsys, lin):
        s = lin.system
        self.n, self.m, self.nf = s.n, s.m, len(lin.singular_set)
        self.nd = len(s.domain)
        self.nb = max(self.nf + self.nd, 1)
        self.n_params = max(len(s.params), 1)
        step = chart_step(dsys)
        self.explicit = step is not None and step[0] == "explicit"
        with generating(dsys.name):
            source = _source(dsys, lin, step, self.explicit)
        self.lib = lib = build(source, "loop")
        self._declare(lib)
        lib.inverse_path.restype = ctypes.c_long
        lib.inverse_path.argtypes = [ctypes.POINTER(PathArgs)]

    def inverse_path(self, x0, Z, params):
        """Φ⁻¹ along the rows of Z, each continued from the previous (the first from x0);
        returns (rows solved, status).

        Parameters
        ----------
        x0 : array-like, (n,)
            The start of Newton's method for the first row.
        Z : array-like, (L, n)
            Points in z.
        params : sequence of float
            Parameter values.

        Returns
        -------
        Y : numpy.ndarray
            (k, n): the preimages of the first k rows.
        status : Status
            DONE, or why row k was not solved.

        Examples
        --------
        >>> import numpy as np, fldisc as fd
        >>> from fldisc.simulation.loops import kernel_for
        >>> ex = fd.examples.paper_example()
        >>> kernel = kernel_for(ex.scheme("lifted forward"), ex.linearization)
        >>> z0 = ex.linearization.phi_numeric(ex.x0)
        >>> Y, status = kernel.inverse_path(ex.x0, [0.9 * z0, 0.8 * z0], ())
        >>> status.name, bool(np.allclose(ex.linearization.phi_numeric(Y[1]), 0.8 * z0))
        ('DONE', True)
        """
        Z = np.ascontiguousarray(Z, dtype=float)
        fields = dict(length=len(Z), x0=np.ascontiguousarray(x0, dtype=float), z=Z, params=param_array(params),
                      y=np.empty_like(Z), status=np.zeros(1, dtype=INT), solved=np.zeros(1, dtype=LONG))
        args = fill(PathArgs, "Kernel.inverse_path", {"N": self.n, "R": len(Z), "P": self.n_params}, fields)
        k = self.lib.inverse_path(ctypes.byref(args))
        return fields["y"][:k], Status(int(fields["status"][0]))


def param_array(values) -> np.ndarray:
    """Parameter values as the C loops take them: float64, at least one entry.

    Parameters
    ----------
    values : sequence of float

    Returns
    -------
    numpy.ndarray

    Examples
    --------
    >>> from fldisc.simulation.kernel import param_array
    >>> param_array(()).tolist(), param_array((2, 3)).tolist()
    ([0.0], [2.0, 3.0])
    """
    return np.array(values if len(values) else [0.0], dtype=float)
