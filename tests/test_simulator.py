"""The Kinect v1 simulator: geometry, noise, shadows, colour, determinism, the sim source."""

import math

import numpy as np
import pytest

from duplog.errors import DuplogError, FileFormatError, ValidationError
from duplog.kinect import camera
from duplog.kinect.camera import NO_DATA, frame_points, raw_to_mm
from duplog.bricks import block_vertices, brick_mesh
from duplog.sim.scene import MAT_NONE, AssemblyScene, PLATE_HALF, _Scene
from duplog.sim import (CameraPose, SimOptions, SimSource, Simulator,
                        simulate_calibration, simulate_scan, simulate_view)
from duplog.representation import Block
from duplog.settings import CaptureSettings, OctreeSettings

CLEAN = SimOptions.preset("clean")
# Realistic noise and light, but the Kinect and the assembly exactly where they should be.
PLACED = SimOptions(tilt_jitter=0.0, position_jitter=0.0, misplacement=0.0, rotation=0.0)


def overhead(height=700.0):
    """A camera straight above the grid centre, looking down at the plate ``height`` mm away."""
    return CameraPose(90.0, (0.0, height, 0.0))


def world_points(sim, frame):
    """(xyz world mm, rgb) of a frame's pixels with depth."""
    xyz, rgb = frame_points(frame.depth, frame.rgb)
    return sim.pose.to_world(xyz), rgb


def model_points(sim, frame, view):
    """A frame's points in model coordinates of the assembly in ``view`` (misplacement undone)."""
    w, rgb = world_points(sim, frame)
    M, m = sim.assembly_transform(view)
    return (w - m) @ M, rgb


def open3d_bricks(blocks):
    """open3d's RaycastingScene of the brick meshes (model mm): an oracle beside the simulator's."""
    import open3d as o3d
    scene = o3d.t.geometry.RaycastingScene()
    for b in blocks:
        scene.add_triangles(o3d.core.Tensor(block_vertices(b).astype(np.float32)),
                            o3d.core.Tensor(brick_mesh(b.kind)[1].astype(np.uint32)))
    return scene


def distance_to_bricks(blocks, pts):
    """(n,) distance (mm) of model points to the brick meshes."""
    import open3d as o3d
    return open3d_bricks(blocks).compute_distance(o3d.core.Tensor(pts.astype(np.float32))).numpy()


# --- ray casting ------------------------------------------------------------

def square(z, x0, x1, half_y=1.0):
    """A square in the plane z (x0 <= x <= x1, |y| <= half_y) as two triangles."""
    v = np.array([[x0, -half_y, z], [x1, -half_y, z], [x1, half_y, z], [x0, half_y, z]], np.float32)
    return v, np.array([[0, 1, 2], [0, 2, 3]])


def test_scene_casts_first_hits_misses_and_occlusion():
    scene = _Scene()
    scene.add(*square(10.0, -1.0, 1.0), material=7)
    scene.add(*square(20.0, -5.0, 5.0, half_y=5.0), material=3)
    dirs = np.array([[[0, 0, 1], [0, 0, 2], [0.3, 0, 1]],
                     [[0.2, 0, 1], [0, 0, -1], [0, 0.05, 1]]], np.float32)
    h = scene.cast(np.zeros(3, np.float32), dirs)            # one origin for all rays
    assert h.t.shape == (2, 3) and h.material.shape == (2, 3) and h.normal.shape == (2, 3, 3)
    np.testing.assert_allclose(h.t, [[10, 5, np.inf], [20, np.inf, 10]], rtol=1e-6)  # units of |d|
    assert h.material.tolist() == [[7, 7, MAT_NONE], [3, MAT_NONE, 7]]
    hit = np.isfinite(h.t)
    np.testing.assert_allclose(np.abs(h.normal[hit]), [[0, 0, 1]] * hit.sum(), atol=1e-7)
    assert not h.normal[~hit].any()
    flat = dirs.reshape(-1, 3)
    origins = np.zeros_like(flat)
    assert scene.occluded(origins, flat, 9.9).tolist() == [False, True, False, False, False, False]
    assert scene.occluded(origins, flat, 10.1).tolist() == [True, True, False, False, False, True]
    assert scene.occluded(origins, flat, np.inf).tolist() == [True, True, False, True, False, True]
    # a mesh added after a cast is there for the next one
    d = np.array([[0.6, 0, 1]], np.float32)
    assert np.isinf(scene.cast(np.zeros(3, np.float32), d).t[0])
    scene.add(*square(5.0, 1.5, 4.5), material=11)
    h = scene.cast(np.zeros(3, np.float32), d)
    assert h.material[0] == 11 and h.t[0] == pytest.approx(5.0)


def test_empty_scene_hits_nothing():
    scene = _Scene()
    h = scene.cast(np.zeros(3, np.float32), np.ones((4, 5, 3), np.float32))
    assert np.isinf(h.t).all() and (h.material == MAT_NONE).all() and not h.normal.any()
    assert scene.occluded(np.zeros((4, 3), np.float32), np.ones((4, 3), np.float32), np.inf).tolist() \
        == [False] * 4


def test_assembly_scene_hits_agree_with_open3d():
    """The bricks' first hits as open3d's ray casting finds them (t to float32 rounding)."""
    import open3d as o3d
    blocks = [Block("d22", -1, -1, 0, "r"), Block("d24", 1, -1, 0, "y"), Block("d42", -1, 1, 1, "b")]
    rng = np.random.default_rng(3)
    n = 20000
    origin = np.array([30.0, 250.0, -500.0], np.float32)
    dirs = (np.array([0.0, -0.45, 1.0]) + rng.normal(0.0, 0.08, (n, 3))).astype(np.float32)
    h = AssemblyScene(blocks).cast(origin, dirs)
    rays = np.concatenate([np.broadcast_to(origin, dirs.shape), dirs], axis=1)
    ref = open3d_bricks(blocks).cast_rays(o3d.core.Tensor(rays))
    t = ref["t_hit"].numpy()
    hit = np.isfinite(t)
    assert 0.1 < hit.mean() < 0.9                             # hits and misses both
    assert np.array_equal(np.isfinite(h.t), hit)
    np.testing.assert_allclose(h.t[hit], t[hit], rtol=1e-6)
    assert np.array_equal(h.material[hit], ref["geometry_ids"].numpy()[hit].astype(np.int32))
    np.testing.assert_allclose(h.normal[hit], ref["primitive_normals"].numpy()[hit], atol=1e-6)


def test_simulator_does_not_import_open3d():
    """Rendering a view casts rays with embreex; open3d (a 0.3 s import) stays out."""
    import subprocess
    import sys
    code = ("import sys\n"
            "from duplog.sim import Simulator, SimOptions\n"
            "from duplog.representation import Block\n"
            "f = Simulator([Block('d22', -1, -1, 0, 'r')], SimOptions()).render('f')\n"
            "print(int((f.depth < 2047).sum()), 'embreex' in sys.modules, 'open3d' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    pixels, embreex, open3d = out.stdout.split()
    assert int(pixels) > 100000 and embreex == "True" and open3d == "False"


# --- depth ------------------------------------------------------------------

def test_flat_plane_at_known_distance_within_quantisation():
    sim = Simulator([], CLEAN, pose=overhead(700.0))
    z = raw_to_mm(sim.render("f").depth)
    centre = z[200:280, 280:400]                    # all on the plate, 700 mm away
    assert np.isfinite(centre).all()
    step = 0.0031 * 0.7 ** 2 * 1000                 # one raw step at 0.7 m, mm
    assert np.abs(centre - 700.0).max() <= step / 2 + 0.05


# Nguyen, Izadi & Lovell 2012, axial noise of a Kinect v1 at normal incidence (mm, z in m).
def nguyen_axial_mm(z_m):
    return 1.2 + 1.9 * (z_m - 0.4) ** 2


def test_flat_plane_noise_follows_nguyens_axial_model():
    for h in (650.0, 1000.0):
        sim = Simulator([], PLACED, pose=overhead(h))
        zs = np.stack([raw_to_mm(sim.render("f", frame=k).depth)[220:260, 300:380] for k in range(3)])
        ok = np.isfinite(zs)
        assert ok.mean() > 0.97                     # a few pixels drop out at random
        err = zs[ok] - h
        assert abs(np.median(err)) < 0.8            # no bias beyond one quantisation step
        # the paper's sigma and the rounding to raw steps (0.0031 z^2 m a step)
        step = 0.0030711 * (h / 1000.0) ** 2 * 1000.0
        expected = math.hypot(nguyen_axial_mm(h / 1000.0), step / math.sqrt(12))
        assert err.std() == pytest.approx(expected, rel=0.2), h


def test_depth_noise_is_correlated_over_the_matching_window():
    def neighbour_correlation(opts):
        z = raw_to_mm(Simulator([], opts, pose=overhead(1000.0)).render("f").depth)[200:280, 260:380]
        e = z - np.nanmean(z)
        a, b = e[:, :-1].ravel(), e[:, 1:].ravel()
        ok = np.isfinite(a) & np.isfinite(b)
        return np.corrcoef(a[ok], b[ok])[0, 1]
    assert neighbour_correlation(PLACED) > 0.5                  # noise_patch = 1 by default
    assert abs(neighbour_correlation(PLACED.with_changes(noise_patch=0))) < 0.15


def test_single_brick_points_lie_on_its_visible_faces():
    blocks = [Block("d22", -1, -1, 0, "r")]
    sim = Simulator(blocks, PLACED)
    pts, _ = model_points(sim, sim.render("f"), "f")
    near = pts[(np.abs(pts[:, 0]) < 25) & (np.abs(pts[:, 2]) < 25) & (pts[:, 1] > 2.0)]
    assert len(near) > 500
    d = distance_to_bricks(blocks, near)
    assert np.median(d) < 1.5 and np.percentile(d, 95) < 4.0
    front = near[(near[:, 2] < -12) & (near[:, 1] < 17)]
    top = near[(near[:, 1] > 17) & (np.abs(near[:, 2]) < 12)]
    back = near[(near[:, 2] > 12) & (near[:, 1] < 17) & (np.abs(near[:, 0]) < 12)]
    assert len(front) > 250 and len(top) > 100
    assert np.median(front[:, 2]) == pytest.approx(-15.85, abs=1.5)
    assert len(back) == 0                            # the back face is hidden


@pytest.mark.parametrize("view", ["l", "b", "r"])
def test_views_show_the_assembly_turned(view):
    blocks = [Block("d42", 1, -3, 0, "b")]           # off centre, so a wrong turn shows
    sim = Simulator(blocks, PLACED)
    frame = sim.render(view)
    pts, _ = model_points(sim, frame, view)
    above = pts[pts[:, 1] > 5.0]                     # clear of the plate's noise
    d = distance_to_bricks(blocks, above)
    on = d < 4.0
    assert on.sum() > 500 and on.mean() > 0.97
    # and the turn is really there: the unturned model would not fit
    w, _ = world_points(sim, frame)
    d0 = distance_to_bricks(blocks, w[w[:, 1] > 5.0])
    assert (d0 < 4.0).mean() < 0.5


def test_misplacement_moves_the_assembly_by_its_recorded_pose():
    blocks = [Block("d22", -1, -1, 0, "y")]
    opts = SimOptions(misplacement=6.0, rotation=5.0, seed=3)
    sim = Simulator(blocks, opts)
    dx, dz, beta = opts.assembly_pose("f")
    assert math.hypot(dx, dz) > 1.0
    frame = sim.render("f")
    pts, _ = model_points(sim, frame, "f")           # the recorded pose undone
    above = pts[pts[:, 1] > 3.0]
    assert np.percentile(distance_to_bricks(blocks, above), 90) < 4.0
    w, _ = world_points(sim, frame)                  # the brick centre moved by (dx, dz)
    top = w[(w[:, 1] > 17) & (w[:, 1] < 20)]
    assert np.median(top[:, 0]) == pytest.approx(dx, abs=3.0)


def test_projector_shadow_band_on_the_predicted_side():
    # The projector sits 75 mm to the depth camera's right (+x, libfreenect's
    # unmirrored images): the band without depth falls LEFT of a near edge in the
    # image (-u), none on its right.
    blocks = [Block("d22", -1, -3, 1, "g"), Block("d22", -1, -3, 0, "g")]   # a tower
    shadowed = Simulator(blocks, CLEAN).render("f").depth
    lit = Simulator(blocks, CLEAN.with_changes(shadows=False)).render("f").depth
    empty = Simulator([], CLEAN.with_changes(shadows=False)).render("f").depth
    near = (lit.astype(int) < empty.astype(int) - 3) & (lit != NO_DATA)   # the tower's pixels
    cols, rows = np.flatnonzero(near.any(axis=0)), np.flatnonzero(near.any(axis=1))
    u_left, u_right = cols.min(), cols.max()
    lost = (shadowed == NO_DATA) & (lit != NO_DATA)
    window = np.zeros_like(lost)                      # around the tower (far away the
    window[rows.min():rows.max() + 1, max(0, u_left - 40):u_right + 40] = True  # table grazes)
    lost &= window
    assert lost.sum() > 200
    lost_u = np.nonzero(lost)[1]
    assert (lost_u < u_left + 2).mean() > 0.9         # beside the left edge ...
    assert (lost_u > u_right).sum() == 0              # ... and nothing on the right
    # the band is about b * (1/z_near - 1/z_far) * fx pixels wide
    z = raw_to_mm(lit)
    rows = np.flatnonzero(lost.sum(axis=1) > 3)
    r = rows[len(rows) // 2]
    width = lost[r].sum()
    z_near = np.nanmin(z[r][near[r]])
    z_far = np.nanmedian(z[r][u_left - width - 12: u_left - width - 2])
    predicted = camera.PROJECTOR_BASELINE_MM * (1 / z_near - 1 / z_far) * camera.DEPTH.fx
    assert width == pytest.approx(predicted, rel=0.35, abs=2)


def test_missing_pixels_beyond_the_table_and_too_near():
    depth = Simulator([], PLACED).render("f").depth
    assert (depth[-5:] == NO_DATA).all()              # the table right under the Kinect: too near
    assert (depth[:5] == NO_DATA).mean() > 0.9        # beyond the table
    assert (depth[230:260] != NO_DATA).mean() > 0.95  # the grid surface


def test_grazing_incidence_loses_depth():
    # the far table is seen at 75 to 85 degrees from its normal; the grid surface at about 68
    lossy = Simulator([], CLEAN).render("f").depth
    kept = Simulator([], CLEAN.with_changes(grazing=90.0)).render("f").depth
    far, grid = (slice(140, 180), slice(100, 540)), (slice(240, 280), slice(280, 400))
    assert (lossy[far] == NO_DATA).mean() > 0.2 + (kept[far] == NO_DATA).mean()
    assert (lossy[grid] == NO_DATA).mean() == 0 == (kept[grid] == NO_DATA).mean()


# --- colour -----------------------------------------------------------------

def test_brick_colours_come_back_through_colour_registration():
    blocks = [Block("d22", -4, -1, 0, "r"), Block("d22", -2, -1, 0, "g"),
              Block("d22", 0, -1, 0, "b"), Block("d22", 2, -1, 0, "y")]
    sim = Simulator(blocks, PLACED)
    pts, rgb = model_points(sim, sim.render("f"), "f")
    refs = OctreeSettings().colours()
    names = list(refs)
    ref = np.array([refs[c] for c in names], float)
    for b in blocks:
        x0 = b.x * 15.85
        sel = (pts[:, 0] > x0 + 4) & (pts[:, 0] < x0 + 27) & (pts[:, 1] > 3) & (pts[:, 2] < -10)
        assert sel.sum() > 100
        med = np.median(rgb[sel].astype(float), axis=0)
        nearest = names[int(np.argmin(((ref - med) ** 2).sum(axis=1)))]
        assert nearest == b.c, (b, med)
    red = rgb[(pts[:, 0] > -59) & (pts[:, 0] < -40) & (pts[:, 1] > 3) & (pts[:, 2] < -10)]
    assert np.median(red[:, 0].astype(int) - np.maximum(red[:, 1], red[:, 2])) > 100


def test_light_options_change_the_image():
    blocks = [Block("d22", -1, -1, 0, "b")]
    bright = Simulator(blocks, PLACED).render("f").rgb.astype(float)
    dim = Simulator(blocks, PLACED.with_changes(light=0.4)).render("f").rgb.astype(float)
    warm = Simulator(blocks, PLACED.with_changes(colour_temperature=(2500, 2500), white_balance=0.0)
                     ).render("f").rgb.astype(float)
    assert dim.mean() < 0.8 * bright.mean()
    # warm light, not balanced: more red than blue on the neutral table
    table = (slice(380, 440), slice(100, 540))
    assert warm[table][..., 0].mean() - warm[table][..., 2].mean() > \
        bright[table][..., 0].mean() - bright[table][..., 2].mean() + 20


# Blackbody light in linear sRGB, green = 1: Planck's law integrated against the
# CIE 1931 2-degree colour-matching functions (360-830 nm, c2 = 1.4388e-2 m K),
# XYZ -> linear sRGB by IEC 61966-2-1's matrix; not from our (Kang et al.) model.
PLANCK_RGB = {3000: (2.0971, 0.3223), 4000: (1.5300, 0.5773), 5000: (1.2632, 0.7937),
              6500: (1.0606, 1.0523)}


def test_light_colour_is_a_blackbodys():
    from duplog.colour import blackbody_rgb
    for kelvin, (r, b) in PLANCK_RGB.items():
        c = blackbody_rgb(kelvin)
        assert c[1] == 1.0
        assert c[0] == pytest.approx(r, rel=0.005) and c[2] == pytest.approx(b, rel=0.005), kelvin
        assert c[0] / c[2] == pytest.approx(r / b, rel=0.01)
    ratios = [blackbody_rgb(k)[0] / blackbody_rgb(k)[2] for k in range(2700, 7000, 100)]
    assert all(a > b for a, b in zip(ratios, ratios[1:]))       # warmer: redder


def test_unbalanced_grey_takes_the_lights_colour():
    """No white balance: the table's linear colour over its albedo is the light's, 3000 K's
    R/B = 6.51 (Planck); with white balance it is neutral again."""
    from duplog.colour import srgb_to_linear
    from duplog.sim.light import TABLE_SRGB
    table = (slice(380, 440), slice(100, 540))
    albedo = srgb_to_linear(TABLE_SRGB)
    for wb, want in ((0.0, PLANCK_RGB[3000][0] / PLANCK_RGB[3000][1]), (1.0, 1.0)):
        opts = CLEAN.with_changes(colour_temperature=(3000, 3000), white_balance=wb)
        img = Simulator([], opts).render("f").rgb[table].reshape(-1, 3)
        lin = srgb_to_linear(img).mean(axis=0) / albedo
        assert lin[0] / lin[2] == pytest.approx(want, rel=0.04), wb


def test_faces_follow_the_cosine_law():
    """A lamp at elevation e straight from the camera's side, ambient share a: horizontal
    faces (the grid plate) and a brick's front face take (a + (1 - a) sin e) and
    (a + (1 - a) cos e) of the light (Lambert's cosine law): 2x apart here."""
    from duplog.colour import srgb_to_linear
    from duplog.sim.light import BRICK_SRGB, PLATE_SRGB
    a, e = 0.3, 75
    opts = CLEAN.with_changes(ambient=a, light_elevation=(e, e), light_azimuth=(0, 0), gloss=0.0,
                              cast_shadows=False)
    sim = Simulator([Block("d22", -1, -1, 0, "b")], opts)
    pts, rgb = model_points(sim, sim.render("f"), "f")
    plate = rgb[(np.abs(pts[:, 1]) < 1.5) & (pts[:, 2] < -30) & (pts[:, 2] > -70) & (np.abs(pts[:, 0]) < 40)]
    front = rgb[(np.abs(pts[:, 0]) < 14) & (pts[:, 2] < -14) & (pts[:, 1] > 4) & (pts[:, 1] < 15)]
    assert len(plate) > 500 and len(front) > 100
    lit_plate = srgb_to_linear(np.median(plate, axis=0)) / srgb_to_linear(PLATE_SRGB)
    lit_front = srgb_to_linear(np.median(front, axis=0)) / srgb_to_linear(BRICK_SRGB["b"])
    want = (a + (1 - a) * math.sin(math.radians(e))) / (a + (1 - a) * math.cos(math.radians(e)))
    assert want > 1.9
    for k in (1, 2):                                  # green and blue: well above the 8-bit steps
        assert lit_plate[k] / lit_front[k] == pytest.approx(want, rel=0.05)


def test_the_default_room_spans_the_light_range():
    """Per scan: 3000 to 6500 K, a lamp from 35 to 75 degrees; per capture: white balance off
    by up to 15 % per channel, exposure by up to 25 %."""
    from duplog.sim.light import capture_gains
    lights = [Simulator([], SimOptions(seed=s)).light for s in range(40)]
    temps = [li.temperature for li in lights]
    assert 3000 <= min(temps) < 3400 and 6000 < max(temps) <= 6500
    assert min(li.elevation for li in lights) < 42 and max(li.elevation for li in lights) > 68
    rng = np.random.default_rng(0)
    light = lights[0]
    draws = [capture_gains(SimOptions(), light, rng) for _ in range(400)]
    nominal, _ = capture_gains(SimOptions(awb_error=0.0), light, rng)
    assert np.allclose(nominal * light.rgb(), 1.0)           # white balance undoes the light
    awb = np.array([g for g, _ in draws]) / nominal
    assert awb.min() > 0.84 and awb.max() < 1.16 and awb.min() < 0.88 and awb.max() > 1.12
    exposure = np.array([x for _, x in draws])
    assert exposure.min() >= 0.75 and exposure.max() <= 1.25 and np.ptp(exposure) > 0.4
    # and the views of one scan differ by it
    sim = Simulator([], SimOptions(seed=3))
    t = [sim.render(v).rgb[380:440, 100:540].reshape(-1, 3).mean(axis=0) for v in "flbr"]
    assert max(np.ptp(np.array(t), axis=0)) > 5


def test_gloss_adds_highlights_on_the_bricks_only():
    blocks = [Block("d22", -1, -1, 0, "b")]
    behind = CLEAN.with_changes(light_azimuth=(0, 0), light_elevation=(25, 25))   # a lamp over the Kinect
    matte = Simulator(blocks, behind.with_changes(gloss=0.0)).render("f").rgb.astype(int)
    glossy = Simulator(blocks, behind.with_changes(gloss=0.5)).render("f").rgb.astype(int)
    diff = (glossy - matte).sum(axis=2)
    assert diff.min() >= 0 and (diff > 60).sum() > 100          # the front face shines
    rows, cols = np.nonzero(diff > 3)
    assert 200 < np.median(rows) < 280 and 290 < np.median(cols) < 390   # on the brick


# --- determinism, options, pose ---------------------------------------------

def test_same_seed_same_frames_other_seed_or_frame_differs():
    blocks = [Block("d24", 0, -2, 0, "r")]
    a = simulate_view(blocks, "l", SimOptions(seed=5))
    b = simulate_view(blocks, "l", SimOptions(seed=5))
    assert np.array_equal(a.depth, b.depth) and np.array_equal(a.rgb, b.rgb)
    c = simulate_view(blocks, "l", SimOptions(seed=6))
    assert not np.array_equal(a.depth, c.depth)
    d = simulate_view(blocks, "l", SimOptions(seed=5), frame=1)
    assert not np.array_equal(a.depth, d.depth)
    # the noise is re-drawn, the pose is not: averaged, the frames agree
    za, zd = raw_to_mm(a.depth), raw_to_mm(d.depth)
    both = np.isfinite(za) & np.isfinite(zd)
    assert np.median(np.abs(za[both] - zd[both])) < 2.5


def test_frames_do_not_depend_on_what_was_rendered_before():
    blocks = [Block("d22", 1, 0, 0, "y")]
    fresh = Simulator(blocks, SimOptions(seed=4)).render("r", frame=6)
    used = Simulator(blocks, SimOptions(seed=4))
    frames = [used.render(v, k) for k in range(7) for v in ("r", "f")]
    again = used.render("r", frame=6)
    assert np.array_equal(fresh.depth, again.depth) and np.array_equal(fresh.rgb, again.rgb)
    # a live stream re-uses a view's ray casting, yet every frame's noise is new
    depths = [f.depth for f in frames[::2]]
    assert all(not np.array_equal(depths[k], depths[k + 4]) for k in range(3))


def test_scan_has_four_views_with_frames_of_the_kinect_format():
    frames = simulate_scan([Block("d22", 0, 0, 0, "g")], SimOptions(seed=1))
    assert list(frames) == ["f", "l", "b", "r"]
    for f in frames.values():
        assert f.depth.dtype == np.uint16 and f.depth.shape == (480, 640)
        assert f.depth.max() <= NO_DATA and f.rgb.dtype == np.uint8
        assert f.tilt == pytest.approx(-22.0, abs=1.0)     # libfreenect: negative = down
        ax, ay, az = f.accel
        assert math.degrees(math.atan2(-az, ay)) == pytest.approx(22.0, abs=1.5)


def test_true_capture_settings_are_the_defaults_without_jitter():
    assert CLEAN.true_capture_settings() == CaptureSettings()


def test_true_capture_settings_align_the_grid_surface():
    opts = SimOptions(seed=11, tilt_jitter=1.0, position_jitter=5.0)
    cs = opts.true_capture_settings()
    assert abs(cs.tilt - 22.0) > 0.01
    frame = simulate_calibration(opts)
    xyz, _ = frame_points(frame.depth, frame.rgb)
    t = math.radians(cs.tilt)
    R = np.array([[1, 0, 0], [0, math.cos(t), -math.sin(t)], [0, math.sin(t), math.cos(t)]])
    p = (xyz + np.array([cs.ox, cs.oy, cs.oz - 4.0])) @ R.T       # undo the push: the true surface
    plate = p[(np.abs(p[:, 0]) < PLATE_HALF - 5) & (np.abs(p[:, 2] - 60) < 25)]
    assert len(plate) > 1000 and abs(np.median(plate[:, 1])) < 0.5
    front = p[(np.abs(p[:, 0]) < 12) & (p[:, 1] > 3) & (p[:, 1] < 16)]   # the reference brick's front
    assert len(front) > 100
    assert np.median(front[:, 0]) == pytest.approx(0.0, abs=1.0)
    assert np.median(front[:, 2]) == pytest.approx(-15.85, abs=1.0)


def test_options_are_validated():
    with pytest.raises(ValidationError):
        SimOptions(noise=-1.0)
    with pytest.raises(ValidationError):
        SimOptions(seed=1.5)
    with pytest.raises(ValidationError, match="preset"):
        SimOptions.preset("impossible")
    assert SimOptions().set_text("noise=2").noise == 2.0
    assert SimOptions.preset("hard").noise > SimOptions().noise > CLEAN.noise
    with pytest.raises(ValidationError, match="view"):
        simulate_view([], "x")


# --- the sim source -----------------------------------------------------------

def test_sim_source_streams_fresh_frames_of_the_demo(tmp_path):
    settings = CaptureSettings(source="sim:demo")
    with SimSource.from_settings(settings, SimOptions(seed=2), fps=1000) as src:
        a, b = src.frame(), src.frame()
        assert not np.array_equal(a.depth, b.depth)
        assert (a.depth != NO_DATA).mean() > 0.3
        src.view = "b"
        c = src.frame()
    assert src.closed
    with pytest.raises(DuplogError):
        src.frame()
    # an assembly file works too, and the same seed gives the same first frame
    f = tmp_path / "a.pl"
    f.write_text("d22(0,0,0,r).\nd42(-2,-2,0,b).\n")
    s1 = SimSource.from_spec(f"sim:{f}", SimOptions(seed=2), fps=1000)
    s2 = SimSource.from_spec(f"sim:{f}", SimOptions(seed=2), fps=1000)
    assert np.array_equal(s1.frame().rgb, s2.frame().rgb)
    assert not np.array_equal(c.rgb, a.rgb)


def test_sim_source_options_in_the_source_string():
    src = SimSource.from_spec("sim:demo;preset=hard;seed=9;noise=0.5", fps=1000)
    o = src.simulator.options
    assert (o.seed, o.noise, o.misplacement) == (9, 0.5, SimOptions.preset("hard").misplacement)
    assert SimSource.from_spec("sim", fps=1000).simulator.options == SimOptions()
    with pytest.raises(ValidationError, match="noise"):
        SimSource.from_spec("sim:demo;noise=-3")
    with pytest.raises(ValidationError, match="unknown simulator settings field"):
        SimSource.from_spec("sim:demo;nosie=1")
    with pytest.raises(ValidationError, match="preset"):
        SimSource.from_spec("sim:demo;preset=brutal")


def test_sim_source_bad_assembly_is_one_clear_error(tmp_path):
    with pytest.raises(FileFormatError, match="sim:demo"):
        SimSource.from_spec(f"sim:{tmp_path / 'missing.pl'}")
    bad = tmp_path / "bad.pl"
    bad.write_text("d22(0,0,0,r). :- halt.\n")
    with pytest.raises(DuplogError) as info:
        SimSource.from_spec(f"sim:{bad}")
    assert "\n" not in str(info.value) and str(bad) in str(info.value)   # which file
    outside = tmp_path / "outside.pl"
    outside.write_text("d22(4,0,0,r).\n")                 # x 4..5 leaves grid G (CR1)
    with pytest.raises(DuplogError, match="outside grid G"):
        SimSource.from_spec(f"sim:{outside}")


def test_one_shot_frames_are_kept_privately_and_read_for_exactly_what_renders_them(tmp_path, monkeypatch):
    import os
    import stat

    from duplog.sim import kept
    monkeypatch.setenv("DUPLOG_CACHE", str(tmp_path / "cache"))
    settings = CaptureSettings(source="sim:demo")
    truth = Simulator(SimSource.from_settings(settings).blocks, SimOptions(seed=4)).render("l", 0, variant=0)

    def shot(seed=4, view="l"):
        src = SimSource.from_settings(settings, SimOptions(seed=seed), view=view, fps=1000, keep=True)
        return src.frame(), src._simulator is not None          # (frame, whether a scene was built)

    first, built = shot()
    assert built and np.array_equal(first.depth, truth.depth) and np.array_equal(first.rgb, truth.rgb)
    d = tmp_path / "cache" / "frames"
    [f] = list(d.iterdir())
    assert stat.S_IMODE(d.stat().st_mode) == 0o700 and stat.S_IMODE(f.stat().st_mode) == 0o600
    again, built = shot()                           # read, not rendered: no scene
    assert not built and np.array_equal(again.depth, truth.depth) and np.array_equal(again.rgb, truth.rgb)
    assert (again.accel, again.tilt, again.timestamp) == (truth.accel, truth.tilt, truth.timestamp)
    assert shot(seed=5)[1] and shot(view="b")[1] and len(list(d.iterdir())) == 3   # other options, view
    # Not this user's private regular file, or not whole: rendered again (and the same frame).
    os.chmod(f, 0o644)
    got, built = shot()
    assert built and np.array_equal(got.rgb, truth.rgb)
    f.write_bytes(f.read_bytes()[:1000])
    os.chmod(f, 0o600)
    got, built = shot()
    assert built and np.array_equal(got.depth, truth.depth)
    # The key covers the simulator's code, its light included (issue 10 changes it).
    names = {os.path.relpath(p, os.path.dirname(kept.__file__)) for p in kept.code_files()}
    assert {"light.py", "render.py", "scene.py", "options.py", "kept.py"} <= names
    assert any(n.endswith("camera.py") for n in names) and any(n.endswith(".ply") for n in names)
    monkeypatch.setenv("DUPLOG_CACHE", "off")
    assert shot()[1]


def test_one_shot_sources_of_one_assembly_share_a_simulator_and_render_the_same_frames(tmp_path, monkeypatch):
    from duplog.sim.source import one_shot_simulator
    monkeypatch.setenv("DUPLOG_CACHE", str(tmp_path / "cache"))
    source = "sim:demo;seed=11"
    sims, frames = [], []
    for view in "lr":
        src = SimSource.from_spec(source, view=view, fps=1000, keep=True)
        frames.append(src.frame())
        sims.append(src._simulator)
    assert sims[0] is sims[1] is one_shot_simulator(src.blocks, src.options)   # one scene for both
    fresh = Simulator(src.blocks, src.options).render("r", 0, variant=0)
    assert np.array_equal(frames[1].depth, fresh.depth) and np.array_equal(frames[1].rgb, fresh.rgb)
