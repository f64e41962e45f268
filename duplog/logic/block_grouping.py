"""Step III, block grouping (thesis 5.2, algorithm 1): bins -> 2x2 blocks.

Python does what algorithm 1 does around the knowledge base: it splits the bins
into block layers (highest first) and colours (r, g, b, y), and for each part
D' asks kb/block_grouping.pl for ``grouping`` given the blocks R found so far.
It translates facts both ways: the bins into the query's data facts (with
their geometry: columns, 2x2x2 windows, which windows overlap), the chosen
``block`` facts into d22 records.  Which windows are blocks is the knowledge
base's decision alone.

Shapes: bins are :class:`duplog.representation.Bin` (x, z, y in bins); blocks
are :class:`duplog.representation.Block` of kind d22 (x, z lowest bin, y the
block layer).
"""

from ..grid import BINS_PER_LAYER, COLOURS
from ..representation import Block

KB_NAME = "block_grouping.pl"
GOAL = "grouping"


def layer_queries(bins):
    """Algorithm 1's split: [(layer, colour, bins)], highest layer first, colours in SR2 order."""
    parts = {}
    for b in bins:
        parts.setdefault((b.y // BINS_PER_LAYER, b.c), []).append(b)
    order = {c: i for i, c in enumerate(COLOURS)}
    keys = sorted(parts, key=lambda lc: (-lc[0], order[lc[1]]))
    return [(layer, colour, sorted(parts[(layer, colour)])) for layer, colour in keys]


def clusters(bins):
    """Split bins into parts no 2x2x2 window reaches across: columns more than 2 apart.

    A window spans two columns in x and z, so windows holding bins of two such
    parts never overlap: the parts are independent queries.  Returns lists of
    bins, in order of their lowest bin.
    """
    cols = {}
    for b in bins:
        cols.setdefault((b.x, b.z), []).append(b)
    seen = set()
    out = []
    for start in sorted(cols):
        if start in seen:
            continue
        seen.add(start)
        stack, part = [start], []
        while stack:
            x, z = stack.pop()
            part += cols[(x, z)]
            for dx in range(-2, 3):
                for dz in range(-2, 3):
                    q = (x + dx, z + dz)
                    if q in cols and q not in seen:
                        seen.add(q)
                        stack.append(q)
        out.append(sorted(part))
    return out


def query_facts(layer, colour, bins, taken=(), worth=None):
    """The data facts of one grouping query (see the head of kb/block_grouping.pl).

    ``bins``: the bins of D' (this layer and colour); ``taken``: (x, z) columns
    of this layer occupied by blocks of R; ``worth``: the window bin counts the
    knowledge base's worth/1 admits (None: every window).  Returns [(functor, args)].
    """
    taken = set(taken)
    columns = {}
    for b in bins:
        columns[(b.x, b.z)] = columns.get((b.x, b.z), 0) + 1
    windows = {}
    for (x, z), n in columns.items():
        for dx in (0, 1):
            for dz in (0, 1):
                q = (x - dx, z - dz)
                windows[q] = windows.get(q, 0) + n
    if worth is not None:
        windows = {q: n for q, n in windows.items() if n in worth}
    facts = [("group", (layer, colour))]
    facts += [("column", (x, z, n)) for (x, z), n in sorted(columns.items())]
    for (qx, qz), n in sorted(windows.items()):
        cells = [(qx + i, qz + k) for i in (0, 1) for k in (0, 1)]
        facts.append(("window", (qx, qz, n, sum(c in taken for c in cells))))
        facts += [("covers", (qx, qz, x, z)) for (x, z) in cells if (x, z) in columns]
    qs = sorted(windows)
    for i, (x1, z1) in enumerate(qs):
        for (x2, z2) in qs[i + 1:]:
            if abs(x1 - x2) < 2 and abs(z1 - z2) < 2:
                facts.append(("overlap", (x1, z1, x2, z2)))
    return facts


def ground_columns(blocks, layer):
    """The (x, z) columns that blocks of a layer occupy."""
    return {cell for b in blocks if b.y == layer for cell in b.footprint()}


def worth_counts(kb):
    """The bin counts worth/1 of the knowledge base admits, evaluated once per KB."""
    cached = getattr(kb, "_worth_counts", None)
    if cached is None:
        cached = frozenset(args[0] for args in kb.facts("worth", 1)) if kb.defines("worth", 1) else None
        kb._worth_counts = cached
    return cached


def run(kb, bins, k=1):
    """Algorithm 1 with knowledge base ``kb`` (a KnowledgeBase) on a bin representation.

    Returns (blocks, steps): the block representation R, and per query
    (layer, colour, [Explanation]) with up to k explanations, best first.
    """
    return run_queries(kb, layer_queries(bins), k=k)


def run_queries(kb, parts, k=1):
    """Algorithm 1 over given parts [(layer, colour, bins)], in the order given.

    Each part is split into independent clusters; the blocks found so far in a
    layer (R) are the context of the next query of that layer (CR7).
    """
    found = []
    steps = []
    worth = worth_counts(kb)
    for layer, colour, part in parts:
        taken = ground_columns(found, layer)
        for cluster in clusters(part):
            facts = query_facts(layer, colour, cluster, taken, worth)
            expl = kb.explain(GOAL, facts, k=k)
            steps.append((layer, colour, expl))
            if expl:
                for x, z, l, c in expl[0].with_functor("block"):
                    found.append(Block("d22", x, z, l, c))
    return sorted(set(found), key=lambda b: (b.y, b.x, b.z, b.c)), steps
