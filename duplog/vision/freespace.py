"""Evidence from free space: which bins the depth rays saw empty (beyond the thesis).

A depth pixel is a ray from the camera's centre to the surface it hit.  The
space the ray crossed before that surface is empty: a bin it passes through
holds nothing that reflects, so it is *seen empty*.  A bin that no ray
reaches and that holds no point (behind a block, under an overhang, in a
projector shadow) is *unknown*: a block may well fill it.  Step III weighs a
missing bin of a candidate block by this, and a bin it holds that the rays
of two views saw through all the same (its points came from a view the
refinement left misplaced; kb/block_grouping.pl).

The rays are taken in octree coordinates (p1's frame, :mod:`duplog.vision.integration`):
each view's camera centre and its points pass through the same affine map
(T, R, K, C_i and the view's refinement), so a ray stays a straight segment
and the bins are cubes of 15.85 mm.  Every point of a percept counts, the
table's and the grid surface's included (most rays that cross empty bins
beside an assembly end there).  Along each ray the bins are visited exactly
(the ray's crossings of the bin planes); a ray passes a bin when it runs at
least MIN_CHORD inside it, and its last MARGIN before the surface does not
count (depth noise, and the push of 4.1.2 that moves faces 3.7 mm into their
block's bins).

A bin is seen empty when at least MIN_VIEWS views each pass at least
MIN_PASSES rays through it, and all their rays outnumber EMPTY_RATIO times
the points it holds (the studs' few millimetres in the bin above a block
leave the rays over them the majority).  One view alone does not make a bin
empty: a view still misplaced by most of a bin after the refinement (the hard
preset's, now and then) carves its rays through blocks that the other views
see, while open space is crossed by two views or more (each looks down at
22 degrees).  A bin is unknown when no view passes MIN_PASSES rays through it
and it holds fewer than UNKNOWN_HITS points.  numpy only.

Shapes: percepts view -> (xyz (n, 3) camera mm, rgb (n, 3) uint8); bins
(x, z, y) in bins of grid G, y the bin row (two per block layer).
"""

from dataclasses import dataclass

import numpy as np

from duplog.grid import VIEWS, Y_SCALE
from duplog.representation import Evidence
from duplog.settings import OctreeSettings
from duplog.vision.refinement import Correction
from duplog.vision.transform import finish, level

# The last stretch of a ray before its surface that does not count, octree mm.
MARGIN = 8.0
# A ray passes a bin when it runs at least this far inside it, octree mm.
MIN_CHORD = 4.0
# A view passes a bin with at least this many rays through it;
MIN_PASSES = 20
# a bin is seen empty when this many views pass it, with more rays than
# EMPTY_RATIO times the points it holds.
MIN_VIEWS = 2
EMPTY_RATIO = 1.0
# A bin no view passes is unknown (hidden) with fewer points than this.
UNKNOWN_HITS = 10
# Bin rows above the highest bin that holds points that are looked at.
ROWS_ABOVE = 2


@dataclass(frozen=True)
class FreeSpace:
    """Rays through and points in the bins of grid G.

    ``passes``: (views, 2n, 2n, rows) int64, the rays of each view that
    passed the bin (x + n, z + n, y); ``hits``: (2n, 2n, rows) int64, the
    points of all views that fell in it.
    """

    n: int
    passes: np.ndarray
    hits: np.ndarray

    def _empty(self):
        crossed = (self.passes >= MIN_PASSES).sum(axis=0)
        return (crossed >= MIN_VIEWS) & (self.passes.sum(axis=0) > EMPTY_RATIO * self.hits)

    def _bins(self, mask):
        return frozenset((int(x) - self.n, int(z) - self.n, int(y)) for x, z, y in np.argwhere(mask))

    def seen_empty(self):
        """The bins (x, z, y) the rays saw empty: a frozenset."""
        return self._bins(self._empty())

    def crossed(self):
        """The bins (x, z, y) some view passes (MIN_PASSES rays or more): a frozenset."""
        return self._bins((self.passes >= MIN_PASSES).any(axis=0))

    def unknown(self):
        """The bins (x, z, y) no view passes that hold fewer than UNKNOWN_HITS points: a frozenset."""
        return self._bins(~(self.passes >= MIN_PASSES).any(axis=0) & (self.hits < UNKNOWN_HITS))

    def counts(self, x, z, y):
        """(rays of all views through it, points in it) of bin (x, z, y); (0, 0) outside the arrays."""
        i, k = x + self.n, z + self.n
        if 0 <= i < self.hits.shape[0] and 0 <= k < self.hits.shape[1] and 0 <= y < self.hits.shape[2]:
            return int(self.passes[:, i, k, y].sum()), int(self.hits[i, k, y])
        return 0, 0


def evidence(space, cloud, bins, octree=None):
    """Step III's Evidence: a FreeSpace, with the faint bins of the combined cloud named.

    ``cloud``: p1 (xyz octree coordinates, rgb), the cloud step II segmented
    into ``bins`` (Bin records) with ``octree``.  A faint bin is not one of
    ``bins``, holds UNKNOWN_HITS points or more and no view passes it (points
    with rays beside them, and no rays through: a partly hidden surface); its
    colour is named as step II names a bin's (o1's colour rule).
    """
    from duplog.vision.segmentation import segment_arrays
    octree = octree or OctreeSettings()
    empty, unknown, crossed = space.seen_empty(), space.unknown(), space.crossed()
    counted = {(b.x, b.z, b.y) for b in bins}
    seg = segment_arrays(cloud[0], cloud[1], octree.with_changes(t_minpoints=UNKNOWN_HITS),
                         require_inside=False, stud_rule=False)
    faint = {}
    for key, code in zip(map(tuple, seg.keys.tolist()), seg.codes.tolist()):
        if key not in counted and key not in crossed and key not in unknown:
            faint[key] = str(code)
    return Evidence(empty, unknown, faint)


def free_space(percepts, capture, octree=None, corrections=None, rows=None, cache=None):
    """Rays and points per bin of the views' percepts: a FreeSpace.

    ``capture``: the CaptureSettings the views were combined with;
    ``corrections``: view -> refinement Correction (integration.combine's);
    ``rows``: how many bin rows to look at (default: up to ROWS_ABOVE above
    the highest row that holds points inside G).  ``cache``: a dict the
    caller keeps between calls (the live scan, whose taken views stay while
    the view in front changes): a view's rays and points per bin are kept
    there by view and used again while the same percept (the same xyz
    array) comes with the same capture settings, grid and Correction.
    """
    octree = octree or OctreeSettings()
    corrections = corrections or {}
    size = np.array([octree.dx, octree.dy * Y_SCALE, octree.dz])
    n = octree.n
    parts = {}
    for v in VIEWS:
        if v not in percepts or percepts[v][0] is None or len(percepts[v][0]) == 0:
            continue
        xyz, rgb = percepts[v]
        fx = corrections.get(v, Correction())
        key = (capture, n, tuple(size), fx)
        kept = cache.get(v) if cache is not None else None
        if kept is None or kept.xyz is not xyz or kept.key != key:
            kept = _ViewRays(xyz, key, *_rays(xyz, rgb, capture, v, fx), size, n)
            if cache is not None:
                cache[v] = kept
        parts[v] = kept
    if rows is None:
        top = max((p.top for p in parts.values()), default=-1)
        rows = max(top + 1 + ROWS_ABOVE, 1)
    shape = (2 * n, 2 * n, rows)
    passes = np.zeros((max(len(parts), 1),) + shape, np.int64)
    hits = np.zeros(shape, np.int64)
    for i, p in enumerate(parts.values()):
        view_passes, view_hits = p.counts(rows)
        passes[i] = view_passes
        hits += view_hits
    return FreeSpace(n, passes, hits)


def _rays(xyz, rgb, capture, view, fx):
    """(camera centre (3,), ray ends (m, 3)) of a view's percept in octree coordinates, float64."""
    q, _ = level(xyz, rgb, capture, drop_below=False)
    ends = finish(q, capture, view, fx.turn, (fx.sx, fx.sz)).astype(np.float64)
    o, _ = level(np.zeros((1, 3), np.float32), np.zeros((1, 3), np.uint8), capture, drop_below=False)
    origin = finish(o, capture, view, fx.turn, (fx.sx, fx.sz)).astype(np.float64)[0]
    return origin, ends


class _ViewRays:
    """One view's rays, and its passes and hits per bin for the most rows asked so far.

    The bins of a row do not depend on how many rows are looked at (a ray's
    pieces are cut at the bin planes, the box's top among them), so the
    counts for fewer rows are the first rows of those for more.
    """

    def __init__(self, xyz, key, origin, ends, size, n):
        self.xyz, self.key = xyz, key
        self.origin, self.ends, self.size, self.n = origin, ends, size, n
        self.cells = _bin_index(ends, size)
        c = self.cells
        inside = c[:, 2][(np.abs(c[:, 0] + 0.5) < n) & (np.abs(c[:, 1] + 0.5) < n) & (c[:, 2] >= 0)]
        self.top = int(inside.max()) if len(inside) else -1
        self._rows, self._passes, self._hits = 0, None, None

    def counts(self, rows):
        """(passes, hits): (2n, 2n, rows) int64 arrays of this view."""
        if rows > self._rows:
            n, size = self.n, self.size
            shape = (2 * n, 2 * n, rows)
            lo = np.array([-n * size[0], 0.0, -n * size[2]])
            hi = np.array([n * size[0], rows * size[1], n * size[2]])
            self._passes = _count(_passed(self.origin, self.ends, size, lo, hi), n, shape)
            self._hits = _count(self.cells, n, shape)
            self._rows = rows
        return self._passes[:, :, :rows], self._hits[:, :, :rows]


def _count(cells, n, shape):
    """How many of the rows (x, z, y) fall in each bin of the (2n, 2n, rows) arrays."""
    inside = np.all((cells >= (-n, -n, 0)) & (cells < (n, n, shape[2])), axis=1)
    c = cells[inside]
    flat = ((c[:, 0] + n) * shape[1] + c[:, 1] + n) * shape[2] + c[:, 2]
    return np.bincount(flat, minlength=shape[0] * shape[1] * shape[2]).reshape(shape)


def _bin_index(xyz, size):
    """(m, 3) octree coordinates -> (m, 3) int64 bins (x, z, y)."""
    b = np.floor(xyz / size).astype(np.int64)
    return b[:, [0, 2, 1]]


def _passed(origin, ends, size, lo, hi):
    """The bins (x, z, y) the rays from ``origin`` to ``ends`` pass (one row per ray and bin).

    A ray's part inside the box [lo, hi] up to MARGIN before its end is cut
    at the bin planes; each piece lies in one bin, which the ray passes when
    the piece is at least MIN_CHORD long.
    """
    # The slab test axis by axis, keeping only the rays still in the box's slabs
    # (most rays of a view miss the box); fmin and fmax pass over the NaN of a
    # ray parallel to a face (0 * inf).
    d = ends - origin
    t_in = np.zeros(len(d))
    t_out = np.ones(len(d))
    for a in (0, 2, 1):
        with np.errstate(divide="ignore", invalid="ignore"):
            inv = 1.0 / d[:, a]
            t1 = (lo[a] - origin[a]) * inv
            t2 = (hi[a] - origin[a]) * inv
        t_in = np.fmax(t_in, np.fmin(t1, t2))
        t_out = np.fmin(t_out, np.fmax(t1, t2))
        near = t_out > t_in
        d, t_in, t_out = d[near], t_in[near], t_out[near]
    with np.errstate(divide="ignore"):
        inv = 1.0 / d
    length = np.sqrt(np.einsum("ij,ij->i", d, d))
    t_out = np.minimum(t_out, 1.0 - MARGIN / length)   # where counting ends
    crosses = t_out > t_in
    d, length, t_in, t_out, inv = d[crosses], length[crosses], t_in[crosses], t_out[crosses], inv[crosses]
    if len(d) == 0:
        return np.zeros((0, 3), np.int64)
    ts = [t_in[:, None], t_out[:, None]]
    for a in range(3):
        planes = lo[a] + size[a] * np.arange(1, int(round((hi[a] - lo[a]) / size[a])))
        with np.errstate(invalid="ignore"):
            t = (planes[None, :] - origin[a]) * inv[:, a:a + 1]
        ts.append(np.where((t > t_in[:, None]) & (t < t_out[:, None]), t, np.inf))
    t = np.sort(np.concatenate(ts, axis=1), axis=1)
    start, end = t[:, :-1], t[:, 1:]
    with np.errstate(invalid="ignore"):
        ok = np.isfinite(end) & ((end - start) * length[:, None] >= MIN_CHORD)
    ray, piece = np.nonzero(ok)
    mid = origin + d[ray] * ((start[ray, piece] + end[ray, piece]) / 2)[:, None]
    return _bin_index(mid, size)
