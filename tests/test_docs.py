"""The documentation names what exists: every `module.name` that README.md and docs/*.md cite
in backticks imports and resolves, and README's Python example prints what it shows."""

import contextlib
import importlib
import io
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
#: The user's and the maintainer's pages; docs/pending-*.md are notes for the lead to fold in.
PAGES = [ROOT / "README.md", *sorted(p for p in (ROOT / "docs").glob("*.md")
                                     if not p.name.startswith("pending-"))]
#: Packages of cncinterp whose modules the docs also name without the package
#: (`frames.measure` for servo/frames.py, `budget.CORNER_TOL` for path/budget.py).
PACKAGES = ("cncinterp", *sorted(
    "cncinterp." + ".".join(p.parent.relative_to(ROOT / "cncinterp").parts)
    for p in (ROOT / "cncinterp").rglob("__init__.py") if p.parent != ROOT / "cncinterp"))
#: Dotted names of other libraries and of objects, not modules of cncinterp.
FOREIGN = {"np", "numpy", "numba", "scipy", "math", "click", "pygcode", "self", "sys", "os",
           "matplotlib", "toppra", "pandas", "pyarrow"}
#: A dotted Python name at the start of a backticked span: `stages.Stage1`,
#: `interpolate.NominalInterpolator.push(Line)`, `smooth.SMOOTHERS["adaptive"]`.
DOTTED = re.compile(r"`([a-z_][a-z0-9_]*(?:\.[A-Za-z_][A-Za-z0-9_]*)+)(?=[`(\[ ])")
FILE_SUFFIXES = {"nc", "ngc", "py", "md", "toml", "csv", "json", "png", "html", "parquet",
                 "pq", "gcode", "svg", "pdf", "txt"}


def _cited(page):
    """The dotted names page cites, with their line numbers."""
    for number, text in enumerate(page.read_text().splitlines(), start=1):
        for match in DOTTED.finditer(text):
            name = match.group(1)
            first, last = name.split(".")[0], name.rsplit(".", 1)[-1]
            if first in FOREIGN or last in FILE_SUFFIXES:
                continue
            yield number, name


def _resolve(name):
    """The object ``name`` names in one of PACKAGES (None if it does not exist)."""
    parts = name.split(".")
    if parts[0] == "cncinterp":                    # the API's names: cncinterp.plan
        obj = importlib.import_module("cncinterp")
        return getattr(obj, parts[1], None) if len(parts) == 2 else _resolve(
            ".".join(parts[1:]))
    for package in PACKAGES:                       # the first package where it resolves
        found = _within(f"{package}.{parts[0]}", parts[1:])
        if found is not None:
            return found
    return None


def _within(module, parts):
    """``module``'s attribute path ``parts`` (submodules imported on the way), or None."""
    try:
        obj = importlib.import_module(module)
    except ModuleNotFoundError:
        return None
    path = module
    for part in parts:
        if hasattr(obj, part):
            obj = getattr(obj, part)
            continue
        try:                                       # a submodule not imported yet
            path += f".{part}"
            obj = importlib.import_module(path)
        except ModuleNotFoundError:
            return None
    return obj


CITED = [(page.relative_to(ROOT), number, name)
         for page in PAGES for number, name in _cited(page)]


def test_pages_cite_names():
    """The scan finds what docs/pipeline.md is made of (so the check below checks)."""
    names = {name for page, _, name in CITED if page.name == "pipeline.md"}
    assert {"stages.Stage1", "interpolate.NominalInterpolator.push",
            "feedrate._final_rows"} <= names
    assert len(names) > 80


@pytest.mark.parametrize("page, line, name", CITED, ids=[f"{p}:{n}:{m}" for p, n, m in CITED])
def test_cited_name_exists(page, line, name):
    assert _resolve(name) is not None, f"{page}:{line}: `{name}` does not exist"


def test_readme_example_prints_what_it_shows():
    """README's ```python block, run, prints its ```text block."""
    text = (ROOT / "README.md").read_text()
    code = re.search(r"```python\n(.*?)```", text, re.DOTALL).group(1)
    shown = re.search(r"```python\n.*?```\n\nprints\n\n```text\n(.*?)```", text, re.DOTALL).group(1)
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        exec(compile(code.replace('"samples/', f'"{ROOT}/samples/'), "README.md", "exec"), {})  # noqa: S102
    assert out.getvalue() == shown


#: A path under cncinterp/ that a page names: `cncinterp/timing/interpolate.py`, cncinterp/cli.
PATH = re.compile(r"\bcncinterp/[a-z_][a-z0-9_/]*(?:\.py)?")


def test_cited_paths_exist():
    """Every cncinterp/ file or folder that README and docs name is there (the moves of issue
    20 left none behind)."""
    missing = [f"{page.relative_to(ROOT)}:{number}: {path}" for page in PAGES
               for number, text in enumerate(page.read_text().splitlines(), start=1)
               for path in PATH.findall(text) if not (ROOT / path.rstrip("/")).exists()]
    assert not missing, "\n".join(missing)
