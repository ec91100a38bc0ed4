"""portable_math: within about an ulp of libm, the same bits as plain Python, as numpy arrays
and compiled; and the planning path calls neither BLAS nor a CPU-dependent libm or SIMD
routine (issue 19: the same bytes on every CPU)."""

from __future__ import annotations

import ast
import math
from pathlib import Path

import numpy as np
import pytest

from cncinterp import portable_math as pm

PACKAGE = Path(__file__).resolve().parents[1] / "cncinterp"
RNG = np.random.default_rng(7)


def _ulps(got, want):
    got, want = np.asarray(got, float), np.asarray(want, float)
    return np.abs(got - want) / np.spacing(np.maximum(np.abs(want), 1e-300))


def test_sin_cos_within_two_ulps_of_libm_and_arrays_equal_scalars():
    x = np.concatenate([RNG.uniform(-10, 10, 5000), RNG.uniform(-8e5, 8e5, 3000),
                        np.arange(1, 400) * (math.pi / 2), [0.0, -0.0, 1e-300, 5e-324]])
    s, c = pm.sin_cos_array(x)
    assert _ulps(s, [math.sin(v) for v in x]).max() <= 2.0
    assert _ulps(c, [math.cos(v) for v in x]).max() <= 2.0
    scalars = np.array([pm.sin_cos(float(v)) for v in x])
    assert scalars[:, 0].tobytes() == s.tobytes() and scalars[:, 1].tobytes() == c.tobytes()
    big = 3.0e7
    assert abs(pm.sin(big) - math.sin(big)) < 1e-8       # fmod by the double 2 pi: 1e-9 rad
    assert np.isnan(pm.sin_cos_array(np.array([np.inf, np.nan]))[0]).all()
    assert math.isnan(pm.sin(math.inf)) and math.isnan(pm.cos(math.nan))


def test_log_and_exp_within_an_ulp_and_at_their_edges():
    x = np.concatenate([RNG.uniform(1e-6, 10, 5000), 10.0 ** RNG.uniform(-300, 300, 3000),
                        [1.0, 2.0, 0.5, 5e-324, 1e308]])
    got = pm.log_array(x)
    assert _ulps(got, [math.log(v) for v in x]).max() <= 1.0
    assert got.tobytes() == np.array([pm.log(float(v)) for v in x]).tobytes()
    out = np.array([0.0, -0.0, -1.0, np.inf, np.nan])
    assert pm.log_array(out, out=out) is out
    assert out[0] == out[1] == -np.inf and np.isnan(out[2]) and out[3] == np.inf
    assert np.isnan(out[4])
    u = np.concatenate([RNG.uniform(-740, 709, 5000), RNG.uniform(-745.1, -700, 500),
                        RNG.uniform(700, 709.78, 500)])
    assert _ulps([pm.exp(float(v)) for v in u], [math.exp(v) for v in u]).max() <= 1.0
    assert pm.exp(pm._EXP_MAX) < math.inf and pm.exp(np.nextafter(pm._EXP_MAX, 1e3)) == math.inf
    assert pm.exp(-800.0) == 0.0 and math.isnan(pm.exp(math.nan)) and pm.exp(0.0) == 1.0


def test_inverse_functions_and_hypot_within_two_ulps():
    a = RNG.uniform(-50, 50, 5000)
    assert _ulps([pm.atan(float(v)) for v in a], [math.atan(v) for v in a]).max() <= 1.0
    yx = RNG.uniform(-5, 5, (5000, 2))
    assert _ulps([pm.atan2(*map(float, v)) for v in yx], [math.atan2(*v) for v in yx]).max() <= 1
    u = RNG.uniform(-1, 1, 5000)
    assert _ulps([pm.acos(float(v)) for v in u], [math.acos(v) for v in u]).max() <= 2.0
    assert _ulps([pm.asin(float(v)) for v in u], [math.asin(v) for v in u]).max() <= 2.0
    assert _ulps([pm.hypot(*map(float, v)) for v in yx], [math.hypot(*v) for v in yx]).max() <= 1
    assert pm.hypot(3e-200, 4e-200) == pytest.approx(5e-200, rel=1e-15)
    assert pm.hypot(3e200, 4e200) == pytest.approx(5e200, rel=1e-15)
    for y, x in [(0.0, -1.0), (-0.0, -1.0), (0.0, 1.0), (-0.0, 1.0), (1.0, 0.0), (-1.0, 0.0),
                 (1.0, -1.0), (-1.0, -1.0), (1e300, 1e-300), (1e-300, -1e300)]:
        assert pm.atan2(y, x) == math.atan2(y, x)
    assert pm.acos(1.0) == 0.0 and pm.acos(-1.0) == math.pi and math.isnan(pm.acos(1.5))


def test_power_is_exact_on_integral_exponents():
    assert pm.power(2.0, 3.0) == 8.0 and pm.power(2.0, -2.0) == 0.25 and pm.power(-3.0, 3.0) == -27
    assert pm.power(2.0, 0.5) == math.sqrt(2.0) and pm.power(0.0, 2.5) == 0.0
    assert pm.power(10.0, 2.5) == pytest.approx(10.0 ** 2.5, rel=4e-16)
    assert math.isnan(pm.power(-2.0, 0.5))
    assert pm.power(-1.0, 100.0) == 1.0 and pm.power(-2.0, 65.0) < -3.6e19    # beyond 64
    assert pm.power(1e-10, -40.0) == math.inf and pm.power(0.5, math.inf) == 0.0
    assert math.isnan(pm.power(2.0, math.nan)) and pm.power(2.0, math.inf) == math.inf


def test_dot_and_norm_sum_in_order():
    v = [0.1, 0.2, 0.3]
    assert pm.dot(v, v) == (0.1 * 0.1 + 0.2 * 0.2) + 0.3 * 0.3
    assert pm.norm(np.array(v)) == math.sqrt(pm.dot(v, v))


def test_compiled_log_and_exp_give_the_python_bits():
    """As numba compiles them (the feedrate kernels call them), bit for bit."""
    u = list(RNG.uniform(-40.0, 40.0, 3000)) + list(RNG.uniform(-745.2, -700.0, 300)) + \
        list(RNG.uniform(700.0, 709.79, 300)) + [pm._EXP_MAX, -800.0, np.inf, -np.inf, np.nan]
    x = list(np.exp(RNG.uniform(-40, 40, 3000))) + [0.0, -0.0, -1.0, 1e-320, np.inf, np.nan]
    for kernel, args in ((pm.exp, u), (pm.log, x)):
        python = np.array([kernel.py_func(float(v)) for v in args])
        assert python.tobytes() == np.array([kernel.dispatcher(v) for v in args]).tobytes()


#: Modules whose arithmetic reaches the trajectory's bytes: the stream, the interpreter, the
#: path, the timing, the pipeline and the writer (servo/, analysis/ and the machine file
#: only read what they write). Every module of those packages, so a new one is checked too.
PLANNING = sorted(
    str(path.relative_to(PACKAGE).with_suffix(""))
    for package in ("stream", "program", "path", "timing", "pipeline")
    for path in (PACKAGE / package).glob("*.py") if path.name != "__init__.py") + [
    "machine/times", "output/trajectory", "output/rows"]
#: Calls whose last bit depends on the CPU: BLAS (vector norms, dot products, matrix
#: products, LAPACK behind leggauss), numpy's SIMD transcendental loops and libm's
#: per-CPU variants.
_NUMPY = {"dot", "vdot", "inner", "matmul", "einsum", "tensordot", "sin", "cos", "tan",
          "arcsin", "arccos", "arctan", "arctan2", "exp", "expm1", "log", "log1p", "log2",
          "power", "hypot", "sinh", "cosh", "tanh", "cbrt"}
_MATH = {"sin", "cos", "tan", "asin", "acos", "atan", "atan2", "exp", "expm1", "log", "log1p",
         "log2", "log10", "pow", "hypot", "sinh", "cosh", "tanh", "cbrt", "exp2"}


def _cpu_dependent_calls(tree):
    for node in ast.walk(tree):
        if isinstance(node, ast.BinOp) and isinstance(node.op, ast.MatMult):
            yield node.lineno, "@"
        if isinstance(node, ast.BinOp) and isinstance(node.op, ast.Pow):
            base = node.left
            if not (isinstance(base, ast.Constant) and isinstance(base.value, int)):
                yield node.lineno, "** (pow)"
        if isinstance(node, ast.Attribute):
            base = node.value
            name = base.id if isinstance(base, ast.Name) else \
                (base.attr if isinstance(base, ast.Attribute) else None)
            if (node.attr == "dot" and name != "pm") or name == "linalg" or \
                    node.attr == "leggauss":
                yield node.lineno, f"{name}.{node.attr}"
            elif name == "np" and node.attr in _NUMPY:
                yield node.lineno, f"np.{node.attr}"
            elif name == "math" and node.attr in _MATH:
                yield node.lineno, f"math.{node.attr}"


@pytest.mark.parametrize("module", PLANNING)
def test_the_planning_path_calls_no_blas_simd_or_libm_variant(module):
    """No @, .dot, np.linalg, np.einsum, numpy transcendental ufunc, libm transcendental or
    float power (Python's float ** calls libm's pow, numpy's array power its SIMD loops) in
    the modules whose results become the trajectory: portable_math, portable_math.row_norms and
    products instead. A power of an integer literal is exact; so is one of integers that a
    line marks ``# exact``."""
    path = PACKAGE / f"{module}.py"
    source = path.read_text()
    exact = {i + 1 for i, line in enumerate(source.splitlines()) if "# exact" in line}
    found = [f"{module}.py:{line}: {what}" for line, what in
             _cpu_dependent_calls(ast.parse(source)) if line not in exact]
    assert not found, "\n".join(found)
