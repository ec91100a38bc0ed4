"""Kernels that numba compiles only once a program turns out to need it.

numba's import and its first call of any kernel (which loads numba's tables and, through
them, scipy.linalg) take about 0.5 s of CPU with the cache warm: more than the whole plan of
a short program. A ``@kernel`` function is ``numba.njit(cache=True)``'s kernel, compiled (or
loaded from numba's cache) when first called. After ``python_first()`` (the CLI calls it for
a short program) the kernels run as plain Python until they have spent ``BUDGET_S`` of CPU
time (s) in Python or a call's first array has more than ``MAX_ROWS`` rows, and compiled from
then on. Both give the same bits: the kernels use only what Python and numba compute alike
(IEEE arithmetic, libm, no sums that numpy would take pairwise); tests/test_jit.py plans the
samples both ways.

    from .jit import kernel

    @kernel
    def f(x, out): ...      # called as before; nested kernel calls stay inside numba

The environment variable ``CNCINTERP_KERNELS`` pins one mode: ``python`` or ``compiled``.
"""

from __future__ import annotations

import os
import time

#: Python-phase budget: CPU time (s) of top-level kernel calls before compiling.
BUDGET_S = 0.25
#: A call whose first array has more rows than this is run compiled.
MAX_ROWS = 8000


class _State:
    pinned = os.environ.get("CNCINTERP_KERNELS", "") in ("python", "compiled")
    compiled = os.environ.get("CNCINTERP_KERNELS", "") != "python"
    spent = 0.0              # s of CPU in top-level kernel calls run as Python
    depth = 0                # > 0 inside a kernel running as Python
    numba = False            # whether a kernel has been handed to numba (its start-up paid)


def python_first():
    """Run the kernels as Python until the budget is spent (unless pinned, or numba is
    already in use)."""
    if not _State.pinned and not _State.numba and _State.spent <= BUDGET_S:
        _State.compiled = False


def compiled() -> bool:
    """Whether the kernels run compiled now."""
    return _State.compiled


def _rows(args) -> int:
    """Rows of the first array argument (the kernels' first array is the one they loop
    over; an output buffer after it may be larger)."""
    return next((len(a) for a in args if getattr(a, "ndim", 0)), 0)


class Kernel:
    """A function run as Python or by numba (see the module docstring); ``py_func`` is the
    Python function, ``dispatcher`` numba's (created, and numba imported, on first use).
    ``python`` (default ``py_func``) is what the Python phase runs: a numpy twin where the
    loop would be slow as Python, giving the same results."""

    def __init__(self, func, python=None):
        self.py_func = func
        self.python = python or func
        self._dispatcher = None
        self.__name__, self.__qualname__ = func.__name__, func.__qualname__
        self.__doc__, self.__module__ = func.__doc__, func.__module__
        self.__wrapped__ = func

    @property
    def dispatcher(self):
        if self._dispatcher is None:
            from numba import njit
            _State.numba = True
            self._dispatcher = njit(cache=True)(self.py_func)
        return self._dispatcher

    @property
    def _numba_type_(self):
        """What numba sees where a compiled kernel calls this one: its dispatcher."""
        return self.dispatcher._numba_type_

    def __call__(self, *args):
        if _State.compiled:
            return (self._dispatcher or self.dispatcher)(*args)
        if _State.depth:
            return self.py_func(*args)
        if not _State.pinned and (_State.spent > BUDGET_S or _rows(args) > MAX_ROWS):
            _State.compiled = True
            return self.dispatcher(*args)
        t0 = time.process_time()
        _State.depth += 1
        try:
            return self.python(*args)
        finally:
            _State.depth -= 1
            _State.spent += time.process_time() - t0


def kernel(func=None, *, python=None):
    """Decorator: ``func`` as a :class:`Kernel`; ``@kernel(python=twin)`` gives its Python
    phase a numpy twin."""
    if func is None:
        return lambda f: Kernel(f, python)
    return Kernel(func, python)
