"""Steps III and IV with the real knowledge bases and ProbLog 2 (duplog.logic).

Bin sets are made from known assemblies (duplog.representation.occupied_bins)
and their visible surface; the expected results are what the rules and the
knowledge bases' parameters imply (parameters read from the KB, not copied).
"""

import math
import os

import pytest

from duplog.assembly import violations
from duplog.sim.demo import demo_blocks
from duplog.logic import assembly_grouping, block_grouping, group_assembly, group_blocks, knowledge_base
from duplog.logic.engine import KB_DIR, KnowledgeBase
from duplog.representation import Bin, Block, Evidence, occupied_bins, parse_blocks

OPEN_DOMAIN = os.path.join(KB_DIR, "domain_open.pl")


def kb3():
    return knowledge_base("block_grouping.pl")


def kb4(domain=None):
    return knowledge_base("assembly_grouping.pl", **({"domain": domain} if domain else {}))


def params(kb):
    return {name: float(value) for name, value in kb.facts("param", 2)}


def all_bins(blocks):
    return sorted(Bin(x, z, y, c) for (x, z, y), c in occupied_bins(blocks).items())


def visible_bins(blocks):
    """Bins with a face open to the outside (sideways or up): the surface a scan can see."""
    occ = occupied_bins(blocks)
    out = []
    for (x, z, y), c in occ.items():
        if any(n not in occ for n in ((x + 1, z, y), (x - 1, z, y), (x, z + 1, y), (x, z - 1, y), (x, z, y + 1))):
            out.append(Bin(x, z, y, c))
    return sorted(out)


def d22_tiles(blocks):
    """The 2x2 blocks a step III should find for an assembly: one per 2x2 tile."""
    out = []
    for b in blocks:
        w, d = b.size
        out += [Block("d22", b.x + i, b.z + k, b.y, b.c) for i in range(0, w, 2) for k in range(0, d, 2)]
    return sorted(out)


def srt(blocks):
    return sorted(blocks)


CUBE = [(x, z, y) for y in (0, 1) for x in (0, 1) for z in (0, 1)]  # the 8 bins of d22(0,0,0,_)


# --- step III: table 5.1 ----------------------------------------------------------

@pytest.mark.parametrize("n", range(1, 9))
def test_table_5_1_grouping_of_n_bins(n):
    kb = kb3()
    p = params(kb)
    bins = [Bin(x, z, y, "r") for (x, z, y) in CUBE[:n]]
    blocks, steps = block_grouping.run(kb, bins)
    as_block = p["p_block"] * p["p_fn"] ** (8 - n)
    as_noise = p["p_fp"] ** n
    best = steps[0][2][0]
    if as_block > as_noise:
        assert blocks == [Block("d22", 0, 0, 0, "r")]
        assert math.isclose(best.probability, as_block, rel_tol=1e-9)
    else:
        assert blocks == []
        assert math.isclose(best.probability, as_noise, rel_tol=1e-9)
    # Table 5.1's boundary: three bins are a block, two are noise.
    assert (blocks != []) == (n >= 3)


def test_explanation_agrees_with_problog_maxsat_route(tmp_path, monkeypatch):
    """The in-process MaxSAT optimum equals ProbLog's own route: its CNF and the bundled maxsatz."""
    import tempfile

    # maxsatz appends to a file "resulttable" in its working directory, and
    # ProbLog leaves its input .cnf files in the temporary directory: keep
    # both in tmp_path, away from the user's and the repository's directories.
    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))
    from problog.cnf_formula import CNF
    from problog.constraint import TrueConstraint
    from problog.evaluator import SemiringLogProbability
    from problog.formula import LogicDAG, LogicFormula
    from problog.logic import Term
    from problog.maxsat import get_solver

    from duplog.logic import engine as E

    class ExplanationWeights(SemiringLogProbability):
        """-ln p for a true fact, nothing for a false one (problog_max, not mpe)."""

        def neg_value(self, a, key=None):
            return self.one()

    kb = kb3()
    for n in (3, 6, 8):
        bins = [Bin(x, z, y, "g") for (x, z, y) in CUBE[:n]] + [Bin(4, 4, 0, "g")]
        facts = block_grouping.query_facts("g", [(0, bins)], {}, block_grouping.worth_counts(kb))
        mine = kb.explain("grouping", facts, 1)[0]
        kb._load()
        db = kb._db.extend()
        for f, a in facts:
            db.add_fact(E._term(f, a))
        lf = kb._engine.ground(db, Term("grouping"), target=LogicFormula(), label="query")
        dag = LogicDAG.create_from(lf)
        qnode = [i for _, i, _ in dag.labeled()][0]
        cnf = CNF.create_from(dag)
        cnf.add_constraint(TrueConstraint(qnode))
        model = get_solver().evaluate(cnf, semiring=ExplanationWeights())
        theirs = sorted(E._fact_of(dag.get_node(v).name) for v in model
                        if v > 0 and type(dag.get_node(v)).__name__ == "atom"
                        and dag.get_node(v).probability is not None)
        assert tuple(theirs) == mine.facts


# --- step III: scenes ---------------------------------------------------------------

def test_clean_demo_bins_give_one_d22_per_tile():
    blocks = demo_blocks()
    assert srt(group_blocks(all_bins(blocks))) == d22_tiles(blocks)


def test_missing_bins_and_noise_bins():
    blocks = demo_blocks()
    bins = all_bins(blocks)
    # Drop two bins of every tile (false negatives), add isolated bins (false positives).
    dropped = {sorted(t.bins())[i] for t in d22_tiles(blocks) for i in (0, 3)}
    noise = [Bin(4, -5, 0, "y"), Bin(-1, 4, 3, "g"), Bin(2, -5, 6, "r"), Bin(2, -4, 6, "r")]
    got = group_blocks([b for b in bins if (b.x, b.z, b.y) not in dropped] + noise)
    assert srt(got) == d22_tiles(blocks)


def test_hidden_block_is_not_found_and_the_rest_is():
    # A blue 2x2 inside a ring of four blocks, a red 2x2 lid on it: no face open.
    ring = parse_blocks("d42(-2,-2,0,r). d24(2,-2,0,b). d42(0,2,0,g). d24(-2,0,0,y)."
                        " d22(0,0,0,b). d22(0,0,1,r).", kinds=("d22", "d24", "d42"), n=5)
    assert violations(ring) == []
    hidden = Block("d22", 0, 0, 0, "b")
    vis = visible_bins(ring)
    assert not [b for b in vis if (b.x, b.z, b.y) in {c for c in hidden.bins()}]
    got = group_blocks(vis)
    assert hidden not in got
    assert srt(got) == d22_tiles([b for b in ring if b != hidden])


def test_candidate_blocks_stay_inside_the_grid():
    # Bins in the corner column only: any block explaining them must lie in G (CR1).
    bins = [Bin(4, 4, y, "b") for y in (0, 1)] + [Bin(3, 4, 0, "b"), Bin(4, 3, 0, "b")]
    got = group_blocks(bins)
    assert got == [Block("d22", 3, 3, 0, "b")]
    assert all(b.in_grid() for b in got)


def test_blocks_found_before_in_a_layer_are_respected():
    # A full red cube, and green bins that a window overlapping the red block would group best.
    red = Block("d22", 0, 0, 0, "r")
    greens = [Bin(2, 0, y, "g") for y in (0, 1)] + [Bin(2, 1, y, "g") for y in (0, 1)]
    got = group_blocks(all_bins([red]) + greens)
    assert red in got
    for g in [b for b in got if b.c == "g"]:
        assert not set(g.footprint()) & set(red.footprint())


# --- step III: evidence from free space ---------------------------------------------------

def _states(e, h, f, colour="r", through=()):
    """Evidence over the 8 - n missing bins of d22(0,0,0): e seen empty, h unknown, f faint of colour;
    the bins ``through`` (held ones) seen empty too."""
    return lambda missing: Evidence(frozenset(missing[:e]) | frozenset(through), frozenset(missing[e:e + h]),
                                    {b: colour for b in missing[e + h:e + h + f]})


@pytest.mark.parametrize("n, e, h, f, t", [(4, 0, 4, 0, 0), (4, 4, 0, 0, 0), (2, 0, 6, 0, 0), (2, 0, 0, 6, 0),
                                           (1, 0, 7, 0, 0), (3, 2, 3, 0, 0), (6, 0, 1, 1, 0), (5, 0, 0, 3, 0),
                                           (2, 3, 3, 0, 0), (8, 0, 0, 0, 0), (8, 0, 0, 0, 1), (8, 0, 0, 0, 4),
                                           (6, 0, 2, 0, 2), (4, 0, 4, 0, 1)])
def test_bins_are_weighed_by_what_the_rays_saw(n, e, h, f, t):
    """P_block * P_seen_empty^(E+S) * P_hidden^H * P_faint^F * P_fn^rest against the bins as noise
    (S: held bins the rays saw through)."""
    kb = kb3()
    p = params(kb)
    bins = [Bin(x, z, y, "r") for (x, z, y) in CUBE[:n]]
    ev = _states(e, h, f, through=CUBE[:t])(CUBE[n:])
    blocks, steps = block_grouping.run(kb, bins, evidence=ev)
    rest = 8 - n - e - h - f
    as_block = (p["p_block"] * p["p_seen_empty"] ** (e + t) * p["p_hidden"] ** h * p["p_faint"] ** f
                * p["p_fn"] ** rest)
    as_noise = p["p_fp"] ** n
    best = steps[0][2][0]
    assert math.isclose(best.probability, max(as_block, as_noise), rel_tol=1e-9)
    assert (blocks == [Block("d22", 0, 0, 0, "r")]) == (as_block > as_noise)


def test_worth_seen_admits_the_windows_more_probable_as_a_block_than_as_noise():
    """worth_seen/5, asked count by count, against the formula of the KB's head on every combination."""
    kb = kb3()
    p = params(kb)
    worth = block_grouping.worth_seen_counts(kb)
    admitted = 0
    for n in range(1, 9):
        for e in range(9 - n):
            for h in range(9 - n - e):
                for f in range(9 - n - e - h):
                    for t in (0, 1, n):
                        rest = 8 - n - e - h - f
                        p_block = (p["p_block"] * p["p_seen_empty"] ** (e + t) * p["p_hidden"] ** h
                                   * p["p_faint"] ** f * p["p_fn"] ** rest)
                        want = p_block > p["p_fp"] ** n
                        assert ((n, e, h, f, t) in worth) == want, (n, e, h, f, t)
                        admitted += want
    assert 100 < admitted
    assert (9, 0, 0, 0, 0) not in worth and (4, 4, 4, 0, 0) not in worth    # no such window


def test_faint_bins_of_another_colour_are_false_negatives():
    kb = kb3()
    p = params(kb)
    bins = [Bin(x, z, y, "r") for (x, z, y) in CUBE[:4]]
    ev = _states(0, 0, 4, colour="g")(CUBE[4:])
    _, steps = block_grouping.run(kb, bins, evidence=ev)
    assert math.isclose(steps[0][2][0].probability, p["p_block"] * p["p_fn"] ** 4, rel_tol=1e-9)


def test_a_block_whose_back_half_is_hidden_is_placed_over_it():
    """The front half of d22(0,0,0,b) seen; the bins behind it unknown, those in front seen empty."""
    front = [Bin(x, 0, y, "b") for x in (0, 1) for y in (0, 1)]
    behind = frozenset((x, 1, y) for x in (0, 1) for y in (0, 1))
    around = frozenset((x, z, y) for x in range(-2, 4) for z in range(-2, 4) for y in (0, 1)) - behind
    ev = Evidence(around - {(b.x, b.z, b.y) for b in front}, behind)
    assert group_blocks(front, evidence=ev) == [Block("d22", 0, 0, 0, "b")]
    # Without the evidence (the thesis) the window shifted onto the empty bins ties with it.
    _, steps = block_grouping.run(kb3(), front, k=2)
    tied = steps[0][2]
    assert len(tied) == 2 and math.isclose(tied[0].probability, tied[1].probability, rel_tol=1e-9)
    assert {e.with_functor("block")[0][:2] for e in tied} == {(0, 0), (0, -1)}


def test_a_block_is_not_placed_on_bins_the_rays_saw_through():
    """Six bins of d22(0,0,0,g) seen, two hidden; a misplaced view adds the four bins of the
    columns (0, 2) and (1, 2), which other views' rays pass through.  Without the evidence of
    them the windows (0, 0) and (0, 1) tie; with it the block is (0, 0)."""
    held = [(0, 0, 0), (1, 0, 0), (0, 0, 1), (1, 0, 1), (0, 1, 1), (1, 1, 1)]
    stray = [(0, 2, 1), (1, 2, 1), (0, 2, 0), (1, 2, 0)]
    bins = [Bin(x, z, y, "g") for x, z, y in held + stray]
    hidden = frozenset({(0, 1, 0), (1, 1, 0)})
    around = frozenset((x, z, y) for x in range(-2, 4) for z in range(-2, 5) for y in (0, 1))
    blind = Evidence(around - set(held) - set(stray) - hidden, hidden)
    _, steps = block_grouping.run(kb3(), bins, k=2, evidence=blind)
    tied = steps[0][2]
    assert math.isclose(tied[0].probability, tied[1].probability, rel_tol=1e-9)
    seen = Evidence(blind.empty | set(stray), hidden)
    assert group_blocks(bins, evidence=seen) == [Block("d22", 0, 0, 0, "g")]


def test_bins_seen_empty_are_not_filled_by_a_block():
    # Three bins make a block in the thesis (table 5.1); with the other five seen empty they are noise.
    three = [Bin(x, z, y, "y") for (x, z, y) in CUBE[:3]]
    assert group_blocks(three) == [Block("d22", 0, 0, 0, "y")]
    ev = Evidence(frozenset((x, z, y) for x in range(-2, 4) for z in range(-2, 4) for y in (0, 1)) -
                  {(b.x, b.z, b.y) for b in three})
    assert group_blocks(three, evidence=ev) == []


# --- step IV --------------------------------------------------------------------------

def test_demo_block_representation_gives_the_demo_assembly():
    blocks = demo_blocks()
    assert srt(group_assembly(d22_tiles(blocks))) == srt(blocks)


def test_two_same_coloured_2x2_side_by_side_under_sr1_become_a_2x4():
    p = params(kb4())
    pair = [Block("d22", 0, 0, 0, "y"), Block("d22", 2, 0, 0, "y")]
    got, expl = assembly_grouping.run(kb4(), pair)
    assert got == [Block("d42", 0, 0, 0, "y")]
    assert math.isclose(expl[0].probability, p["p_d42"])
    along_z = [Block("d22", 0, 0, 0, "g"), Block("d22", 0, 2, 0, "g")]
    assert group_assembly(along_z) == [Block("d24", 0, 0, 0, "g")]


def test_second_same_coloured_pair_when_that_colour_has_no_2x4_left():
    """D holds one yellow 2x4 and one yellow 2x2: of two yellow pairs one is the 2x4, the other a 2x2 and noise."""
    p = params(kb4())
    pairs = [Block("d22", -4, -4, 0, "y"), Block("d22", -2, -4, 0, "y"),
             Block("d22", 2, 1, 0, "y"), Block("d22", 2, 3, 0, "y")]
    got, expl = assembly_grouping.run(kb4(), pairs)
    assert violations(got) == []
    assert sorted(b.kind for b in got) in (["d22", "d24"], ["d22", "d42"])
    assert math.isclose(expl[0].probability, max(p["p_d24"], p["p_d42"]) * p["p_d22"] * p["p_noise"])


def test_two_same_coloured_2x2_without_sr1_stay_two_2x2():
    """SR1 lifted: two d22 (P_d22^2) beat one 2x4 (P_d42) by the probabilities."""
    kb = kb4(OPEN_DOMAIN)
    p = params(kb)
    assert p["p_d22"] ** 2 > p["p_d42"]
    pair = [Block("d22", 0, 0, 0, "y"), Block("d22", 2, 0, 0, "y")]
    got, expl = assembly_grouping.run(kb, pair)
    assert srt(got) == srt(pair)
    assert math.isclose(expl[0].probability, p["p_d22"] ** 2)


def test_a_fourth_red_2x4_is_impossible_under_sr1():
    # Four red pairs in a row of separate layer-0 places: D holds two red 2x4 and one red 2x2.
    pairs = []
    for x0, z0 in ((-5, -5), (-5, -1), (-5, 3), (1, -5)):
        pairs += [Block("d22", x0, z0, 0, "r"), Block("d22", x0 + 2, z0, 0, "r")]
    got = group_assembly(pairs)
    assert violations(got) == []
    assert sum(b.kind in ("d24", "d42") for b in got) == 2
    assert sum(b.kind == "d22" for b in got) == 1
    # Everything kept is one of the input places, nothing invented.
    assert {c for b in got for c in b.footprint()} <= {c for b in pairs for c in b.footprint()}


def test_a_floating_block_is_noise():
    ground = Block("d22", 0, 0, 0, "b")
    floating = Block("d22", 3, 3, 2, "g")
    assert group_assembly([ground, floating]) == [ground]


def test_a_block_hanging_under_a_supported_block_stays():
    # CR6: "a supported block directly under or above": the green 2x2 hangs under the red 2x4.
    tower = [Block("d22", 0, 0, 0, "b"), Block("d22", 0, 0, 1, "y")]
    bridge = [Block("d22", 0, 0, 2, "r"), Block("d22", 2, 0, 2, "r")]
    hanging = Block("d22", 2, 0, 1, "g")
    got = group_assembly(tower + bridge + [hanging])
    assert hanging in got
    assert Block("d42", 0, 0, 2, "r") in got


def test_a_block_hanging_under_a_hanging_block_stays():
    # The red 2x2 hangs under the red 2x4 bridge, the blue 2x4 hangs under the red 2x2.
    assembly = parse_blocks("d22(0,0,0,b). d22(0,0,1,y). d22(0,0,2,g). d42(0,0,3,r)."
                            " d22(2,0,2,r). d24(2,0,1,b).", kinds=("d22", "d24", "d42"), n=5)
    assert violations(assembly) == []
    assert srt(group_assembly(d22_tiles(assembly))) == srt(assembly)


def test_blocks_cannot_hold_each_other_up():
    # Two blocks at layer 1 and 2, stacked, with nothing on the ground: both float.
    got = group_assembly([Block("d22", 0, 0, 1, "r"), Block("d22", 0, 0, 2, "g")])
    assert got == []


def test_overlapping_input_blocks_keep_one():
    given = [Block("d22", 0, 0, 0, "r"), Block("d22", 1, 0, 0, "g")]
    got = group_assembly(given)
    assert len(got) == 1 and got[0] in given      # CR7: the other one is explained as noise


# --- round trip: visible bins through III and IV ----------------------------------------

ASSEMBLIES = {
    "demo": None,
    "staircase": "d42(-4,-4,0,r). d24(0,-4,0,b). d22(-4,-4,1,y). d42(-2,-4,1,r). d22(-2,-4,2,g).",
    "towers": "d22(-5,3,0,g). d24(3,-5,0,y). d22(3,-5,1,b). d42(-1,-1,0,r). d22(-1,-1,1,r). d24(1,-1,1,g).",
}


@pytest.mark.parametrize("name", sorted(ASSEMBLIES))
def test_round_trip_visible_bins_give_the_assembly_back(name):
    text = ASSEMBLIES[name]
    blocks = demo_blocks() if text is None else parse_blocks(text, kinds=("d22", "d24", "d42"), n=5)
    assert violations(blocks) == []
    assert srt(group_assembly(group_blocks(visible_bins(blocks)))) == srt(blocks)


# --- a researcher changes the knowledge bases --------------------------------------------

def test_changed_parameter_changes_the_grouping(tmp_path):
    """The parameters at the head of the KB decide (and the static predicates follow them)."""
    from duplog.logic.engine import KnowledgeBase

    text = open(os.path.join(KB_DIR, "block_grouping.pl")).read()
    assert "param(p_fp, 0.02)." in text
    kb = tmp_path / "noisy.pl"
    kb.write_text(text.replace("param(p_fp, 0.02).", "param(p_fp, 0.2)."))
    noisy = KnowledgeBase(str(kb))
    three = [Bin(x, z, y, "r") for (x, z, y) in CUBE[:3]]
    five = [Bin(x, z, y, "r") for (x, z, y) in CUBE[:5]]
    assert group_blocks(three) == [Block("d22", 0, 0, 0, "r")]
    # With P_fp = 0.2: 0.95 * 0.2^5 < 0.2^3, three bins are noise now; five still a block.
    assert group_blocks(three, kb=noisy) == []
    assert group_blocks(five, kb=noisy) == [Block("d22", 0, 0, 0, "r")]


def test_lifting_sr1_is_a_change_of_facts(tmp_path):
    domain = open(os.path.join(KB_DIR, "domain.pl")).read()
    assert "\nfixed_set.\n" in domain
    lifted = tmp_path / "lifted.pl"
    lifted.write_text(domain.replace("\nfixed_set.\n", "\n"))
    pairs = []
    for x0, z0 in ((-5, -5), (-5, -1), (-5, 3), (1, -5)):
        pairs += [Block("d22", x0, z0, 0, "r"), Block("d22", x0 + 2, z0, 0, "r")]
    got = group_assembly(pairs, kb=knowledge_base("assembly_grouping.pl", domain=str(lifted)))
    # Without the fixed set every pair is kept; two d22 beat a 2x4 by the probabilities.
    assert srt(got) == srt(pairs)


def test_a_query_with_only_certain_or_impossible_facts_is_explained(tmp_path):
    """Probabilities of 1 and 0 leave the solver nothing to weigh: still an answer, not a crash."""
    path = tmp_path / "certain.pl"
    path.write_text("1::h.\nq :- h.\n0.0::g.\nr :- \\+ g.\ns :- g.\n")
    kb = KnowledgeBase(str(path), domain=None, store=False)
    assert [e.probability for e in kb.explain("q", [], k=3)] == [1.0]
    assert [e.probability for e in kb.explain("r", [], k=3)] == [1.0]
    assert kb.explain("s", []) == []
