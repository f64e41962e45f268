"""Colour calibration: picks learn centre and spread, hold under other light, refuse what is wrong."""

import pytest
import numpy as np

from duplog.errors import NotInGridError, VisionError
from duplog.evaluation.score import bin_scores
from duplog.kinect.camera import frame_points
from duplog.representation import parse_blocks
from duplog.scan import colour_pick_blocks, simulated_colours
from duplog.settings import CaptureSettings, OctreeSettings
from duplog.sim import SimOptions, Simulator
from duplog.errors import ColourPickError
from duplog.vision.colorpick import MAX_SPREAD, families, pick_colour
from duplog.vision.integration import align, combine
from duplog.vision.segmentation import SUBS, _cell_bins, cell_index, segment, segment_arrays
from vision_scans import sim_scan

ASSEMBLY = ("d22(-5,-5,0,b). d22(3,3,0,g). d24(-5,-5,1,y). d42(-5,-5,2,r). d42(-1,0,0,r). "
            "d22(0,0,1,r). d24(3,-3,0,b).")

# The ends of the room light's range (the default preset draws between them):
# a warm lamp low at the side, and daylight from high above.
ROOMS = {"warm lamp": dict(colour_temperature=(3000, 3000), light_elevation=(35, 35),
                           light_azimuth=(-60, -60)),
         "daylight": dict(colour_temperature=(6500, 6500), light_elevation=(75, 75),
                          light_azimuth=(40, 40))}


def percept(blocks, opt):
    f = Simulator(blocks, opt).render("f", placement=False)
    return frame_points(f.depth, f.rgb)


def picked_octree(room, seed):
    o, refused = simulated_colours(SimOptions.preset("default", seed=seed, **ROOMS[room]))
    assert refused == {}
    return o


def scan_bins(room, octree):
    views, opt = sim_scan(ASSEMBLY, "default", seed=4, **ROOMS[room])
    xyz, rgb = combine(views, opt.true_capture_settings())
    return bin_scores(segment(xyz, rgb, octree), parse_blocks(ASSEMBLY))


@pytest.mark.parametrize("pick_room,scan_room", [("warm lamp", "daylight"), ("daylight", "warm lamp")])
def test_colours_picked_under_other_light_hold(pick_room, scan_room):
    o = picked_octree(pick_room, seed=7)
    assert o.colours() != OctreeSettings().colours() and o.spread != OctreeSettings().spread
    _, _, picked = scan_bins(scan_room, o)
    assert picked >= 0.98
    _, _, default = scan_bins(scan_room, OctreeSettings())      # and without any pick
    assert default >= 0.98


def test_the_thesis_rule_is_kept_for_comparison():
    """The same bins, o1's colour_rule=rgb: the thesis's nearest RGB.  Daylight from above
    with exposure at the range's low end: dark faces, which it reads wrong."""
    views, opt = sim_scan(ASSEMBLY, "default", seed=4, light=0.75, **ROOMS["daylight"])
    xyz, rgb = combine(views, opt.true_capture_settings())
    rgb_rule = OctreeSettings(colour_rule="rgb")
    chroma = {(b.x, b.z, b.y): b.c for b in segment(xyz, rgb, OctreeSettings())}
    thesis = {(b.x, b.z, b.y): b.c for b in segment(xyz, rgb, rgb_rule)}
    assert set(chroma) <= set(thesis)          # the same bins (the rgb rule drops fewer)
    assert bin_scores(segment(xyz, rgb, rgb_rule), parse_blocks(ASSEMBLY))[2] < 0.95
    assert bin_scores(segment(xyz, rgb, OctreeSettings()), parse_blocks(ASSEMBLY))[2] >= 0.98


def test_refusals_name_the_reason():
    opt = SimOptions.preset("default", seed=1)
    cap = opt.true_capture_settings()
    reds = percept(colour_pick_blocks("r"), opt)
    with pytest.raises(ColourPickError, match="nothing yellow in view: the bins are red"):
        pick_colour(*reds, cap, code="y")
    both = percept(colour_pick_blocks("r")[:1] + colour_pick_blocks("y")[1:], opt)
    with pytest.raises(ColourPickError, match="several colours in view"):
        pick_colour(*both, cap, code="y")
    forced = pick_colour(*both, cap, code="y", force=True)
    assert "several colours" in forced.forced and forced.rgb[0] > forced.rgb[2] + 100
    assert pick_colour(*reds, cap, code="r").forced == ""


def test_table_and_grid_surface_do_not_count():
    """Only the blocks' bins are used: a percept with no block has nothing to pick."""
    opt = SimOptions.preset("default", seed=1)
    cap = opt.true_capture_settings()
    xyz, rgb = percept([], opt)
    with pytest.raises(VisionError, match="no block in view"):
        pick_colour(xyz, rgb, cap, code="r")
    with pytest.raises(NotInGridError, match="calibrate"):
        pick_colour(xyz, rgb, CaptureSettings(ox=2000.0), code="r")
    # grey blocks in view (a grid plate's colour): grey is no colour of the four
    import numpy as np
    grey = percept(colour_pick_blocks("r"), opt)
    grey = (grey[0], np.full_like(grey[1], 128))
    with pytest.raises(ColourPickError, match="only grey"):
        pick_colour(*grey, cap, code="r")


def test_colorpick_tool(register, run_tool):
    opt = SimOptions.preset("default", seed=2, light=0.6)
    register.create("f", "pointcloud")
    register.create("f1", "capture")
    register.create("o1", "octree")
    register.settings("f1").write(opt.true_capture_settings())
    register.cloud("f").write(*percept(colour_pick_blocks("g"), opt))
    out = run_tool("colorpick", "f", "o1", "g", "--dry-run")
    assert out.returncode == 0, out.stderr
    assert register.settings("o1").read() == OctreeSettings()
    out = run_tool("colorpick", "f", "o1", "g")
    assert out.returncode == 0, out.stderr
    o = register.settings("o1").read()
    assert o.green != OctreeSettings().green and o.green[1] > o.green[0] and o.green[1] > o.green[2]
    assert o.spread[1] != OctreeSettings().spread[1] or "spread 4 deg" in out.stdout
    assert out.stdout.startswith("green = ") and "hue" in out.stdout and "warning" not in out.stderr
    before = register.settings("o1").read()
    register.create("e", "pointcloud")
    for args in (("f", "o1", "purple"), ("e", "o1", "r"), ("f", "f1", "r"), ("f", "o1"),
                 ("f", "o1", "r", "--capture", "nosuch"),
                 ("f", "o1", "y")):                       # yellow asked, green in view
        out = run_tool("colorpick", *args)
        assert out.returncode == 2 and len(out.stderr.splitlines()) == 1, (args, out.stderr)
    assert "nothing yellow in view" in out.stderr and "--force" in out.stderr
    # Blocks of two colours in view: refused, o1 unchanged; --force takes it with a warning.
    register.cloud("f").write(*percept(colour_pick_blocks("g")[:1] + colour_pick_blocks("b")[1:], opt))
    out = run_tool("colorpick", "f", "o1", "g")
    assert out.returncode == 2 and "several colours" in out.stderr, out.stderr
    assert register.settings("o1").read() == before
    out = run_tool("colorpick", "f", "o1", "b", "--force", "--dry-run")
    assert out.returncode == 0 and "--force" in out.stderr, out.stderr
    register.settings("f1").update(ox=2000.0)        # not calibrated: nothing inside the grid
    out = run_tool("colorpick", "f", "o1", "r")
    assert out.returncode == 2 and "calibrate" in out.stderr
    assert register.settings("o1").read() == before


def painted(xyz, rgb, cap, a, b):
    """The percept with its front view's bins painted: half of them colour a, as many b, the rest
    (one bin if their number is odd, and every point in no bin) grey."""
    n = len(xyz)
    tag = np.stack([np.arange(n) >> 16, (np.arange(n) >> 8) & 255, np.arange(n) & 255], 1)
    p, t = align(xyz, tag.astype(np.uint8), cap, "f")          # which points align keeps
    kept = (t[:, 0].astype(np.intp) << 16) | (t[:, 1].astype(np.intp) << 8) | t[:, 2]
    octree = OctreeSettings()
    keys = segment_arrays(*align(xyz, rgb, cap, "f"), octree).keys
    at = _cell_bins(cell_index(p, octree) // SUBS, octree)
    which = [np.flatnonzero((at == k).all(axis=1)) for k in keys.tolist()]
    half = len(keys) // 2
    assert half >= 2
    out = np.full_like(rgb, 128)
    for i, rows in enumerate(which[:2 * half]):
        out[kept[rows]] = a if i < half else b
    return xyz, out


# Red bins either side of red's hue.  Pale ones: each is red (chroma just over t_chroma), but
# the centre, their per-channel median, has less chroma (grey).  Strong ones: the centre is
# red, their hues spread about 25 degrees.
PALE = ((90, 60, 66), (102, 78, 60))
STRONG = ((200, 10, 70), (200, 80, 10))


def test_centre_of_another_family_and_wide_spread_refused(register, run_tool):
    """Both refusals after the bins' families passed: the tool exits 2 in one line, o1 unchanged."""
    for a, b in (PALE, STRONG):
        assert families(np.array([a, b], np.uint8)).tolist() == ["r", "r"]
    centre = np.mean(PALE, axis=0).round().astype(np.uint8)
    assert families(centre[None])[0] == ""
    opt = SimOptions.preset("default", seed=3)
    cap = opt.true_capture_settings()
    reds = percept(colour_pick_blocks("r"), opt)
    register.create("f", "pointcloud")
    register.create("f1", "capture")
    register.create("o1", "octree")
    register.settings("f1").write(cap)
    before = register.settings("o1").read()
    for colours, why in ((PALE, "is grey, not red"), (STRONG, "hues spread")):
        register.cloud("f").write(*painted(*reds, cap, *colours))
        out = run_tool("colorpick", "f", "o1", "r")
        assert out.returncode == 2 and len(out.stderr.splitlines()) == 1, out.stderr
        assert why in out.stderr and "--force" in out.stderr, out.stderr
        assert register.settings("o1").read() == before
        out = run_tool("colorpick", "f", "o1", "r", "--force")
        assert out.returncode == 0 and why in out.stderr, out.stderr
        register.settings("o1").write(before)
    # Through the library: the numbers behind the two refusals.
    pale = pick_colour(*painted(*reds, cap, *PALE), cap, code="r", force=True)
    assert families(np.array([pale.rgb], np.uint8))[0] == "" and pale.bins >= 4
    strong = pick_colour(*painted(*reds, cap, *STRONG), cap, code="r", force=True)
    assert families(np.array([strong.rgb], np.uint8))[0] == "r" and strong.spread > MAX_SPREAD
