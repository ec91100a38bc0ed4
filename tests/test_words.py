"""The block reader: pygcode tokenises each block and gives the modal groups; words.py's own
checks and its work-arounds for what pygcode reads wrongly, each against pygcode's reading."""

import random

import pygcode.gcodes
import pygcode.words
import pytest
from pygcode.exceptions import GCodeWordStrError

from cncinterp.program import words
from cncinterp.program.interpreter import Interpreter
from cncinterp.program.words import GROUP, MOTION_CODES, read_block
from cncinterp.stream.errors import GCodeError

from .conftest import lines_of

# LinuxCNC 2.9's modal groups (RS274NGC manual, "Modal Groups"; interp_array.cc).
LINUXCNC_G = {
    0: "G4 G10 G28 G28.1 G30 G30.1 G52 G53 G92 G92.1 G92.2 G92.3",
    1: "G0 G1 G2 G3 G5 G5.1 G5.2 G5.3 G33 G33.1 G38.2 G38.3 G38.4 G38.5 G73 G74 G76 G80 "
       "G81 G82 G83 G84 G85 G86 G87 G88 G89",
    2: "G17 G18 G19 G17.1 G18.1 G19.1", 3: "G90 G91", 4: "G90.1 G91.1", 5: "G93 G94 G95",
    6: "G20 G21", 7: "G40 G41 G42 G41.1 G42.1", 8: "G43 G43.1 G43.2 G49", 10: "G98 G99",
    12: "G54 G55 G56 G57 G58 G59 G59.1 G59.2 G59.3", 13: "G61 G61.1 G64", 14: "G96 G97",
    15: "G7 G8"}
LINUXCNC_M = {4: "M0 M1 M2 M30 M60", 5: "M62 M63 M64 M65 M66 M67 M68", 6: "M6 M61",
              7: "M3 M4 M5", 8: "M7 M8 M9", 9: "M48 M49 M50 M51 M52 M53",
              10: " ".join(f"M{n}" for n in range(100, 200))}


def pygcode_reads(text):
    """What pygcode's own tokenizer makes of ``text``: [(letter, value)] or its error."""
    try:
        return [(w.letter, w.value) for w in pygcode.words.text2words(text)]
    except GCodeWordStrError as exc:
        return f"error: {exc}"


def refusal(text):
    with pytest.raises(GCodeError) as info:
        read_block(4, text)
    assert info.value.line == 4
    return info.value.message


# -- pygcode is the tokenizer ---------------------------------------------------------------

def test_the_words_are_pygcodes_tokens(monkeypatch):
    """read_block calls pygcode's text2words once, on the block without spaces or comments,
    and the values it returns are the ones pygcode's tokenizer gave."""
    assert words.text2words is pygcode.words.text2words
    calls = []

    def doubling_x(text):
        calls.append(text)
        for w in pygcode.words.text2words(text):
            yield pygcode.words.Word("X", 2 * w.value) if w.letter == "X" else w

    monkeypatch.setattr(words, "text2words", doubling_x)
    block = read_block(3, "N3 g1 X1.5 (cut) y2 F600 ; end")
    assert calls == ["N3g1X1.5y2F600"]
    assert block.g == ["G1"] and block.words == {"N": 3.0, "X": 3.0, "Y": 2.0, "F": 600.0}


def test_lines_pygcode_cannot_read_whole_still_go_through_it(monkeypatch):
    """On a line with a word pygcode mis-reads, the other words still come from pygcode."""
    calls = []

    def spy(text):
        calls.append(text)
        return pygcode.words.text2words(text)

    monkeypatch.setattr(words, "text2words", spy)
    block = read_block(1, "G1 X+1 T1.5 Y2 F600")
    assert calls == ["G1X1", "Y2F600"]
    assert block.words == {"X": 1.0, "T": 1.5, "Y": 2.0, "F": 600.0}


def test_the_modal_groups_come_from_pygcodes_classes(monkeypatch):
    class Plane:
        modal_group = 2

    monkeypatch.setattr(words, "word_gcode_class",
                        lambda w: Plane if (w.letter, w.value) == ("G", 1) else None)
    assert words._pygcode_groups() == {"G1": ("G", 2)}


def test_groups_are_linuxcncs():
    expected = {**{c: ("G", g) for g, codes in LINUXCNC_G.items() for c in codes.split()},
                **{c: ("M", g) for g, codes in LINUXCNC_M.items() for c in codes.split()}}
    assert GROUP == expected
    assert MOTION_CODES == set(LINUXCNC_G[1].split())


def test_the_linuxcnc_table_holds_only_what_pygcode_has_wrong_or_lacks():
    from_pygcode = words._pygcode_groups()
    for (letter, group), codes in words._LINUXCNC_GROUPS.items():
        for code in codes.split():
            assert from_pygcode.get(code) != (letter, group), code
    assert len(from_pygcode) > 60          # pygcode's table gives most groups


def test_every_word_pygcode_is_given_it_reads_as_linuxcnc_does():
    """_READABLE's claim, on random words: a line of words it accepts is read by pygcode's
    tokenizer to exactly the numbers written (letters other than O, signs, dots, digits)."""
    rng = random.Random(11)
    letters = "ABCDEFGHIJKLMNPQRSTUVWXYZabcdefghijklmnpqrstuvwxyz"
    checked = 0
    for _ in range(3000):
        line = []
        for _ in range(rng.randint(1, 5)):
            number = "".join(rng.choice("0123456789.-+") for _ in range(rng.randint(1, 6)))
            line.append((rng.choice(letters), number))
        text = "".join(letter + number for letter, number in line)
        if words._READABLE.fullmatch(text) is None:
            continue
        checked += 1
        assert [(l, float(v)) for l, v in pygcode_reads(text)] == \
            [(l.upper(), float(n)) for l, n in line], text
    assert checked > 300


# -- pygcode's mis-reads and how the reader works around them --------------------------------

@pytest.mark.parametrize("text,pygcode,g,values", [
    # pygcode's float pattern has no '+' sign: LinuxCNC reads X+1 as X1
    ("X+1", "error: word 'X' value invalid", [], {"X": 1.0}),
    # G and M: pygcode reads \d+(\.\d)?, drops what follows or refuses it
    ("G1.25X1", [("G", 1.2), ("X", 1.0)], ["G1.25"], {"X": 1.0}),
    ("G01.00", "error: block code remaining '0'", ["G1"], {}),
    ("G.5", "error: word 'G' value invalid", ["G0.5"], {}),
    # L, N and T: pygcode reads digits only (T as a string)
    ("T1.5M6", [("T", "1"), ("M", 6.0)], [], {"T": 1.5}),
    ("L-1", "error: word 'L' value invalid", [], {"L": -1.0}),
    ("N1.5G1", [("N", 1), ("G", 1.0)], ["G1"], {"N": 1.5}),
])
def test_words_pygcode_misreads_are_read_here(text, pygcode, g, values):
    assert pygcode_reads(text) == pygcode
    block = read_block(1, text)
    assert block.g == g and block.words == values


@pytest.mark.parametrize("text,pygcode,message", [
    # pygcode skips what it cannot read between words: X1..2Y3 would be X1 Y3
    ("X1..2Y3", [("X", 1.0), ("Y", 3.0)], "malformed number 'X1..2'"),
    ("X1.2.3Y3", [("X", 1.2), ("Y", 3.0)], "malformed number 'X1.2.3'"),
    ("X+-1", "error: word 'X' value invalid", "malformed number 'X+-1'"),
    ("G1X1&Y2", [("G", 1.0), ("X", 1.0), ("Y", 2.0)], "character '&' is not valid G-code"),
    # pygcode's \d takes any Unicode digit: X\u0663 would be X3
    ("G1X\u0663", [("G", 1.0), ("X", 3.0)],
     "character '\u0663' (U+0663) is not valid G-code outside a comment"),
    # pygcode reads O's value as the rest of the line
    ("G1O100", [("G", 1.0), ("O", "100")], "O-words (subroutines, loops) are not supported"),
])
def test_text_pygcode_would_skip_or_swallow_is_refused(text, pygcode, message):
    assert pygcode_reads(text) == pygcode
    assert refusal(text) == message


def test_m6_t1_keeps_t_as_the_tool_word():
    """pygcode's words2gcodes makes T1 a parameter of M6 (no tool selection); the reader
    keeps the words in order and the interpreter selects, then changes, the tool."""
    gcodes, rest = pygcode.gcodes.words2gcodes(list(pygcode.words.text2words("M6T1")))
    assert [type(g).__name__ for g in gcodes] == ["GCodeToolChange"] and not rest
    assert "T" in gcodes[0].params
    block = read_block(1, "M6 T1")
    assert block.m == ["M6"] and block.words == {"T": 1.0}


@pytest.mark.parametrize("text,message", [
    ("G80 G0 G1 X1", "two motion codes on one line (G0 and G1)"),     # pygcode: G80 no group
    ("G4 P1 G92 X0", "two codes of one modal group on one line (G4 and G92)"),     # group 0
    ("G52 X1 G10 L2 P1", "two codes of one modal group on one line (G52 and G10)"),   # G52 unknown
    ("M6 M61 Q1", "two codes of one modal group on one line (M6 and M61)"),
    ("M62 M64 P1", "two codes of one modal group on one line (M62 and M64)"),
    ("M50 M51 P1", "two codes of one modal group on one line (M50 and M51)"),
    ("M100 M101", "two codes of one modal group on one line (M100 and M101)"),  # pygcode: none
    ("G84 G81 X1", "two motion codes on one line (G84 and G81)"),
])
def test_linuxcnc_groups_where_pygcode_has_none(text, message):
    assert refusal(text) == message


def test_codes_pygcode_does_not_know_are_read():
    assert pygcode.gcodes.word_gcode_class(pygcode.words.Word("G", 52)) is None
    assert pygcode.gcodes.word_gcode_class(pygcode.words.Word("M", 100)) is None
    block = read_block(1, "G52 X1 M100 P2")
    assert block.g == ["G52"] and block.m == ["M100"] and block.words == {"X": 1.0, "P": 2.0}


@pytest.mark.parametrize("text,message", [
    ("T1.5 M6", "tool number T1.5 must be a whole number >= 0"),
    ("G1.25 X1", "G1.25 is not supported"),
    ("G91 G81 X1 Z-1 R1 L-1 F60", "L (repeats) must be a whole number >= 1, got -1"),
])
def test_the_interpreter_sees_the_numbers_written(xyz, text, message):
    with pytest.raises(GCodeError) as info:
        list(Interpreter(xyz).run(lines_of(text)))
    assert info.value.message == message and info.value.line == 1


# -- LinuxCNC's checks that pygcode lacks ---------------------------------------------------

def test_an_overflowing_code_number_is_refused():
    assert refusal("G" + "9" * 400) == "word G has a non-finite value"
    assert read_block(1, "L" + "9" * 400).words == {"L": float("inf")}


def test_a_long_malformed_number_is_refused():
    """(Its time, linear in the length: benchmarks/parse_speed.py --pathological.)"""
    assert refusal("G1X" + "9" * 4000 + "..") == f"malformed number 'X{'9' * 4000}..'"
    assert refusal("G1X-." + "1" * 4000 + ".") == f"malformed number 'X-.{'1' * 4000}.'"


def test_a_full_length_line_of_codes_is_read():
    """(Its time: benchmarks/parse_speed.py --pathological.)"""
    text = "".join(f"G{n}" for n in range(100, 1000))[:words.MAX_BLOCK]
    block = read_block(1, text)
    assert len(block.g) > 800


def test_errors_keep_the_order_of_the_words():
    assert refusal("G1 X1 X2 Y1..2") == "word X appears twice"
    assert refusal("G1 X1..2 X1 X2") == "malformed number 'X1..2'"
    assert refusal("G1 T1.5 G2 X1") == "two motion codes on one line (G1 and G2)"


@pytest.mark.parametrize("text,g", [
    ("G90 G17 G40 G80 G00 G21", ["G90", "G17", "G40", "G0", "G21"]),    # as CAM posts write it
    ("G0 G80 X1", ["G0"]),
    ("G80 G81 X1 Z-1 R1", ["G81"]),
    ("G80 G80", ["G80"]),
])
def test_g80_beside_another_motion_code_is_dropped_as_linuxcnc_reads_it(text, g):
    """LinuxCNC's read_g: G80 with another group-1 code on a line is ignored, in either
    order; two real motion codes stay refused (test_linuxcnc_groups_where_pygcode_has_none)."""
    assert read_block(1, text).g == g


def test_polar_words_are_read():
    block = read_block(1, "G1 @5.5^-90 F100")
    assert block.words == {"@": 5.5, "^": -90.0, "F": 100.0}
    assert refusal("G1 @1 @2") == "word @ appears twice"
    assert refusal("G1 ^") == "word ^ has no number"
