"""The memo of ground programs is right: each group asked relative to its corner gives the
answer that grounding the same query in the grid's own coordinates gives.

The knowledge bases never read an absolute position (their stated rule), so a
group of bins or blocks moved anywhere has one ground program.  These tests
check that on hundreds of random groups and scenes (random assemblies of set
D, random bins anywhere in G, groups at the grid's edge where CR1 cuts
windows, blocks of earlier colours, floating and clashing 2x2 blocks, more
than set D makes): the memo path (canonical queries, ground programs shared
between recurring groups, step IV split into groups and SR1) against a
knowledge base without any store, asked the whole query in absolute
coordinates.
"""

import math
import os
import random

import pytest

from duplog.errors import AssemblyError
from duplog.evaluation.generate import generate
from duplog.logic import assembly_grouping, block_grouping
from duplog.logic.engine import KB_DIR, Explanation, KnowledgeBase, moved
from duplog.representation import Bin, Block, Evidence

from test_logic import visible_bins

N = 5
OPEN_DOMAIN = os.path.join(KB_DIR, "domain_open.pl")


def random_bins(rng):
    """Bins of one colour scattered in a random 2 to 5 bins wide patch anywhere in G, edges included."""
    w, d = rng.randint(2, 5), rng.randint(2, 5)
    x0 = rng.choice([-N, N - w, rng.randint(-N, N - w)])
    z0 = rng.choice([-N, N - d, rng.randint(-N, N - d)])
    layer = rng.randint(0, 3)
    c = rng.choice("rgby")
    cells = [(x, z, y) for x in range(x0, x0 + w) for z in range(z0, z0 + d)
             for y in (2 * layer, 2 * layer + 1)]
    keep = rng.uniform(0.3, 1.0)
    return sorted(Bin(x, z, y, c) for x, z, y in cells if rng.random() < keep)


def step3_groups(rng, count):
    """(colour, layer, group bins, taken) of random scenes: assemblies' surfaces and scattered bins."""
    out = []
    seed = 0
    while len(out) < count:
        seed += 1
        if seed % 3:
            bins = visible_bins(generate(rng.randint(1, 9), seed=1000 + seed))
        else:
            bins = random_bins(rng) + random_bins(rng)
        for layer, colour, part in block_grouping.layer_queries(bins):
            for group in block_grouping.components(part):
                taken = {}
                if rng.random() < 0.4:      # a block of an earlier colour next to the group
                    b = rng.choice(group)
                    tx, tz = b.x + rng.randint(-2, 1), b.z + rng.randint(-2, 1)
                    taken[layer] = {(tx + i, tz + k) for i in (0, 1) for k in (0, 1)}
                out.append((colour, layer, group, taken))
    return out[:count]


@pytest.fixture(scope="module")
def kbs(tmp_path_factory):
    store = str(tmp_path_factory.mktemp("store"))
    path3 = os.path.join(KB_DIR, "block_grouping.pl")
    path4 = os.path.join(KB_DIR, "assembly_grouping.pl")
    return {"memo3": KnowledgeBase(path3, store=store), "fresh3": KnowledgeBase(path3, store=False),
            "memo4": KnowledgeBase(path4, store=store), "fresh4": KnowledgeBase(path4, store=False),
            "memo4o": KnowledgeBase(path4, domain=OPEN_DOMAIN, store=store),
            "fresh4o": KnowledgeBase(path4, domain=OPEN_DOMAIN, store=False)}


def same_explanations(got, want):
    """Equal k best probabilities; equal facts where the best is not tied."""
    assert [round(math.log(e.probability), 6) for e in got] == [round(math.log(e.probability), 6) for e in want]
    if len(want) == 1 or want[1].probability < want[0].probability * (1 - 1e-9):
        assert got[0].facts == want[0].facts


def test_step3_memo_equals_fresh_grounding_on_random_groups(kbs):
    rng = random.Random(13)
    memo, fresh = kbs["memo3"], kbs["fresh3"]
    worth = block_grouping.worth_counts(fresh)
    groups = step3_groups(rng, 240)
    at_edge = 0
    pieces = 0
    for colour, layer, group, taken in groups:
        origin = (min(b.x for b in group), min(b.z for b in group), layer)
        canonical = block_grouping.query_facts(colour, [(layer, group)], taken, worth, N, origin)
        absolute = block_grouping.query_facts(colour, [(layer, group)], taken, worth, N)
        rename = moved(origin, block_grouping.POSITIONS)
        got = [Explanation(e.probability, tuple(sorted(rename(f, a) for f, a in e.facts)))
               for e in block_grouping.explain_group(memo, canonical, k=3)]
        want = fresh.explain(block_grouping.GOAL, absolute, k=3)
        same_explanations(got, want)
        xs = [b.x for b in group] + [b.z for b in group]
        at_edge += min(xs) == -N or max(xs) == N - 1
        pieces += len(block_grouping.pieces(canonical))
    assert at_edge >= 40                          # CR1 cut windows of many of them
    assert memo.groundings < 0.5 * pieces         # recurring pieces were grounded once
    assert fresh.groundings >= 0.95 * len(groups)


def test_step3_group_moved_anywhere_is_grounded_once(kbs):
    memo, fresh = kbs["memo3"], kbs["fresh3"]
    shape = [(0, 0, 0), (0, 0, 1), (1, 0, 0), (1, 1, 1), (0, 1, 0), (2, 1, 0), (2, 1, 1)]
    worth = block_grouping.worth_counts(fresh)
    block_grouping.run(memo, [Bin(x, z, y, "g") for x, z, y in shape])
    before = memo.groundings
    for x0 in range(-N + 1, N - 3):
        for z0 in (-N + 1, 0, N - 3):
            bins = [Bin(x0 + x, z0 + z, 2 + y, "g") for x, z, y in shape]
            [(_, _, got)] = block_grouping.run(memo, bins, k=2)[1]
            want = fresh.explain(block_grouping.GOAL, block_grouping.query_facts("g", [(1, bins)], {}, worth, N), k=2)
            same_explanations(got, want)
    assert memo.groundings == before              # inside G, off its edge: the same pieces


def random_evidence(rng, group, layer, colour):
    """Free-space evidence around a group: each bin near it not in it seen empty, unknown, faint or
    nothing; some of its own bins seen through."""
    held = {(b.x, b.z, b.y) for b in group}
    empty = {b for b in held if rng.random() < 0.15}     # bins the rays saw through all the same
    unknown, faint = set(), {}
    for x in range(min(b.x for b in group) - 1, max(b.x for b in group) + 2):
        for z in range(min(b.z for b in group) - 1, max(b.z for b in group) + 2):
            for y in (2 * layer, 2 * layer + 1):
                if (x, z, y) in held:
                    continue
                kind = rng.choice(["empty", "empty", "unknown", "unknown", "faint", "other", None])
                if kind == "empty":
                    empty.add((x, z, y))
                elif kind == "unknown":
                    unknown.add((x, z, y))
                elif kind == "faint":
                    faint[(x, z, y)] = colour
                elif kind == "other":
                    faint[(x, z, y)] = rng.choice([c for c in "rgby" if c != colour] + [""])
    return Evidence(frozenset(empty), frozenset(unknown), faint)


def test_step3_memo_with_free_space_evidence_equals_fresh_grounding(kbs):
    """The evidence is data relative to each window (rays/7): memo and fresh grounding agree."""
    rng = random.Random(29)
    memo, fresh = kbs["memo3"], kbs["fresh3"]
    worth = block_grouping.worth_seen_counts(fresh)
    kinds = set()
    for colour, layer, group, taken in step3_groups(rng, 160):
        ev = random_evidence(rng, group, layer, colour)
        origin = (min(b.x for b in group), min(b.z for b in group), layer)
        canonical = block_grouping.query_facts(colour, [(layer, group)], taken, worth, N, origin, ev)
        absolute = block_grouping.query_facts(colour, [(layer, group)], taken, worth, N, evidence=ev)
        rename = moved(origin, block_grouping.POSITIONS)
        got = [Explanation(e.probability, tuple(sorted(rename(f, a) for f, a in e.facts)))
               for e in block_grouping.explain_group(memo, canonical, k=3)]
        want = fresh.explain(block_grouping.GOAL, absolute, k=3)
        same_explanations(got, want)
        kinds |= {tuple(v > 0 for v in a[3:]) for f, a in absolute if f == "rays"}
    assert {k[:3] for k in kinds} >= {(True, True, True), (False, True, False)}   # E, H and F all met
    assert {k[3] for k in kinds} == {False, True}                                 # and S


def test_step3_group_moved_with_its_evidence_is_grounded_once(kbs):
    memo = kbs["memo3"]
    shape = [(0, 0, 0), (0, 0, 1), (1, 0, 0), (1, 0, 1)]        # the front half of a block
    behind = [(0, 1, 0), (0, 1, 1), (1, 1, 0), (1, 1, 1)]

    def scene(x0, z0, layer):
        bins = [Bin(x0 + x, z0 + z, 2 * layer + y, "b") for x, z, y in shape]
        hidden = frozenset((x0 + x, z0 + z, 2 * layer + y) for x, z, y in behind)
        near = frozenset((x0 + x, z0 + z, 2 * layer + y) for x in range(-2, 4) for z in range(-2, 4)
                         for y in (0, 1)) - hidden - {(b.x, b.z, b.y) for b in bins}
        return bins, Evidence(near, hidden)

    bins, ev = scene(-2, -2, 0)
    first = block_grouping.run(memo, bins, evidence=ev)[0]
    assert first == [Block("d22", -2, -2, 0, "b")]
    before = memo.groundings
    for x0, z0, layer in ((0, 0, 1), (1, -3, 2), (-1, 1, 3)):
        bins, ev = scene(x0, z0, layer)
        assert block_grouping.run(memo, bins, evidence=ev)[0] == [Block("d22", x0, z0, layer, "b")]
    assert memo.groundings == before              # the same pieces, moved


def step4_scenes(rng, count, open_domain=False):
    """Lists of d22 blocks: tiles of random assemblies, some taken off, noise 2x2 blocks added."""
    out = []
    for i in range(count):
        if open_domain:
            big = {(b, c): 100 for b in ("2x2", "2x4") for c in "rgby"}
            scene = generate(rng.randint(3, 14), seed=5000 + i, n=8, block_set=big)
        else:
            scene = generate(rng.randint(1, 9), seed=3000 + i)
        cubes = [Block("d22", b.x + dx, b.z + dz, b.y, b.c)
                 for b in scene for dx in range(0, b.size[0], 2) for dz in range(0, b.size[1], 2)]
        cubes = [c for c in cubes if rng.random() > 0.1]
        for _ in range(rng.choice([0, 0, 1, 2, 3])):  # noise: floating, clashing, over SR1
            cubes.append(Block("d22", rng.randint(-N, N - 2), rng.randint(-N, N - 2),
                               rng.randint(0, 3), rng.choice("rgby")))
        if cubes:
            out.append(sorted(set(cubes)))
    return out


@pytest.mark.parametrize("domain", ["set D", "SR1 lifted"])
def test_step4_groups_and_count_equal_the_whole_query(kbs, domain):
    rng = random.Random(41)
    lifted = domain != "set D"
    memo, fresh = (kbs["memo4o"], kbs["fresh4o"]) if lifted else (kbs["memo4"], kbs["fresh4"])
    tiles, bricks = assembly_grouping.tiles_of(fresh), assembly_grouping.bricks_of(fresh)
    scenes = step4_scenes(rng, 30 if lifted else 70, lifted)
    split = 0
    for cubes in scenes:
        try:
            assembly_grouping.check_capacity(fresh, cubes)
        except AssemblyError:
            continue
        got = assembly_grouping.explain(memo, cubes, k=3)
        want = fresh.explain(assembly_grouping.GOAL, assembly_grouping.query_facts(cubes, tiles, bricks), k=3)
        same_explanations(got, want)
        split += len(assembly_grouping.groups(cubes, tiles)) > 1
    assert split >= len(scenes) // 4


def test_step4_scene_moved_is_answered_from_the_memo(kbs):
    memo = kbs["memo4"]
    scene = [Block("d22", 0, 0, 0, "r"), Block("d22", 2, 0, 0, "r"), Block("d22", 1, 0, 1, "g"),
             Block("d22", -4, 3, 0, "y")]
    first = assembly_grouping.explain(memo, scene)
    before = memo.groundings
    for dx, dz in ((-1, -2), (1, 1), (-1, 1)):
        moved_scene = [Block(b.kind, b.x + dx, b.z + dz, b.y, b.c) for b in scene]
        got = assembly_grouping.explain(memo, moved_scene)
        assert got[0].probability == first[0].probability
        assert sorted((k, x - dx, z - dz, y, c) for k, x, z, y, c in got[0].with_functor("block")) == \
            sorted(first[0].with_functor("block"))
    assert memo.groundings == before
