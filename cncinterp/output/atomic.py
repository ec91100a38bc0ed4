"""Output files that appear whole or not at all.

    with atomic_output("traj.csv") as f:   # binary handle; the file is replaced on success
        f.write(data)
"""

from __future__ import annotations

import os
import signal
import tempfile
from contextlib import contextmanager
from pathlib import Path

#: The temporary files being written now, as (pid, path): what a process that must end at
#: once removes (``remove_temporary_files``).
_WRITING: set = set()


def remove_temporary_files():
    """Remove the temporary files this process is writing (for an exit that skips the
    ``atomic_output`` blocks, os._exit on a signal); the targets stay as they were."""
    for pid, tmp in list(_WRITING):
        if pid == os.getpid():
            try:
                os.unlink(tmp)
            except OSError:
                pass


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
        _WRITING.discard(entry)
        os.replace(tmp, path)
    except BaseException:
        _WRITING.discard(entry)
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise
