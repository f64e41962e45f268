"""Step III, block grouping (thesis 5.2, algorithm 1): bins -> 2x2 blocks.

Python does what algorithm 1 does around the knowledge base: it splits the bins
into block layers and colours, and asks kb/block_grouping.pl for ``grouping``
of each part D' given the blocks R found so far; the colours follow in SR2
order (r, g, b, y), each with the blocks of the colours before it as R (CR7).
A part is asked per independent group of its bins (no 2x2 window joins them,
:func:`components`): the most probable grouping of D' is the union of the
groups' most probable groupings.  A group is given relative to its own
corner (its lowest bin column, layer 0; CR1 as data: which window columns
lie outside G), and asked by pieces (:func:`pieces`): each column of it with
the windows over it, relative to that column.  Such a piece recurs wherever
the same few bins do, in any layer and place in G, so its ground program is
made once (and kept between processes: duplog.logic.store), and the group's
answer is solved from the pieces' ground programs.  Python translates facts
both ways:
the bins into the query's data facts (with their geometry: columns, 2x2x2
windows, which windows overlap), the chosen ``block`` facts into d22 records.
Which windows are blocks is the knowledge base's decision alone.

Shapes: bins are :class:`duplog.representation.Bin` (x, z, y in bins); blocks
are :class:`duplog.representation.Block` of kind d22 (x, z lowest bin, y the
block layer).
"""

from duplog.disjoint import DisjointSet
from duplog.grid import BINS_PER_LAYER, COLOURS, N
from duplog.representation import Block, in_order

KB_NAME = "block_grouping.pl"
GOAL = "grouping"
# Where the position (x, z, layer) starts in the probabilistic facts of step III.
POSITIONS = {"block": 0, "noise": 0}


def layer_queries(bins):
    """Algorithm 1's split: [(layer, colour, bins)], highest layer first, colours in SR2 order."""
    parts = {}
    for b in bins:
        parts.setdefault((b.y // BINS_PER_LAYER, b.c), []).append(b)
    order = {c: i for i, c in enumerate(COLOURS)}
    keys = sorted(parts, key=lambda lc: (-lc[0], order[lc[1]]))
    return [(layer, colour, sorted(parts[(layer, colour)])) for layer, colour in keys]


def query_facts(colour, parts, taken=None, worth=None, n=N, origin=None, evidence=None):
    """The data facts of one grouping query (see the head of kb/block_grouping.pl).

    ``parts``: [(layer, bins)], the bins D' of colour ``colour`` per block
    layer; ``taken``: {layer: (x, z) columns occupied by blocks of R};
    ``worth``: the window bin counts the knowledge base's worth/1 admits
    (None: every window); ``n``: CR1's bound (a window's columns outside G
    count among its unavailable ones, T).  With ``origin`` (x, z, layer)
    every coordinate and layer is given relative to it (the query's
    canonical form).  ``evidence``: an Evidence (free space) or None; with
    it each window's missing bins are counted as seen empty, unknown or
    faint, and its bins seen through (``rays`` facts), and ``worth`` holds
    the (N, E, H, F, S) that worth_seen/5 admits.  Returns [(functor, args)].
    """
    ox, oz, ol = origin or (0, 0, 0)
    facts = []
    for layer, bins in parts:
        state = None
        if evidence is not None:
            def state(x, z, row, layer=layer):
                return evidence.state(x + ox, z + oz, BINS_PER_LAYER * layer + row)
        facts += _layer_facts(layer - ol, colour, [(b.x - ox, b.z - oz, b.y) for b in bins],
                              {(x - ox, z - oz) for x, z in (taken or {}).get(layer, ())}, worth,
                              lambda x, z: -n <= x + ox < n and -n <= z + oz < n, state)
    return facts


def _window_evidence(qx, qz, cells, colour, state):
    """(E, H, F, S) of window (qx, qz): of its bins not in ``cells``, those seen
    empty, unknown, faint of ``colour``; of those in ``cells``, those seen empty."""
    e = h = f = through = 0
    for i in (0, 1):
        for k in (0, 1):
            for row in range(BINS_PER_LAYER):
                s = state(qx + i, qz + k, row)
                if (qx + i, qz + k, row) in cells:
                    through += s == "empty"
                    continue
                e += s == "empty"
                h += s == "unknown"
                f += s == colour
    return e, h, f, through


def _layer_facts(layer, colour, cells, taken, worth, in_grid, state=None):
    columns = {}
    for x, z, _y in cells:
        columns[(x, z)] = columns.get((x, z), 0) + 1
    windows = {}
    for (x, z), n in columns.items():
        for dx in (0, 1):
            for dz in (0, 1):
                q = (x - dx, z - dz)
                windows[q] = windows.get(q, 0) + n
    seen = {}
    if state is not None:
        held = {(x, z, y % BINS_PER_LAYER) for x, z, y in cells}
        seen = {q: _window_evidence(q[0], q[1], held, colour, state) for q in windows}
        if worth is not None:
            windows = {q: n for q, n in windows.items() if (n,) + seen[q] in worth}
    elif worth is not None:
        windows = {q: n for q, n in windows.items() if n in worth}
    facts = [("group", (layer, colour))]
    facts += [("column", (x, z, layer, n)) for (x, z), n in sorted(columns.items())]
    for (qx, qz), n in sorted(windows.items()):
        cells = [(qx + i, qz + k) for i in (0, 1) for k in (0, 1)]
        # T: columns a block of this window cannot have (CR7 against R, CR1)
        facts.append(("window", (qx, qz, layer, n, sum(c in taken or not in_grid(*c) for c in cells))))
        if state is not None:
            facts.append(("rays", (qx, qz, layer) + seen[(qx, qz)]))
        facts += [("covers", (qx, qz, x, z, layer)) for (x, z) in cells if (x, z) in columns]
    near = {}
    for q in windows:
        near.setdefault((q[0] // 2, q[1] // 2), []).append(q)
    for (x1, z1) in sorted(windows):
        for gx in (x1 // 2 - 1, x1 // 2, x1 // 2 + 1):
            for gz in (z1 // 2 - 1, z1 // 2, z1 // 2 + 1):
                for (x2, z2) in near.get((gx, gz), ()):
                    if (x1, z1) < (x2, z2) and abs(x1 - x2) < 2 and abs(z1 - z2) < 2:
                        facts.append(("overlap", (x1, z1, x2, z2, layer)))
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


def worth_seen_counts(kb):
    """The (N, E, H, F, S) that worth_seen/5 of the knowledge base admits, as a container.

    ``counts in worth_seen_counts(kb)`` asks the knowledge base once per
    combination of counts (kept in the process and the store); None when it
    has no worth_seen/5 (every window is sent).
    """
    return _Admitted(kb, "worth_seen") if kb.defines("worth_seen", 5) else None


class _Admitted:
    """The argument tuples a deterministic predicate of a KB holds for, asked one by one."""

    def __init__(self, kb, functor):
        self.kb, self.functor = kb, functor

    def __contains__(self, args):
        return self.kb.holds(self.functor, args)


def grid_bound(kb):
    """CR1's n as the knowledge base's domain states it (grid_bound/1; duplog.grid.N without one)."""
    rows = kb.facts("grid_bound", 1)
    return int(rows[0][0]) if rows else N


def run(kb, bins, k=1, evidence=None):
    """Algorithm 1 with knowledge base ``kb`` (a KnowledgeBase) on a bin representation.

    ``evidence``: the scan's Evidence from free space, or None (the thesis:
    every missing bin a false negative).  Returns (blocks, steps): the block
    representation R, and per query (colour, layers, [Explanation]) with up
    to k explanations, best first.
    """
    return run_queries(kb, layer_queries(bins), k=k, evidence=evidence)


def run_queries(kb, parts, k=1, evidence=None):
    """Algorithm 1 over given parts [(layer, colour, bins)].

    The colours follow in SR2 order (r, g, b, y): the blocks found for
    earlier colours in a layer (R) are the context of the later ones (CR7).
    Within a colour, layers are independent (no block spans two) and so are
    groups of bins far apart (:func:`components`): each is one query, and
    their explanations are combined into the colour's.  Returns (blocks,
    [(colour, layers, [Explanation])]), one entry per colour.
    """
    found = []
    steps = []
    worth = worth_counts(kb) if evidence is None else worth_seen_counts(kb)
    order = {c: i for i, c in enumerate(COLOURS)}
    by_colour = {}
    for layer, colour, part in parts:
        by_colour.setdefault(colour, []).append((layer, part))
    for colour in sorted(by_colour, key=order.get):
        layer_parts = sorted(by_colour[colour], key=lambda lp: -lp[0])
        taken = {layer: ground_columns(found, layer) for layer, _ in layer_parts}
        expl = _explain_components(kb, colour, layer_parts, taken, worth, k, evidence)
        steps.append((colour, [layer for layer, _ in layer_parts], expl))
        if expl:
            for x, z, l, c in expl[0].with_functor("block"):
                found.append(Block("d22", x, z, l, c))
    return in_order(found), steps



def components(bins):
    """Bins of one layer and colour, split into groups that no 2x2 window or overlap joins.

    Two columns 3 or more bins apart (along x or z) lie in no common window,
    and no window over one overlaps a window over the other (windows overlap
    when their lowest bins are less than 2 apart), so groups of columns
    further apart than that are independent groupings.  Returns [bins] per
    group, sorted.
    """
    cols = sorted({(b.x, b.z) for b in bins})
    sets = DisjointSet(cols)
    for i, a in enumerate(cols):
        for b in cols[i + 1:]:
            if b[0] - a[0] > 2:
                break
            if abs(a[1] - b[1]) <= 2:
                sets.union(a, b)
    groups = {}
    for b in bins:
        groups.setdefault(sets.find((b.x, b.z)), []).append(b)
    return [sorted(g) for _, g in sorted(groups.items())]


def _explain_components(kb, colour, layer_parts, taken, worth, k, evidence=None):
    """The k best groupings of one colour query, asked component by component.

    The grouping query is a conjunction over columns and overlapping pairs of
    windows, and two components share neither, so the most probable grouping
    of the colour is the union of the components' most probable groupings and
    its probability their product; the k best are the k most probable
    combinations of the components' k best (first explanations first on a
    tie).  Each component is one query to the knowledge base (and its memo):
    a scan after a change grounds only the components that changed.
    """
    import heapq

    from duplog.logic.engine import Explanation

    per = []
    for (goal, facts), rename in _group_queries(kb, colour, layer_parts, taken, worth, evidence):
        expl = [_moved(e, rename) for e in explain_group(kb, facts, k)]
        if not expl:
            return []
        per.append(expl)
    combos = [(1.0, ())]
    for expl in per:
        combos = heapq.nlargest(
            k, ((p * e.probability, picked + (j,)) for p, picked in combos for j, e in enumerate(expl)),
            key=lambda t: t[0])
    return [Explanation(p, tuple(sorted(f for e, j in zip(per, picked) for f in e[j].facts)))
            for p, picked in combos]


def _group_queries(kb, colour, layer_parts, taken, worth, evidence=None):
    """[((goal, facts), rename)]: the query of each group of a colour's bins, relative to its corner."""
    from duplog.logic.engine import moved

    n = grid_bound(kb)
    out = []
    for layer, bins in layer_parts:
        for group in components(bins):
            origin = (min(b.x for b in group), min(b.z for b in group), layer)
            facts = tuple(query_facts(colour, [(layer, group)], taken, worth, n, origin, evidence))
            out.append(((GOAL, facts), moved(origin, POSITIONS)))
    return out


def pieces(facts):
    """A group's query split by column: [(data, (x, z))], each piece's data relative to its column.

    ``facts``: a group's query facts (one layer, see :func:`query_facts`).
    ``grouping`` is a conjunction over the columns that hold bins (each is
    explained) and over the pairs of overlapping windows (not both blocks):
    a piece is a column that holds bins or where two windows first overlap
    (in (x, z) order), with the windows over it.  The conjunction of the
    pieces' ``grouping`` is the group's (their block and noise facts shared
    by name); a piece's data is local, so pieces recur far more often than
    groups do.
    """
    group = [a for f, a in facts if f == "group"]
    columns = {a[:2]: a for f, a in facts if f == "column"}
    windows = {a[:2]: a for f, a in facts if f == "window"}
    rays = {a[:2]: a for f, a in facts if f == "rays"}
    layer, colour = group[0]
    first = {}
    for f, a in facts:
        if f == "overlap":
            x1, z1, x2, z2, _ = a
            shared = sorted({(x1 + i, z1 + j) for i in (0, 1) for j in (0, 1)}
                            & {(x2 + i, z2 + j) for i in (0, 1) for j in (0, 1)})
            first.setdefault(shared[0], []).append(a)
    over = {}
    for (qx, qz) in windows:
        for i in (0, 1):
            for j in (0, 1):
                over.setdefault((qx + i, qz + j), []).append((qx, qz))
    out = []
    for x, z in sorted(set(columns) | set(first)):
        data = [("group", (layer, colour))]
        if (x, z) in columns:
            data.append(("column", (0, 0) + columns[(x, z)][2:]))
        for qx, qz in sorted(over.get((x, z), ())):
            data.append(("window", (qx - x, qz - z) + windows[(qx, qz)][2:]))
            if (qx, qz) in rays:
                data.append(("rays", (qx - x, qz - z) + rays[(qx, qz)][2:]))
            if (x, z) in columns:
                data.append(("covers", (qx - x, qz - z, 0, 0, layer)))
        for x1, z1, x2, z2, l in first.get((x, z), ()):
            data.append(("overlap", (x1 - x, z1 - z, x2 - x, z2 - z, l)))
        out.append((tuple(data), (x, z)))
    return out


def explain_group(kb, facts, k=1):
    """The k best explanations of one group's query (in the query's coordinates), asked by pieces."""
    from duplog.logic.engine import best_explanations, moved

    facts = tuple(facts)

    def solve():
        parts = pieces(facts)
        return best_explanations([(kb.ground(GOAL, data), moved((x, z, 0), POSITIONS))
                                  for data, (x, z) in parts], k)
    return kb.answer(("grouping", facts, k), solve)


def _moved(expl, rename):
    from duplog.logic.engine import Explanation

    return Explanation(expl.probability, tuple(sorted(rename(f, a) for f, a in expl.facts)))
