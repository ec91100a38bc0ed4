"""The pipeline's front in a second process (front_process.py): the same bytes and summary as
in one process, the program's errors as in one process, no child left behind, bounded
look-ahead."""

import io
import math
import os
import socket

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from cncinterp.path.budget import ToleranceBudget
from cncinterp.pipeline.front_process import _CACHES, ForkedFront, _Channel
from cncinterp.pipeline.planner import plan_program
from cncinterp.stream.errors import GCodeError
from cncinterp.timing.caps import SpeedCaps

from .conftest import lines_of

pytestmark = pytest.mark.skipif(not hasattr(os, "fork"), reason="needs os.fork")

HSM = os.path.join(os.path.dirname(__file__), "..", "samples", "hsm_pocket.nc")

#: Lines, arcs in two planes, a helix, a spline, a dwell before the first move, a stop, a
#: feed change and G64 blending: every kind of Stage1 output and of segment crosses over.
MIXED = """G21 G90 G17 G64 P0.05
G4 P0.2
G0 X0 Y0 Z0
G1 X5 F900
G3 X10 Y5 I0 J5.004
G1 Y10 F600
G2 X14 Y14 Z-1 I4 J0
G5 X20 Y14 I2 J2 P2 Q-2
M0
G18 G2 X24 Z-1 I2 K0
G17 G1 X0 Y0 F1200
M2
"""


def _plan(text, machine, processes, **kw):
    buf = io.BytesIO()
    summary = plan_program(lines_of(text), machine, buf if not kw.get("time_only") else None,
                           processes=processes, **kw)
    return buf.getvalue(), summary


def _no_children():
    with pytest.raises(ChildProcessError):
        os.waitpid(-1, os.WNOHANG)


@pytest.mark.parametrize("tolerance", [0.0, 0.05])
def test_two_processes_write_the_same_bytes_and_summary(xyz, tolerance):
    one = _plan(MIXED, xyz, 1, tolerance=tolerance)
    two = _plan(MIXED, xyz, 2, tolerance=tolerance)
    assert one[0] == two[0] and len(one[0]) > 10_000
    assert one[1] == two[1]
    _no_children()


def test_a_long_program_is_the_same_in_two_processes(xyz):
    with open(HSM) as f:
        text = f.read()
    one = _plan(text, xyz, 1, tolerance=0.02)
    two = _plan(text, xyz, 2, tolerance=0.02)
    assert one == two
    assert one[1]["nominal_increments"] > 10_000         # several messages crossed over


def test_time_only_is_the_same_in_two_processes(xyz):
    assert _plan(MIXED, xyz, 1, time_only=True)[1] == _plan(MIXED, xyz, 2, time_only=True)[1]


def test_the_programs_error_comes_back_as_in_one_process(xyz):
    bad = MIXED.replace("G1 Y10 F600", "G1 Y10 F600 Q")
    with pytest.raises(GCodeError) as one:
        _plan(bad, xyz, 1)
    with pytest.raises(GCodeError) as two:
        _plan(bad, xyz, 2)
    assert (two.value.line, two.value.message) == (one.value.line, one.value.message)
    _no_children()


def test_a_failure_of_the_caller_stops_the_child(xyz):
    """The observer raises at the first chunk: the child is killed and reaped."""
    def observer(pos, line):
        raise RuntimeError("stop here")

    with open(HSM) as f:
        text = f.read()
    with pytest.raises(RuntimeError, match="stop here"):
        plan_program(lines_of(text), xyz, io.BytesIO(), observer=observer, processes=2)
    _no_children()


def test_the_sender_waits_once_a_window_of_messages_is_unread():
    a, b = socket.socketpair(socket.AF_UNIX, socket.SOCK_SEQPACKET)
    sender, receiver = _Channel(a), _Channel(b)
    for i in range(_Channel.WINDOW):
        sender.send(("msg", i, np.arange(1000.0)))
    a.settimeout(0.2)
    with pytest.raises(TimeoutError):
        sender.send(("one too many", np.zeros(3)))
    got = receiver.receive()
    assert got[:2] == ("msg", 0) and np.array_equal(got[2], np.arange(1000.0))
    assert got[2].flags.writeable
    sender.close()
    receiver.close()


def test_the_front_stops_when_the_caller_does(xyz):
    """Closing the ForkedFront before reading to the end kills and reaps the child."""
    from cncinterp.pipeline.options import PlanOptions
    from cncinterp.timing.timeloss import TimeLoss

    with open(HSM) as f:
        text = f.read()
    front = ForkedFront(lines_of(text), xyz, TimeLoss(xyz), PlanOptions())
    next(iter(front.outputs()))
    front.close()
    _no_children()


_MOVE = st.tuples(st.sampled_from(["G1", "G2", "G3"]), st.integers(-20, 20),
                  st.integers(-20, 20), st.integers(200, 3000))


@settings(max_examples=int(os.environ.get("CNCINTERP_EXAMPLES", 12)) // 2 + 4, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(moves=st.lists(_MOVE, min_size=1, max_size=8),
       tolerance=st.sampled_from([0.0, 0.01, 0.1]))
def test_random_programs_are_the_same_in_two_processes(xyz, moves, tolerance):
    text = ["G21 G90 G17 G0 X0 Y0"]
    for code, x, y, feed in moves:
        arc = f" R{abs(x) + abs(y) + 5}" if code != "G1" else ""
        text.append(f"{code} X{x} Y{y}{arc} F{feed}")
    text = "\n".join(text + ["M2"])
    try:
        one = _plan(text, xyz, 1, tolerance=tolerance)
    except GCodeError as exc:
        with pytest.raises(GCodeError) as two:
            _plan(text, xyz, 2, tolerance=tolerance)
        assert two.value.message == exc.message
        return
    assert _plan(text, xyz, 2, tolerance=tolerance) == one


def test_the_command_in_two_processes(tmp_path):
    """plan --processes 2 writes plan --processes 1's bytes; a bad program gives one
    FILE:LINE line, exit code 2 and no output file."""
    from click.testing import CliRunner

    from cncinterp.cli import main

    with open(HSM) as f:
        text = f.read()
    program = tmp_path / "hsm.nc"
    program.write_text(text)
    runner = CliRunner()
    outs = []
    for n in ("1", "2"):
        out = tmp_path / f"p{n}.csv"
        result = runner.invoke(main, ["plan", str(program), "-o", str(out), "-q",
                                      "--processes", n])
        assert result.exit_code == 0, result.output
        outs.append(out.read_bytes())
    assert outs[0] == outs[1]
    lines = text.splitlines()
    lines[1500] += " Q"
    program.write_text("\n".join(lines))
    out = tmp_path / "bad.csv"
    result = runner.invoke(main, ["plan", str(program), "-o", str(out), "--processes", "2"])
    assert result.exit_code == 2
    assert result.output.strip().splitlines() == [f"{program}:1501: " +
                                                  result.output.split(":1501: ", 1)[1].strip()]
    assert not out.exists()
    _no_children()


def test_a_long_program_on_stdin_plans_in_two_processes(monkeypatch):
    """For stdin the bytes already waiting stand for the size: a long program's first 4 KB
    are there at once, a short one is all there is (and runs its kernels as Python first)."""
    import click

    from cncinterp import jit
    from cncinterp.cli import planning, policy

    called = []
    monkeypatch.setattr(jit, "python_first", lambda: called.append(True))
    monkeypatch.setattr(os, "sched_getaffinity", lambda pid: {0, 1}, raising=False)
    monkeypatch.setattr(policy, "others_running", lambda: 0)
    with open(HSM, "rb") as f:
        long_text = f.read()
    for data, processes, python_first in ((long_text, 2, []), (long_text[:3000], 1, [True])):
        called.clear()
        with click.Context(planning.plan):
            stream = io.BufferedReader(io.BytesIO(data))
            policy.short_program(stream, None)
            assert policy.processes("-", "auto") == processes
            assert stream.read() == data                  # peeking consumed nothing
        assert called == python_first


def test_auto_keeps_one_process_while_the_other_cpus_are_busy(tmp_path, monkeypatch):
    import click

    from cncinterp.cli import options, planning, policy

    monkeypatch.setattr(os, "sched_getaffinity", lambda pid: {0, 1}, raising=False)
    program = tmp_path / "p.nc"
    program.write_text(open(HSM).read())
    with click.Context(planning.plan):
        for others, processes in ((0, 2), (1, 1), (3, 1)):
            monkeypatch.setattr(policy, "others_running", lambda n=others: n)
            assert policy.processes(str(program), "auto") == processes
        assert policy.processes(str(program), "2") == 2
        for others, thread in ((0, True), (1, False)):   # the CSV thread follows the load
            monkeypatch.setattr(policy, "others_running", lambda n=others: n)
            assert options.plan_options(str(program), ()).text_thread is thread
    assert policy.others_running() >= 0


# -- failures of the second process and of its caller ------------------------------------------

LOOP = "G21 G90\n#1 = 0\nO100 while [#1 LT 20000000]\n#1 = [#1 + 1]\nO100 endwhile\nM2\n"


def test_a_child_that_dies_is_one_line_and_exit_code_1(tmp_path, monkeypatch):
    from click.testing import CliRunner

    import cncinterp.pipeline.front_process as fp
    from cncinterp.cli import main

    monkeypatch.setattr(fp, "_serve", lambda *a: os._exit(9))
    with open(HSM) as f:
        (tmp_path / "p.nc").write_text(f.read())
    out = tmp_path / "p.csv"
    result = CliRunner().invoke(main, ["plan", str(tmp_path / "p.nc"), "-o", str(out),
                                       "--processes", "2"])
    assert result.exit_code == 1
    assert result.output.strip() == (f"{tmp_path / 'p.nc'}: the front process ended without "
                                     "finishing (exit code 9)")
    assert not out.exists()
    _no_children()


def test_a_child_killed_mid_stream_is_reported(xyz, monkeypatch):
    """SIGKILL to the child while the caller works: FrontProcessError, never a silent end."""
    import signal

    import cncinterp.pipeline.front_process as fp
    from cncinterp.pipeline.front_process import FrontProcessError

    pids = []
    real = fp.ForkedFront.__init__

    def init(self, *a, **k):
        real(self, *a, **k)
        pids.append(self._pid)
    monkeypatch.setattr(fp.ForkedFront, "__init__", init)

    def observer(pos, line):
        if pids:
            os.kill(pids.pop(), signal.SIGKILL)
    with open(HSM) as f:
        text = f.read()
    with pytest.raises(FrontProcessError, match="killed by signal 9"):
        plan_program(lines_of(text), xyz, io.BytesIO(), observer=observer, processes=2)
    _no_children()


def test_poll_is_called_for_each_record_and_may_stop_the_plan(xyz):
    """The CLI passes its signal check as ``poll``: a time-only plan, which writes nothing,
    still stops on a signal that reached only the caller."""
    calls = []

    def poll():
        calls.append(1)
        if len(calls) == 5:
            raise KeyboardInterrupt
    with open(HSM) as f:
        text = f.read()
    with pytest.raises(KeyboardInterrupt):
        plan_program(lines_of(text), xyz, None, time_only=True, processes=2, poll=poll)
    assert len(calls) == 5
    _no_children()


def test_a_message_of_many_buffers_arrives_whole():
    """A record of thousands of splines carries thousands of out-of-band buffers: the span
    table travels in the memory file, not in the socket's packet."""
    a, b = socket.socketpair(socket.AF_UNIX, socket.SOCK_SEQPACKET)
    sender, receiver = _Channel(a), _Channel(b)
    arrays = [np.full(3 + i % 5, float(i)) for i in range(9000)]
    sender.send(arrays)
    got = receiver.receive()
    assert len(got) == 9000 and all(np.array_equal(x, y) for x, y in zip(arrays, got))
    sender.close()
    receiver.close()


def _segments_with_caches(machine):
    """A Line, a blend and a trimmed arc, each with the caches the front's stages keep."""
    from cncinterp.stream.segments import Arc, Line
    from cncinterp.path.parabola import Parabola, Trimmed
    segs = [Line([0.0, 0.0, 0.0], [1.0, 2.0, 0.5], 20.0, 3),
            Parabola([1.0, 2.0, 0.5], [1.5, 2.0, 0.5], [1.5, 2.5, 0.25], 20.0, 4),
            Trimmed(Arc([0.0, 0.0, 0.0], [2.0, 0.0, -1.0], (0, 1), [1.0, 0.0], -math.pi,
                        25.0, 5), 0.25, 2.0)]
    segs[1].blend = 0.02
    for seg in segs:
        SpeedCaps(machine, ToleranceBudget.of(machine)).ends(seg)
        seg.tangent(0.0), seg.tangent(seg.length)
        seg.curvature_between(np.array([0.0]), np.array([seg.length]))
    return segs


def test_segments_arrive_without_their_caches_and_recompute_them(xyz):
    """The segments' float arrays travel in one buffer, as views of it, the same bits and
    shapes; their caches (front_process._CACHES) stay behind and come out the same."""

    a, b = socket.socketpair(socket.AF_UNIX, socket.SOCK_SEQPACKET)
    sender, receiver = _Channel(a), _Channel(b)
    segs = _segments_with_caches(xyz)
    sender.send(("record", segs, segs[2].base))
    _, got, base = receiver.receive()
    assert got[2].base is base                    # shared within a message, as sent
    s = np.linspace(0.0, 1.0, 7)
    for seg, back in zip(segs, got):
        assert type(back) is type(seg)
        assert not set(back.__dict__) & _CACHES
        assert set(seg.__dict__) & _CACHES or type(seg).__name__ == "Trimmed"   # none of its own
        for name, value in vars(seg).items():
            if name not in _CACHES and isinstance(value, np.ndarray):
                sent = getattr(back, name)
                assert sent.dtype == value.dtype and sent.shape == value.shape
                assert sent.tobytes() == value.tobytes() and sent.flags.writeable
        assert back.points(s * seg.length).tobytes() == seg.points(s * seg.length).tobytes()
        budget = ToleranceBudget.of(xyz)
        assert SpeedCaps(xyz, budget).ends(back) == SpeedCaps(xyz, budget).ends(seg)
        assert back.tangent(seg.length).tobytes() == seg.tangent(seg.length).tobytes()
    sender.close()
    receiver.close()


def test_segments_of_one_class_with_other_arrays_arrive_as_they_were():
    """Segments with the same attribute names but, for one, an int array, a 0-d array or a
    list where the others have a float array, and one with an empty array: each arrives
    with its own values and types."""
    from cncinterp.stream.segments import Line

    segs = [Line([0.0, 0.0], [float(i), 1.0], 10.0, i) for i in range(1, 6)]
    segs[1].delta = np.array([1, 1])
    segs[2].delta = np.array(2.5)
    segs[3].delta = [1.0, 2.0]
    segs[4].end = np.arange(4.0).reshape(2, 2)
    segs.append(Line([0.0, 0.0], [1.0, 1.0], 10.0, 6))
    segs[5].empty = np.zeros((0, 3))                # a layout of its own
    a, b = socket.socketpair(socket.AF_UNIX, socket.SOCK_SEQPACKET)
    sender, receiver = _Channel(a), _Channel(b)
    for _ in range(2):                             # the layouts are known the second time
        sender.send(segs)
        got = receiver.receive()
        for seg, back in zip(segs, got):
            for name, value in vars(seg).items():
                sent = getattr(back, name)
                assert type(sent) is type(value) and np.array_equal(sent, value)
                assert np.shape(sent) == np.shape(value)
                assert getattr(sent, "dtype", None) == getattr(value, "dtype", None)
    sender.close()
    receiver.close()


def test_the_sender_waits_on_bytes_as_well_as_messages():
    a, b = socket.socketpair(socket.AF_UNIX, socket.SOCK_SEQPACKET)
    sender = _Channel(a)
    sender.BYTES_AHEAD = 1 << 16
    sender.send(np.zeros(10_000))                    # 80 kB: over the bytes, but alone
    a.settimeout(0.2)
    with pytest.raises(TimeoutError):
        sender.send(np.zeros(10))
    sender.close()
    b.close()


def test_program_events_hold_one_text_per_line_and_the_ends_of_a_run_of_stops(xyz):
    from cncinterp.timing.timeloss import ProgramEvents, TimeLoss

    side = ProgramEvents(xyz)
    for i in range(1000):
        side.note_text(7, f"text {i}")
        side.stop_at(10 + i)
    events = side.take()
    assert events == [("note_text", 7, "text 999"), ("stop_at", 10), ("stop_at", 1009)]
    tl = TimeLoss(xyz)
    tl.replay(events)
    assert tl.texts == {7: "text 999"} and tl.last_stop_line == 1009 and side.take() == []


def test_the_child_dies_with_its_parent(tmp_path):
    """A parent killed by SIGKILL takes the child with it, even while the child runs a long
    loop without motion and so sends nothing."""
    import signal
    import subprocess
    import sys
    import time

    script = tmp_path / "parent.py"
    script.write_text(f"""
import sys
import cncinterp.pipeline.front_process as fp
from cncinterp.machine.config import preset
from cncinterp.pipeline.planner import plan_program
real = fp.ForkedFront.__init__
def init(self, *a, **k):
    real(self, *a, **k)
    print(self._pid, flush=True)
fp.ForkedFront.__init__ = init
plan_program(enumerate({LOOP!r}.splitlines(), 1), preset("table5.1-xyz"), None, processes=2)
""")
    proc = subprocess.Popen([sys.executable, str(script)], stdout=subprocess.PIPE)
    child = int(proc.stdout.readline())
    time.sleep(0.3)
    proc.send_signal(signal.SIGKILL)
    proc.wait(timeout=30)
    deadline = time.time() + 10
    while time.time() < deadline:
        try:
            os.kill(child, 0)
        except ProcessLookupError:
            return
        time.sleep(0.05)
    os.kill(child, signal.SIGKILL)
    pytest.fail("the child outlived its parent")


def test_a_caller_that_ignores_sigchld(xyz):
    import signal

    previous = signal.signal(signal.SIGCHLD, signal.SIG_IGN)
    try:
        assert _plan(MIXED, xyz, 2) == _plan(MIXED, xyz, 1)
    finally:
        signal.signal(signal.SIGCHLD, previous)


def test_an_error_leaves_no_descriptor_open(xyz):
    """The exception from the child does not keep the look-ahead (its memory files) alive."""
    import gc

    bad = MIXED.replace("G1 Y10 F600", "G1 Y10 F600 Q")
    fds = len(os.listdir("/proc/self/fd"))
    gc.disable()
    try:
        for _ in range(3):
            with pytest.raises(GCodeError):
                _plan(bad, xyz, 2)
        assert len(os.listdir("/proc/self/fd")) == fds
    finally:
        gc.enable()


def test_a_failed_fork_leaves_nothing_behind(xyz, monkeypatch):
    import gc

    from cncinterp.timing.timeloss import TimeLoss

    def no_fork():
        raise OSError(11, "Resource temporarily unavailable")
    monkeypatch.setattr(os, "fork", no_fork)
    fds = len(os.listdir("/proc/self/fd"))
    with pytest.raises(OSError):
        ForkedFront(lines_of(MIXED), xyz, TimeLoss(xyz), {})
    assert gc.get_freeze_count() == 0 and len(os.listdir("/proc/self/fd")) == fds


def test_errors_keep_their_fields_and_notes_across_processes():
    import pickle

    from cncinterp.output import TrajectoryFormatError

    for exc in (GCodeError(3, "bad"), TrajectoryFormatError(4, "bad row")):
        exc.add_note("from the child")
        back = pickle.loads(pickle.dumps(exc))
        assert (type(back), back.line, back.message, back.__notes__) == \
            (type(exc), exc.line, exc.message, ["from the child"])
