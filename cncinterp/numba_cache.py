"""Whether numba's cache holds a kernel, told without importing numba (0.25 s of CPU).

    missing(functions)      # those of the Python functions whose cache index is absent or stale

After an install numba's cache is empty, and compiling every kernel takes 15-45 s of CPU, so
the kernels' Python phase (jit.py) runs on much longer then. numba keeps one index file per
function, ``<module>.<qualname>-<first line>.py<XY><abiflags>.nbi``, in the first of these
folders that it can write to (numba.core.caching's locators): ``NUMBA_CACHE_DIR`` (in a
subfolder named after the source folder and the SHA-1 of its path), the ``__pycache__``
beside the source, the user's cache folder (``~/.cache/numba`` on Linux, in the same kind of
subfolder). The index, pickled, holds the SHA-256 of the source it was made from (numba's
freshness stamp): an index of another source is stale. These are numba's internals (0.68):
tests/test_jit.py checks the path against numba's own. Where the locators are overridden
(``NUMBA_CACHE_LOCATOR_CLASSES``) every index counts as present. An index made on another CPU or by another numba version (its version is not
checked: importlib.metadata alone takes 0.3 s to import) counts as present too: numba then
compiles as before.
"""

from __future__ import annotations

import hashlib
import os
import sys
from functools import cache


def missing(functions) -> list:
    """The functions of ``functions`` whose numba cache index is absent or stale."""
    if os.environ.get("NUMBA_CACHE_LOCATOR_CLASSES"):
        return []
    return [f for f in functions
            if not _fresh(index_path(f), _source_digest(f.__code__.co_filename))]


def index_path(func) -> str:
    """The path of the cache index numba would use for ``func`` (a Python function)."""
    source = os.path.abspath(func.__code__.co_filename)
    folder = os.path.dirname(source)
    module = os.path.splitext(os.path.basename(source))[0]
    base = f"{module}.{func.__qualname__}".replace("<", "").replace(">", "")
    name = (f"{base}-{func.__code__.co_firstlineno}.py{sys.version_info[0]}"
            f"{sys.version_info[1]}{getattr(sys, 'abiflags', '')}.nbi")
    sub = f"{os.path.basename(folder)}_{hashlib.sha1(folder.encode()).hexdigest()}"
    if os.environ.get("NUMBA_CACHE_DIR"):
        return os.path.join(os.environ["NUMBA_CACHE_DIR"], sub, name)
    tree = os.path.join(folder, "__pycache__")
    if os.access(tree if os.path.isdir(tree) else folder, os.W_OK):
        return os.path.join(tree, name)
    return os.path.join(_user_cache(), sub, name)


def _user_cache() -> str:
    """numba's user-wide cache folder (appdirs' user_cache_dir("numba"))."""
    if sys.platform == "darwin":
        return os.path.expanduser("~/Library/Caches/numba")
    return os.path.join(os.environ.get("XDG_CACHE_HOME") or os.path.expanduser("~/.cache"),
                        "numba")


def _fresh(path, digest) -> bool:
    """Whether the index at ``path`` is one for the source of SHA-256 ``digest`` (its
    pickled stamp holds those 32 bytes as they are)."""
    try:
        with open(path, "rb") as f:
            return digest in f.read()
    except OSError:
        return False


@cache
def _source_digest(path) -> bytes:
    try:
        with open(path, "rb") as f:
            return hashlib.sha256(f.read()).digest()
    except OSError:
        return b""
