"""Output files that appear whole or not at all.

    with atomic_output("traj.csv") as f:   # binary handle; the file is replaced on success
        f.write(data)
"""

from __future__ import annotations

import os
import signal
import tempfile
import threading
from contextlib import contextmanager
from pathlib import Path

#: The temporary files being written now, as (pid, path): what a process that must end at
#: once removes (``exit_now``).
_WRITING: set = set()
#: Held while a temporary file is created and noted in _WRITING, put in place or removed and
#: dropped from it, and by ``exit_now`` until the process ends: an exit from another thread
#: (the CLI's signal timer) never falls between a file and its note.
_LOCK = threading.Lock()


def exit_now(code: int):
    """End the process at once (os._exit, skipping the ``atomic_output`` blocks) with exit
    ``code``, the temporary files it is writing removed first and the targets as they were;
    no temporary file is created, put in place or removed meanwhile."""
    _LOCK.acquire()
    for pid, tmp in list(_WRITING):
        if pid == os.getpid():
            try:
                os.unlink(tmp)
            except OSError:
                pass
    os._exit(code)


@contextmanager
def atomic_output(path: str | Path):
    """Binary file handle that replaces ``path`` only when the block succeeds; on an error the
    temporary file is removed and nothing is left behind. A symbolic link is followed (its
    target is replaced); a path that is not a regular file (/dev/null, a FIFO) is written to
    directly, as there is nothing there to leave half-written."""
    if os.path.exists(path) and not os.path.isfile(path):
        # /dev/stdout into a pipe resolves to a name that is not in the file system: open
        # the path as given
        with open(path, "wb") as f:
            yield f
        return
    path = Path(os.path.realpath(path))
    # A signal between creating the file and entering the try below would leave it behind:
    # SIGINT and SIGTERM wait until the try is entered.
    held = {signal.SIGINT, signal.SIGTERM}
    masked = hasattr(signal, "pthread_sigmask")
    old = signal.pthread_sigmask(signal.SIG_BLOCK, held) if masked else None
    with _LOCK:
        try:
            fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
        except BaseException:
            if masked:
                signal.pthread_sigmask(signal.SIG_SETMASK, old)
            raise
        entry = (os.getpid(), tmp)
        _WRITING.add(entry)
    try:
        if masked:
            signal.pthread_sigmask(signal.SIG_SETMASK, old)
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)  # the mode an ordinary new file gets, not mkstemp's 0600
        with os.fdopen(fd, "wb", buffering=1 << 20) as f:
            yield f
        with _LOCK:
            os.replace(tmp, path)
            _WRITING.discard(entry)
    except BaseException:
        with _LOCK:
            try:
                os.unlink(tmp)
            except FileNotFoundError:
                pass
            _WRITING.discard(entry)
        raise
