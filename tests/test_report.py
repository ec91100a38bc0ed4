"""The report: decimation and histogram with flat memory, the HTML page parsed and its images
decoded, the PNG figure, the command line, and the page in a real browser (when one is
installed)."""

import base64
import shutil
import subprocess
from html.parser import HTMLParser

import numpy as np
import pytest
from click.testing import CliRunner

from cncinterp.analysis import report
from cncinterp.analysis.report import (BINS, Decimator, Histogram, collect, png_size,
                                       write_html, write_png)

from .conftest import SAMPLES, lines_of

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
PROGRAM = """G21 G90 G17
G0 X0 Y0 Z1
G1 Z-1 F600
G1 X10 F6000
G3 X10 Y10 I0 J5
G4 P0.05
G1 X0 (back)
G1 Y0
G0 Z1
M2
"""


@pytest.mark.parametrize("mode", ["mean", "absmax"])
def test_decimator_blocks_and_bound(mode):
    rng = np.random.default_rng(1)
    val = rng.normal(size=10_000)
    pos = np.column_stack([np.arange(10_000.0), val])
    dec = Decimator(mode, points=300)
    cuts = np.sort(rng.integers(0, 10_000, 40))
    for p, v in zip(np.split(pos, cuts), np.split(val, cuts), strict=True):   # views
        dec.push(p, v)
    assert not any(np.shares_memory(p, pos) for p in dec.pos)   # the chunks can be freed
    kept_pos, kept = dec.arrays()
    k = dec.k
    assert len(kept) <= 2 * 300 + 1 and k == 32
    blocks = val[:len(val) // k * k].reshape(-1, k)
    if mode == "mean":
        expect = blocks.mean(axis=1)
    else:
        expect = blocks[np.arange(len(blocks)), np.abs(blocks).argmax(axis=1)]
    assert np.allclose(kept[:len(expect)], expect)
    assert np.array_equal(kept_pos[:len(expect), 0], np.arange(len(expect)) * k)


def test_histogram_doubles_its_range_exactly():
    rng = np.random.default_rng(2)
    h = Histogram()
    chunks = [rng.normal(scale=s, size=5000) for s in (1e-3, 1.0, 30.0)]
    for c in chunks:
        h.add(c)
    x = np.concatenate(chunks)
    assert h.counts.sum() == len(x)
    assert h.r > np.max(np.abs(x))
    counts, _ = np.histogram(x, h.edges())
    assert np.array_equal(h.counts, counts)
    assert len(h.counts) == BINS


class _Page(HTMLParser):
    def __init__(self):
        super().__init__()
        self.images, self.tags, self.text = [], [], []

    def handle_starttag(self, tag, attrs):
        self.tags.append(tag)
        if tag == "img":
            self.images.append(dict(attrs))

    def handle_data(self, data):
        self.text.append(data)


def _decoded(img):
    head, payload = img["src"].split(",", 1)
    assert head == "data:image/png;base64"
    png = base64.b64decode(payload, validate=True)
    assert png[:8] == PNG_SIGNATURE and png[12:16] == b"IHDR"
    assert png_size(png) == (int(img["width"]), int(img["height"]))
    return png


def _html(data):
    import io
    buf = io.BytesIO()
    write_html(data, buf)
    return buf.getvalue().decode()


def test_html_page_parses_and_its_images_decode(xyz):
    data = collect(lines_of(PROGRAM), xyz, {"program": "prog.nc", "tolerance": "0 mm"})
    text = _html(data)
    page = _Page()
    page.feed(text)
    assert "script" not in page.tags and "link" not in page.tags
    assert "http" not in text.replace("http-equiv", "")
    assert [i["alt"] for i in page.images] == [
        "Cycle time split", "Path, coloured by the achieved speed over the programmed feed"]
    pngs = [_decoded(i) for i in page.images]
    width, height = png_size(pngs[1])
    assert width > 2.5 * height                   # Z moves: XY, XZ and YZ side by side
    words = " ".join(page.text)
    split = data.summary["time_lost"]
    assert f"{data.summary['cycle_time_s']:.4f} s" in words
    assert f"{split['stops_dwells_s']:.4f}" in words
    assert "G4 P0.05" in words and "G1 X0 (back)" in words
    assert "vmax 60 mm/s, amax 2000 mm/s^2" in words and "prog.nc" in words
    assert split["stops_dwells_s"] == pytest.approx(0.05, abs=1e-4)


def test_xy_program_draws_one_view(xy):
    data = collect(lines_of("G1 X10 Y5 F3000\nG1 X0\nM2"), xy, {})
    page = _Page()
    page.feed(_html(data))
    width, height = png_size(_decoded(page.images[1]))
    assert width < 2 * height


def test_long_program_keeps_flat_data(xy, monkeypatch):
    monkeypatch.setattr(report, "POINTS", 500)
    rows = ["G1 X0 Y0 F6000"] + [f"G1 X{0.5 * i:.1f} Y{(i % 2) * 0.5:.1f}"
                                 for i in range(1, 200)]
    data = collect(lines_of("\n".join(rows)), xy, {})
    pos, ratio = data.path.arrays()
    assert data.summary["samples"] > 50 * 2 * 500
    assert len(ratio) <= 2 * 500 + 1
    assert np.all((ratio >= 0) & (ratio <= 1.0 + 1e-3))
    assert pos[-1] == pytest.approx([99.5, 0.5], abs=0.6)


def test_png_report_is_one_figure(xyz):
    import io
    data = collect(lines_of(PROGRAM), xyz, {"program": "prog.nc"})
    buf = io.BytesIO()
    write_png(data, buf)
    png = buf.getvalue()
    assert png[:8] == PNG_SIGNATURE
    width, height = png_size(png)
    assert width >= 1200 and height >= 800


def test_cli_report_html_png_and_bad_extension(tmp_path):
    from cncinterp.cli import main

    prog = tmp_path / "p.nc"
    prog.write_text(PROGRAM)
    machine = str(SAMPLES / "mill3.toml")
    runner = CliRunner()
    out = tmp_path / "r.html"
    res = runner.invoke(main, ["report", str(prog), "--machine", machine, "-o", str(out)])
    assert res.exit_code == 0, res.output
    assert out.read_text().startswith("<!DOCTYPE html>")
    assert "time split" in res.stderr and "accel/decel" in res.stderr
    png = tmp_path / "r.png"
    res = runner.invoke(main, ["report", str(prog), "--machine", machine, "-o", str(png),
                               "--tolerance", "0.02", "-q"])
    assert res.exit_code == 0 and png.read_bytes()[:8] == PNG_SIGNATURE
    res = runner.invoke(main, ["report", str(prog), "--machine", machine, "-o",
                               str(tmp_path / "r.pdf")])
    assert res.exit_code == 2 and res.stderr.count("\n") == 1 and "r.pdf" in res.stderr
    bad = tmp_path / "bad.nc"
    bad.write_text("G1 X1 F100\nG1 Q\n")
    res = runner.invoke(main, ["report", str(bad), "-o", str(tmp_path / "b.html")])
    assert res.exit_code == 2 and res.stderr.startswith(f"{bad}:2:")
    assert not (tmp_path / "b.html").exists()


BROWSER = shutil.which("chromium") or shutil.which("chromium-browser")


@pytest.mark.skipif(BROWSER is None, reason="no chromium installed (apt-get install chromium)")
def test_page_renders_in_a_real_browser(tmp_path, xyz):
    from matplotlib.image import imread

    page = tmp_path / "r.html"
    page.write_text(_html(collect(lines_of(PROGRAM), xyz, {"program": "prog.nc"})))
    shot = tmp_path / "shot.png"
    subprocess.run([BROWSER, "--headless", "--no-sandbox", "--disable-gpu",
                    "--hide-scrollbars", "--window-size=1280,2200",
                    f"--screenshot={shot}", page.as_uri()], check=True, timeout=120,
                   capture_output=True, cwd=tmp_path)
    rgb = imread(shot)[..., :3]
    assert rgb.shape[:2] == (2200, 1280)
    # the embedded images drew: the path's green and the split's red are on the screen
    r, g, b = rgb[..., 0], rgb[..., 1], rgb[..., 2]
    assert np.count_nonzero((g > 0.45) & (r < 0.3) & (b < 0.45)) > 500
    assert np.count_nonzero((r > 0.7) & (g < 0.3) & (b < 0.3)) > 500


def test_controller_adds_the_contour_error(xy):
    from cncinterp.servo import get_controller, load_plant

    data = collect(lines_of("G1 X5 F3000\nG1 Y5\nG2 X0 Y5 I-2.5 J0\nM2"), xy, {},
                   controller=get_controller("tff-csc-pid"), plant=load_plant(xy))
    page = _Page()
    page.feed(_html(data))
    assert [i["alt"] for i in page.images][-1] == "Contour error"
    _decoded(page.images[-1])
    sim = data.simulation
    assert data.errors.hist.counts.sum() == sim["samples"]
    _, e_um = data.errors.along.arrays()
    assert np.max(np.abs(e_um)) == pytest.approx(1000 * sim["max_contour_error_mm"], rel=1e-9)
    words = " ".join(page.text)
    assert f"{1000 * sim['max_contour_error_mm']:.3f} um" in words


def test_cli_report_unknown_controller_is_one_line(tmp_path):
    from cncinterp.cli import main

    prog = tmp_path / "p.nc"
    prog.write_text("G1 X1 F600\nM2\n")
    res = CliRunner().invoke(main, ["report", str(prog), "--controller", "nope", "-o",
                                    str(tmp_path / "r.html")])
    assert res.exit_code == 2 and res.stderr.count("\n") == 1
    assert "nope" in res.stderr and "tff-csc-pid" in res.stderr
    assert not (tmp_path / "r.html").exists()


def test_cli_report_to_stdout_with_summary(tmp_path):
    import json

    from cncinterp.cli import main

    prog = tmp_path / "p.nc"
    prog.write_text(PROGRAM)
    summary = tmp_path / "s.json"
    res = CliRunner().invoke(main, ["report", str(prog), "--machine",
                                    str(SAMPLES / "mill3.toml"), "--summary", str(summary),
                                    "-q"])
    assert res.exit_code == 0 and res.stderr == ""
    assert res.stdout.startswith("<!DOCTYPE html>") and res.stdout.endswith("</html>\n")
    split = json.loads(summary.read_text())["time_lost"]
    assert split["worst_lines"][0]["text"] == "G4 P0.05"
    assert sum(split[p] for p in report.PARTS) == pytest.approx(split["cycle_time_s"])
