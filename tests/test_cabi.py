"""The typed C boundary: fldisc_kernel.h and fldisc.simulation.cabi agree, and arrays that do
not fit are refused with a named error before C sees them."""

import ctypes
import re

import numpy as np
import pytest

import fldisc as fd
from fldisc.errors import DimensionError, InvalidInputError
from fldisc.numeric import ccode
from fldisc.simulation import cabi
from fldisc.simulation.digital import kernel_of
from fldisc.simulation.loops import kernel_for

needs_cc = pytest.mark.skipif(ccode.compiler() is None, reason="no C compiler")

C_SCALARS = {"long": ctypes.c_long, "int": ctypes.c_int, "double": ctypes.c_double}
C_POINTEES = {"double": np.float64, "int": np.intc, "long": cabi.LONG}


def header_structs():
    """{struct name: [(field, C type text)]} of every typedef struct of the header."""
    text = re.sub(r"/\*.*?\*/", "", cabi.header(), flags=re.S)
    out = {}
    for body, name in re.findall(r"typedef struct \{(.*?)\}\s*(\w+);", text, flags=re.S):
        fields = []
        for decl in body.split(";"):
            decl = " ".join(decl.split())
            if decl:
                m = re.fullmatch(r"(const )?(\w+) (\*)?(\w+)", decl.replace("* ", "*").replace(" *", " *"))
                assert m, decl
                fields.append((m.group(4), bool(m.group(1)), m.group(2), bool(m.group(3))))
        out[name] = fields
    return out


def header_enum():
    text = re.sub(r"/\*.*?\*/", "", cabi.header(), flags=re.S)
    body = re.search(r"typedef enum \{(.*?)\}\s*fk_status;", text, flags=re.S).group(1)
    return {name: int(value) for name, value in re.findall(r"FK_(\w+)\s*=\s*(\d+)", body)}


@pytest.mark.parametrize("c_name, struct", [("fk_loop_args", cabi.LoopArgs), ("fk_path_args", cabi.PathArgs),
                                            ("fk_step_args", cabi.StepArgs)])
def test_structs_mirror_the_header(c_name, struct):
    declared = header_structs()[c_name]
    spec = struct.SPEC
    assert [f[0] for f in declared] == [name for name, _ in spec] == [name for name, _ in struct._fields_]
    for (name, const, ctype, pointer), (_, kind) in zip(declared, spec):
        if pointer:
            assert isinstance(kind, cabi.ArrayField), name
            assert kind.dtype == np.dtype(C_POINTEES[ctype]), name
            assert kind.output == (not const), name
        else:
            assert kind is C_SCALARS[ctype], name


def test_the_status_enum_mirrors_the_header():
    assert header_enum() == {s.name: s.value for s in cabi.Status}
    assert all(s.meaning for s in cabi.Status)


def test_the_entry_points_take_the_structs():
    text = cabi.header()
    for fn, struct in [("closed_loop_rows", "fk_loop_args"), ("linear_loop_rows", "fk_loop_args"),
                       ("digital_loop_rows", "fk_loop_args"), ("inverse_path", "fk_path_args"),
                       ("digital_step", "fk_step_args")]:
        assert re.search(rf"long {fn}\(const {struct} \*a\);", text), fn


@pytest.fixture(scope="module")
def ex():
    return fd.examples.paper_example()


def loop_values(ex, R=2, L=11):
    return dict(xc=np.tile(ex.x0, (R, 1)), x_out=np.full((R, L, 5), np.nan), u_out=np.full((R, L - 1, 2), np.nan),
                steps=10, every=1, h=0.01, gain=np.ascontiguousarray(ex.controller.K, dtype=float),
                params=np.zeros(1), signs=np.ones((R, 1)), bounds=np.full(R, 1e6), stol=1e-10)


@needs_cc
def test_a_batch_through_the_struct_matches_the_honest_loop(ex):
    kernel = kernel_for(ex.scheme("lifted forward"), ex.linearization)
    values = loop_values(ex)
    values["xc"][1] *= 0.5
    X = values["x_out"]
    args = kernel.arguments("compiled", **values)
    assert kernel.run(args) == 0 and args.arrays["kend"].tolist() == [10, 10]
    honest = fd.simulate(ex.scheme("lifted forward"), 0.5 * ex.x0, ex.controller, T=0.1, method="step")
    assert np.allclose(X[1], honest.x, rtol=0, atol=1e-12)


@needs_cc
@pytest.mark.parametrize("field, bad, error", [
    ("x_out", lambda v: v[:, :5], DimensionError),
    ("x_out", lambda v: np.full((2, 22, 5), np.nan)[:, ::2], InvalidInputError),
    ("xc", lambda v: v.astype(np.float32), InvalidInputError),
    ("xc", lambda v: np.asfortranarray(np.tile(v, (1, 2))[:, ::2]), InvalidInputError),
    ("u_out", lambda v: _readonly(v), InvalidInputError),
    ("bounds", lambda v: v.tolist(), InvalidInputError),
    ("status", None, InvalidInputError),
    ("gain", lambda v: v.T.copy(), DimensionError),
    ("bounds", lambda v: v[:1], DimensionError),
])
def test_arrays_that_do_not_fit_are_refused(ex, field, bad, error):
    kernel = kernel_for(ex.scheme("lifted forward"), ex.linearization)
    values = loop_values(ex)
    if bad is None:
        values[field] = np.zeros(2, dtype=np.intc)
    else:
        values[field] = bad(values[field])
    with pytest.raises(error, match=field if bad is not None else "made here"):
        kernel.arguments("compiled", **values)


def _readonly(a):
    a = a.copy()
    a.flags.writeable = False
    return a


@needs_cc
def test_the_linear_loop_requires_its_matrices(ex):
    kernel = kernel_for(ex.scheme("lifted forward"), ex.linearization)
    with pytest.raises(InvalidInputError, match="closed is required"):
        kernel.arguments("linear", **loop_values(ex))
    with pytest.raises(InvalidInputError, match="no loop 'digital'"):
        kernel.arguments("digital", **loop_values(ex))
    with pytest.raises(InvalidInputError, match="unknown"):
        kernel.arguments("compiled", spare=1, **loop_values(ex))


@needs_cc
def test_too_few_parameter_values_are_refused():
    ex = fd.examples.pvtol()
    kernel = kernel_for(ex.scheme("lifted forward"), ex.linearization)
    values = dict(xc=np.array([ex.x0]), x_out=np.empty((1, 2, 8)), u_out=np.empty((1, 1, 2)), steps=1,
                  every=1, h=0.01, gain=np.ascontiguousarray(ex.controller.K, dtype=float),
                  params=np.zeros(1), signs=np.ones((1, kernel.nb - kernel.nd)), bounds=np.array([1e6]),
                  stol=1e-10)
    assert kernel.n_params == len(ex.extended.params) == 2
    with pytest.raises(DimensionError, match="params"):
        kernel.arguments("compiled", **values)


@needs_cc
def test_the_digital_step_checks_its_arrays(ex):
    kernel = kernel_of(ex.linearization)
    with pytest.raises(DimensionError, match="mu"):
        kernel.step(ex.x0, [1.0], 0.1, 1, ())
    with pytest.raises(DimensionError, match="x"):
        kernel.step(ex.x0[:4], [1.0, 2.0], 0.1, 1, ())


def test_the_generated_source_is_cached_by_its_inputs(tmp_path, monkeypatch):
    monkeypatch.setenv("FLDISC_CACHE", str(tmp_path))
    import sympy as sp
    a = sp.Symbol("a")
    calls = []

    def make():
        calls.append(1)
        return ccode.c_function("f", [("x", [a])], [a ** 2])
    first = ccode.cached_source("t", [a ** 2], make)
    assert ccode.cached_source("t", [a ** 2], make) == first and len(calls) == 1
    ccode.cached_source("t", [a ** 3], make)
    assert len(calls) == 2 and len(list(tmp_path.glob("t_*.c"))) == 2
    path = next(tmp_path.glob("t_*.c"))
    path.unlink()   # a source removed meanwhile is generated again
    ccode.cached_source("t", [a ** 2], make)
    ccode.cached_source("t", [a ** 3], make)
    assert len(calls) == 3


# Gallery systems: with parameters (PVTOL, lander, two masses), with an angle (PVTOL, kinematic
# car), with states named like fldisc's own symbols (lander: h; two masses: v1).
SYSTEMS = ("pvtol", "lander", "two_masses", "kinematic_car")


@needs_cc
@pytest.mark.parametrize("name", SYSTEMS)
def test_the_typed_loops_agree_with_the_python_step_on_gallery_systems(name):
    ex = getattr(fd.examples, name)()
    scheme, params = ex.scheme("lifted forward"), ex.params or None
    T = 20 * ex.h
    X0 = ex.x0 + 1e-3 * np.arange(3)[:, None]
    honest = fd.simulate(scheme, X0, ex.controller, T=T, params=params, method="step")
    for method in fd.simulation.methods_for(scheme, ex.controller)[:-1]:
        fast = fd.simulate(scheme, X0, ex.controller, T=T, params=params, method=method)
        assert fast.method == method and np.abs(fast.x - honest.x).max() < 1e-9, method
    digital = fd.simulation.digital_loop(scheme, X0, ex.controller, T=T, params=params, substeps=2)
    python = fd.simulation.digital_loop(scheme, X0, ex.controller, T=T, params=params, substeps=2, method="step")
    assert digital.method == "digital, compiled" and python.method == "digital, step"
    assert np.abs(digital.x - python.x).max() < 1e-10


@needs_cc
def test_the_shared_functions_are_generated_once_per_cache(tmp_path, monkeypatch):
    ex = fd.examples.pvtol()
    monkeypatch.setenv("FLDISC_CACHE", str(tmp_path))
    Kernel = fd.simulation.kernel.Kernel
    Kernel(ex.scheme("lifted forward"), ex.linearization)
    sources = sorted(p.name for p in tmp_path.glob("loop_*.c"))
    assert len(sources) == 1 and len(list(tmp_path.glob("loop_*.so"))) == 1
    calls = []
    monkeypatch.setattr(fd.simulation.kernel, "shared_functions", lambda lin: calls.append(lin) or "")
    Kernel(ex.scheme("lifted forward"), ex.linearization)     # warm: read back, nothing generated
    assert not calls and sorted(p.name for p in tmp_path.glob("loop_*.c")) == sources
