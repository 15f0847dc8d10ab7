"""fldisc.numeric: sympy → numeric callables (lambdify with cse, scalar and batch paths, fused
multi-stage programs), all cached."""

import math

import numpy as np
import pytest
import sympy as sp
from hypothesis import given
from hypothesis import strategies as st

from fldisc.errors import InvalidInputError
from fldisc.numeric import (compile_batch, compile_matrix, compile_program, compile_scalar,
                            program_body)

x, y, z, h = sp.symbols("x y z h", real=True)
EXPR = sp.Matrix([x**2 * y + sp.sqrt(1 + z**2), (x - y) / (1 + x**2), sp.sin(x) * h, 3])
finite = st.floats(-5, 5, allow_nan=False, allow_infinity=False)


def reference(expr, values):
    return np.array([float(e.subs(values)) for e in expr])


@given(finite, finite, finite, finite)
def test_the_three_paths_agree_with_sympy(a, b, c, d):
    values = {x: a, y: b, z: c, h: d}
    ref = reference(EXPR, values)
    m = compile_matrix(EXPR, (x, y, z), (h,))((a, b, c), (d,))
    s = compile_scalar(EXPR, (x, y, z), (h,))((a, b, c), (d,))
    bt = compile_batch(EXPR, (x, y, z), (h,))(np.array([[a, b, c]]), np.array([[d]]))
    assert m.shape == (4, 1) and bt.shape == (1, 4)
    assert isinstance(s, tuple) and all(isinstance(v, (float, int)) for v in s)
    np.testing.assert_allclose(m[:, 0], ref, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(np.array(s, float), ref, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(bt[0], ref, rtol=1e-12, atol=1e-12)


def test_batch_is_the_scalar_path_row_by_row():
    rng = np.random.default_rng(0)
    P = rng.normal(size=(50, 3))
    hv = np.full((50, 1), 0.1)
    batch = compile_batch(EXPR, (x, y, z), (h,))(P, hv)
    scal = compile_scalar(EXPR, (x, y, z), (h,))
    assert batch.shape == (50, 4)
    for i in range(50):
        np.testing.assert_allclose(batch[i], scal(tuple(P[i]), (0.1,)), rtol=1e-13, atol=1e-15)
    # a single point for a group broadcasts over the batch; a constant output fills its column
    np.testing.assert_allclose(compile_batch(EXPR, (x, y, z), (h,))(P, [0.1]), batch)
    assert np.all(batch[:, 3] == 3)


def test_compiled_once():
    assert compile_scalar(EXPR, (x, y, z), (h,)) is compile_scalar(EXPR, (x, y, z), (h,))
    a = compile_batch(EXPR, (x, y, z), (h,))
    b = compile_batch(EXPR, (x, y, z), (h,))
    assert a.program is b.program


def test_a_program_chains_stages_and_equals_substitution():
    u, v = sp.symbols("u v", real=True)
    stages = [((u,), (x + h * y**2,)), ((v,), (sp.sqrt(1 + u**2) - x,))]
    prog = compile_program([(x, y), (h,)], stages, [u * v, v**3, u])
    direct = sp.Matrix([(x + h * y**2) * (sp.sqrt(1 + (x + h * y**2)**2) - x),
                        (sp.sqrt(1 + (x + h * y**2)**2) - x)**3, x + h * y**2])
    vals = {x: 0.3, y: -1.2, h: 0.05}
    np.testing.assert_allclose(prog((0.3, -1.2), (0.05,)), reference(direct, vals), rtol=1e-13)
    nprog = compile_program([(x, y), (h,)], stages, [u * v, v**3, u], module="numpy")
    cols = np.array([[0.3, 1.0], [-1.2, 2.0]])
    out = nprog(cols, (0.05,))
    np.testing.assert_allclose([o[0] for o in out], reference(direct, vals), rtol=1e-13)
    assert "def program" in prog.source and prog.lines("  ")[0].startswith("  ")


def test_copy_propagation_cancels_trivial_residuals():
    u1, u2, r = sp.symbols("u1 u2 r", real=True)
    _, body, outs, _ = program_body([(x, y)], [((u1, u2), (y, x**2)), ((r,), (u1 - y,))], [r, u2],
                                    "math")
    # u1 = y is substituted, so r = y − y is the number 0: the only line computes u2 = x²
    assert len(body) == 2 and body[0].endswith("(_v0*_v0)") and outs == ["_o0", body[0].split(" =")[0]]
    prog = compile_program([(x, y)], [((u1, u2), (y, x**2)), ((r,), (u1 - y,))], [r, u2])
    assert prog((3.0, 2.0)) == (0, 9.0)


def test_small_powers_are_products():
    prog = compile_program([(x, y)], (), [x**2 * y**-3, (x + y)**2, x**7])
    assert "(_v0*_v0)/(_v1*_v1*_v1)" in prog.source and "_v0**7" in prog.source
    np.testing.assert_allclose(prog((1.5, -0.5)), (1.5**2 * (-0.5)**-3, 1.0, 1.5**7), rtol=1e-14)


def test_domain_errors_raise_in_math_and_give_nan_in_numpy():
    prog = compile_program([(x,)], (), [sp.sqrt(x), 1 / x])
    with pytest.raises(ValueError):
        prog((-1.0,))
    with pytest.raises(ZeroDivisionError):
        compile_program([(x,)], (), [1 / x])((0.0,))
    nprog = compile_program([(x,)], (), [sp.sqrt(x)], module="numpy")
    with np.errstate(all="ignore"):
        assert math.isnan(nprog(np.array([[-1.0]]))[0][0])


def test_bad_arguments():
    with pytest.raises(InvalidInputError, match="module"):
        compile_program([(x,)], (), [x], module="fortran")
    with pytest.raises(InvalidInputError, match="identifier"):
        compile_program([(x,)], (), [x], name="not a name")
    with pytest.raises(InvalidInputError, match="one expression per target"):
        compile_program([(x,)], [((y, z), (x,))], [y])
