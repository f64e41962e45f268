"""Evidence from free space (duplog.vision.freespace): which bins the depth rays saw empty.

Oracles that do not come from the module: a percept cast analytically here
(the depth camera's pixel rays against a box on the grid surface, by slab
tests), whose bins are judged by whether the segment from the camera to
points in them crosses the box; and the simulator's own scene (the truth's
occupied bins) for a whole scan of four views.
"""

import numpy as np
import pytest

from duplog.evaluation.generate import generate
from duplog.grid import DX, DY, DZ, VIEW_ANGLES, VIEWS, tilt_rotation, view_rotation
from duplog.kinect.camera import DEPTH, pixel_rays
from duplog.representation import Evidence, occupied_bins
from duplog.settings import CaptureSettings
from duplog.vision.freespace import MIN_PASSES, MIN_VIEWS, evidence, free_space
from duplog.vision.refinement import Correction

# A box on the grid surface filling bins x -1..0, z -1..0, rows 0..1 (model mm), 0.5 mm
# inside their outer faces: turned by a capture angle it is the same box, so one cast
# serves all four views.
BOX_LO = np.array([-DX + 0.5, 0.0, -DZ + 0.5])
BOX_HI = np.array([DX - 0.5, 2 * DY - 0.5, DZ - 0.5])


def _slab(origin, d, lo, hi):
    """Per ray (origin (3,) or (m, 3), directions (m, 3)): (t_in, t_out) of the box [lo, hi]."""
    with np.errstate(divide="ignore", invalid="ignore"):
        t1 = (lo - origin) / d
        t2 = (hi - origin) / d
    t1 = np.where(np.isnan(t1), -np.inf, t1)
    t2 = np.where(np.isnan(t2), np.inf, t2)
    return np.minimum(t1, t2).max(axis=1), np.maximum(t1, t2).min(axis=1)


def box_percept(capture):
    """A view of the box on an endless grid surface, cast ray by ray: (xyz camera mm, rgb, camera centre).

    The camera centre is in the view's levelled frame (model mm for the front view).
    """
    r = tilt_rotation(capture.tilt)
    centre = r @ np.array([capture.ox, capture.oy, capture.oz])
    rays = pixel_rays(DEPTH).reshape(-1, 2)
    cam = np.column_stack([rays, np.ones(len(rays))]).astype(np.float64)
    d = cam @ r.T
    t_in, t_out = _slab(centre, d, BOX_LO, BOX_HI)
    hit_box = (t_out >= t_in) & (t_in > 0)
    with np.errstate(divide="ignore"):
        t_floor = np.where(d[:, 1] < 0, -centre[1] / d[:, 1], np.inf)
    t = np.where(hit_box, np.minimum(t_in, t_floor), t_floor)
    xyz = cam * t[:, None]
    keep = np.isfinite(t) & (xyz[:, 2] <= capture.threshold)
    return xyz[keep].astype(np.float32), np.zeros((int(keep.sum()), 3), np.uint8), centre


def bin_oracle(camera, x, z, y, samples=3):
    """(inside the box, seen from ``camera`` (model mm) at every sample, at none) for bin (x, z, y)."""
    f = (np.arange(samples) + 0.5) / samples
    pts = np.array([((x + a) * DX, (y + b) * DY, (z + c) * DZ) for a in f for b in f for c in f])
    inside = np.all((pts > BOX_LO) & (pts < BOX_HI), axis=1)
    t_in, t_out = _slab(pts, camera - pts, BOX_LO, BOX_HI)
    hidden = (t_out >= t_in) & (t_out > 0) & (t_in < 1) & ~inside
    return inside.any(), not hidden.any() and not inside.any(), hidden.all()


def cameras(centre):
    """The four views' camera centres in model mm (C_i turns a view's frame into the model's)."""
    return {v: view_rotation(VIEW_ANGLES[v]) @ centre for v in VIEWS}


def test_bins_two_views_see_through_are_empty_the_box_never():
    capture = CaptureSettings()
    xyz, rgb, centre = box_percept(capture)
    space = free_space({v: (xyz, rgb) for v in VIEWS}, capture)
    empty = space.seen_empty()
    rows = space.hits.shape[2]
    assert rows >= 3                                  # the box's two rows and some above
    seen = 0
    for x in range(-5, 5):
        for z in range(-5, 5):
            for y in range(rows):
                judged = [bin_oracle(c, x, z, y) for c in cameras(centre).values()]
                if judged[0][0]:
                    assert (x, z, y) not in empty, (x, z, y)
                elif sum(visible for _, visible, _ in judged) >= 2:
                    seen += 1
                    assert (x, z, y) in empty, ((x, z, y), space.counts(x, z, y))
    assert seen > 300


def test_one_view_leaves_its_shadow_unknown_and_empties_nothing():
    capture = CaptureSettings()
    xyz, rgb, centre = box_percept(capture)
    space = free_space({"f": (xyz, rgb)}, capture)
    assert not space.seen_empty()                     # one view alone never empties a bin
    unknown = space.unknown()
    rows = space.hits.shape[2]
    shadow = crossed = 0
    for x in range(-5, 5):
        for z in range(-5, 5):
            for y in range(rows):
                inside, visible, hidden = bin_oracle(centre, x, z, y)
                if hidden:
                    shadow += 1
                    assert (x, z, y) in unknown, ((x, z, y), space.counts(x, z, y))
                elif visible:
                    crossed += 1
                    assert (x, z, y) not in unknown
                    assert space.counts(x, z, y)[0] >= MIN_PASSES
    assert shadow >= 2 and crossed > 300


def test_a_bin_needs_enough_rays_to_be_seen_empty():
    capture = CaptureSettings()
    xyz, rgb, _ = box_percept(capture)
    sparse = free_space({v: (xyz[::64], rgb[::64]) for v in VIEWS}, capture)   # one pixel in 64
    dense = free_space({v: (xyz, rgb) for v in VIEWS}, capture)
    assert len(sparse.seen_empty()) < len(dense.seen_empty())
    for x, z, y in sparse.seen_empty():
        assert sparse.counts(x, z, y)[0] >= MIN_VIEWS * MIN_PASSES


@pytest.fixture(scope="module")
def scanned():
    from duplog.scan import sim_options, simulate_and_scan
    truth = generate(9, seed=17)          # a blue 2x4 whose back half no camera sees
    return truth, simulate_and_scan(truth, seed=17, level="default", options=sim_options("default", seed=17))


def test_simulated_scan_no_occupied_bin_is_seen_empty(scanned):
    truth, result = scanned
    occ = occupied_bins(truth)
    ev = result.evidence
    assert not [b for b in ev.empty if b in occ]
    top = max(y for _, _, y in occ)
    free = [(x, z, y) for x in range(-5, 5) for z in range(-5, 5) for y in range(top + 1)
            if (x, z, y) not in occ]
    assert sum(b in ev.empty for b in free) > 0.9 * len(free)
    # Occupied bins with no bin fact are unknown or faint, never empty.
    counted = {(b.x, b.z, b.y) for b in result.bins}
    lost = [b for b in occ if b not in counted]
    assert lost and all(ev.state(*b) != "empty" for b in lost)
    assert any(ev.state(*b) == "unknown" for b in lost)


def test_faint_bins_are_named_by_their_colour(scanned):
    truth, result = scanned
    occ = occupied_bins(truth)
    faint = {b: c for b, c in result.evidence.faint.items() if c}
    assert len(faint) >= 3
    assert all(b in occ for b in faint)                  # a partly hidden surface: a block's bin
    assert sum(occ[b] == c for b, c in faint.items()) > len(faint) / 2
    assert not set(faint) & {(b.x, b.z, b.y) for b in result.bins}
    assert not set(faint) & (result.space.crossed() | result.evidence.unknown)


def test_evidence_of_a_cloud_keeps_counted_bins_out(scanned):
    _, result = scanned
    ev = evidence(result.space, result.cloud, result.bins)
    assert ev.empty == result.evidence.empty and ev.faint == result.evidence.faint
    one = result.bins[0]
    fewer = evidence(result.space, result.cloud, [b for b in result.bins if b != one])
    assert fewer.state(one.x, one.z, one.y) == one.c      # no longer counted: a faint bin of its colour


def test_evidence_states():
    ev = Evidence(frozenset({(0, 0, 0)}), frozenset({(1, 0, 0)}), {(2, 0, 0): "r", (3, 0, 0): ""})
    assert [ev.state(x, 0, 0) for x in range(5)] == ["empty", "unknown", "r", "", None]


def test_the_cache_traces_a_kept_view_once_and_gives_the_same_counts():
    from duplog.capture.acquisition import percept
    from duplog.settings import OctreeSettings
    from duplog.sim import SimOptions, Simulator
    from duplog.steps import interpret
    opts = SimOptions.preset("default", seed=3)
    cap, octree = opts.true_capture_settings(), OctreeSettings()
    sim = Simulator(generate(5, seed=3), opts)
    views = {v: percept([sim.render(v, 0)], cap.threshold) for v in VIEWS}
    it = interpret(views, cap, octree)
    cache = {}
    taller = free_space(views, cap, octree, it.corrections, rows=12, cache=cache)
    kept = dict(cache)
    plain = free_space(views, cap, octree, it.corrections)
    cached = free_space(views, cap, octree, it.corrections, cache=cache)
    assert plain.passes.shape[3] < 12                     # fewer rows: the first of the 12 traced
    assert np.array_equal(cached.passes, plain.passes) and np.array_equal(cached.hits, plain.hits)
    assert np.array_equal(taller.passes[..., :plain.passes.shape[3]], plain.passes)
    assert all(cache[v] is kept[v] for v in VIEWS)
    # a new front percept (a new array) is traced anew, the other views are not
    views["f"] = percept([sim.render("f", 1)], cap.threshold)
    again = free_space(views, cap, octree, it.corrections, cache=cache)
    assert cache["f"] is not kept["f"] and all(cache[v] is kept[v] for v in "lbr")
    assert np.array_equal(again.passes, free_space(views, cap, octree, it.corrections).passes)
    # and a view whose Correction changed (settled by a whole bin) too
    moved = dict(it.corrections, l=Correction(it.corrections["l"].turn, it.corrections["l"].sx + DX, 0.0))
    free_space(views, cap, octree, moved, cache=cache)
    assert cache["l"] is not kept["l"]


def test_evidence_as_plain_data():
    import json

    from duplog.errors import RepresentationError
    ev = Evidence(frozenset({(0, 0, 0), (-3, 2, 5)}), frozenset({(1, 0, 0)}), {(2, 0, 0): "r", (3, 0, 0): ""})
    assert Evidence.from_data(json.loads(json.dumps(ev.data()))) == ev
    assert Evidence.from_data({}) == Evidence()
    for bad in ({"empty": [[0, 0]]}, {"faint": [[0, 0, 0, 1]]}, {"unknown": "x"}, [1, 2]):
        with pytest.raises(RepresentationError, match="evidence"):
            Evidence.from_data(bad)
