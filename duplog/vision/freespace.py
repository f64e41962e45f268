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
beside an assembly end there).  Along each ray the bins are visited exactly,
in order (the ray's crossings of the bin planes; all the views' rays at once,
as Amanatides and Woo's grid traversal); a ray passes a bin when it runs at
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
    stale = [p for p in parts.values() if p.rows < rows]
    for p, traced in zip(stale, _passes([p.origin for p in stale], [p.ends for p in stale], size, n, rows)):
        p.rows, p.passes = rows, traced
    passes = np.zeros((max(len(parts), 1),) + shape, np.int64)
    hits = np.zeros(shape, np.int64)
    for i, p in enumerate(parts.values()):
        passes[i] = p.passes[:, :, :rows]
        hits += p.hits(rows)
    return FreeSpace(n, passes, hits)


def _rays(xyz, rgb, capture, view, fx):
    """(camera centre (3,) float64, ray ends (m, 3) float32) of a view's percept, octree coordinates."""
    q, _ = level(xyz, rgb, capture, drop_below=False)
    ends = finish(q, capture, view, fx.turn, (fx.sx, fx.sz))
    o, _ = level(np.zeros((1, 3), np.float32), np.zeros((1, 3), np.uint8), capture, drop_below=False)
    origin = finish(o, capture, view, fx.turn, (fx.sx, fx.sz)).astype(np.float64)[0]
    return origin, ends


class _ViewRays:
    """One view's rays, its points over G's bins, and its passes for the most rows traced so far.

    The passes of a row do not depend on how many rows are traced (a ray's
    pieces end at the bin planes, the box's top among them), so those for
    fewer rows are the first rows of those for more.
    """

    def __init__(self, xyz, key, origin, ends, size, n):
        self.xyz, self.key = xyz, key
        self.origin, self.ends, self.n = origin, ends, n
        # The points over G's footprint (x, z in -n..n-1, y >= 0): a float32
        # pass with 1 mm to spare, then the bins in float64.
        e = ends
        rim = np.array([n * size[0] + 1.0, n * size[2] + 1.0], np.float32)
        near = (np.abs(e[:, 0]) < rim[0]) & (np.abs(e[:, 2]) < rim[1]) & (e[:, 1] > -1.0)
        c = np.floor(e[near].astype(np.float64) / size).astype(np.int64)
        inside = (c[:, 0] >= -n) & (c[:, 0] < n) & (c[:, 2] >= -n) & (c[:, 2] < n) & (c[:, 1] >= 0)
        c = c[inside]
        self._column = (c[:, 0] + n) * (2 * n) + c[:, 2] + n
        self._row = c[:, 1]
        self.top = int(self._row.max()) if len(self._row) else -1
        self.rows, self.passes = 0, None

    def hits(self, rows):
        """(2n, 2n, rows) int64: this view's points in each bin."""
        keep = self._row < rows
        flat = self._column[keep] * rows + self._row[keep]
        return np.bincount(flat, minlength=4 * self.n * self.n * rows).reshape(2 * self.n, 2 * self.n, rows)


def _passes(origins, ends, size, n, rows):
    """(views, 2n, 2n, rows) int64: the rays of each view that pass each bin (x + n, z + n, y).

    ``origins``: a (3,) float64 camera centre per view; ``ends``: its (m, 3)
    float32 ray ends, octree mm; ``size``: (3,) bin size (x, y, z), mm.  A
    ray's part inside the box of the bins [lo, hi] up to MARGIN before its
    end is cut at the bin planes; each piece lies in one bin, which the ray
    passes when the piece is at least MIN_CHORD long.  The pieces are walked
    in order, all rays at once, as the grid traversal of Amanatides and Woo
    ("A fast voxel traversal algorithm for ray tracing", Eurographics 1987):
    a ray's next crossing is its nearest next plane on the three axes, whose
    t is computed from the plane's position (never summed), so the pieces
    are those of the ray's sorted plane crossings.
    """
    lo = np.array([-n * size[0], 0.0, -n * size[2]])
    hi = np.array([n * size[0], rows * size[1], n * size[2]])
    shape = (len(origins), 2 * n, 2 * n, rows)
    cut = [_clip(o, e, lo, hi) for o, e in zip(origins, ends)]
    view = np.repeat(np.arange(len(cut)), [len(c[1]) for c in cut])
    if len(view) == 0:
        return np.zeros(shape, np.int64)
    d = np.concatenate([c[0] for c in cut], axis=1)
    t_in, t_out, length = (np.concatenate([c[i] for c in cut]) for i in (1, 2, 3))
    walk = _Walk(np.asarray(origins, np.float64), view, d, t_in, t_out, length, size, n, rows)
    return walk.run().reshape(shape)


def _clip(origin, ends, lo, hi):
    """A view's rays cut to the box [lo, hi] and to MARGIN before their end.

    Returns (d (3, k), t_in, t_out, length) float64 of the k rays left, t
    along d (0 at the camera, 1 at the ray's end).  The rays whose direction
    is outside the box's silhouette seen from the camera (most of a view's)
    are dropped first, with 0.5 mm to spare, in float32.
    """
    planes = _silhouette(origin, lo, hi)
    if planes is None:
        keep = np.arange(len(ends))
    else:
        side, mask, ok = np.empty(len(ends), np.float32), np.ones(len(ends), bool), np.empty(len(ends), bool)
        for normal, offset in zip(*planes):
            np.matmul(ends, normal, out=side)
            mask &= np.greater_equal(side, offset, out=ok)
        keep = np.flatnonzero(mask)
    rays = ends.take(keep, axis=0).astype(np.float64)
    rays -= origin
    d = rays.T
    # The slab test (fmin and fmax pass over the NaN of a ray in a face's plane, 0 * inf).
    k = len(keep)
    t_in, t_out, inv, t1, t2 = np.zeros(k), np.ones(k), np.empty(k), np.empty(k), np.empty(k)
    with np.errstate(divide="ignore", invalid="ignore"):
        for a in (0, 2, 1):
            np.divide(1.0, d[a], out=inv)
            np.multiply(lo[a] - origin[a], inv, out=t1)
            np.multiply(hi[a] - origin[a], inv, out=t2)
            np.fmax(t_in, np.fmin(t1, t2, out=inv), out=t_in)
            np.fmin(t_out, np.fmax(t1, t2, out=inv), out=t_out)
        length = np.sqrt(np.einsum("ij,ij->i", rays, rays))
        np.minimum(t_out, np.subtract(1.0, np.divide(MARGIN, length, out=t1), out=t1), out=t_out)  # where counting ends
    left = np.flatnonzero(t_out > t_in)
    return d.take(left, axis=1), t_in.take(left), t_out.take(left), length.take(left)


def _silhouette(origin, lo, hi, spare=0.5):
    """The planes through ``origin`` around the box [lo, hi]: (normals (f, 3) float32, offsets (f,) float32).

    A ray from ``origin`` that meets the box ends at a point p with normals @ p
    >= offsets (the cone of the box's silhouette, widened by ``spare`` mm);
    None when ``origin`` is in the box or within ``spare`` of it.
    """
    if np.all(origin > lo - spare) and np.all(origin < hi + spare):
        return None
    corners = np.array([[(lo, hi)[i >> a & 1][a] for a in range(3)] for i in range(8)]) - origin
    i, j = np.triu_indices(8, 1)
    normals = np.cross(corners[i], corners[j])
    norm = np.linalg.norm(normals, axis=1)
    normals = normals[norm > 1e-9 * norm.max()] / norm[norm > 1e-9 * norm.max(), None]
    side = corners @ normals.T
    normals = np.concatenate([normals[np.all(side >= -1e-9, axis=0)], -normals[np.all(side <= 1e-9, axis=0)]])
    return normals.astype(np.float32), (normals @ origin - spare).astype(np.float32)


class _Walk:
    """The rays' walk through the bins, plane by plane (see _passes).

    Per axis a ray keeps: ``t``, the t of the next plane it crosses (inf when
    none); ``at``, that plane's index in the views' table of planes (their
    positions minus the view's camera's, -inf and inf past the ends, so that
    t there is inf ahead and -inf behind); ``step`` (+1, -1, 0).  ``flat`` is
    the index of the ray's bin in the (views, 2n, 2n, rows) counts.  The rays
    are sorted by how many pieces they have (1 + the bins between the one
    entered and the one left, estimated), so that the rays still walking at
    a step are the first ones: each step works on a prefix of the arrays.
    """

    def __init__(self, origins, view, d, t_in, t_out, length, size, n, rows):
        self.planes = (2 * n, rows, 2 * n)                # bins per axis x, y, z
        self.strides = (2 * n * rows, 1, rows)            # of x, y, z in the counts
        self.cells = len(origins) * 4 * n * n * rows
        first = (-n, 0, -n)
        k = len(view)
        real, whole = np.empty(k), np.empty(k, np.int64)

        def bin_at(a, oa, t, out):
            """The bin (0 .. planes - 1) along axis a at t of each ray (rounded as the points' bins)."""
            np.multiply(d[a], t, out=real)
            np.add(real, oa, out=real)
            np.floor(np.divide(real, size[a], out=real), out=real)
            out[...] = real
            out -= first[a]
            return np.clip(out, 0, self.planes[a] - 1, out=out)

        entered, pieces = [], np.ones(k, np.int64)
        for a in range(3):
            oa = origins[:, a].take(view)
            cell = bin_at(a, oa, t_in, np.empty(k, np.int64))
            entered.append(cell)
            np.subtract(bin_at(a, oa, t_out, whole), cell, out=whole)
            pieces += np.abs(whole, out=whole)
        order = np.argsort(-pieces.astype(np.int16), kind="stable")
        view, d, t_in = view.take(order), d.take(order, axis=1), t_in.take(order)
        entered = [c.take(order) for c in entered]
        self.t_out, self.length, self.start = t_out.take(order), length.take(order), t_in
        # prefixes[i]: how many rays have more than i pieces
        self.prefixes = np.cumsum(np.bincount(pieces, minlength=int(pieces.max()) + 1)[::-1])[::-1][1:].tolist()
        self.flat = view * (self.cells // len(origins))
        self.t, self.at, self.step, self.inv, self.table = [], [], [], [], []
        test = np.empty(k, bool)
        with np.errstate(divide="ignore", invalid="ignore"):
            for a in range(3):
                m = self.planes[a]
                w = m + 2
                table = np.empty((len(origins), w))
                table[:, :m + 1] = (first[a] * size[a] + size[a] * np.arange(m + 1)) - origins[:, a:a + 1]
                table[:, 0], table[:, m], table[:, m + 1] = -np.inf, np.inf, 1.0
                table = table.ravel()
                step = np.sign(d[a]).astype(np.int8)
                moving = step != 0
                inv = np.divide(1.0, d[a])
                cell = entered[a]
                at = np.multiply(view, w)
                at += cell
                at += step > 0
                still = np.flatnonzero(~moving)            # parallel to the planes: t = 1.0 * inf
                inv[still] = np.inf
                at[still] = view[still] * w + m + 1
                # Entered a bin too far or not far enough by rounding: a plane
                # behind t_in is crossed, one at it or before is not (as sorted).
                np.subtract(at, step, out=whole)
                np.take(table, whole, out=real, mode="clip")
                real *= inv
                back = np.flatnonzero(np.greater(real, t_in, out=test) & moving)
                at[back] -= step[back]
                cell[back] -= step[back]
                np.take(table, at, out=real, mode="clip")
                real *= inv
                ahead = np.flatnonzero(np.less_equal(real, t_in, out=test) & moving)
                at[ahead] += step[ahead]
                cell[ahead] += step[ahead]
                cell *= self.strides[a]
                self.flat += cell
                t = np.take(table, at, mode="clip")
                t *= inv
                self.t.append(t)
                self.at.append(at)
                self.step.append(step)
                self.inv.append(inv)
                self.table.append(table)
        self.end, self.chord, self.hit, self.move = real, np.empty(k), test, whole
        self.passed = np.empty(k, np.int64)

    def run(self):
        """The rays through each bin: (views * 2n * 2n * rows,) int64."""
        counts = np.zeros(self.cells, np.int64)
        for k in self.prefixes:
            self._step(k, counts)
        while True:                      # a ray the estimate left a piece short (rounding)
            going = np.flatnonzero(self.start < self.t_out)
            if len(going) == 0:
                return counts
            self._keep(going)
            self._step(len(going), counts)

    def _step(self, k, counts):
        """The next piece of the first k rays: counted when MIN_CHORD long, then its end plane crossed."""
        t = [x[:k] for x in self.t]
        start, end, chord, hit, move, flat = (x[:k] for x in (self.start, self.end, self.chord, self.hit,
                                                               self.move, self.flat))
        np.minimum(t[0], t[1], out=end)
        np.minimum(end, t[2], out=end)
        np.minimum(end, self.t_out[:k], out=end)
        np.subtract(end, start, out=chord)
        chord *= self.length[:k]
        np.greater_equal(chord, MIN_CHORD, out=hit)
        passed = self.passed[:np.count_nonzero(hit)]
        np.compress(hit, flat, out=passed)
        counts += np.bincount(passed, minlength=self.cells)
        for a in range(3):
            # Every axis whose plane is at the piece's end is crossed (a ray
            # through an edge: the piece between is empty, so not counted).
            at = self.at[a][:k]
            np.equal(t[a], end, out=hit)
            np.multiply(self.step[a][:k], hit, out=move)
            at += move
            move *= self.strides[a]
            flat += move
            np.take(self.table[a], at, out=t[a], mode="clip")
            t[a] *= self.inv[a][:k]
        start[...] = end

    def _keep(self, rays):
        """Only these rays (indices) go on walking."""
        for name in ("t", "at", "step", "inv"):
            setattr(self, name, [x.take(rays) for x in getattr(self, name)])
        for name in ("flat", "t_out", "length", "start"):
            setattr(self, name, getattr(self, name).take(rays))
