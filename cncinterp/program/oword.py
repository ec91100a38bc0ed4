"""The O-word executor of the RS274NGC macro layer, as LinuxCNC 2.9 runs it (interp_o_word.cc):
subroutines (``O sub``/``endsub``/``call``/``return``, Fanuc ``M98``/``M99``, ``name.ngc``
files), ``if``/``while``/``do``/``repeat`` with ``break`` and ``continue``, and the parameter
settings of each line. :func:`expand` is the macro layer: it turns the program into plain
G-code lines before pygcode parses each block (:mod:`cncinterp.program.parameters` keeps the
parameters, :mod:`cncinterp.program.line_compiler` compiles each line and
:mod:`cncinterp.program.expressions` its expressions).

    params = Parameters()
    for number, text in expand(lines, params, program_dir="parts/"):
        ...                              # plain G-code: no '#', '[', O-words, M98/M99

``lines`` iterates (line number, text). The stage is lazy: each output line is yielded before
the next source line is read or executed, so a consumer that writes system parameters into
``params`` after each block (the interpreter: 5420-5428 current position, 5221-5389 work
offsets, ...) has them current when a later line reads them. Lines without ``#``, ``[``,
``O``/``o``, M98/M99, ``%`` or a leading ``/`` pass through unchanged (the fast path).

Line numbers: every expanded line carries the number of its source line in the program. Lines
of a subroutine read from its own file (``O<name> call`` finding ``name.ngc``) carry the
number of the outermost call line in the program, and errors inside such a file name it:
``GCodeError(call_line, "name.ngc:7: Attempt to divide by zero")``.

Numbers are written without exponent (``line_compiler.format_number``); values in the
program's units (mm or inch: the layer does not know units) and angles in degrees.
"""

from __future__ import annotations

import os

from .expressions import MacroSyntaxError, round_half_away
from .line_compiler import M98_M99, compile_line, is_plain, oword_line
from .parameters import ParameterError, Parameters
from ..stream.errors import GCodeError

MAX_CALL_DEPTH = 9              # calls below the main program (INTERP_SUB_ROUTINE_LEVELS 10,
#                                 which counts the main program)
MAX_IDLE_BLOCKS = 10_000_000    # blocks executed inside loops/calls without an axis word (X Y Z
#                                 A B C U V W) before the program is stopped as an endless loop


# -- cursors over line sequences -------------------------------------------------------------------

class _Stream:
    """The program's lines, read lazily. Lines from the oldest held position on are kept so
    that loops can jump back; only the last line read is kept while nothing is held."""

    def __init__(self, lines):
        self.it = iter(lines)
        self.buf: list = []
        self.base = self.pos = 0
        self.holds: list[int] = []

    def next(self):
        k = self.pos - self.base
        if k < len(self.buf):
            item = self.buf[k]
        else:
            item = next(self.it, None)
            if item is None:
                return None
            if self.holds:
                self.buf.append(item)
            else:                       # keep only the line just read (a loop may hold it)
                self.buf, self.base = [item], self.pos
        self.pos += 1
        return item

    def seek(self, pos: int):
        self.pos = pos

    def hold(self, pos: int):
        self.holds.append(pos)

    def release(self, pos: int):
        self.holds.remove(pos)
        keep = min(self.holds + [self.pos - 1])
        if keep > self.base:
            del self.buf[:keep - self.base]
            self.base = keep


class _List:
    """A recorded subroutine body."""

    def __init__(self, lines):
        self.lines = lines
        self.pos = 0

    def next(self):
        if self.pos >= len(self.lines):
            return None
        self.pos += 1
        return self.lines[self.pos - 1]

    def seek(self, pos: int):
        self.pos = pos

    def hold(self, pos: int):
        pass

    def release(self, pos: int):
        pass


class _Sub:
    __slots__ = ("kind", "lines", "origin")

    def __init__(self, kind, lines, origin):
        self.kind, self.lines, self.origin = kind, lines, origin


class _Frame:
    """One level of execution: main program, O-word subroutine ("sub") or M98 ("fanuc")."""

    __slots__ = ("cur", "kind", "key", "blocks", "origin", "line", "count")

    def __init__(self, cur, kind, key=None, origin=None, line=0, count=1):
        self.cur, self.kind, self.key, self.origin = cur, kind, key, origin
        self.blocks: list = []          # open if/while/do/repeat: [kind, key, pos, count, line]
        self.line, self.count = line, count


class _Exit(Exception):
    """Top-level M99 or a second '%': the program ends here."""


_LOOP_END = {"while": "endwhile", "do": "while", "repeat": "endrepeat"}


def expand(lines, params: Parameters, program_dir=None, search_path=(), block_delete=False):
    """Yield (line number, plain G-code text) for the (line number, text) pairs of ``lines``,
    executing parameter settings and O-words as LinuxCNC does. ``program_dir`` and
    ``search_path`` (folders) are searched for ``name.ngc`` when ``O<name> call`` names a
    subroutine the program does not define; ``block_delete`` skips lines that start with '/'
    (else the slash is dropped and the line runs). Raises words.GCodeError."""
    return _Expander(lines, params, program_dir, search_path, block_delete).run()


class _Expander:
    def __init__(self, lines, params, program_dir, search_path, block_delete):
        self.p = params
        self.main = _Stream(lines)
        self.frames = [_Frame(self.main, "main")]
        self.dirs = ([program_dir] if program_dir is not None else []) + list(search_path)
        self.block_delete = block_delete
        self.subs: dict[str, _Sub] = {}
        self.percent = False
        self.idle = 0

    def run(self):
        frames = self.frames
        while frames:
            f = frames[-1]
            item = f.cur.next()
            if item is None:
                self._frame_end(f)
                continue
            n, text = item
            deep = len(frames) > 1 or f.blocks
            if not deep and is_plain(text):
                yield item
                continue
            try:
                out, motion = self._block(f, n, text)
            except (ParameterError, MacroSyntaxError) as exc:
                line, where = self._where(f, n)
                raise GCodeError(line, where + exc.message) from None
            except OverflowError:
                line, where = self._where(f, n)
                raise GCodeError(line, where + "number out of range") from None
            except _Exit:
                return
            if deep:
                self.idle = 0 if motion else self.idle + 1
                if self.idle > MAX_IDLE_BLOCKS:
                    raise GCodeError(self._where(f, n)[0], f"{MAX_IDLE_BLOCKS} blocks in "
                                     "loops or subroutines without an axis word: endless loop")
            if out:
                yield (f.line if f.origin else n), out

    def _where(self, f, n):
        if f.origin is None:
            return n, ""
        return f.line, f"{os.path.basename(f.origin)}:{n}: "

    def _frame_end(self, f):
        if f.blocks:
            kind, key, _pos, _count, line = f.blocks[-1]
            raise GCodeError(self._where(f, line)[0],
                             f"missing O{key} {_LOOP_END.get(kind, 'endif')}")
        if f.kind == "main":
            self.frames.pop()
        else:
            self._return(f, None)

    def _block(self, f, n, text):
        """Execute one line of frame ``f``: (text to yield or None, has an axis word)."""
        s = text.lstrip()
        if s.startswith("/"):
            if self.block_delete:
                return None, False
            text = s[1:]
            s = text.lstrip()
        if s.startswith("%"):
            if self.percent or len(self.frames) > 1:
                raise _Exit
            self.percent = True
            return None, False
        line = compile_line(text)
        if line.plain is not None:
            return line.plain, line.motion
        self.p.globals["_line"] = float(n)
        if line.keyword is not None:
            self._oword(f, n, line)
            return None, False
        out, assigns = line.fn(self.p, self.p.numbered)
        if line.m98:
            target, loops = line.m98(self.p, self.p.numbered)
        for kind, target_, value in assigns:
            if kind:
                self.p.set_named(target_, value)
            else:
                self.p.numbered[target_] = value
        if line.m98:
            self._m98(f, n, target, loops)
        elif line.m99:
            self._m99(f, n)
        return out, line.motion

    # -- O-words ---------------------------------------------------------------------------
    def _oword(self, f, n, line):
        key, args = line.fn(self.p, self.p.numbered)
        kw = line.keyword
        if kw == "sub":
            if f.kind != "main":
                raise MacroSyntaxError("Nested subroutine definition")
            self._register(key, self._record(f.cur, key, n, "sub"), f.origin)
        elif kw == "":
            if f.kind != "main" or f.blocks:
                raise MacroSyntaxError(f"O{key} without a keyword inside a subroutine or loop")
            # at the top of the main program a bare O-word is its title (Fanuc O1 ... M30)
        elif kw in ("endsub", "return"):
            if f.kind != "sub":
                raise MacroSyntaxError(f"O{key} {kw} outside a subroutine")
            self._return(f, args[0] if args else None)
        elif kw == "call":
            sub = self._find(key, n)
            if sub.kind != "sub":
                raise MacroSyntaxError("Fanuc 'O....' subroutine must be called with 'M98'")
            self._call(f, n, key, sub)
            self.p.push(args)
        else:
            self._flow(f, n, key, kw, args)

    def _call(self, f, n, key, sub, count=1):
        if len(self.frames) > MAX_CALL_DEPTH:
            raise MacroSyntaxError(f"Too many nested subroutine calls (LinuxCNC allows "
                                   f"{MAX_CALL_DEPTH} below the main program)")
        line = f.line if f.origin else n
        self.frames.append(_Frame(_List(sub.lines), sub.kind, key, sub.origin, line, count))

    def _return(self, f, value):
        if f.kind == "fanuc":
            f.count -= 1
            if f.count > 0:
                f.cur.seek(0)
                return
        self.frames.pop()
        if f.kind == "sub":
            self.p.pop(value)

    def _m98(self, f, n, target, loops):
        if target is None:
            raise MacroSyntaxError("Found 'm98' code with no P-word")
        key = str(Parameters.index_of(target)) if target >= 1 else str(int(target))
        sub = self._find(key, n)
        if sub.kind != "fanuc":
            raise MacroSyntaxError("RS274NGC 'O... sub' subroutine must be called with "
                                   "'O... call', not 'M98'")
        count = int(round(loops))
        if count > 0:
            self._call(f, n, key, sub, count)

    def _m99(self, f, n):
        if f.kind == "fanuc":
            self._return(f, None)
        elif f.kind == "main":
            raise _Exit          # M99 in the main program ends it (LinuxCNC's rs274 does)
        else:
            raise MacroSyntaxError("RS274NGC 'O... sub' subroutine must end with "
                                   "'O... endsub', not 'M99'")

    def _flow(self, f, n, key, kw, args):
        """if/elseif/else/endif, while/endwhile, do/while, repeat/endrepeat, break, continue."""
        cur, top = f.cur, (f.blocks[-1] if f.blocks else None)
        is_top = top is not None and top[1] == key
        if kw == "if":
            if args[0] != 0.0:
                f.blocks.append(["if", key, 0, 0, n])
            else:
                self._skip_if(f, key, n)
        elif kw in ("elseif", "else", "endif"):
            if not (is_top and top[0] == "if"):
                raise MacroSyntaxError(f"O{key} {kw} without a matching O{key} if")
            f.blocks.pop()
            if kw != "endif":
                self._skip(f, key, ("endif",), n)
        elif kw == "while" and is_top and top[0] == "do":
            self._loop_end(f, top, args[0] != 0.0)
        elif kw == "while":
            if args[0] != 0.0:
                f.blocks.append(["while", key, cur.pos - 1, 0, n])
                cur.hold(cur.pos - 1)
            else:
                self._skip(f, key, ("endwhile",), n)
        elif kw == "do":
            f.blocks.append(["do", key, cur.pos, 0, n])
            cur.hold(cur.pos)
        elif kw == "repeat":
            count = round_half_away(args[0])
            if count > 0:
                f.blocks.append(["repeat", key, cur.pos, count, n])
                cur.hold(cur.pos)
            else:
                self._skip(f, key, ("endrepeat",), n)
        elif kw in ("endwhile", "endrepeat"):
            kind = kw[3:]
            if not (is_top and top[0] == kind):
                raise MacroSyntaxError(f"O{key} {kw} without a matching O{key} {kind}")
            self._loop_end(f, top, kind == "while" or top[3] > 1)
        else:
            self._break(f, n, key, kw)

    def _loop_end(self, f, block, again):
        """At a loop's end: jump back (a while re-reads its condition line) or leave it."""
        if block[0] == "repeat":
            block[3] -= 1
        if again:
            f.cur.seek(block[2])
            if block[0] == "while":
                f.blocks.pop()
                f.cur.release(block[2])
        else:
            f.blocks.pop()
            f.cur.release(block[2])

    def _break(self, f, n, key, kw):
        loops = [b for b in f.blocks if b[1] == key and b[0] in _LOOP_END]
        if not loops:
            raise MacroSyntaxError(f"O{key} {kw} outside an O{key} loop")
        block = loops[-1]
        while f.blocks[-1] is not block:
            f.blocks.pop()
        end = _LOOP_END[block[0]]
        if kw == "continue" and block[0] == "while":
            self._loop_end(f, block, True)
            return
        line = self._skip(f, key, (end,), n)
        if kw == "continue":
            args = line.fn(self.p, self.p.numbered)[1]
            self._loop_end(f, block, args[0] != 0.0 if block[0] == "do" else block[3] > 1)
        else:
            f.blocks.pop()
            f.cur.release(block[2])

    # -- skipping, recording and finding subroutines ---------------------------------------
    def _okey(self, line):
        if line.key is not None:
            return line.key
        try:
            return line.fn(self.p, self.p.numbered)[0]
        except (ParameterError, OverflowError):
            return None

    def _skip(self, f, key, kinds, n):
        """Read past lines of ``f`` without running them, up to O``key`` with a keyword in
        ``kinds``; returns that compiled line."""
        while True:
            item = f.cur.next()
            if item is None:
                raise MacroSyntaxError(f"missing O{key} {' or '.join(kinds)}")
            line = oword_line(item[1])
            if line is not None and line.keyword in kinds and self._okey(line) == key:
                return line

    def _skip_if(self, f, key, n):
        while True:
            line = self._skip(f, key, ("elseif", "else", "endif"), n)
            if line.keyword == "endif":
                return
            if line.keyword == "else" or line.fn(self.p, self.p.numbered)[1][0] != 0.0:
                f.blocks.append(["if", key, 0, 0, n])
                return

    def _record(self, cur, key, n, kind, origin=None):
        """The body of subroutine ``key`` (its lines up to and including O``key`` endsub, or
        the M99 line of a Fanuc subprogram), read from ``cur`` after its first line ``n``."""
        lines = []
        while True:
            item = cur.next()
            if item is None:
                end = "endsub" if kind == "sub" else "M99"
                self._record_error(origin, n, f"missing {end} of O{key}")
            lines.append(item)
            m, text = item
            line = oword_line(text)
            if line is not None:
                same = self._okey(line) == key
                if line.keyword in ("sub", "") and not (kind == "fanuc" and line.keyword == ""
                                                       and not same):
                    self._record_error(origin, m, "Nested subroutine definition")
                if line.keyword == "endsub" and same:
                    if kind == "sub":
                        return lines
                    self._record_error(origin, m, "Fanuc 'O....' subroutine definition must "
                                       "end with 'M99'")
            elif M98_M99.search(text):
                try:
                    m99 = compile_line(text.lstrip().lstrip("/")).m99
                except MacroSyntaxError:
                    m99 = False
                if m99 and kind == "fanuc":
                    return lines
                if m99:
                    self._record_error(origin, m, "RS274NGC 'O... sub' subroutine must end "
                                       "with 'O... endsub', not 'M99'")

    @staticmethod
    def _record_error(origin, line, message):
        if origin is None:
            raise GCodeError(line, message)
        raise MacroSyntaxError(f"{os.path.basename(origin)}:{line}: {message}")

    def _register(self, key, lines, origin, kind="sub"):
        self.subs.setdefault(key, _Sub(kind, lines, origin))

    def _find(self, key, n):
        """The subroutine ``key``: defined already, later in the program (read ahead and
        kept), or (named ones) in ``name.ngc`` in the program's folder or the search path."""
        if key in self.subs:
            return self.subs[key]
        main = self.main
        start = main.pos
        main.hold(start)
        refused = None
        try:
            while key not in self.subs:
                item = main.next()
                if item is None or (self.percent and item[1].lstrip().startswith("%")):
                    break
                line = oword_line(item[1])
                if line is None or line.keyword not in ("sub", ""):
                    continue
                kind, k = ("sub" if line.keyword else "fanuc"), self._okey(line)
                try:
                    self._register(k, self._record(main, k, item[0], kind), None, kind)
                except GCodeError as exc:
                    if kind == "sub":
                        raise
                    if k == key:    # else a bare O-word may be a program title
                        refused = exc
        finally:
            main.seek(start)
            main.release(start)
        if key not in self.subs and refused is not None:
            raise refused
        if key not in self.subs and key.startswith("<"):
            self._load_file(key)
        if key not in self.subs:
            raise MacroSyntaxError(f"Unknown subroutine O{key}" + (
                f" (no {key[1:-1]}.ngc in {', '.join(map(str, self.dirs)) or 'no folder'})"
                if key.startswith("<") else ""))
        return self.subs[key]

    def _load_file(self, key):
        for folder in self.dirs:
            path = os.path.join(folder, key[1:-1] + ".ngc")
            if not os.path.isfile(path):
                continue
            try:
                with open(path, "rb") as fh:
                    raw = fh.read().decode("ascii")
            except (OSError, UnicodeDecodeError) as exc:
                raise MacroSyntaxError(f"{path}: cannot read ({exc})") from None
            cur = _List([(i, t) for i, t in enumerate(raw.splitlines(), start=1)])
            while (item := cur.next()) is not None:
                line = oword_line(item[1])
                if line is not None and line.keyword == "sub" and self._okey(line) == key:
                    self._register(key, self._record(cur, key, item[0], "sub", path), path)
                    return
            raise MacroSyntaxError(f"{path} does not define O{key} sub")
