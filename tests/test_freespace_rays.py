"""The rays' traversal of the bins (duplog.vision.freespace): the counts against two oracles.

1. By definition, ray by ray: for each bin, the exact slab test of the bin's
   cube against the stretch of the ray that counts (from the camera up to
   MARGIN before its end); the ray passes the bin when that stretch runs at
   least MIN_CHORD inside the cube.  Small random inputs (rays from inside
   and outside the grid, rays along a bin plane's axis, rays through bin
   edges), and real simulated scans, their rays taken one in ten.
2. The traversal as it was before (sorting each ray's plane crossings; kept
   here, not in the library): every ray of real simulated scans, the counts
   and the evidence they give.
"""

import numpy as np
import pytest

from duplog.evaluation.generate import generate
from duplog.grid import VIEWS, Y_SCALE
from duplog.settings import OctreeSettings
from duplog.vision import freespace
from duplog.vision.freespace import MARGIN, MIN_CHORD, FreeSpace, evidence, free_space
from duplog.vision.transform import finish, level


# --- oracle 1: the definition, ray by ray --------------------------------------

def reference_passes(origin, ends, size, n, rows):
    """(2n, 2n, rows) int64: for each bin (x + n, z + n, y), the rays that run MIN_CHORD in it.

    ``origin`` (3,) and ``ends`` (m, 3) in octree mm (x, y, z); bin (x, z, y)
    is the cube [x, x + 1) * dx by [y, y + 1) * dy' by [z, z + 1) * dz.
    """
    gx, gz, gy = np.meshgrid(np.arange(-n, n), np.arange(-n, n), np.arange(rows), indexing="ij")
    k = np.stack([gx.ravel(), gy.ravel(), gz.ravel()], axis=1)       # (bins, 3) x, y, z
    low, high = k * size, (k + 1) * size
    counts = np.zeros(len(k), np.int64)
    for end in ends:
        d = end - origin
        length = np.sqrt(d @ d)
        if length <= MARGIN:
            continue
        stop = 1.0 - MARGIN / length                  # the stretch that counts: t in [0, stop]
        enter, leave = np.zeros(len(k)), np.full(len(k), stop)
        for a in range(3):
            if d[a] == 0:
                outside = (origin[a] < low[:, a]) | (origin[a] >= high[:, a])
                leave[outside] = -np.inf
                continue
            t1 = (low[:, a] - origin[a]) / d[a]
            t2 = (high[:, a] - origin[a]) / d[a]
            enter = np.maximum(enter, np.minimum(t1, t2))
            leave = np.minimum(leave, np.maximum(t1, t2))
        counts += (leave - enter) * length >= MIN_CHORD
    return counts.reshape(2 * n, 2 * n, rows)


# --- oracle 2: the traversal before, every plane crossing of a ray sorted -----

def before_passes(origin, ends, size, n, rows):
    """(2n, 2n, rows) int64: the rays through each bin as freespace counted them before."""
    lo = np.array([-n * size[0], 0.0, -n * size[2]])
    hi = np.array([n * size[0], rows * size[1], n * size[2]])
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
    with np.errstate(divide="ignore"):
        t_out = np.minimum(t_out, 1.0 - MARGIN / length)
    crosses = t_out > t_in
    d, length, t_in, t_out, inv = d[crosses], length[crosses], t_in[crosses], t_out[crosses], inv[crosses]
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
    return bin_counts(mid, size, n, rows)


def bin_counts(xyz, size, n, rows):
    """(2n, 2n, rows) int64: the points (m, 3) octree mm in each bin."""
    b = np.floor(xyz / size).astype(np.int64)[:, [0, 2, 1]]
    inside = np.all((b >= (-n, -n, 0)) & (b < (n, n, rows)), axis=1)
    counts = np.zeros((2 * n, 2 * n, rows), np.int64)
    np.add.at(counts, (b[inside, 0] + n, b[inside, 1] + n, b[inside, 2]), 1)
    return counts


# --- small random inputs ------------------------------------------------------

def random_rays(rng, size, n, rows, m):
    """(origin (3,), ends (m, 3)) float32 values as float64: rays in, across and beside the box."""
    lo = np.array([-n * size[0], 0.0, -n * size[2]])
    hi = np.array([n * size[0], rows * size[1], n * size[2]])
    span = hi - lo
    if rng.random() < 0.3:                            # the camera inside the box
        origin = lo + span * rng.uniform(0.1, 0.9, 3)
    else:
        origin = lo + span * rng.uniform(-1.5, 2.5, 3)
        if rng.random() < 0.5:                        # above, as the Kinect is
            origin[1] = hi[1] + span[1] * rng.uniform(0.2, 3.0)
    ends = lo + span * rng.uniform(-0.3, 1.3, (m, 3))
    short = rng.random(m) < 0.1                       # ends a few mm from the camera
    ends[short] = origin + rng.normal(0, 6.0, (short.sum(), 3))
    for a in range(3):                                # rays parallel to a bin plane
        flat = rng.random(m) < 0.05
        ends[flat, a] = origin[a]
    return origin.astype(np.float32).astype(np.float64), ends.astype(np.float32).astype(np.float64)


SIZES = [np.array([15.85, 15.85, 15.85]), np.array([10.0, 7.3, 13.1]), np.array([16.0, 16.0, 16.0])]


@pytest.mark.parametrize("seed", range(12))
def test_small_random_rays_pass_the_bins_the_definition_says(seed):
    rng = np.random.default_rng(seed)
    size = SIZES[seed % len(SIZES)]
    n, rows = int(rng.integers(1, 4)), int(rng.integers(1, 5))
    views = [random_rays(rng, size, n, rows, 300) for _ in range(3)]
    got = freespace._passes([o for o, _ in views], [e.astype(np.float32) for _, e in views], size, n, rows)
    assert got.shape == (3, 2 * n, 2 * n, rows)
    for i, (origin, ends) in enumerate(views):
        want = reference_passes(origin, ends, size, n, rows)
        assert want.sum() > 0
        assert np.array_equal(got[i], want), (i, np.argwhere(got[i] != want))
        assert np.array_equal(got[i], before_passes(origin, ends, size, n, rows))


def test_single_rays_one_at_a_time():
    """Each ray alone: the set of bins it passes is the definition's (not only the sums)."""
    rng = np.random.default_rng(99)
    size, n, rows = SIZES[0], 2, 3
    origin, ends = random_rays(rng, size, n, rows, 400)
    passed = 0
    for end in ends:
        got = freespace._passes([origin], [end[None].astype(np.float32)], size, n, rows)[0]
        want = reference_passes(origin, end[None], size, n, rows)
        assert np.array_equal(got, want)
        passed += got.sum()
    assert passed > 100


def test_rays_through_bin_edges():
    """x and z the same for camera and ends, cubic bins: every ray crosses x and z planes at once."""
    rng = np.random.default_rng(7)
    size, n, rows = SIZES[0], 3, 4
    origin, ends = random_rays(rng, size, n, rows, 500)
    origin[2] = origin[0]
    ends[:, 2] = ends[:, 0]
    got = freespace._passes([origin], [ends.astype(np.float32)], size, n, rows)[0]
    want = reference_passes(origin, ends, size, n, rows)
    assert want.sum() > 200
    assert np.array_equal(got, want)
    assert np.array_equal(got, before_passes(origin, ends, size, n, rows))
    # the rays' bins lie on the diagonal x = z: an edge touched is not a bin passed
    x, z, _ = np.nonzero(got)
    assert np.all(x == z)


def test_rays_the_estimate_leaves_short_are_walked_to_their_end(monkeypatch):
    """The walk's estimate of each ray's pieces cut to two steps: the rays left are walked on."""
    rng = np.random.default_rng(5)
    size, n, rows = SIZES[1], 3, 4
    views = [random_rays(rng, size, n, rows, 300) for _ in range(2)]
    ends = [e.astype(np.float32) for _, e in views]
    whole = freespace._passes([o for o, _ in views], ends, size, n, rows)
    init = freespace._Walk.__init__

    def short(self, *args):
        init(self, *args)
        assert len(self.prefixes) > 3
        self.prefixes = self.prefixes[:2]
    monkeypatch.setattr(freespace._Walk, "__init__", short)
    cut = freespace._passes([o for o, _ in views], ends, size, n, rows)
    assert whole.sum() > 500 and np.array_equal(cut, whole)
    assert np.array_equal(cut[1], reference_passes(*views[1], size, n, rows))


def test_rays_that_enter_on_a_bin_plane_start_in_the_bin_they_walk_into():
    """Whole-mm rays over 16 mm bins enter the box on bin planes: the walk starts past those planes."""
    rng = np.random.default_rng(3)
    size, n, rows = SIZES[2], 2, 2
    origins = [np.array([x, 80.0, z]) for x, z in rng.integers(-40, 41, (4, 2))]
    ends = [rng.integers(-48, 49, (400, 3)).astype(np.float32) for _ in origins]
    lo, hi = np.array([-32.0, 0.0, -32.0]), np.array([32.0, 32.0, 32.0])
    cut = [freespace._clip(o, e, lo, hi) for o, e in zip(origins, ends)]
    view = np.repeat(np.arange(4), [len(c[1]) for c in cut])
    d = np.concatenate([c[0] for c in cut], axis=1)
    t_in, t_out, length = (np.concatenate([c[i] for c in cut]) for i in (1, 2, 3))
    walk = freespace._Walk(np.array(origins), view, d, t_in, t_out, length, size, n, rows)
    entry = walk.start
    for a in range(3):
        moving = walk.step[a] != 0
        behind = walk.table[a].take(walk.at[a] - walk.step[a]) * walk.inv[a]
        assert np.all(walk.t[a][moving] > entry[moving])          # the next plane is ahead
        assert not np.any(behind[moving] > entry[moving])         # and the one behind is not
    got = walk.run().reshape(4, 2 * n, 2 * n, rows)
    for i, o in enumerate(origins):
        assert np.array_equal(got[i], reference_passes(o, ends[i].astype(np.float64), size, n, rows))
    assert got.sum() > 1000


def test_no_rays_and_rays_that_miss():
    size, n, rows = SIZES[0], 2, 2
    origin = np.array([0.0, 500.0, -600.0])
    beside = np.array([[300.0, 0.0, 300.0], [-300.0, 0.0, 300.0]], np.float32)
    got = freespace._passes([origin, origin], [np.zeros((0, 3), np.float32), beside], size, n, rows)
    assert got.shape == (2, 4, 4, 2) and not got.any()
    assert freespace._passes([], [], size, n, rows).shape == (0, 4, 4, 2)


# --- real simulated scans ---------------------------------------------------------

@pytest.fixture(scope="module", params=[("default", 9, 1), ("hard", 7, 2)], ids=["default", "hard"])
def scan(request):
    """(percepts, capture, octree, corrections) of a simulated scan of four views."""
    from duplog.capture.acquisition import percept
    from duplog.sim import SimOptions, Simulator
    from duplog.steps import interpret
    preset, blocks, seed = request.param
    opts = SimOptions.preset(preset, seed=seed)
    cap, octree = opts.true_capture_settings(), OctreeSettings()
    sim = Simulator(generate(blocks, seed=seed), opts)
    views = {v: percept([sim.render(v, 0)], cap.threshold) for v in VIEWS}
    return views, cap, octree, interpret(views, cap, octree).corrections


def rays(xyz, rgb, capture, view, fx):
    """A view's camera centre (3,) and ray ends (m, 3), octree mm: T, R, K, C_i and its Correction."""
    q, _ = level(xyz, rgb, capture, drop_below=False)
    ends = finish(q, capture, view, fx.turn, (fx.sx, fx.sz)).astype(np.float64)
    o, _ = level(np.zeros((1, 3), np.float32), np.zeros((1, 3), np.uint8), capture, drop_below=False)
    return finish(o, capture, view, fx.turn, (fx.sx, fx.sz)).astype(np.float64)[0], ends


def size_of(octree):
    return np.array([octree.dx, octree.dy * Y_SCALE, octree.dz])


def test_a_scan_counts_and_evidence_are_those_of_the_traversal_before(scan):
    views, cap, octree, corrections = scan
    space = free_space(views, cap, octree, corrections)
    n, rows, size = octree.n, space.hits.shape[2], size_of(octree)
    before = np.zeros_like(space.passes)
    hits = np.zeros_like(space.hits)
    for i, v in enumerate(VIEWS):
        origin, ends = rays(*views[v], cap, v, corrections[v])
        before[i] = before_passes(origin, ends, size, n, rows)
        hits += bin_counts(ends, size, n, rows)
    assert before.sum() > 100000
    assert np.array_equal(space.passes, before)
    assert np.array_equal(space.hits, hits)
    old = FreeSpace(n, before, hits)
    assert space.seen_empty() == old.seen_empty() and len(old.seen_empty()) > 300
    assert space.unknown() == old.unknown() and space.crossed() == old.crossed()
    from duplog.steps import interpret
    it = interpret(views, cap, octree)
    assert evidence(space, it.cloud, it.bins, octree) == evidence(old, it.cloud, it.bins, octree)


def test_a_scan_one_ray_in_ten_passes_the_bins_the_definition_says(scan):
    views, cap, octree, corrections = scan
    thin = {v: (xyz[3::10], rgb[3::10]) for v, (xyz, rgb) in views.items()}
    space = free_space(thin, cap, octree, corrections)
    n, rows, size = octree.n, space.hits.shape[2], size_of(octree)
    for i, v in enumerate(VIEWS):
        origin, ends = rays(*thin[v], cap, v, corrections[v])
        # the rays whose segment's bounding box meets the grid's box (no other can pass a bin)
        box_lo, box_hi = np.array([-n * size[0], 0, -n * size[2]]), np.array([n * size[0], rows * size[1], n * size[2]])
        near = np.all((np.maximum(ends, origin) >= box_lo) & (np.minimum(ends, origin) <= box_hi), axis=1)
        want = reference_passes(origin, ends[near], size, n, rows)
        assert want.sum() > 5000
        assert np.array_equal(space.passes[i], want), v
