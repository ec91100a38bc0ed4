"""How a command ends (cncinterp/cli/exits.py): SIGTERM and SIGINT end it with the shell's
exit codes (143, 130), soon, and with no output file or temporary file left behind."""

import subprocess
import sys

import pytest


def _long_program(path):
    path.write_text("G21 G90 G1 F6000\n" + "".join(f"X{(i % 2) * 20} Y{i * 0.01:.2f}\n"
                                                   for i in range(1, 20000)) + "M2\n")


def test_signals_exit_with_the_shell_codes_and_leave_no_file(tmp_path):
    import signal
    import time

    prog = tmp_path / "long.nc"
    _long_program(prog)
    for sig, code in ((signal.SIGTERM, 143), (signal.SIGINT, 130)):
        out = tmp_path / "t.csv"
        # a shell's background job inherits SIGINT ignored: give the child the default
        proc = subprocess.Popen([sys.executable, "-m", "cncinterp.cli", "plan", str(prog), "-o",
                                 str(out), "-q"], stderr=subprocess.PIPE,
                                preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
        deadline = time.time() + 120
        while time.time() < deadline and not any(p.name.startswith(".t.csv.")
                                                 for p in tmp_path.iterdir()):
            time.sleep(0.05)
        proc.send_signal(sig)
        _, err = proc.communicate(timeout=180)
        assert proc.returncode == code, err
        assert b"Traceback" not in err
        assert sorted(p.name for p in tmp_path.iterdir()) == ["long.nc"]


def test_a_signal_is_raised_at_the_next_line_or_write():
    """The handler only notes the signal: raised inside numba's compiler (which calls back
    into Python from C) the exception was dropped ("Exception ignored on calling ctypes
    callback function") and a CI run planned the whole program and exited 0. The line reader
    and the output's writes raise it instead."""
    import io
    import signal

    from cncinterp.cli import exits, streams

    for sig, exc in ((signal.SIGTERM, exits.Terminated), (signal.SIGINT, KeyboardInterrupt)):
        exits.signalled.clear()
        exits.on_signal(sig, None)                 # notes it, raises nothing
        with pytest.raises(exc):
            list(streams.program_lines(io.BytesIO(b"G1 X1 F60\nM2\n"), "p.nc", None))
        with pytest.raises(exc):
            exits.Interruptible(io.BytesIO()).write(b"row\n")
    exits.signalled.clear()
    assert list(streams.program_lines(io.BytesIO(b"G1 X1 F60\n"), "p.nc", None)) == \
        [(1, "G1 X1 F60")]


@pytest.mark.parametrize("processes", ["1", "2"])
@pytest.mark.parametrize("sig_code", [("SIGTERM", 143), ("SIGINT", 130)])
@pytest.mark.parametrize("program", ["G1 X100 F1\nM2\n", "G1 X1 F600\nG4 P100000\nM2\n"],
                         ids=["slow move", "long dwell"])
def test_a_signal_inside_a_long_move_stops_the_plan_within_a_second(tmp_path, processes,
                                                                    sig_code, program):
    """One slow move of 6000 s (6 M servo ticks, planned in pieces), or a dwell of 1e5 s
    (1e8 ticks at rest, written in pieces): the signal, sent once the rows are being
    written, ends the plan within 1 s in either process layout, with the shell's exit code,
    no temporary file and the previous output as it was."""
    import signal
    import time

    sig, code = getattr(signal, sig_code[0]), sig_code[1]
    prog = tmp_path / "slow.nc"
    prog.write_text(program)
    out = tmp_path / "t.csv"
    out.write_bytes(b"previous output\n")
    proc = subprocess.Popen([sys.executable, "-m", "cncinterp.cli", "plan", str(prog), "-o",
                             str(out), "-q", "--preset", "router1k", "--processes", processes],
                            stderr=subprocess.PIPE,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    deadline = time.time() + 60
    while time.time() < deadline and proc.poll() is None and not any(
            p.name.startswith(".t.csv.") and p.stat().st_size > 0 for p in tmp_path.iterdir()):
        time.sleep(0.02)
    sent = time.monotonic()
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=60)
    took = time.monotonic() - sent
    assert proc.returncode == code, err
    assert took < 1.0, took
    assert b"Traceback" not in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["slow.nc", "t.csv"]
    assert out.read_bytes() == b"previous output\n"


def test_a_signal_where_no_check_comes_ends_the_process_after_the_grace(tmp_path):
    """Where the main thread does not reach a signal check (numba's import and cache loading,
    a long compiled call: here a sleep), the noted signal ends the process SIGNAL_GRACE_S
    later: exit 143, the temporary file removed, the previous output as it was."""
    import signal
    import time

    out = tmp_path / "t.csv"
    out.write_bytes(b"previous output\n")
    script = ("import signal, sys, time\n"
              "from cncinterp.cli import exits\n"
              "from cncinterp.output.atomic import atomic_output\n"
              "exits.end_armed.append(True)\n"
              "signal.signal(signal.SIGTERM, exits.on_signal)\n"
              f"with atomic_output({str(out)!r}) as f:\n"
              "    f.write(b'partial')\n"
              "    print('writing', flush=True)\n"
              "    time.sleep(30)\n")
    proc = subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.PIPE)
    assert proc.stdout.readline() == b"writing\n"
    assert any(p.name.startswith(".t.csv.") for p in tmp_path.iterdir())
    sent = time.monotonic()
    proc.send_signal(signal.SIGTERM)
    assert proc.wait(timeout=30) == 143
    assert time.monotonic() - sent < 1.0
    assert sorted(p.name for p in tmp_path.iterdir()) == ["t.csv"]
    assert out.read_bytes() == b"previous output\n"


#: The child of the next test: planted at one of atomic_output's steps (argv[1]: just after
#: the temporary file's creation, before its replacing the target, before its removal after
#: an error), the signal timer's exit (exits.end_now) starts in another thread, the step
#: held 0.3 s.
_AT_A_STEP = """import os, signal, sys, tempfile, threading, time
from cncinterp.cli import exits
from cncinterp.output import atomic
exits.end_armed.append(True)
step, out = sys.argv[1:3]
module, name = {"create": (tempfile, "mkstemp"), "replace": (os, "replace"),
                "remove": (os, "unlink")}[step]
real = getattr(module, name)
def held(*args, **kwargs):
    done = real(*args, **kwargs) if step == "create" else None     # the file exists now
    if not held.fired:
        held.fired = True
        threading.Thread(target=exits.end_now, args=(signal.SIGTERM,)).start()
        time.sleep(0.3)
    return done if step == "create" else real(*args, **kwargs)
held.fired = False
setattr(module, name, held)
try:
    with atomic.atomic_output(out) as f:
        f.write(b"new output\\n")
        if step == "remove":
            raise RuntimeError("the block fails")
except RuntimeError:
    pass
time.sleep(10)
"""


_OLD, _NEW = b"previous output\n", b"new output\n"


@pytest.mark.parametrize("step, left", [("create", (_OLD, _NEW)), ("replace", (_NEW,)),
                                        ("remove", (_OLD,))])
def test_the_signal_timers_exit_leaves_no_temporary_file_at_any_step(tmp_path, step, left):
    """The timer's exit waits for atomic_output's step in hand: a temporary file created but
    not yet noted, or dropped from the note but not yet put in place or removed, was left
    behind. The exit code is the signal's; the target is as it was, or whole and new (after
    the creation, the block may finish before the waiting exit takes the lock)."""
    out = tmp_path / "t.csv"
    out.write_bytes(_OLD)
    proc = subprocess.run([sys.executable, "-c", _AT_A_STEP, step, str(out)], timeout=60,
                          check=False)
    assert proc.returncode == 143
    assert sorted(p.name for p in tmp_path.iterdir()) == ["t.csv"]
    assert out.read_bytes() in left
