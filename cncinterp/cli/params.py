"""The CLI's click parameter types: choices loaded when first needed (the smoothers, the
simulator's controllers), help built when shown, and finite numbers within bounds
(--tolerance in mm, --feed-override in percent), each refusal one line (exit code 2)."""

from __future__ import annotations

import math

import click

from .exits import Failure


class LazyChoice(click.Choice):
    """A ``click.Choice`` whose names come from ``load()`` when first needed, so that the
    module defining them (smooth.py, the simulator's scipy) is imported only by the commands
    that parse the option, not by ``cncinterp --help`` or ``plan``."""

    def __init__(self, load, case_sensitive=True):
        self._load, self._choices = load, None
        self.case_sensitive = case_sensitive

    @property
    def choices(self):
        if self._choices is None:
            self._choices = tuple(self._load())
        return self._choices

    @choices.setter
    def choices(self, value):
        self._choices = tuple(value)


class LazyHelpOption(click.Option):
    """A ``click.Option`` whose help text is ``lazy_help()``, built when help is shown."""

    def __init__(self, *args, lazy_help=None, **kwargs):
        self._lazy_help = lazy_help
        super().__init__(*args, **kwargs)

    @property
    def help(self):
        return self._lazy_help() if self._lazy_help is not None else self._help

    @help.setter
    def help(self, value):
        self._help = value


def smoother_names():
    from ..path.smooth import SMOOTHERS
    return list(SMOOTHERS)


class Number(click.ParamType):
    """A finite number for which ``accept(v)`` holds, else one line naming the option and
    ``expected`` (e.g. "a finite number >= 0 (mm)")."""

    def __init__(self, name, accept, expected):
        self.name, self.accept, self.expected = name, accept, expected

    def convert(self, value, param, ctx):
        try:
            v = float(value)
        except (TypeError, ValueError):
            v = math.nan
        if not math.isfinite(v) or not self.accept(v):
            raise Failure(f"--{param.name.replace('_', '-')}: expected {self.expected}, got "
                           f"{value!r}")
        return v


#: --tolerance: mm, >= 0; --feed-override: percent in (0, 1000].
TOLERANCE = Number("MM", lambda v: v >= 0, "a finite number >= 0 (mm)")
PERCENT = Number("PERCENT", lambda v: 0 < v <= 1000, "a percentage in (0, 1000]")


def controller_names():
    from ..servo import CONTROLLERS
    return list(CONTROLLERS)


class Controller(LazyChoice):
    """A controller name from the simulator's table (imported when the option is parsed or
    its help shown); an unknown one is one line listing the valid ones (exit code 2)."""

    def __init__(self):
        super().__init__(controller_names)

    def convert(self, value, param, ctx):
        try:
            return super().convert(value, param, ctx)
        except click.BadParameter:
            raise Failure(f"unknown controller {value!r}; choose one of "
                           f"{', '.join(self.choices)}") from None


def controller_help():
    return "Controller: " + ", ".join(controller_names()) + "."
