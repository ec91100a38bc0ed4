"""The process policy of planning: one process or two (a fork of the front), by the
program's size, the CPUs usable and how busy the machine is; the CSV text's own thread; and
whether a short program starts with the kernels run as Python (jit.python_first)."""

from __future__ import annotations

import os
import sys

import click

from .exits import Failure

#: Programs up to this size (bytes) start with the kernels run as Python (jit.python_first).
SHORT_PROGRAM_BYTES = 4096


def processes(program, choice) -> int:
    """How many processes plan ``program`` (--processes ``choice``): auto gives two for a
    program over SHORT_PROGRAM_BYTES (a file's size; for stdin, the bytes waiting when plan
    began: short_program) on Linux where two CPUs are ours and another is free, else one."""
    if not sys.platform.startswith("linux"):
        if choice == "2":
            raise Failure("--processes 2 needs Linux (fork, memfd, SEQPACKET sockets)")
        return 1
    if choice != "auto":
        return int(choice)
    if program == "-":
        size = click.get_current_context().meta.get("stdin_bytes")
    else:
        size = os.path.getsize(program) if os.path.isfile(program) else None
    if size is None or size <= SHORT_PROGRAM_BYTES:
        return 1
    from ..output.rows import usable_cpus

    return 2 if usable_cpus() >= 2 and not busy() else 1


def busy() -> bool:
    """Whether other tasks keep every CPU of ours but one busy when plan starts: a second
    process, or the CSV text's thread, would then only add CPU time."""
    from ..output.rows import usable_cpus

    return others_running() >= usable_cpus() - 1


def others_running() -> int:
    """Tasks running or runnable on this machine now besides this one (/proc/loadavg's
    fourth field, which counts this process): where they keep the other CPUs busy, a second
    process would only add the hand-over's CPU time."""
    try:
        with open("/proc/loadavg") as f:
            return int(f.read().split()[3].split("/")[0]) - 1
    except (OSError, IndexError, ValueError):
        return 0


def short_program(stream, size):
    """Let a program of ``size`` bytes run its kernels as Python first (jit.python_first): a
    short one then plans without numba's start-up. For stdin (``size`` None) the bytes
    already waiting stand for the size: up to SHORT_PROGRAM_BYTES + 1 of them are peeked (a
    CAM pipeline's long program is then planned compiled, in two processes)."""
    if size is None and hasattr(stream, "peek"):
        size = len(stream.peek(SHORT_PROGRAM_BYTES + 1))
        click.get_current_context().meta["stdin_bytes"] = size
    if size is None or size <= SHORT_PROGRAM_BYTES:
        from ..jit import python_first
        python_first()
