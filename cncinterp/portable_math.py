"""Elementary functions that give the same bits on every CPU.

libm (glibc picks FMA or AVX2 variants per CPU), numpy's SIMD loops (AVX-512 and SVML for
np.log, np.sin, np.cos, array powers) and BLAS (@, .dot, np.linalg.norm of a vector, whose
kernels OpenBLAS picks per CPU) may each differ in the last bit from one processor to
another, and a last bit in a path's angle or arc length changes the written trajectory. The
functions here use only IEEE-754 operations that are correctly rounded everywhere (+, -, *,
/, sqrt, floor, frexp, ldexp, fmod), in a fixed order, and so agree bit for bit on every
x86-64 CPU, as plain Python, as numpy arrays and compiled by numba (which contracts no
multiply-add unless asked to). They follow the classic fdlibm algorithms (argument reduction,
then minimax polynomials on a small interval; fdlibm's published coefficients), within about
one ulp of the exact value. Arguments are radians; angles in mm-free units.

    sin(x), cos(x), sin_cos(x), tan(x)     scalars (Python floats)
    atan(x), atan2(y, x), asin(x), acos(x), hypot(x, y)
    log(x), exp(x)                         kernels: callable from numba kernels too
    sin_cos_array(theta) -> (sin, cos)     numpy arrays
    log_array(x, out=None)                 numpy arrays
    row_norms(x)                           |x_i| of each row (m, d), columns added in order
"""

from __future__ import annotations

import math

import numpy as np

from .jit import kernel

_SQRT_HALF = 0.7071067811865476
_LN2_HI = 6.93147180369123816490e-01    # ln 2's first 32 bits: k * _LN2_HI is exact
_LN2_LO = 1.90821492927058770002e-10
_INV_LN2 = 1.44269504088896338700e+00
_LG = (6.666666666666735130e-01, 3.999999999940941908e-01, 2.857142874366239149e-01,
       2.222219843214978396e-01, 1.818357216161805012e-01, 1.531383769920937332e-01,
       1.479819860511658591e-01)
_LG1, _LG2, _LG3, _LG4, _LG5, _LG6, _LG7 = _LG
_P1, _P2, _P3, _P4, _P5 = (1.66666666666666019037e-01, -2.77777777770155933842e-03,
                           6.61375632143793436117e-05, -1.65339022054652515390e-06,
                           4.13813679705723846039e-08)
#: e**x overflows past _EXP_MAX and is 0 below _EXP_MIN (dimensionless).
_EXP_MAX = 709.782712893384
_EXP_MIN = -745.1332191019412
#: 2^k for _POW2_LOW <= k <= _POW2_HIGH, normal numbers: exp scales by them (a product is
#: twice as fast as a call of ldexp in compiled code).
_POW2_LOW, _POW2_HIGH = -1021, 1023
_POW2 = np.array([math.ldexp(1.0, k) for k in range(_POW2_LOW, _POW2_HIGH + 1)])

_S1, _S2, _S3, _S4, _S5, _S6 = (-1.66666666666666324348e-01, 8.33333333332248946124e-03,
                                -1.98412698298579493134e-04, 2.75573137070700676789e-06,
                                -2.50507602534068634195e-08, 1.58969099521155010221e-10)
_C1, _C2, _C3, _C4, _C5, _C6 = (4.16666666666666019037e-02, -1.38888888888741095749e-03,
                                2.48015872894767294178e-05, -2.75573143513906633035e-07,
                                2.08757232129817482790e-09, -1.13596475577881948265e-11)
_INV_PIO2 = 6.36619772367581382433e-01
_PIO2_1 = 1.57079632673412561417e+00     # pi/2's first 33 bits: n * _PIO2_1 exact, n < 2^20
_PIO2_2 = 6.07710050630396597660e-11     # the next 33 bits
_PIO2_2T = 2.02226624879595063154e-21    # pi/2 - _PIO2_1 - _PIO2_2
#: Past this |x| (rad) an angle is first taken modulo 2 pi (the double nearest it) by the
#: exact fmod, so that n stays below 2^20.
_REDUCE_MAX = 823549.6
_TWO_PI = 2.0 * math.pi

_ATAN_HI = (4.63647609000806093515e-01, 7.85398163397448278999e-01,
            9.82793723247329054082e-01, 1.57079632679489655800e+00)
_ATAN_LO = (2.26987774529616870924e-17, 3.06161699786838301793e-17,
            1.39033110312309984516e-17, 6.12323399573676603587e-17)
_AT = (3.33333333333329318027e-01, -1.99999999998764832476e-01, 1.42857142725034663711e-01,
       -1.11111104054623557880e-01, 9.09088713343650656196e-02, -7.69187620504482999495e-02,
       6.66107313738753120669e-02, -5.83357013379057348645e-02, 4.97687799461593236017e-02,
       -3.65315727442169155270e-02, 1.62858201153657823623e-02)
_PI = 3.1415926535897931160e+00
_PI_LO = 1.2246467991473531772e-16
_PIO2 = 1.57079632679489655800e+00


@kernel
def _log_poly(f, k):
    """log(2^k (1 + f)) for sqrt(1/2) - 1 <= f < sqrt(2) - 1 (floats or arrays alike):
    f - f^2/2 + s (f^2/2 + R(s^2)), s = f / (2 + f)."""
    s = f / (2.0 + f)
    z = s * s
    w = z * z
    t1 = w * (_LG2 + w * (_LG4 + w * _LG6))
    t2 = z * (_LG1 + w * (_LG3 + w * (_LG5 + w * _LG7)))
    hfsq = 0.5 * f * f
    return k * _LN2_HI - ((hfsq - (s * (hfsq + (t2 + t1)) + k * _LN2_LO)) - f)


@kernel
def log(x):
    """Natural logarithm of ``x``: -inf at 0, NaN below 0 and for NaN, inf at inf."""
    if not x > 0.0:
        return -math.inf if x == 0.0 else math.nan
    if x == math.inf:
        return x
    m, e = math.frexp(x)                  # x = m 2^e, 1/2 <= m < 1, subnormals too
    if m < _SQRT_HALF:
        m *= 2.0
        e -= 1
    return _log_poly(m - 1.0, float(e))


def log_array(x, out=None):
    """``log`` of each element of the float array ``x`` (1-d), into ``out`` if given."""
    x = np.asarray(x, float)
    if out is None:
        out = np.empty_like(x)
    _log_into(x, out)
    return out


def _log_into_numpy(x, out):
    """``_log_into``'s numpy twin (the Python phase): the same values, vectorised."""
    m, e = np.frexp(x)
    low = m < _SQRT_HALF
    m = np.where(low, m * 2.0, m)
    with np.errstate(divide="ignore", invalid="ignore"):    # 0 and inf: replaced below
        r = _log_poly.py_func(m - 1.0, (e - low).astype(float))
    if not (x > 0.0).all() or np.isinf(x).any():
        r = np.where(x > 0.0, np.where(np.isinf(x), x, r), np.where(x == 0.0, -np.inf, np.nan))
    np.copyto(out, r)


@kernel(python=_log_into_numpy)
def _log_into(x, out):
    """``log`` of each element of ``x`` (m,) into ``out`` (m,)."""
    for i in range(len(x)):
        out[i] = log(x[i])


@kernel
def exp(x):
    """e**x: inf past _EXP_MAX, 0 below _EXP_MIN, NaN for NaN."""
    if x != x:
        return x
    if x > _EXP_MAX:
        return math.inf
    if x < _EXP_MIN:
        return 0.0
    k = math.floor(x * _INV_LN2 + 0.5)
    hi = x - k * _LN2_HI
    lo = k * _LN2_LO
    r = hi - lo
    z = r * r
    c = r - z * (_P1 + z * (_P2 + z * (_P3 + z * (_P4 + z * _P5))))
    y = 1.0 - ((lo - (r * c) / (2.0 - c)) - hi)
    if _POW2_LOW <= k <= _POW2_HIGH:
        return float(y * _POW2[int(k) - _POW2_LOW])   # ldexp's value: one rounding
    return math.ldexp(y, int(k))               # near over- and underflow


def _sin_poly(r):
    """sin(r) for |r| <= pi/4 (floats or arrays)."""
    z = r * r
    p = _S2 + z * (_S3 + z * (_S4 + z * (_S5 + z * _S6)))
    return r + z * r * (_S1 + z * p)


def _cos_poly(r):
    """cos(r) for |r| <= pi/4 (floats or arrays)."""
    z = r * r
    p = z * (_C1 + z * (_C2 + z * (_C3 + z * (_C4 + z * (_C5 + z * _C6)))))
    hz = 0.5 * z
    w = 1.0 - hz
    return w + (((1.0 - w) - hz) + z * p)


def _reduced(x, n):
    """x - n pi/2 (floats or arrays), n the nearest integer to x / (pi/2) as a float."""
    return ((x - n * _PIO2_1) - n * _PIO2_2) - n * _PIO2_2T


def sin_cos(x: float) -> tuple[float, float]:
    """(sin x, cos x) of the angle ``x`` (rad)."""
    if x != x or x in (math.inf, -math.inf):
        return math.nan, math.nan
    if abs(x) > _REDUCE_MAX:
        x = math.fmod(x, _TWO_PI)
    n = math.floor(x * _INV_PIO2 + 0.5)
    r = _reduced(x, float(n))
    s, c = _sin_poly(r), _cos_poly(r)
    q = n & 3
    if q == 0:
        return s, c
    if q == 1:
        return c, -s
    if q == 2:
        return -s, -c
    return -c, s


def sin(x: float) -> float:
    """Sine of ``x`` (rad)."""
    return sin_cos(x)[0]


def cos(x: float) -> float:
    """Cosine of ``x`` (rad)."""
    return sin_cos(x)[1]


def tan(x: float) -> float:
    """Tangent of ``x`` (rad): sin / cos, within about two ulps."""
    s, c = sin_cos(x)
    return s / c


def sin_cos_array(theta):
    """(sin, cos) of each angle of the float array ``theta`` (rad), as ``sin_cos``."""
    x = np.asarray(theta, float)
    big = np.abs(x) > _REDUCE_MAX
    with np.errstate(invalid="ignore"):          # inf and NaN: NaN, set below
        if big.any():
            x = np.where(big, np.fmod(x, _TWO_PI), x)
        n = np.floor(x * _INV_PIO2 + 0.5)
        r = _reduced(x, n)
    s, c = _sin_poly(r), _cos_poly(r)
    q = np.where(np.isfinite(n), n, 0.0).astype(np.int64) & 3
    sin = np.where(q == 0, s, np.where(q == 1, c, np.where(q == 2, -s, -c)))
    cos = np.where(q == 0, c, np.where(q == 1, -s, np.where(q == 2, -c, s)))
    if not np.isfinite(x).all():
        bad = ~np.isfinite(x)
        sin[bad] = np.nan
        cos[bad] = np.nan
    return sin, cos


def atan(x: float) -> float:
    """Arc tangent of ``x`` (rad, in [-pi/2, pi/2])."""
    if x != x:
        return x
    sign = -1.0 if x < 0.0 else 1.0
    x = abs(x)
    if x > 7.378697629483821e19:             # 2^66: atan is pi/2 to the last bit
        return sign * (_ATAN_HI[3] + _ATAN_LO[3])
    if x < 0.4375:
        i = -1
    elif x < 0.6875:
        i, x = 0, (2.0 * x - 1.0) / (2.0 + x)
    elif x < 1.1875:
        i, x = 1, (x - 1.0) / (x + 1.0)
    elif x < 2.4375:
        i, x = 2, (x - 1.5) / (1.0 + 1.5 * x)
    else:
        i, x = 3, -1.0 / x
    z = x * x
    w = z * z
    a = _AT
    s1 = z * (a[0] + w * (a[2] + w * (a[4] + w * (a[6] + w * (a[8] + w * a[10])))))
    s2 = w * (a[1] + w * (a[3] + w * (a[5] + w * (a[7] + w * a[9]))))
    if i < 0:
        return sign * (x - x * (s1 + s2))
    return sign * (_ATAN_HI[i] - ((x * (s1 + s2) - _ATAN_LO[i]) - x))


def atan2(y: float, x: float) -> float:
    """The angle (rad, in [-pi, pi]) of the point (x, y), as libm's atan2 for finite
    arguments and signed zeros."""
    if x != x or y != y:
        return math.nan
    if y == 0.0:
        if math.copysign(1.0, x) > 0.0:
            return y                             # +-0
        return math.copysign(_PI, y)
    if x == 0.0:
        return math.copysign(_PIO2, y)
    if x == 1.0:
        return atan(y)
    ratio = abs(y / x)
    if ratio > 1.152921504606847e18:             # 2^60
        z = _PIO2 + 0.5 * _PI_LO
    elif x < 0.0 and ratio < 8.673617379884035e-19:   # 2^-60
        z = 0.0
    else:
        z = atan(ratio)
    if x > 0.0:
        return z if y > 0.0 else -z
    return _PI - (z - _PI_LO) if y > 0.0 else (z - _PI_LO) - _PI


def asin(x: float) -> float:
    """Arc sine of ``x`` in [-1, 1] (rad); NaN outside."""
    if not -1.0 <= x <= 1.0:
        return math.nan
    return atan2(x, math.sqrt((1.0 - x) * (1.0 + x)))


def acos(x: float) -> float:
    """Arc cosine of ``x`` in [-1, 1] (rad, in [0, pi]); NaN outside."""
    if not -1.0 <= x <= 1.0:
        return math.nan
    return atan2(math.sqrt((1.0 - x) * (1.0 + x)), x)


def hypot(x: float, y: float) -> float:
    """sqrt(x^2 + y^2) (within an ulp), scaled where the squares would under- or overflow."""
    x, y = abs(x), abs(y)
    if x == math.inf or y == math.inf:
        return math.inf
    big = max(x, y)
    if big == 0.0 or big != big:
        return big if big == big else math.nan
    if 1e-150 < big < 1e150:
        return math.sqrt(x * x + y * y)
    e = math.frexp(big)[1]
    x, y = math.ldexp(x, -e), math.ldexp(y, -e)
    return math.ldexp(math.sqrt(x * x + y * y), e)


def dot(u, v) -> float:
    """u . v of two vectors of a few elements (arrays or lists), summed in order from the
    first (BLAS's ddot may sum in another order on another CPU)."""
    if u.__class__ is np.ndarray:
        u = u.tolist()
    if v.__class__ is np.ndarray:
        v = v.tolist()
    acc = u[0] * v[0]
    for i in range(1, len(u)):
        acc += u[i] * v[i]
    return acc


def norm(v) -> float:
    """Euclidean length of the vector ``v``: sqrt(v . v), summed in order."""
    return math.sqrt(dot(v, v))


def power(x: float, y: float) -> float:
    """x**y: by repeated squaring for an integral |y| <= 64 (so 2**3 is 8 exactly), sqrt for
    y = 1/2, else exp(y log |x|) (relative error about |y log x| ulps), negative for a
    negative x and an odd integral y; NaN for x < 0 and a non-integral y, or a NaN argument.
    Results that overflow are inf, those that underflow 0."""
    if y != y or x != x:
        return math.nan
    if y == 0.0:
        return 1.0
    if x == 0.0:
        return 0.0 if y > 0.0 else math.inf
    integral = abs(y) != math.inf and y == math.floor(y)
    if integral and abs(y) <= 64.0:
        n, base, acc = int(abs(y)), x, 1.0
        while n:
            if n & 1:
                acc *= base
            base *= base
            n >>= 1
        if y > 0.0:
            return acc
        return 1.0 / acc if acc != 0.0 else math.copysign(math.inf, acc)
    if x < 0.0 and not integral:
        return math.nan
    if y == 0.5:
        return math.sqrt(x)
    if abs(x) == 1.0:
        magnitude = 1.0
    elif abs(y) == math.inf:
        magnitude = math.inf if (abs(x) > 1.0) == (y > 0.0) else 0.0
    else:
        magnitude = exp.py_func(y * log.py_func(abs(x)))
    odd = integral and abs(y) < 2.0 ** 53 and int(y) % 2 == 1
    return -magnitude if x < 0.0 and odd else magnitude


def row_norms(x):
    """Euclidean length of each row of ``x`` (m, d): the squares added column by column, in
    order (the same bits on every CPU; np.linalg.norm(x, axis=1)'s values, for fewer than 8
    columns)."""
    acc = x[:, 0] * x[:, 0]
    for j in range(1, x.shape[1]):
        acc += x[:, j] * x[:, j]
    return np.sqrt(acc, out=acc)
