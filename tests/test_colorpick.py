"""Colour calibration: picks learn centre and spread, hold under other light, refuse what is wrong."""

import pytest

from duplog.errors import NotInGridError, VisionError
from duplog.evaluation.score import bin_scores
from duplog.kinect.camera import frame_points
from duplog.representation import parse_blocks
from duplog.scan import colour_pick_blocks, simulated_colours
from duplog.settings import CaptureSettings, OctreeSettings
from duplog.sim import SimOptions, Simulator
from duplog.errors import ColourPickError
from duplog.vision.colorpick import pick_colour
from duplog.vision.integration import combine
from duplog.vision.segmentation import segment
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
