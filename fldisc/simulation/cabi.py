"""The typed boundary between Python and the generated C loops (``fldisc_kernel.h``).

The header declares one argument struct per kind of entry point and the status enum; this
module mirrors them: :class:`Status` (an ``enum.IntEnum``), :class:`LoopArgs`, :class:`PathArgs`
and :class:`StepArgs` (``ctypes.Structure``), each field described by :data:`LOOP_FIELDS`,
:data:`PATH_FIELDS`, :data:`STEP_FIELDS`. An array field names its dtype, its shape (in the
dimensions N, M, NB, R, K, L, P of the call) and whether C writes it; :func:`fill` checks every
array against that description before it writes its address into a struct, so a wrong dtype,
order, shape or a read-only output raises a named fldisc error instead of corrupting memory.
``tests/test_cabi.py`` parses the header and checks that it and this module agree.
"""

from __future__ import annotations

import ctypes
import enum
from dataclasses import dataclass
from importlib.resources import files

import numpy as np

from ..errors import DimensionError, InvalidInputError

#: The numpy dtype of a C ``long`` (the step counters ``kend``).
LONG = np.dtype(f"i{ctypes.sizeof(ctypes.c_long)}")
#: The numpy dtype of a C ``int`` (the status codes).
INT = np.dtype(np.intc)
F64 = np.dtype(np.float64)


class Status(enum.IntEnum):
    """Why a C loop stopped at a step (``fk_status`` of ``fldisc_kernel.h``).

    Parameters
    ----------
    value : int
        The C status code.

    Attributes
    ----------
    name : str
        The enumerator's name without its ``FK_`` prefix.
    meaning : str
        What it says, in words.

    Examples
    --------
    >>> from fldisc.simulation.cabi import Status
    >>> Status(7).name, Status(7).meaning
    ('OTHER_COMPONENT', "Newton's root lies in another component of the regular set")
    """

    DONE = 0
    NO_CONVERGENCE = 1
    SINGULAR = 2
    NOT_FINITE = 3
    DIVERGED = 4
    FACTOR = 5
    CONTROL = 6
    OTHER_COMPONENT = 7

    @property
    def meaning(self) -> str:
        """What the status says, in words."""
        return _MEANINGS[self]


_MEANINGS = {
    Status.DONE: "the loop reached its last step",
    Status.NO_CONVERGENCE: "Newton's method for Φ⁻¹ did not converge",
    Status.SINGULAR: "DΦ is singular along Newton's method",
    Status.NOT_FINITE: "Φ is not real and finite along Newton's method",
    Status.DIVERGED: "diverged",
    Status.FACTOR: "a factor of the singular set vanished or changed sign",
    Status.CONTROL: "the control is not finite",
    Status.OTHER_COMPONENT: "Newton's root lies in another component of the regular set",
}

#: The states where a loop stopped *at* a bad state (the Python check names it).
BAD_STATE = frozenset({Status.DIVERGED, Status.FACTOR})


@dataclass(frozen=True)
class ArrayField:
    """An array argument of a C entry point.

    Parameters
    ----------
    dtype : numpy.dtype
    shape : tuple of str
        Its shape in the call's dimensions (N, M, NB, R, K, L, "L-1", P, "1").
    output : bool, optional
        Whether C writes it (then it must be writeable).
    optional : bool, optional
        Whether it may be NULL (None).

    Attributes
    ----------
    dtype, shape, output, optional
        As given.

    Examples
    --------
    >>> from fldisc.simulation.cabi import LOOP_FIELDS
    >>> dict(LOOP_FIELDS)["x_out"]
    ArrayField(dtype=dtype('float64'), shape=('R', 'L', 'N'), output=True, optional=False)
    """

    dtype: np.dtype
    shape: tuple[str, ...]
    output: bool = False
    optional: bool = False


def _in(*shape, optional=False, dtype=F64):
    return ArrayField(np.dtype(dtype), shape, False, optional)


def _out(*shape, optional=False, dtype=F64):
    return ArrayField(np.dtype(dtype), shape, True, optional)


_L, _I, _D = ctypes.c_long, ctypes.c_int, ctypes.c_double

#: The fields of ``fk_loop_args``, in order.
LOOP_FIELDS = (
    ("rows", _L), ("k0", _L), ("steps", _L), ("every", _L), ("substeps", _L), ("with_base", _I),
    ("h", _D), ("stol", _D),
    ("params", _in("P")), ("gain", _in("M", "N")), ("offsets", _in("K", "M", optional=True)),
    ("closed", _in("N", "N", optional=True)), ("ah", _in("N", "N", optional=True)),
    ("bh", _in("N", "M", optional=True)), ("base_p", _in("N", "N", optional=True)),
    ("base_pb", _in("N", "M", optional=True)), ("signs", _in("R", "NB")), ("bounds", _in("R")),
    ("xc", _out("R", "N")), ("zc", _out("R", "N", optional=True)), ("x_out", _out("R", "L", "N")),
    ("u_out", _out("R", "L-1", "M")), ("status", _out("R", dtype=INT)), ("kend", _out("R", dtype=LONG)),
)
#: The fields of ``fk_path_args``, in order.
PATH_FIELDS = (
    ("length", _L), ("x0", _in("N")), ("z", _in("R", "N")), ("params", _in("P")), ("y", _out("R", "N")),
    ("status", _out("1", dtype=INT)), ("solved", _out("1", dtype=LONG)),
)
#: The fields of ``fk_step_args``, in order.
STEP_FIELDS = (
    ("substeps", _L), ("h", _D), ("x", _in("N")), ("mu", _in("M")), ("params", _in("P")),
    ("x_next", _out("N")), ("status", _out("1", dtype=INT)),
)


def _ctypes_fields(spec):
    return [(name, ctypes.c_void_p if isinstance(kind, ArrayField) else kind) for name, kind in spec]


class LoopArgs(ctypes.Structure):
    """``fk_loop_args``: the arguments of ``closed_loop_rows``, ``linear_loop_rows`` and
    ``digital_loop_rows``.

    Made by :func:`fill`, which checks every array.

    Attributes
    ----------
    SPEC : tuple
        The fields, in order (:data:`LOOP_FIELDS`): a ctypes scalar type, or an :class:`ArrayField`
        (a ``c_void_p`` holding the array's address).
    arrays : dict
        The arrays of a filled struct (kept alive with it).

    Examples
    --------
    >>> from fldisc.simulation.cabi import LoopArgs
    >>> LoopArgs._fields_[0][0]
    'rows'
    """

    _fields_ = _ctypes_fields(LOOP_FIELDS)
    SPEC = LOOP_FIELDS


class PathArgs(ctypes.Structure):
    """``fk_path_args``: the arguments of ``inverse_path``.

    Made by :func:`fill`, which checks every array.

    Attributes
    ----------
    SPEC : tuple
        The fields, in order (:data:`PATH_FIELDS`): a ctypes scalar type, or an :class:`ArrayField`
        (a ``c_void_p`` holding the array's address).
    arrays : dict
        The arrays of a filled struct (kept alive with it).

    Examples
    --------
    >>> from fldisc.simulation.cabi import PathArgs
    >>> PathArgs._fields_[0][0]
    'length'
    """

    _fields_ = _ctypes_fields(PATH_FIELDS)
    SPEC = PATH_FIELDS


class StepArgs(ctypes.Structure):
    """``fk_step_args``: the arguments of ``digital_step``.

    Made by :func:`fill`, which checks every array.

    Attributes
    ----------
    SPEC : tuple
        The fields, in order (:data:`STEP_FIELDS`): a ctypes scalar type, or an :class:`ArrayField`
        (a ``c_void_p`` holding the array's address).
    arrays : dict
        The arrays of a filled struct (kept alive with it).

    Examples
    --------
    >>> from fldisc.simulation.cabi import StepArgs
    >>> StepArgs._fields_[0][0]
    'substeps'
    """

    _fields_ = _ctypes_fields(STEP_FIELDS)
    SPEC = STEP_FIELDS


def header() -> str:
    """The text of ``fldisc_kernel.h`` (prepended to every generated loop).

    Returns
    -------
    str

    Examples
    --------
    >>> from fldisc.simulation.cabi import header
    >>> "typedef struct" in header() and "fk_status" in header()
    True
    """
    return files("fldisc.simulation").joinpath("fldisc_kernel.h").read_text()


def checked(owner: str, name: str, a, field: ArrayField, dims: dict) -> np.ndarray:
    """``a`` if it fits ``field`` with the dimensions ``dims``, else a named error.

    Parameters
    ----------
    owner : str
        The caller, for the message.
    name : str
        The field's name.
    a : numpy.ndarray
    field : ArrayField
    dims : dict
        The sizes of the dimension names of ``field.shape`` (N, M, NB, R, K, L, "L-1", P, "1";
        :func:`fill` derives "L-1" and "1").

    Returns
    -------
    numpy.ndarray
        ``a`` itself (never a copy: C writes into outputs).

    Raises
    ------
    InvalidInputError
        Not a numpy array, the wrong dtype, not C-contiguous, or a read-only output.
    DimensionError
        The wrong shape.

    Examples
    --------
    >>> import numpy as np
    >>> from fldisc.simulation.cabi import LOOP_FIELDS, checked
    >>> spec = dict(LOOP_FIELDS)
    >>> checked("demo", "bounds", np.ones(3), spec["bounds"], {"R": 3}).shape
    (3,)
    >>> checked("demo", "bounds", np.ones(3, dtype=np.float32), spec["bounds"], {"R": 3})
    Traceback (most recent call last):
    ...
    fldisc.errors.InvalidInputError: demo: the array bounds has dtype float32, expected float64
    >>> checked("demo", "xc", np.ones((3, 4)), spec["xc"], {"R": 3, "N": 5})
    Traceback (most recent call last):
    ...
    fldisc.errors.DimensionError: demo: the array xc has shape (3, 4), expected (3, 5) (R, N)
    """
    if not isinstance(a, np.ndarray):
        raise InvalidInputError(f"{owner}: the array {name} must be a numpy array, got {type(a).__name__}")
    if a.dtype != field.dtype:
        raise InvalidInputError(f"{owner}: the array {name} has dtype {a.dtype}, expected {field.dtype}")
    shape = tuple(map(dims.__getitem__, field.shape))
    if a.shape != shape:
        raise DimensionError(f"{owner}: the array {name} has shape {a.shape}, expected {shape} "
                             f"({', '.join(field.shape)})")
    if not a.flags.c_contiguous:
        raise InvalidInputError(f"{owner}: the array {name} is not C-contiguous")
    if field.output and not a.flags.writeable:
        raise InvalidInputError(f"{owner}: the output array {name} is read-only")
    return a


def fill(struct_type, owner: str, dims: dict, values: dict, required=()):
    """A ``struct_type`` holding ``values``, every array checked (see :func:`checked`).

    The struct keeps a reference to its arrays (``.arrays``), so they live as long as it does.

    Parameters
    ----------
    struct_type : type
        :class:`LoopArgs`, :class:`PathArgs` or :class:`StepArgs`.
    owner : str
        The caller, for the messages.
    dims : dict
        The sizes of the dimension names of the call.
    values : dict
        A value for every field; an optional array may be None (NULL).
    required : iterable of str
        Optional array fields that this call needs (not None).

    Returns
    -------
    ctypes.Structure

    Raises
    ------
    InvalidInputError, DimensionError
        A missing or unknown field, a missing required array, or an array that does not fit.

    Examples
    --------
    >>> import numpy as np
    >>> from fldisc.simulation.cabi import StepArgs, fill
    >>> args = fill(StepArgs, "demo", {"N": 2, "M": 1, "P": 1},
    ...             dict(substeps=1, h=0.1, x=np.zeros(2), mu=np.zeros(1), params=np.zeros(1),
    ...                  x_next=np.empty(2), status=np.zeros(1, np.intc)))
    >>> args.substeps, args.h
    (1, 0.1)
    """
    spec = struct_type.SPEC
    names = {name for name, _ in spec}
    if set(values) != names:
        extra, missing = sorted(set(values) - names), sorted(names - set(values))
        raise InvalidInputError(f"{owner}: the fields of {struct_type.__name__} do not match: "
                                f"unknown {extra}, missing {missing}")
    dims = dict(dims, **{"1": 1, "L-1": dims.get("L", 1) - 1})
    struct, arrays = struct_type(), {}
    for name, kind in spec:
        value = values[name]
        if not isinstance(kind, ArrayField):
            setattr(struct, name, value)
        elif value is None:
            if not kind.optional or name in required:
                raise InvalidInputError(f"{owner}: the array {name} is required")
        else:
            arrays[name] = checked(owner, name, value, kind, dims)
            setattr(struct, name, value.ctypes.data)
    struct.arrays = arrays
    return struct


__all__ = ["BAD_STATE", "INT", "LONG", "LOOP_FIELDS", "PATH_FIELDS", "STEP_FIELDS", "ArrayField", "LoopArgs",
           "PathArgs", "Status", "StepArgs", "checked", "fill", "header"]
