"""Step IV, assembly grouping (thesis 5.3): 2x2 blocks -> d22, d24, d42 blocks.

One answer for the whole block representation R, as the thesis asked.
Python translates facts both ways: the d22 blocks of R into ``cube`` facts
with their geometry (which block rests on which, which overlap), the chosen
``block`` facts of the best explanation into Block records.
kb/assembly_grouping.pl decides.

The query ``assembly`` is ``arrangement`` (every block explained, no overlap,
nothing floats) and ``within_set`` (SR1).  ``arrangement`` holds for R when
it holds for every group of 2x2 blocks that no candidate block, overlap or
resting joins to others (:func:`groups`), so each group is asked on its own,
relative to its corner, and ``within_set`` (SR1) per brick and colour over
the candidates, by their numbers alone; the ground programs are solved as one (their probabilistic
facts are shared by name), so the answer is the whole query's.  A group that
recurs (a scan after a change, step III's tied groupings, the same shape
elsewhere) is grounded once.  A KB without ``arrangement`` is asked
``assembly`` over all of R.

SR1 bounds what step IV can make of its input: more 2x2 blocks of a colour
than set D's bricks of that colour have tiles cannot all be explained, and
choosing which to leave out as noise is a counting problem that grows fast
with the excess.  Up to MAX_LEFT_OUT blocks over set D's capacity per colour
the best assembly is found (the rest noise); beyond that the input is refused
with an AssemblyError at once (:func:`check_capacity`).
"""

from duplog.disjoint import DisjointSet
from duplog.errors import AssemblyError, RepresentationError
from duplog.grid import COLOUR_NAMES
from duplog.representation import Block, in_order

KB_NAME = "assembly_grouping.pl"
GOAL = "assembly"
LOCAL_GOAL = "arrangement"
SET_GOAL = "within_set"
# 2x2 blocks of one colour beyond set D's tiles that step IV leaves out as noise.
MAX_LEFT_OUT = 4


def tiles_of(kb):
    """{kind: [(dx, dz)]}: how the domain tiles each block kind with 2x2 blocks (tile/3 facts)."""
    cached = getattr(kb, "_tiles", None)
    if cached is None:
        cached = {}
        for kind, dx, dz in kb.facts("tile", 3):
            cached.setdefault(kind, []).append((dx, dz))
        kb._tiles = cached
    return cached


def bricks_of(kb):
    """{kind: brick}: the domain's kind/4 facts."""
    cached = getattr(kb, "_bricks", None)
    if cached is None:
        cached = kb._bricks = {kind: brick for kind, _, _, brick in kb.facts("kind", 4)}
    return cached


def capacity(kb):
    """{colour: (tiles, {brick: count})} of the fixed set D (SR1), or None when SR1 is lifted.

    ``tiles``: how many 2x2 blocks of that colour set D's bricks can make
    (in_set/3 counts times the tiles of the brick's kinds).
    """
    cached = getattr(kb, "_capacity", False)
    if cached is False:
        cached = None
        if kb.facts("fixed_set", 0):
            tiles, bricks = tiles_of(kb), bricks_of(kb)
            per_brick = {}
            for kind, brick in bricks.items():
                per_brick[brick] = max(per_brick.get(brick, 0), len(tiles.get(kind, ())))
            cached = {}
            for brick, colour, count in kb.facts("in_set", 3):
                t, counts = cached.get(colour, (0, {}))
                cached[colour] = (t + count * per_brick.get(brick, 0), {**counts, brick: count})
        kb._capacity = cached
    return cached


def check_capacity(kb, blocks, max_left_out=MAX_LEFT_OUT):
    """AssemblyError when a colour has more 2x2 blocks than set D makes plus ``max_left_out``."""
    cap = capacity(kb)
    if cap is None:
        return
    count = {}
    for b in blocks:
        count[b.c] = count.get(b.c, 0) + 1
    for colour, n in sorted(count.items()):
        tiles, bricks = cap.get(colour, (0, {}))
        if n > tiles + max_left_out:
            name = COLOUR_NAMES.get(colour, colour)
            made = ", ".join(f"{v} {k}" for k, v in sorted(bricks.items())) or "none"
            raise AssemblyError(
                f"no assembly of set D explains these blocks: {n} {name} 2x2 blocks, set D's {name} "
                f"bricks ({made}) make at most {tiles}, and step IV leaves at most {max_left_out} out "
                f"as noise")


def _cubes(blocks):
    cubes = in_order(blocks)
    for b in cubes:
        if b.kind != "d22":
            raise RepresentationError(
                f"{b.fact()}: step IV groups 2x2 blocks: give the block representation (d22 facts)")
    return cubes


def _candidates(cubes, tiles):
    """[(kind, x, z, layer, colour, [(px, pz)])]: the blocks the 2x2 blocks can tile, in order."""
    have = {(b.x, b.z, b.y, b.c) for b in cubes}
    out = []
    for b in cubes:
        for kind, offsets in sorted((tiles or {}).items()):
            parts = [(b.x + dx, b.z + dz) for dx, dz in sorted(offsets)]
            if all((px, pz, b.y, b.c) in have for px, pz in parts):
                out.append((kind, b.x, b.z, b.y, b.c, parts))
    return out


def _rests(cubes):
    """[(upper, lower)] cube pairs: lower lies in the layer below, under part of upper."""
    by_layer = {}
    for b in cubes:
        by_layer.setdefault(b.y, []).append(b)
    return [(b, u) for b in cubes for u in by_layer.get(b.y - 1, ())
            if abs(b.x - u.x) < 2 and abs(b.z - u.z) < 2]


def _clashes(cubes):
    by_layer = {}
    for b in cubes:
        by_layer.setdefault(b.y, []).append(b)
    return [(a, b) for row in by_layer.values() for i, a in enumerate(row) for b in row[i + 1:]
            if abs(a.x - b.x) < 2 and abs(a.z - b.z) < 2]


def _local_facts(cubes, cands, rests, clashes, origin, ground=True):
    """The data facts of ``arrangement`` for these cubes, relative to origin (x, z, layer)."""
    ox, oz, ol = origin
    facts = [("cube", (b.x - ox, b.z - oz, b.y - ol, b.c)) for b in cubes]
    if ground and any(b.y == 0 for b in cubes):
        facts.append(("on_grid_surface", (-ol,)))
    owners = {}
    for kind, x, z, y, c, parts in cands:
        head = (kind, x - ox, z - oz, y - ol, c)
        rel = [(px - ox, pz - oz) for px, pz in parts]
        facts.append(("fits", head))
        facts += [("part", head + p) for p in rel]
        facts += [("tiles_with", head + p + q) for p in rel for q in rel if p != q]
        for p in rel:
            owners.setdefault(p + (y - ol,), []).append((kind, x - ox, z - oz, c))
    pairs = set()
    for (_, _, layer), cs in owners.items():
        cs = sorted(cs)
        for i, one in enumerate(cs):
            for two in cs[i + 1:]:
                pairs.add(one + two + (layer,))
    facts += [("shares", p) for p in sorted(pairs)]
    facts += [("rests_on", (b.x - ox, b.z - oz, b.y - ol, u.x - ox, u.z - oz, u.y - ol)) for b, u in rests]
    facts += [("clash", (a.x - ox, a.z - oz, b.x - ox, b.z - oz, a.y - ol)) for a, b in clashes]
    return facts


def _numbered(cands, bricks):
    """{(brick, colour): [candidate]} in candidate order: SR1's numbering."""
    out = {}
    for cand in cands:
        out.setdefault(((bricks or {}).get(cand[0], cand[0]), cand[4]), []).append(cand)
    return out


def query_facts(blocks, tiles=None, bricks=None):
    """The data facts of the whole ``assembly`` query (see the head of kb/assembly_grouping.pl).

    ``blocks``: d22 Blocks (x, z lowest bin, y layer); ``tiles``: {kind:
    [(dx, dz)]}, the domain's tile/3 facts; ``bricks``: {kind: brick}, its
    kind/4 facts.  Returns [(functor, args)], in the grid's coordinates.
    """
    cubes = _cubes(blocks)
    cands = _candidates(cubes, tiles)
    facts = _local_facts(cubes, cands, _rests(cubes), _clashes(cubes), (0, 0, 0))
    for (brick, c), rows in _numbered(cands, bricks).items():
        facts += [("brick_candidate", (brick, c, i, k, x, z, y)) for i, (k, x, z, y, _, _) in enumerate(rows)]
    return facts


def groups(blocks, tiles=None):
    """The d22 blocks split into groups no candidate, clash or rests_on joins; [[Block]], in order."""
    cubes = _cubes(blocks)
    sets = DisjointSet(cubes)
    where = {(b.x, b.z, b.y, b.c): b for b in cubes}
    for kind, x, z, y, c, parts in _candidates(cubes, tiles):
        for px, pz in parts:
            sets.union(where[(x, z, y, c)], where[(px, pz, y, c)])
    for a, b in _rests(cubes) + _clashes(cubes):
        sets.union(a, b)
    out = {}
    for b in cubes:
        out.setdefault(sets.find(b), []).append(b)
    return sorted(out.values(), key=lambda g: (g[0].y, g[0].x, g[0].z, g[0].c))


def explain(kb, blocks, k=1):
    """The k best explanations of ``assembly`` for d22 ``blocks`` (facts in the grid's coordinates)."""
    from duplog.logic.engine import best_explanations, moved

    cubes = _cubes(blocks)
    if not kb.defines(LOCAL_GOAL):
        return kb.explain(GOAL, query_facts(cubes, tiles_of(kb), bricks_of(kb)), k=k)
    tiles, bricks = tiles_of(kb), bricks_of(kb)
    queries = []
    for group in groups(cubes, tiles):
        origin = (min(b.x for b in group), min(b.z for b in group), min(b.y for b in group))
        cands = _candidates(group, tiles)
        facts = _local_facts(group, cands, _rests(group), _clashes(group), origin)
        queries.append(((LOCAL_GOAL, tuple(facts)), moved(origin, POSITIONS)))
    if kb.defines(SET_GOAL):
        # SR1 counts per brick and colour and reads candidates by their
        # numbers only: each brick and colour is asked on its own, candidate i
        # named (kind, i, 0, 0, colour), so that a count is grounded once per
        # sequence of kinds.
        for (brick, c), rows in sorted(_numbered(_candidates(cubes, tiles), bricks).items()):
            facts, real = [], {}
            for i, (kind, x, z, y, _, _) in enumerate(rows):
                facts += [("fits", (kind, i, 0, 0, c)), ("brick_candidate", (brick, c, i, kind, i, 0, 0))]
                real[("block", (kind, i, 0, 0, c))] = ("block", (kind, x, z, y, c))
            queries.append(((SET_GOAL, tuple(facts)), lambda f, a, real=real: real.get((f, a), (f, a))))
    parts = [(kb.ground(*q), rename) for q, rename in queries]
    return best_explanations(parts, k)


# Where the position (x, z, layer) starts in the probabilistic facts of step IV.
POSITIONS = {"block": 1, "noise": 0}


def run(kb, blocks, k=1):
    """Step IV with knowledge base ``kb``: (assembly, [Explanation]) with up to k explanations.

    AssemblyError (at once) when the blocks are more than set D can make by
    more than MAX_LEFT_OUT of a colour.
    """
    if not blocks:
        return [], []
    check_capacity(kb, blocks)
    expl = kb.answer((GOAL, tuple(in_order(blocks)), k), lambda: explain(kb, blocks, k))
    assembly = []
    if expl:
        assembly = [Block(kind, x, z, y, c) for kind, x, z, y, c in expl[0].with_functor("block")]
    return in_order(assembly), expl
