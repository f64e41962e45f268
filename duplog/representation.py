"""Bin, block and assembly representations (thesis 3.4, 3.5, 4.2, 5).

* bin representation: ``bin(X, Z, Y, C).`` facts, one per occupied bin of
  grid G (X, Z, Y in bins, C a qualitative colour);
* block representation (step III): ``d22(X, Z, Y, C).`` facts;
* assembly representation (step IV): ``d22``, ``d24`` and ``d42`` facts.

For blocks, X and Z are the bin of the block with the lowest coordinates and Y
is the block layer (bin y divided by 2).  ``d42`` is 4 bins along x, ``d24`` 4
bins along z.

Parsing is strict: text is accepted only when every fact matches the grammar
exactly, so nothing that is not a plain ground fact (a directive, a clause, a
second statement smuggled in an argument) ever reaches ProbLog.
"""

import re
from dataclasses import dataclass, field

from duplog.errors import RepresentationError
from duplog.grid import BINS_PER_LAYER, BLOCK_SIZES, COLOURS, N, in_bounds

_INT = r"(-?\d{1,4})"
_FACT = re.compile(
    r"\s*(bin|d22|d24|d42)\(\s*" + _INT + r"\s*,\s*" + _INT + r"\s*,\s*" + _INT
    + r"\s*,\s*([a-z]\w*)\s*\)\s*\.\s*"
)
_COMMENT = re.compile(r"%[^\n]*")


@dataclass(frozen=True, order=True)
class Bin:
    """One occupied bin of grid G: position in bins (x, z, y), colour c."""

    x: int
    z: int
    y: int
    c: str

    def __post_init__(self):
        _check_colour(self.c, self)

    def in_grid(self, n=N):
        """CR1: inside -n <= x, z < n, and not below the grid surface."""
        return in_bounds(self.x, self.z, n) and self.y >= 0

    def fact(self):
        return f"bin({self.x},{self.z},{self.y},{self.c})."


@dataclass(frozen=True, order=True)
class Block:
    """One Duplo block of an assembly: kind d22/d24/d42, lowest bin (x, z), layer y."""

    kind: str
    x: int
    z: int
    y: int
    c: str

    def __post_init__(self):
        if self.kind not in BLOCK_SIZES:
            raise RepresentationError(
                f"unknown block kind {self.kind!r}: use one of {', '.join(BLOCK_SIZES)}")
        if self.y < 0:
            raise RepresentationError(f"{self.fact()} has a negative layer")
        _check_colour(self.c, self)

    @property
    def size(self):
        """Footprint (w, d) in bins along x and z."""
        return BLOCK_SIZES[self.kind]

    def bins(self):
        """The bins (x, z, y) the block occupies (CR2, CR3), studs excluded."""
        w, d = self.size
        y0 = self.y * BINS_PER_LAYER
        return [(self.x + i, self.z + k, y0 + j)
                for i in range(w) for k in range(d) for j in range(BINS_PER_LAYER)]

    def footprint(self):
        """The (x, z) cells the block covers."""
        w, d = self.size
        return [(self.x + i, self.z + k) for i in range(w) for k in range(d)]

    def in_grid(self, n=N):
        """CR1: every bin inside -n <= x, z < n (a Block's layer is never negative)."""
        w, d = self.size
        return -n <= self.x and self.x + w <= n and -n <= self.z and self.z + d <= n

    def fact(self):
        return f"{self.kind}({self.x},{self.z},{self.y},{self.c})."


def _check_colour(c, where):
    if c not in COLOURS:
        raise RepresentationError(
            f"unknown colour {c!r} in {type(where).__name__.lower()}: "
            f"use one of {', '.join(COLOURS)}")


def parse_facts(text, allowed=("bin", "d22", "d24", "d42")):
    """Parse fact text into Bin and Block records, in order.

    Facts are separated by white space; ``%`` comments are ignored.  Any text
    that is not a fact of an allowed predicate raises RepresentationError
    naming the first offending piece.
    """
    body = _COMMENT.sub("", text)
    out = []
    pos = 0
    while pos < len(body):
        if body[pos:].strip() == "":
            break
        m = _FACT.match(body, pos)
        if not m:
            snippet = body[pos:].strip().splitlines()[0][:60]
            raise RepresentationError(
                f"not a fact: {snippet!r}: write facts like bin(0,0,0,r). or d22(0,0,0,r).")
        pred, x, z, y, c = m.groups()
        if pred not in allowed:
            raise RepresentationError(
                f"{pred} facts are not expected here: this input takes {', '.join(allowed)}")
        x, z, y = int(x), int(z), int(y)
        out.append(Bin(x, z, y, c) if pred == "bin" else Block(pred, x, z, y, c))
        pos = m.end()
    return out


def parse_bins(text, n=None):
    """Parse a bin representation; with ``n``, check CR1 bounds too."""
    bins = parse_facts(text, allowed=("bin",))
    return bins if n is None else check_in_grid(bins, n)


def parse_blocks(text, kinds=("d22", "d24", "d42"), n=None):
    """Parse a block or assembly representation; with ``n``, check CR1 too."""
    blocks = parse_facts(text, allowed=kinds)
    return blocks if n is None else check_in_grid(blocks, n)


def order_key(record):
    """The representations' order: layer (bin row y for bins), then x, z, colour."""
    return (record.y, record.x, record.z, record.c)


def in_order(records):
    """Bin or Block records without repeats, in :func:`order_key` order."""
    return sorted(set(records), key=order_key)


def check_in_grid(records, n=N):
    """RepresentationError naming the first record outside grid G (CR1); records as given."""
    for r in records:
        if not r.in_grid(n):
            raise RepresentationError(f"{r.fact()} lies outside grid G (-{n} <= x, z < {n}, y >= 0)")
    return records


def format_facts(records, sep="\n"):
    """Facts one per line (the pipes' format), ending with a newline if any."""
    lines = [r.fact() for r in records]
    return sep.join(lines) + ("\n" if lines and sep == "\n" else "")


def occupied_bins(blocks):
    """Map (x, z, y) -> colour over all bins of the blocks (later blocks win)."""
    occ = {}
    for b in blocks:
        for cell in b.bins():
            occ[cell] = b.c
    return occ


@dataclass(frozen=True)
class Evidence:
    """What a scan's depth rays say of the bins of grid G (beyond the thesis).

    ``empty``: bins (x, z, y) that rays passed through (seen empty; a bin
    with a bin fact among them holds points of a misplaced view);
    ``unknown``: bins no ray reached and (nearly) no point fell in (hidden);
    ``faint``: {(x, z, y): colour} of the other bins that hold points, too
    few for a bin (t_minpoints, the stud rule), named by their median colour
    ('' for none).  Made by duplog.vision.freespace, read by step III
    (duplog.logic.block_grouping).
    """

    empty: frozenset = frozenset()
    unknown: frozenset = frozenset()
    faint: dict = field(default_factory=dict)

    def state(self, x, z, y):
        """"empty", "unknown", the colour of a faint bin, or None (nothing known) for bin (x, z, y)."""
        if (x, z, y) in self.empty:
            return "empty"
        if (x, z, y) in self.unknown:
            return "unknown"
        return self.faint.get((x, z, y))

    def data(self):
        """Plain data (lists of ints and strings, for JSON): {"empty", "unknown": [[x, z, y]],
        "faint": [[x, z, y, colour]]}, sorted; :meth:`from_data` reads it back."""
        return {"empty": sorted(map(list, self.empty)), "unknown": sorted(map(list, self.unknown)),
                "faint": sorted([x, z, y, c] for (x, z, y), c in self.faint.items())}

    @classmethod
    def from_data(cls, data):
        """The Evidence of :meth:`data`'s plain data; RepresentationError naming what is malformed."""
        def cells(key, width):
            rows = data.get(key, []) if isinstance(data, dict) else None
            if not isinstance(rows, list) or not all(
                    isinstance(r, list) and len(r) == width
                    and all(type(v) is int for v in r[:3]) and all(isinstance(v, str) for v in r[3:])
                    for r in rows):
                raise RepresentationError(f"evidence {key!r}: expected a list of [x, z, y"
                                          + (", colour]" if width == 4 else "]") + f", got {rows!r:.80}")
            return rows
        return cls(frozenset(tuple(r) for r in cells("empty", 3)),
                   frozenset(tuple(r) for r in cells("unknown", 3)),
                   {tuple(r[:3]): r[3] for r in cells("faint", 4)})
