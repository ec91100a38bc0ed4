"""How a command ends: its exit code, and the signals that end it early.

Exit codes: 0 done, 1 a failure of cncinterp itself (``Internal``), 2 bad input or an output
that cannot be written (``Failure``: one line on stderr), 130 interrupted (SIGINT), 143
terminated (SIGTERM). ``main``, the command group (class ``Cli``), turns each into its code;
a signal is only noted (``on_signal``) and raised where the work checks for it
(``check_signals``: the line reader, the output's writes), so that output files are cleaned
up, or after SIGNAL_GRACE_S s the process ends at once (``end_now``).
"""

from __future__ import annotations

import signal
import sys

import click


class Failure(click.ClickException):
    exit_code = 2

    def show(self, file=None):
        click.echo(self.message, err=True)


class Internal(click.ClickException):
    """A failure of cncinterp itself, not of its input (exit code 1)."""

    exit_code = 1

    def show(self, file=None):
        click.echo(self.message, err=True)


class Terminated(BaseException):
    """SIGTERM, raised where the program is so that output files are cleaned up as on
    SIGINT."""


#: Signals received. The handler only notes them: an exception raised in it could land in a
#: C callback (numba compiling a kernel calls back into Python), which drops it and leaves
#: the compiler half torn down. The line reader and the output's writes raise it instead.
signalled: list = []


#: Seconds a noted signal may wait for the next check (a chunk's work) before the process
#: ends at once (``end_now``): the main thread can be where no check comes for longer
#: (importing numba and loading its kernels, a long compiled call).
SIGNAL_GRACE_S = 0.5
#: Whether a noted signal may end the process at once (while Cli.main runs the command).
end_armed: list = []


def on_signal(signum, frame):
    signalled.append(signum)
    if end_armed and len(signalled) == 1:
        import threading
        timer = threading.Timer(SIGNAL_GRACE_S, end_now, (signum,))
        timer.daemon = True
        timer.start()


def end_now(signum):
    """End the process with the signal's exit code if the signal noted SIGNAL_GRACE_S ago
    has not ended it yet: its temporary output files removed (the targets stay as they
    were), a forked front's child killed with it (PR_SET_PDEATHSIG)."""
    if not end_armed:
        return
    from ..output.atomic import exit_now

    exit_now(143 if signum == signal.SIGTERM else 130)


class Interruptible:
    """A binary output stream whose writes first raise a signal noted by ``on_signal``."""

    def __init__(self, stream):
        self._stream = stream

    def write(self, data):
        check_signals()
        return self._stream.write(data)

    def __getattr__(self, name):
        return getattr(self._stream, name)


def check_signals():
    """Raise what a received SIGTERM (``Terminated``) or SIGINT (KeyboardInterrupt) means."""
    if signalled:
        raise Terminated() if signalled[0] == signal.SIGTERM else KeyboardInterrupt()


class Cli(click.Group):
    """The command group; turns signals into the shell's exit codes (130, 143)."""

    def main(self, args=None, prog_name=None, complete_var=None, standalone_mode=True,
             **extra):
        if not standalone_mode:
            return super().main(args, prog_name, complete_var, False, **extra)
        signalled.clear()
        end_armed.append(True)
        previous = signal.signal(signal.SIGTERM, on_signal)
        previous_int = signal.getsignal(signal.SIGINT)
        if previous_int is signal.default_int_handler:
            signal.signal(signal.SIGINT, on_signal)
        try:
            rc = super().main(args, prog_name, complete_var, False, **extra)
        except click.ClickException as exc:
            exc.show()
            sys.exit(exc.exit_code)
        except (click.Abort, KeyboardInterrupt):
            sys.exit(130)
        except Terminated:
            sys.exit(143)
        finally:
            end_armed.clear()
            signal.signal(signal.SIGTERM, previous)
            signal.signal(signal.SIGINT, previous_int)
        sys.exit(rc if isinstance(rc, int) else 0)


@click.group(cls=Cli, context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(package_name="cncinterp")
def main():
    """cncinterp: time-optimal, limit-exact servo trajectories from G-code."""
