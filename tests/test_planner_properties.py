"""Property-based tests: random programs of lines, arcs and splines, planned end to end; the
written CSV keeps every hard guarantee (limits at the servo rate, feed, exact start and end,
path and corners within 1 um)."""

import math
import os

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from cncinterp.stream.segments import Segment

from cncinterp.machine.config import preset

from .conftest import run_plan, segments
from .guarantees import check_trajectory

coord = st.floats(-3.0, 3.0, allow_nan=False).map(lambda v: round(v, 3))
feed = st.sampled_from([300, 1200, 3000, 7200, 12000])


@st.composite
def move(draw):
    kind = draw(st.sampled_from(["G1", "G2", "G3", "G5", "G5.1"]))
    f = draw(feed)
    if kind == "G1":
        return lambda x, y: (f"G1 X{x + draw(coord):.3f} Y{y + draw(coord):.3f} F{f}", None)
    if kind in ("G2", "G3"):
        r = draw(st.floats(0.05, 3.0)).__round__(3)
        phi = draw(st.floats(-math.pi, math.pi))
        sweep = draw(st.floats(0.2, 6.0))
        def arc(x, y):
            cx, cy = x - r * math.cos(phi), y - r * math.sin(phi)
            end = phi + (sweep if kind == "G3" else -sweep)
            ex, ey = cx + r * math.cos(end), cy + r * math.sin(end)
            return (f"{kind} X{ex:.6f} Y{ey:.6f} I{cx - x:.6f} J{cy - y:.6f} F{f}", None)
        return arc
    i, j, p, q = (draw(coord) for _ in range(4))
    dx, dy = draw(coord), draw(coord)
    if kind == "G5":
        return lambda x, y: (f"G5 X{x + dx:.3f} Y{y + dy:.3f} I{i} J{j} P{p} Q{q} F{f}", None)
    return lambda x, y: (f"G5.1 X{x + dx:.3f} Y{y + dy:.3f} I{i} J{j} F{f}", None)


@st.composite
def program(draw):
    steps = draw(st.lists(move(), min_size=1, max_size=4))
    lines = ["G21 G90 G17", "G0 X0 Y0"]
    x = y = 0.0
    for make in steps:
        text, _ = make(x, y)
        lines.append(text)
        words = dict((w[0], float(w[1:])) for w in text.split()[1:] if w[0] in "XY")
        x, y = words.get("X", x), words.get("Y", y)
    if draw(st.booleans()):
        lines.insert(3, "G4 P0.001")
    lines.append("M2")
    return "\n".join(lines)


@settings(max_examples=int(os.environ.get("CNCINTERP_EXAMPLES", "60")), deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(program())
def test_random_programs_keep_every_guarantee(text):
    xy = preset("table5.1")
    segs = [s for s in segments(text, xy) if isinstance(s, Segment)]
    summary, cols = run_plan(text, xy)
    feeds = {s.line: s.feed for s in segs}
    check_trajectory(cols, xy, segs, feeds)
    assert summary["window_overflows"] == 0


@settings(max_examples=int(os.environ.get("CNCINTERP_EXAMPLES", "60")) // 2, deadline=None,
          suppress_health_check=[HealthCheck.too_slow])
@given(program(), st.sampled_from([0.005, 0.05, 0.3]), st.sampled_from(["adaptive", "average",
                                                                        "arc"]))
def test_random_line_arc_spline_chains_with_a_tolerance_stay_in_the_band(text, tol, smoother):
    import io

    import numpy as np

    from cncinterp.pipeline.planner import plan_program

    from .conftest import lines_of
    xy = preset("table5.1")
    segs = [s for s in segments(text, xy) if isinstance(s, Segment)]
    buf = io.BytesIO()
    plan_program(lines_of(text), xy, buf, tolerance=tol, smoother=smoother)
    buf.seek(0)
    header = buf.readline().decode().strip().split(",")
    data = np.loadtxt(buf, delimiter=",", ndmin=2)
    cols = {name: data[:, i] for i, name in enumerate(header)}
    check_trajectory(cols, xy, segs, {s.line: s.feed for s in segs}, path_tol=tol,
                     corner_tol=tol)


def test_sharp_reversal_and_corners(xy):
    text = "G1 X2 F7200\nX0\nY2\nX2 Y0\nM2"
    segs = [s for s in segments(text, xy) if isinstance(s, Segment)]
    _, cols = run_plan(text, xy)
    check_trajectory(cols, xy, segs, {s.line: s.feed for s in segs})


def test_three_axis_helix_and_plunge(xyz):
    text = "G0 Z1\nG1 X1 F3000\nG1 Z-0.5 F600\nG3 X1 Y0 Z-1.5 I-1 J0 F3000\nG0 Z2\nM2"
    segs = [s for s in segments(text, xyz) if isinstance(s, Segment)]
    _, cols = run_plan(text, xyz)
    check_trajectory(cols, xyz, segs)


# -- real machines: servo periods 0.25-2 ms, routers and fast machines (issue 8) --------------

@st.composite
def real_machine(draw):
    from cncinterp.machine.config import machine_from_dict

    period = draw(st.sampled_from([2.5e-4, 5e-4, 1e-3, 2e-3]))
    vmax, amax = draw(st.sampled_from([(100.0, 1000.0), (3000.0, 30000.0), (250.0, 4000.0)]))
    return machine_from_dict({"servo_period": period, "axes": {
        "x": {"vmax": vmax, "amax": amax}, "y": {"vmax": vmax, "amax": amax},
        "z": {"vmax": vmax / 2, "amax": amax / 2}}})


@st.composite
def cam_move(draw):
    """A move as CAM writes them: short lines (near-stops), tangent-ish fillet arcs with a
    rounded centre, helices, splines; coordinates rounded to 3 decimals."""
    kind = draw(st.sampled_from(["short", "G1", "fillet", "helix", "G5"]))
    f = draw(st.sampled_from([150, 1000, 6000, 60000]))
    if kind == "short":
        d = draw(st.floats(0.001, 0.02))
        a = draw(st.floats(-math.pi, math.pi))
        return lambda x, y, z: (f"G1 X{x + d * math.cos(a):.3f} Y{y + d * math.sin(a):.3f} "
                                f"F{f}", z)
    if kind == "G1":
        return lambda x, y, z: (f"G1 X{x + draw(coord):.3f} Y{y + draw(coord):.3f} F{f}", z)
    if kind in ("fillet", "helix"):
        r = round(draw(st.floats(0.1, 5.0)), 3)
        phi = draw(st.floats(-math.pi, math.pi))
        sweep = draw(st.floats(0.3, 6.0))
        ccw = draw(st.booleans())
        dz = round(draw(st.floats(-1.0, 1.0)), 3) if kind == "helix" else 0.0

        def arc(x, y, z):
            cx, cy = x - r * math.cos(phi), y - r * math.sin(phi)
            end = phi + (sweep if ccw else -sweep)
            ex, ey = cx + r * math.cos(end), cy + r * math.sin(end)
            code = "G3" if ccw else "G2"
            return (f"{code} X{ex:.3f} Y{ey:.3f} Z{z + dz:.3f} I{cx - x:.3f} J{cy - y:.3f} "
                    f"F{f}", z + dz)
        return arc
    i, j, p, q = (draw(coord) for _ in range(4))
    dx, dy = draw(coord), draw(coord)
    return lambda x, y, z: (f"G5 X{x + dx:.3f} Y{y + dy:.3f} I{i} J{j} P{p} Q{q} F{f}", z)


@st.composite
def cam_program(draw):
    steps = draw(st.lists(cam_move(), min_size=1, max_size=5))
    lines = ["G21 G90 G17", "G0 X0 Y0 Z0"]
    x = y = z = 0.0
    for make in steps:
        text, z = make(x, y, z)
        words = dict((w[0], float(w[1:])) for w in text.split()[1:] if w[0] in "XY")
        x, y = words.get("X", x), words.get("Y", y)
        lines.append(text)
    lines.append("M2")
    return "\n".join(lines)


@settings(max_examples=int(os.environ.get("CNCINTERP_EXAMPLES", "60")) // 2, deadline=None,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])
@given(real_machine(), cam_program())
def test_random_cam_programs_on_real_machines_keep_every_guarantee(machine, text):
    from cncinterp.stream.errors import GCodeError

    try:
        segs = [s for s in segments(text, machine) if isinstance(s, Segment)]
    except GCodeError:            # an arc the rounding made invalid: the interpreter refuses
        return
    summary, cols = run_plan(text, machine)
    check_trajectory(cols, machine, segs, {s.line: s.feed for s in segs})
    assert summary["window_overflows"] == 0


@settings(max_examples=int(os.environ.get("CNCINTERP_EXAMPLES", "60")) // 2, deadline=None,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])
@given(real_machine(), cam_program(), st.sampled_from([0.002, 0.01, 0.05, 0.2]),
       st.sampled_from(["adaptive", "average", "arc"]))
def test_random_cam_programs_with_a_tolerance_keep_band_limits_and_end(machine, text, tol,
                                                                      smoother):
    """Issue 10: every corner kind rounded and the band used along the path, on real
    machines; the trajectory stays within the tolerance, the limits hold, the end is exact."""
    import io

    import numpy as np

    from cncinterp.pipeline.planner import plan_program
    from cncinterp.stream.errors import GCodeError

    from .conftest import lines_of
    try:
        segs = [s for s in segments(text, machine) if isinstance(s, Segment)]
    except GCodeError:
        return
    buf = io.BytesIO()
    summary = plan_program(lines_of(text), machine, buf, tolerance=tol, smoother=smoother)
    buf.seek(0)
    header = buf.readline().decode()
    if header.startswith("#"):
        header = buf.readline().decode()
    names = header.strip().split(",")
    data = np.loadtxt(buf, delimiter=",", ndmin=2)
    cols = {name: data[:, i] for i, name in enumerate(names)}
    check_trajectory(cols, machine, segs, {s.line: s.feed for s in segs}, path_tol=tol,
                     corner_tol=tol)
    assert summary["window_overflows"] == 0


# -- issue 19: per-line feed changes keep every line's feed -----------------------------------

def _feed_machine(period):
    """The fuzz machines of issue 19: three axes, a 1 ms router-like servo with fast axes or
    the 40 us table."""
    from cncinterp.machine.config import machine_from_dict

    vmax, amax = (3000.0, 30000.0) if period >= 1e-3 else (120.0, 5000.0)
    axis = {"vmax": vmax, "amax": amax}
    return machine_from_dict({"servo_period": period,
                              "axes": {"x": dict(axis), "y": dict(axis), "z": dict(axis)}})


@st.composite
def feed_move(draw):
    """A move with its own feed, 6-20000 mm/min as CAM varies it line to line: a short or a
    long line, an arc in any plane, a helix, a spline; sometimes a dwell after it. Below
    3000 mm/min the move shrinks with its feed, which bounds its duration."""
    f = round(math.exp(draw(st.floats(math.log(6.0), math.log(20000.0)))), 3)
    kind = draw(st.sampled_from(["short", "G1", "G17", "G18", "G19", "helix", "G5", "G5.1"]))
    scale = min(1.0, f / 3000.0)         # a slow move is short: a few thousand ticks at most
    c = [round(scale * draw(st.floats(-2.0, 2.0)), 4) for _ in range(4)]
    dwell = draw(st.sampled_from(["", "", "", "\nG4 P0.0023"]))
    if kind == "short":
        return lambda p: (f"G1 X{p[0] + c[0] / 100:.4f} Y{p[1] + c[1] / 100:.4f} F{f}",
                          (p[0] + c[0] / 100, p[1] + c[1] / 100, p[2]), dwell)
    if kind == "G1":
        return lambda p: (f"G1 X{p[0] + c[0]:.4f} Y{p[1] + c[1]:.4f} Z{p[2] + c[2] / 4:.4f} "
                          f"F{f}", (p[0] + c[0], p[1] + c[1], p[2] + c[2] / 4), dwell)
    if kind == "G5":
        return lambda p: (f"G17 G5 X{p[0] + c[0]:.4f} Y{p[1] + c[1]:.4f} I{c[2]} J{c[3]} "
                          f"P{c[1]} Q{c[0]} F{f}", (p[0] + c[0], p[1] + c[1], p[2]), dwell)
    if kind == "G5.1":
        return lambda p: (f"G17 G5.1 X{p[0] + c[0]:.4f} Y{p[1] + c[1]:.4f} I{c[2]} J{c[3]} "
                          f"F{f}", (p[0] + c[0], p[1] + c[1], p[2]), dwell)
    r = round(scale * draw(st.floats(0.05, 3.0)), 4) or 0.001
    phi, sweep = draw(st.floats(-math.pi, math.pi)), draw(st.floats(0.2, 5.0))
    code = draw(st.sampled_from(["G2", "G3"]))
    plane, (i, j), letters = {"G18": ("G18", (2, 0), "KI"), "G19": ("G19", (1, 2), "JK")}.get(
        kind, ("G17", (0, 1), "IJ"))
    lift = c[2] / 2 if kind == "helix" else 0.0

    def arc(p):
        centre = (p[i] - r * math.cos(phi), p[j] - r * math.sin(phi))
        end = phi + (sweep if code == "G3" else -sweep)
        q = list(p)
        q[i], q[j] = centre[0] + r * math.cos(end), centre[1] + r * math.sin(end)
        if kind == "helix":
            q[2] = p[2] + lift
        q = [round(v, 5) for v in q]
        words = " ".join(f"{a}{v:.5f}" for a, v in zip("XYZ", q))
        return (f"{plane} {code} {words} {letters[0]}{centre[0] - p[i]:.5f} "
                f"{letters[1]}{centre[1] - p[j]:.5f} F{f}", tuple(q), dwell)
    return arc


@st.composite
def feed_program(draw):
    steps = draw(st.lists(feed_move(), min_size=2, max_size=5))
    lines = ["G21 G90 G17", "G0 X0 Y0 Z0"]
    p = (0.0, 0.0, 0.0)
    for make in steps:
        text, p, dwell = make(p)
        p = tuple(round(v, 5) for v in p)
        lines.append(text + dwell)
    lines.append("M2")
    return "\n".join(lines)


@settings(max_examples=int(os.environ.get("CNCINTERP_EXAMPLES", "60")) // 2, deadline=None,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])
@given(st.sampled_from([1e-3, 4e-5]), feed_program(),
       st.sampled_from([0.0, 0.0, 0.002, 0.03, 0.2]), st.sampled_from(["adaptive", "arc"]))
def test_per_line_feed_changes_keep_every_lines_feed(period, text, tol, smoother):
    """Issue 19: each line its own feed, with and without a tolerance, at 1 ms and 40 us;
    every servo step keeps the feed of its line (guarantees.check_feed) and every other
    guarantee holds."""
    from cncinterp.stream.errors import GCodeError

    machine = _feed_machine(period)
    try:
        segs = [s for s in segments(text, machine) if isinstance(s, Segment)]
    except GCodeError:            # an arc or a spline the rounding made invalid
        return
    summary, cols = run_plan(text, machine, tolerance=tol, smoother=smoother)
    bound = max(tol, 1e-3)
    check_trajectory(cols, machine, segs, {s.line: s.feed for s in segs}, path_tol=bound,
                     corner_tol=bound)
    assert summary["window_overflows"] == 0
