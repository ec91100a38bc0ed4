"""The error a program's line raises, wherever in the pipeline it is found: the interpreter,
the band, the travel envelope. The CLI prints it as ``FILE:LINE: message``, exit code 2.
"""

from __future__ import annotations


class GCodeError(ValueError):
    """A program line that cannot be run: ``line`` (1-based) and ``message``."""

    def __init__(self, line: int, message: str):
        super().__init__(message)
        self.line = line
        self.message = message

    def __reduce__(self):
        return type(self), (self.line, self.message), self.__dict__
