"""What a screenshot tells besides the content: axes, origin, legend, camera presets, a truth.

Real off-screen renders (EGL/OSMesa) checked pixel by pixel, as in test_viewer_scene.
"""

import numpy as np
import pytest

from duplog.grid import BINS_PER_LAYER, DX, DY, DZ
from duplog.representation import Block, format_facts, parse_blocks
from duplog.settings import VisualizationSettings

from test_viewer_scene import classify, patch, scene_mod  # noqa: F401  (a fixture)

KNOWN = parse_blocks("d42(-5,-5,0,b). d22(2,-5,0,r). d24(-4,1,0,y). d22(1,2,0,g). d22(1,2,1,y).")


def hue_masks(pixels):
    """Pixels that are clearly red, green or blue (the axes x, y, z, shaded or not)."""
    p = np.asarray(pixels, int)
    r, g, b = p[..., 0], p[..., 1], p[..., 2]
    return {"x": (r > 150) & (g < 110) & (b < 110), "y": (g > 150) & (r < 110) & (b < 110),
            "z": (b > 150) & (r < 110) & (g < 150)}


def near(pixels, rgb, tol=30):
    """True when some pixel of ``pixels`` is within ``tol`` (sum of channel differences) of ``rgb``."""
    d = np.abs(np.asarray(pixels, int).reshape(-1, 3) - np.asarray(rgb, int)).sum(axis=1)
    return bool((d <= tol).any())


def top_centre(b):
    """Model point (mm) at the centre of a block's top face, between its studs."""
    w, d = b.size
    return ((b.x + w / 2) * DX, (b.y + 1) * BINS_PER_LAYER * DY, (b.z + d / 2) * DZ)


def legend_chip(scene, i, line):
    """Pixel (column, row of image()) inside the colour chip of legend line ``i`` (``line`` px a
    line), where the legend's layout puts it: the upper right corner, one line after another."""
    return scene.settings.width - 13, 6 + i * line + line // 2 + 2


def test_legend_names_the_structure_and_counts_each_colour(scene_mod):
    s = scene_mod.Scene(VisualizationSettings(width=640, height=480))
    try:
        s.set_caption("s2 (string)")
        s.show_blocks(KNOWN)
        img = s.image()
        texts = [t for t, _ in s.legend_lines]
        assert texts[:2] == ["s2 (string)", "5 blocks"]
        assert texts[2:] == ["red: 1 (d22 1)", "green: 1 (d22 1)", "blue: 1 (d42 1)",
                             "yellow: 2 (d22 1, d24 1)"]
        for i, (text, rgb) in enumerate(s.legend_lines):
            col, row = legend_chip(s, i, scene_mod.LEGEND_LINE)
            if rgb is None:
                assert tuple(img[row, col]) == (255, 255, 255), text
            else:
                assert tuple(img[row, col]) == rgb, text                # the chip: the brick colour
            # The words left of the chip: dark glyphs on the white background.
            words = img[row - 6:row + 6, col - 13 - 7 * len(text):col - 13]
            assert words.min() < 100, text
        # Bins and clouds say what they are too.
        from duplog.representation import Bin
        s.show_bins([Bin(0, 0, 0, "r"), Bin(1, 0, 0, "r"), Bin(0, 1, 0, "b")])
        assert [t for t, _ in s.legend_lines][1:] == ["3 bins", "red: 2", "blue: 1"]
        s.show_cloud(np.zeros((10, 3), np.float32), np.full((10, 3), 200, np.uint8))
        assert s.legend_lines[1] == ("10 points, model mm", (200, 200, 200))
    finally:
        s.close()
    plain = scene_mod.Scene(VisualizationSettings(width=640, height=480, legend=False))
    try:
        plain.set_caption("s2 (string)")
        plain.show_blocks(KNOWN)
        img = plain.image()
        assert plain.legend_lines == []
        assert np.all(img[:90, 420:] == 255)                            # the corner stays empty
    finally:
        plain.close()


def test_origin_marker_and_axes_triad(scene_mod):
    s = scene_mod.Scene(VisualizationSettings(width=400, height=300, plane=False, legend=False))
    try:
        img = s.image()
        (c0, r0), (cx, rx), (cy, ry) = s.project([(0, 0, 0), (0.6 * DX, 0, 0), (0, 0.6 * DX, 0)])
        assert near(patch(img, c0, r0, 1), scene_mod.ORIGIN_RGB, 10)         # the dark ball
        assert near(patch(img, cx, rx, 1), scene_mod.AXIS_RGB["x"], 10)      # model x: to the right
        assert near(patch(img, cy, ry, 1), scene_mod.AXIS_RGB["y"], 10)      # model y: up
        assert cx > c0 + 5 and ry < r0 - 5
        # The triad in the lower left corner: x right of its centre in the front view.
        h, w, _ = img.shape
        corner = img[int(h * 0.8):, :int(w * 0.2)]
        m = hue_masks(corner)
        cols = {k: np.nonzero(v)[1] for k, v in m.items()}
        assert len(cols["x"]) > 10 and len(cols["y"]) > 10
        assert cols["x"].mean() > cols["y"].mean() + 3
    finally:
        s.close()
    off = scene_mod.Scene(VisualizationSettings(width=400, height=300, plane=False, legend=False, axes=False))
    try:
        assert np.all(off.image() == 255) and off.helpers() == []
    finally:
        off.close()


@pytest.mark.parametrize("camera,axis,sign", [("left", "z", -1), ("right", "z", +1), ("back", "x", -1)])
def test_triad_turns_with_the_camera_preset(scene_mod, camera, axis, sign):
    """From the left, model +z (the back) points left; from the right, right; from the back, x points left."""
    s = scene_mod.Scene(VisualizationSettings(width=400, height=300, plane=False, legend=False), camera=camera)
    try:
        img = s.image()
        h, w, _ = img.shape
        corner = img[int(h * 0.8):, :int(w * 0.2)]
        m = hue_masks(corner)
        centre = np.nonzero(m["y"])[1].mean()          # y is up in every side view: the triad's column
        cols = np.nonzero(m[axis])[1]
        assert len(cols) > 10
        assert sign * (cols.mean() - centre) > 3
    finally:
        s.close()


def test_camera_presets_look_from_their_side(scene_mod):
    left_block, right_block = Block("d22", -5, -1, 0, "b"), Block("d22", 3, -1, 0, "r")
    seen = {}
    for camera in scene_mod.CAMERAS:
        s = scene_mod.Scene(VisualizationSettings(width=400, height=300), camera=camera)
        try:
            s.show_blocks([left_block, right_block])
            img = s.image()
            (lc, lr), (rc, rr) = s.project([top_centre(left_block), top_centre(right_block)])
            for b, (c, r) in ((left_block, (lc, lr)), (right_block, (rc, rr))):
                assert 0 <= c < 400 and 0 <= r < 300, camera
                assert classify(patch(img, c, r), scene_mod.BRICK_RGB) == b.c, (camera, b.fact())
            seen[camera] = (lc, lr, rc, rr)
        finally:
            s.close()
    lc, lr, rc, rr = seen["front"]
    assert lc < rc and abs(lr - rr) < 2                 # from the Kinect's side: x to the right
    lc, lr, rc, rr = seen["back"]
    assert lc > rc and abs(lr - rr) < 2                 # from behind: mirrored
    lc, lr, rc, rr = seen["left"]
    assert lr > rr + 20                                 # the left block is nearer: lower in the picture
    lc, lr, rc, rr = seen["right"]
    assert rr > lr + 20
    lc, lr, rc, rr = seen["top"]
    assert lc < rc and abs(lr - rr) < 2
    lc, lr, rc, rr = seen["iso"]
    assert lc < rc and rr > lr                          # from the front right, above
    # The camera frame's front is the Kinect's own view.
    pos, focal, up = scene_mod.camera_pose("front", "camera")
    assert np.allclose(pos, 0) and focal[2] < 0 and up == (0.0, 1.0, 0.0)
    from duplog.errors import ValidationError
    with pytest.raises(ValidationError, match="unknown camera 'side'"):
        scene_mod.Scene(VisualizationSettings(width=64, height=64), camera="side")


def test_scan_against_a_truth_marks_missing_and_extra_blocks(scene_mod):
    kept, lost, phantom = Block("d22", -3, -3, 0, "r"), Block("d22", 2, 1, 0, "g"), Block("d22", 1, -4, 0, "b")
    s = scene_mod.Scene(VisualizationSettings(width=640, height=480), camera="iso")
    try:
        s.set_truth([kept, lost], "truth.pl")
        s.show_blocks([kept, phantom])
        img = s.image()
        assert s.overlays() == ["extra", "missing"]
        texts = [t for t, _ in s.legend_lines]
        assert "right: 1 of 2 in truth.pl" in texts and "missing: 1 (outlined in their colours)" in texts
        assert "extra: 1 (magenta frame)" in texts
        g, magenta = scene_mod.BRICK_RGB["g"], scene_mod.EXTRA_RGB
        # The missing block: its outline in its colour, its inside not filled.
        top = (lost.y + 1) * BINS_PER_LAYER * DY
        (ce, re_), (cc, rc) = s.project([((lost.x + 1) * DX, top, lost.z * DZ), top_centre(lost)])
        assert near(patch(img, ce, re_, 2), g, 10)
        assert classify(patch(img, cc, rc, 1), scene_mod.BRICK_RGB) is None
        # The extra block: drawn, and framed in magenta; the right one is not framed.
        (cp, rp), = s.project([top_centre(phantom)])
        assert classify(patch(img, cp, rp), scene_mod.BRICK_RGB) == "b"
        edge = [((phantom.x + 1) * DX, top + 1.5, phantom.z * DZ - 1.5)]
        (cf, rf), = s.project(edge)
        assert near(patch(img, cf, rf, 2), magenta, 10)
        (ck, rk), = s.project([((kept.x + 1) * DX, top, kept.z * DZ)])
        assert not near(patch(img, ck, rk, 3), magenta, 60)
        # Without the truth the marks go.
        s.set_truth(None)
        s.show_blocks([kept, phantom])
        img = s.image()
        assert s.overlays() == [] and not near(patch(img, cf, rf, 2), magenta, 60)
        assert not near(patch(img, ce, re_, 2), g, 10)
    finally:
        s.close()


def test_dvis_screenshot_with_camera_and_truth(register, run_tool, tmp_path, scene_mod):
    from vtkmodules.vtkIOImage import vtkPNGReader
    from vtkmodules.util.numpy_support import vtk_to_numpy
    kept, lost = Block("d22", -3, -3, 0, "r"), Block("d22", 2, 1, 0, "g")
    register.create("s2", "string")
    register.create("v4", "visualization")
    register.string("s2").write(format_facts([kept]))
    register.settings("v4").update(structure="s2", width=400, height=300)
    truth = tmp_path / "truth.pl"
    truth.write_text(format_facts([kept, lost]))
    png = tmp_path / "s2.png"
    out = run_tool("dvis", "v4", "--screenshot", png, "--camera", "top", "--truth", truth, timeout=120)
    assert out.returncode == 0, out.stderr
    r = vtkPNGReader()
    r.SetFileName(str(png))
    r.Update()
    img = vtk_to_numpy(r.GetOutput().GetPointData().GetScalars()).reshape(300, 400, -1)[::-1, :, :3]
    probe = scene_mod.Scene(VisualizationSettings(width=400, height=300), camera="top")
    try:
        top = BINS_PER_LAYER * DY
        # From the top, the lost block's outline: its left edge, halfway along.
        (ce, re_), (ck, rk) = probe.project([(lost.x * DX, top, (lost.z + 1) * DZ), top_centre(kept)])
    finally:
        probe.close()
    assert near(patch(img, ce, re_, 2), scene_mod.BRICK_RGB["g"], 10)
    assert classify(patch(img, ck, rk), scene_mod.BRICK_RGB) == "r"
    # A truth file that is no assembly: one line, exit 2, no picture.
    bad = tmp_path / "bad.pl"
    bad.write_text("bin(0,0,0,r).\n")
    out = run_tool("dvis", "v4", "--screenshot", tmp_path / "no.png", "--truth", bad)
    assert out.returncode == 2 and out.stderr.startswith("dvis: error: --truth: ")
    assert len(out.stderr.strip().splitlines()) == 1 and not (tmp_path / "no.png").exists()
    out = run_tool("dvis", "v4", "--screenshot", tmp_path / "no.png", "--camera", "side")
    assert out.returncode == 2 and "invalid choice: 'side'" in out.stderr
