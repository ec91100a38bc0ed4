"""``python -m cncinterp.cli``: the console script (``cncinterp``)."""

from . import run

if __name__ == "__main__":
    run()
