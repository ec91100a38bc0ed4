"""Kernels that numba compiles only once a program turns out to need it.

numba's import and its tables (``_load_numba``) take about 0.25 s of CPU, and each kernel
some ms more to load from numba's cache at its first call: more than the whole plan of a
short program. A ``@kernel`` function is ``numba.njit(cache=True)``'s kernel, compiled (or
loaded from numba's cache) when first called. After ``python_first()`` (the CLI calls it for
a short program) the kernels run as plain Python until they have spent ``BUDGET_S`` of CPU
time (s), and compiled from then on: a CPU-time timer stops the call that runs over, puts
back the arrays it was given and runs it compiled, so a long program loses at most the budget.
Both give the same bits: the kernels use only what Python and numba compute alike (IEEE
arithmetic, square roots, portable_math's exp and log, no sums that numpy would take
pairwise; not libm's transcendental functions nor numpy's, whose last bit depends on the
CPU); tests/test_jit.py plans the samples both ways.

    from .jit import kernel

    @kernel
    def f(x, out): ...      # called as before; nested kernel calls stay inside numba

Where numba's cache lacks kernels imported so far (numba_cache.py: after an install, or a
change of the source), compiling them costs about ``COMPILE_S`` each (15-45 s of CPU for all),
so the budget grows to a third of that, up to ``COLD_BUDGET_S`` (``cold_budget``);
``python_first(cold_only=True)`` starts the Python phase only then (a command whose kernels
are cheap to load compiled, when cached, starts compiled).

The environment variable ``CNCINTERP_KERNELS`` pins one mode: ``python`` or ``compiled``.
The Python phase needs the main thread and ``signal.setitimer`` (POSIX); elsewhere kernels
run compiled.
"""

from __future__ import annotations

import os
import signal
import threading
import time

import numpy as np

#: Python-phase budget: CPU time (s) of top-level kernel calls before compiling
#: (samples/circle.nc took 2.27 s of CPU compiled at once, 1.18 s with it, 7d40dee).
BUDGET_S = 0.15
#: CPU time (s) numba takes to compile one kernel into its cache, about (20-35 s for the 58
#: here, on a loaded machine); the Python phase may spend ``COLD_SHARE`` of what compiling
#: the kernels numba's cache lacks would cost, at most ``COLD_BUDGET_S``: a run that turns
#: out long loses at most that much.
COMPILE_S = 0.45
COLD_SHARE = 1.0 / 3.0
COLD_BUDGET_S = 6.0


class _State:
    pinned = os.environ.get("CNCINTERP_KERNELS", "") in ("python", "compiled")
    compiled = os.environ.get("CNCINTERP_KERNELS", "") != "python"
    spent = 0.0              # s of CPU in top-level kernel calls run as Python
    budget = BUDGET_S        # s of CPU the Python phase may spend
    cold = False             # numba's cache lacked a kernel when the Python phase began
    depth = 0                # > 0 inside a kernel running as Python
    armed = False            # the budget timer may stop the running kernel
    numba = False            # whether a kernel has been handed to numba (its start-up paid)


class _OverBudget(BaseException):
    """Raised by the budget timer inside a kernel running as Python."""


def _on_timer(signum, frame):
    if _State.armed:
        _State.armed = False
        raise _OverBudget()


def python_first(cold_only=False):
    """Run the kernels as Python until the budget is spent: ``BUDGET_S``, more where
    numba's cache lacks kernels (``cold_budget``); with ``cold_only``, only then. Nothing
    changes where the mode is pinned, numba is in use already, or no timer can stop a kernel
    here."""
    if _State.pinned or _State.numba or not hasattr(signal, "setitimer") or \
            threading.current_thread() is not threading.main_thread():
        return
    budget = cold_budget()
    cold = budget > BUDGET_S
    if (cold_only and not cold) or _State.spent >= budget:
        return
    signal.signal(signal.SIGVTALRM, _on_timer)
    _State.compiled, _State.budget, _State.cold = False, budget, cold


def ran_cold() -> bool:
    """Whether the Python phase began with numba's cache cold and no kernel has been
    compiled since (so the cache is cold still)."""
    return _State.cold and not _State.numba


def cold_budget() -> float:
    """The Python phase's budget (s of CPU) for the kernels of cncinterp's imported so far:
    ``COLD_SHARE`` of ``COMPILE_S`` for each that numba's cache lacks (or holds a stale
    index for: numba_cache.py), within ``BUDGET_S`` .. ``COLD_BUDGET_S``. A kernel that no
    run of this program calls may be missing for good; it counts for little."""
    from .numba_cache import missing

    n = len(missing([k.py_func for k in _KERNELS if k.__module__.startswith("cncinterp.")]))
    return min(COLD_BUDGET_S, max(BUDGET_S, COLD_SHARE * COMPILE_S * n))


def load_numba():
    """Import numba and load its tables now if the kernels run compiled (a process about to
    fork does, so that its child inherits them)."""
    if _State.compiled and not _State.numba:
        _load_numba()


def preload(*modules, skip=()):
    """Load from numba's cache the kernels of ``modules`` that Python calls (those no other
    kernel calls), but for those named in ``skip``, each signature cached for this CPU, as
    their first calls would: a process that would idle until its first input does it then.
    It reads numba's cache index, an internal: if numba's internals differ, it loads
    nothing."""
    if not _State.compiled:
        return
    load_numba()
    kernels = {k.py_func.__name__: k for m in modules for k in vars(m).values()
               if isinstance(k, Kernel) and k.__module__ == m.__name__}
    called = {name for k in kernels.values() for name in _names(k.py_func.__code__)}
    try:
        for name, k in kernels.items():
            if name in called or name in skip:
                continue
            d = k.dispatcher
            here = d.targetctx.codegen().magic_tuple()
            for key in d._cache._cache_file._load_index():
                if key[1] == here:
                    d.compile(key[0])
    except (AttributeError, TypeError, IndexError):
        return


def _names(code) -> set:
    """The global names ``code`` and the functions defined in it use."""
    names = set(code.co_names)
    for const in code.co_consts:
        if hasattr(const, "co_names"):
            names |= _names(const)
    return names


def compiled() -> bool:
    """Whether the kernels run compiled now."""
    return _State.compiled


class Kernel:
    """A function run as Python or by numba (see the module docstring); ``py_func`` is the
    Python function, ``dispatcher`` numba's (created, and numba imported, on first use).
    ``python`` (default ``py_func``) is what the Python phase runs: a numpy twin where the
    loop would be slow as Python, giving the same results."""

    def __init__(self, func, python=None, nogil=False):
        self.py_func = func
        self.python = python or func
        self.nogil = nogil
        self._dispatcher = None
        self.__name__, self.__qualname__ = func.__name__, func.__qualname__
        self.__doc__, self.__module__ = func.__doc__, func.__module__
        self.__wrapped__ = func
        _KERNELS.append(self)

    @property
    def dispatcher(self):
        if self._dispatcher is None:
            if not _State.numba:
                _load_numba()
            from numba import njit
            self._dispatcher = njit(cache=True, nogil=self.nogil)(self.py_func)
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
        if _State.pinned:
            return self._timed(args, None)
        saved = [(a, a.copy()) for a in _writable_arrays(args)]
        try:
            return self._timed(args, _State.budget - _State.spent)
        except _OverBudget:
            _settle(0.0, 0.0)
            for a, copy in saved:
                np.copyto(a, copy)
            _State.compiled = True
            return self.dispatcher(*args)

    def _timed(self, args, limit):
        """``python(*args)`` counted in the budget; with a ``limit`` (s), stopped by
        _OverBudget once it has run that long."""
        t0 = time.process_time()
        try:
            _State.depth = 1
            if limit is not None:
                if limit <= 0.0:
                    raise _OverBudget()
                _State.armed = True
                signal.setitimer(signal.ITIMER_VIRTUAL, limit)
            return self.python(*args)
        finally:
            _settle(t0, time.process_time())


def _writable_arrays(args):
    """The writeable arrays among ``args``, those inside tuples and lists included (a kernel
    may take its state packed, as simulate's ``run_loop`` does): what a call stopped midway
    may have changed."""
    for a in args:
        if isinstance(a, np.ndarray):
            if a.flags.writeable:
                yield a
        elif isinstance(a, (tuple, list)):
            yield from _writable_arrays(a)


#: Every Kernel created, in order.
_KERNELS: list = []


class _ScipyLinalgAbsent:
    """Import hook that fails ``import scipy.linalg`` (and its submodules) while installed."""

    @staticmethod
    def find_spec(name, path=None, target=None):
        if name == "scipy.linalg" or name.startswith("scipy.linalg."):
            raise ImportError("scipy.linalg is not loaded for numba's BLAS probe")
        return None


def _load_numba():
    """Import numba and load its tables, once. Loading them probes for BLAS by importing
    scipy.linalg (0.15-0.2 s of CPU, a quarter of numba's start-up) so that np.dot and its
    kin may call BLAS in compiled code; no kernel calls them, so unless scipy.linalg is
    loaded already the probe is answered "absent". Only numba's choice of its own loop over
    BLAS in such calls depends on it (np.convolve and np.correlate in other numba code of
    this process then take numba's loop); scipy.linalg imports as usual afterwards.
    numba's events around each call into LLVM (``_quiet_llvm_lock``) are turned off."""
    import sys

    from numba.core import entrypoints
    from numba.core.registry import cpu_target

    _quiet_llvm_lock()
    entrypoints.init_all()                # numba's extensions load as usual, first
    probe = "scipy.linalg" not in sys.modules
    if probe:
        sys.meta_path.insert(0, _ScipyLinalgAbsent)
    try:
        cpu_target.target_context.refresh()
    finally:
        if probe:
            sys.meta_path.remove(_ScipyLinalgAbsent)
    _State.numba = True


def _quiet_llvm_lock():
    """Unregister numba's callbacks on llvmlite's lock, which broadcast a "numba:llvm_lock"
    event at each of the hundreds of calls into LLVM that loading one kernel from the cache
    makes (a sixth of the load's time): they only time compilations (a dispatcher's
    ``timers`` metadata, 0 without them), for all numba code in this process. It reads
    llvmlite's list of callbacks, an internal: where that differs, nothing changes."""
    from llvmlite.binding import ffi

    try:
        callbacks = list(ffi.lib._lock._cblist)
    except AttributeError:
        return
    for acquire, release in callbacks:
        if getattr(acquire, "__module__", "") == "numba.core.base":
            ffi.unregister_lock_callback(acquire, release)


def _settle(t0, t1):
    """End a Python-phase call (also after _OverBudget cut its ``finally`` short): the
    timer off, depth 0, the CPU time from ``t0`` to ``t1`` (s) spent."""
    _State.armed = False
    if hasattr(signal, "setitimer"):
        signal.setitimer(signal.ITIMER_VIRTUAL, 0.0)
    _State.depth = 0
    _State.spent += t1 - t0


def kernel(func=None, *, python=None, nogil=False):
    """Decorator: ``func`` as a :class:`Kernel`; ``@kernel(python=twin)`` gives its Python
    phase a numpy twin; ``nogil=True`` compiles it to release the GIL while it runs (for a
    kernel that other threads may call once compiled: the Python phase is the main thread's)."""
    if func is None:
        return lambda f: Kernel(f, python, nogil)
    return Kernel(func, python, nogil)
