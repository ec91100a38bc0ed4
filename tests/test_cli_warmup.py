"""Who starts the background warm-up of numba's cache (cncinterp/cli/warmup.py): a command
that ran cold, unless CNCINTERP_WARM=0."""

from __future__ import annotations

import importlib.util
import os
import subprocess
import sys

from cncinterp.cli import warmup

#: A child that runs the console script (cli.run) with warmup.spawn replaced by a print.
CHILD = ("import sys\nfrom cncinterp import cli\nfrom cncinterp.cli import warmup\n"
         "warmup.spawn = lambda: print('spawned', flush=True)\n"
         "sys.argv = ['cncinterp'] + sys.argv[1:]\ncli.run()\n")


def _run(tmp_path, extra_env):
    prog = tmp_path / "one.nc"
    prog.write_text("G21 G90\nG1 X1 F600\nM2\n")
    env = {k: v for k, v in os.environ.items() if k not in ("CNCINTERP_KERNELS",
                                                            "NUMBA_CACHE_DIR")}
    return subprocess.run([sys.executable, "-c", CHILD, "plan", str(prog), "-o",
                           str(tmp_path / "o.csv"), "-q"], capture_output=True, text=True,
                          check=True, env={**env, **extra_env}).stdout


def test_a_command_that_ran_cold_starts_the_warm_up_and_a_warm_one_does_not(tmp_path):
    assert _run(tmp_path, {"NUMBA_CACHE_DIR": str(tmp_path / "empty")}) == "spawned\n"
    assert _run(tmp_path, {"CNCINTERP_KERNELS": "compiled"}) == ""


def test_the_switch_turns_it_off(monkeypatch):
    """CNCINTERP_WARM=0: nothing started; else warm.py by its module name (the CLI does not
    import it)."""
    started = []
    monkeypatch.setattr(subprocess, "Popen", lambda *a, **k: started.append(a))
    for value, expected in (("0", []), ("1", [[sys.executable, "-m", "cncinterp.warm"]])):
        monkeypatch.setenv(warmup.SWITCH, value)
        monkeypatch.delenv("CNCINTERP_KERNELS", raising=False)
        started.clear()
        warmup.spawn()
        assert [args[0] for args in started] == expected
    assert importlib.util.find_spec("cncinterp.warm") is not None
