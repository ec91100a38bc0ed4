"""RS274NGC parameters as LinuxCNC 2.9 keeps them (interp_namedparams.cc): numbered #1-#5602,
named ``#<local>`` and ``#<_global>``, the predefined ones (``#<_x>`` is #5420, ...), the
read-only ``#<_hal[...]>`` and ``#<_ini[...]>`` values, and the #1-#30 and locals each
subroutine call saves and restores. Values are floats in the program's units (mm or inch) and
angles in degrees.
"""

from __future__ import annotations

MAX_PARAMETER = 5602            # numbered parameters #1..#5602 (LinuxCNC's RS274NGC_MAX_PARAMETERS)
SUB_PARAMS = 30                 # #1..#30 are local to a subroutine call (INTERP_SUB_PARAMS)


class ParameterError(LookupError):
    """A parameter that cannot be read or written; ``message`` is LinuxCNC's wording."""

    def __init__(self, message: str):
        super().__init__(message)
        self.message = message


# LinuxCNC's predefined named parameters that are numbered ones under another name
ALIASES = {"_x": 5420, "_y": 5421, "_z": 5422, "_a": 5423, "_b": 5424, "_c": 5425,
           "_u": 5426, "_v": 5427, "_w": 5428, "_current_tool": 5400,
           "_abs_x": 5021, "_abs_y": 5022, "_abs_z": 5023, "_abs_a": 5024, "_abs_b": 5025,
           "_abs_c": 5026, "_abs_u": 5027, "_abs_v": 5028, "_abs_w": 5029}


def is_read_only(name: str) -> bool:
    """Whether the normalised name is a HAL or INI value (``_hal[...]``, ``_ini[...]``)."""
    return name.startswith(("_hal[", "_ini["))


class Parameters:
    """RS274NGC parameters: ``params[5221]`` numbered (1..5602, unset reads 0.0),
    ``params["name"]`` named (case and spaces ignored; a leading ``_`` makes it global, else it
    is local to the current subroutine call). Reading an unset named parameter raises
    :class:`ParameterError`; ``key in params`` is EXISTS. Values are floats in program units.
    Predefined: ``#<_value>``, ``#<_value_returned>``, ``#<_call_level>``, ``#<_line>`` (the
    source line being expanded) and :data:`ALIASES` (``#<_x>`` is #5420, ...).

    ``#<_hal[NAME]>`` and ``#<_ini[SECTION]NAME>`` (LinuxCNC's HAL and INI values) are
    read-only: they read what :meth:`provide` gave (the machine file's ``[parameters]``,
    ``--param``), and reading one not given names both ways to give it.
    """

    def __init__(self):
        self.numbered = [0.0] * (MAX_PARAMETER + 1)
        self.globals = {"_value": 0.0, "_value_returned": 0.0, "_call_level": 0.0,
                        "_line": 0.0}
        self.locals: dict[str, float] = {}
        self.provided: dict[str, float] = {}
        self._saved: list = []

    def provide(self, values: dict):
        """Take the values (program units) of read-only names (``_hal[...]``,
        ``_ini[...]``), keyed by the name between ``#<`` and ``>`` (case and spaces
        ignored)."""
        self.provided.update({self._name(k): float(v) for k, v in values.items()})

    @staticmethod
    def _name(key: str) -> str:
        return "".join(key.split()).lower()

    def __getitem__(self, key):
        if isinstance(key, str):
            return self.named(self._name(key))
        return self.number(key)

    def __setitem__(self, key, value):
        if isinstance(key, str):
            self.set_named(self._name(key), value)
        else:
            self.numbered[self.index_of(key)] = float(value)

    def __contains__(self, key) -> bool:
        if isinstance(key, str):
            name = self._name(key)
            return self.exists_named(name) == 1.0
        return 1 <= key <= MAX_PARAMETER

    @staticmethod
    def index_of(key) -> int:
        index = int(round(key))
        if abs(index - key) > 1e-6:
            raise ParameterError(f"Parameter number {key} is not an integer")
        if not 1 <= index <= MAX_PARAMETER:
            raise ParameterError("Parameter number out of range")
        return index

    def number(self, key) -> float:
        """Value of numbered parameter ``key`` (a float close to an integer is accepted)."""
        return self.numbered[self.index_of(key)]

    def named(self, name: str) -> float:
        """Value of the normalised (lower case, no spaces) named parameter ``name``."""
        table = self.globals if name.startswith("_") else self.locals
        try:
            return table[name]
        except KeyError:
            if name in ALIASES:
                return self.numbered[ALIASES[name]]
            if name in self.provided:
                return self.provided[name]
            message = f"Named parameter #<{name}> not defined"
            if is_read_only(name):
                message += (f": give it in the machine file's [parameters] table "
                            f"(\"{name}\" = VALUE) or with --param '{name}=VALUE'")
            raise ParameterError(message) from None

    def shown(self, name: str):
        """A named parameter's value for a (DEBUG,...) comment: None when it is unset."""
        try:
            return self.named(name)
        except ParameterError:
            return None

    def set_named(self, name: str, value: float):
        if is_read_only(name):
            raise ParameterError(f"Cannot assign to read-only parameter #<{name}>")
        (self.globals if name.startswith("_") else self.locals)[name] = float(value)

    def exists_number(self, key) -> float:
        """EXISTS of a numbered parameter: 1.0 inside 1..5602, else 0.0."""
        return 1.0 if 1 <= round(key) <= MAX_PARAMETER else 0.0

    def exists_named(self, name: str) -> float:
        table = self.globals if name.startswith("_") else self.locals
        return 1.0 if name in table or name in ALIASES or name in self.provided else 0.0

    @property
    def depth(self) -> int:
        """Subroutine calls below the main program."""
        return len(self._saved)

    def push(self, args=()):
        """Enter a subroutine call: save #1-#30 and the local named parameters, set #1.. to
        ``args`` and the rest of #1-#30 to 0 (as LinuxCNC)."""
        if len(args) > SUB_PARAMS:
            raise ParameterError(f"more than {SUB_PARAMS} subroutine arguments")
        self._saved.append((self.numbered[1:SUB_PARAMS + 1], self.locals))
        values = [float(a) for a in args]
        self.numbered[1:SUB_PARAMS + 1] = values + [0.0] * (SUB_PARAMS - len(values))
        self.locals = {}
        self.globals["_call_level"] = float(len(self._saved))

    def pop(self, value=None):
        """Leave a call: restore the caller's #1-#30 and locals; set #<_value> to ``value``
        (0 when None) and #<_value_returned> to 1 or 0."""
        saved, self.locals = self._saved.pop()
        self.numbered[1:SUB_PARAMS + 1] = saved
        self.globals["_value"] = 0.0 if value is None else float(value)
        self.globals["_value_returned"] = 0.0 if value is None else 1.0
        self.globals["_call_level"] = float(len(self._saved))
