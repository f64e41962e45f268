"""Bin, block and assembly representations: parsing is strict, formats round-trip."""

import pytest

from duplog.errors import RepresentationError
from duplog.representation import (Bin, Block, format_facts, occupied_bins, parse_bins,
                                   parse_blocks, parse_facts)


def test_thesis_example_parses_and_round_trips():
    text = "d22(-5, -5, 0, b). d22(3, 3, 0, g). d24(-5, -5, 1, y). d42(-5,-5,2,r)."
    blocks = parse_blocks(text, n=5)
    assert blocks[0] == Block("d22", -5, -5, 0, "b")
    assert blocks[3] == Block("d42", -5, -5, 2, "r")
    assert parse_blocks(format_facts(blocks)) == blocks


def test_block_bins_follow_cr2_cr3():
    assert len(Block("d22", 0, 0, 0, "r").bins()) == 8
    d42 = Block("d42", -2, 0, 1, "g").bins()
    assert len(d42) == 16
    assert {x for x, _, _ in d42} == {-2, -1, 0, 1}
    assert {y for _, _, y in d42} == {2, 3}
    assert {z for _, z, _ in Block("d24", 0, 0, 0, "y").bins()} == {0, 1, 2, 3}


@pytest.mark.parametrize("text", [
    "bin(0,0,0,r)). halt.",
    "bin(0,0,0,r). :- halt.",
    "bin(0,0,0,X) :- true.",
    "bin(0,0,0,r)",
    "bin(0,0,0,purple).",
    "bin(0,0,0,r). foo(1).",
    "query(bin(0,0,0,r)).",
])
def test_smuggled_prolog_is_rejected(text):
    with pytest.raises(RepresentationError):
        parse_bins(text)


def test_bounds_and_kinds():
    with pytest.raises(RepresentationError, match="outside grid G"):
        parse_bins("bin(5,0,0,r).", n=5)
    with pytest.raises(RepresentationError, match="outside grid G"):
        parse_blocks("d42(2,0,0,r).", n=5)
    with pytest.raises(RepresentationError, match="not expected"):
        parse_bins("d22(0,0,0,r).")
    assert parse_facts("% a comment\nbin(1,2,3,y).\n") == [Bin(1, 2, 3, "y")]


def test_occupied_bins_colours():
    occ = occupied_bins([Block("d22", 0, 0, 0, "r"), Block("d22", 0, 0, 1, "b")])
    assert occ[(1, 1, 1)] == "r" and occ[(0, 0, 2)] == "b" and len(occ) == 16
