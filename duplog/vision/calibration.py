"""Automatic camera calibration: tilt theta and offsets (ox, oy, oz) from one percept.

The thesis calibrates by hand against a cube grid in the viewer (7.2.1).
Here one percept of the grid surface with a reference 2x2 brick on it (by
default centred on the origin: ``d22(-1,-1,0,c)``) is enough:

1. the table is the dominant plane of the percept (RANSAC on a subsample,
   then least squares on its inliers): its normal gives the tilt theta (and
   the roll, which the thesis's R cannot express: reported, not corrected);
2. levelled by theta, the grid surface is the table or, where a plate lies on
   the table, the plate's top: the median height of the surface in a ring
   around the brick;
3. the brick stands out above the surface (refused when much else does, or
   when its top face is not a 2x2's width): the x-extent of its top face
   (symmetric, whatever the perspective) gives its centre's x, the median
   depth of its front face its front's z, and so its centre's z;
4. the offsets put the brick's known place at its model position and add
   the push of 4.1.2 (settings.DEFAULT_PUSH along the optical axis).

The result is a CaptureSettings (the given one with tilt, ox, oy, oz
replaced); every field stays adjustable by hand afterwards.
"""

import math
from dataclasses import dataclass

import numpy as np

from duplog.errors import CalibrationError
from duplog.grid import DX, DZ
from duplog.cloud import check_cloud, drop_nan, require_points
from duplog.grid import tilt_rotation
from duplog.settings import DEFAULT_PUSH, CaptureSettings

BRICK_HEIGHT = 19.2        # mm, a Duplo brick without studs
BRICK_SIDE = 2 * DX        # mm, a 2x2 brick's side
DEFAULT_BRICK = (-1, -1)   # lowest bin (x, z) of the reference d22: centred on the origin


@dataclass(frozen=True)
class Calibration:
    """What calibrate found, besides the settings.

    capture: the CaptureSettings with tilt, ox, oy, oz set.
    roll: degrees the camera leans sideways (not correctable; warn when > 1).
    height: mm, the camera above the grid surface.
    table_points, brick_points: how many points the fit used.
    plate: mm, the height of the grid surface above the table (0 without a plate).
    """

    capture: CaptureSettings
    roll: float
    height: float
    table_points: int
    brick_points: int
    plate: float


def parse_brick(text):
    """'X,Z' -> (x, z): the reference 2x2 brick's lowest bin, inside grid G (else ValidationError)."""
    from duplog.errors import ValidationError
    from duplog.grid import N
    from duplog.representation import Block
    try:
        x, z = (int(v) for v in text.split(","))
    except ValueError:
        raise ValidationError(f"the reference brick is given as X,Z (its lowest bin), like -1,-1, "
                              f"not {text!r}") from None
    if not Block("d22", x, z, 0, "r").in_grid():
        raise ValidationError(f"reference brick {text}: a 2x2 brick must lie inside grid G: "
                              f"X and Z from {-N} to {N - 2}")
    return x, z


def fit_plane(p, rng, iterations=300, tol=2.5):
    """Dominant plane of (n, 3) points: (unit normal (3,), d) with n . x + d = 0, and inliers.

    RANSAC on at most 20000 points, then least squares (SVD) on all points
    within ``tol`` mm.  The normal points towards the camera (the origin).
    """
    sub = p if len(p) <= 20000 else p[rng.choice(len(p), 20000, replace=False)]
    best, best_n = None, -1
    idx = rng.integers(0, len(sub), (iterations, 3))
    for i, j, k in idx:
        a, b, c = sub[i], sub[j], sub[k]
        n = np.cross(b - a, c - a)
        norm = np.linalg.norm(n)
        if norm < 1e-6:
            continue
        n = n / norm
        d = -float(n @ a)
        count = int((np.abs(sub @ n + d) < tol).sum())
        if count > best_n:
            best, best_n = (n, d), count
    if best is None:
        raise CalibrationError("no table plane in the percept: point the Kinect at the grid surface")
    n, d = best
    inl = np.abs(p @ n + d) < tol
    q = p[inl].astype(np.float64)
    c = q.mean(axis=0)
    _, _, vt = np.linalg.svd(q - c, full_matrices=False)
    n = vt[2]
    d = -float(n @ c)
    if d < 0:                     # make the normal face the camera at the origin
        n, d = -n, -d
    inl = np.abs(p @ n + d) < tol
    return n, d, inl


def calibrate_full(xyz, rgb, capture=None, brick=DEFAULT_BRICK, seed=0):
    """Calibrate from one percept; returns a :class:`Calibration`.

    xyz: (n, 3) camera coordinates, mm (a percept of the grid surface with the
    reference 2x2 brick whose lowest bin is ``brick`` = (bx, bz)); rgb: (n, 3)
    uint8 (unused but validated).  Raises CalibrationError when there is no
    table plane or no brick.
    """
    capture = capture or CaptureSettings()
    xyz, rgb = check_cloud(xyz, rgb, "the calibration percept", allow_nan=True)
    require_points(xyz, "the calibration percept")
    xyz, rgb, _ = drop_nan(xyz, rgb)
    xyz = xyz[xyz[:, 2] <= capture.threshold].astype(np.float64)
    if len(xyz) < 1000:
        raise CalibrationError(
            f"only {len(xyz)} points within the threshold ({capture.threshold:g} mm): "
            f"point the Kinect at the grid surface, or raise threshold in f1")
    rng = np.random.default_rng(seed)
    n, d, inl = fit_plane(xyz, rng)
    if inl.sum() < 0.2 * len(xyz):
        raise CalibrationError(
            "no dominant table plane in the percept: clear the table and point the "
            "Kinect at the grid surface")
    # World up in camera axes is (0, cos t, -sin t) (for no roll).
    tilt = math.degrees(math.atan2(-n[2], n[1]))
    roll = math.degrees(math.asin(max(-1.0, min(1.0, float(n[0])))))
    if abs(tilt) > 89.0:
        raise CalibrationError(f"the table plane gives a tilt of {tilt:.1f} deg: is the Kinect level, "
                               f"and the cloud a percept (camera coordinates, not p1)?")
    r = tilt_rotation(tilt)
    q = xyz @ r.T                                    # levelled, camera at the origin
    # Heights above the table plane itself (so that a leaning camera still
    # finds the brick), and levelled heights (for the origin).
    h = xyz @ n + d
    table_y = float(np.median(q[inl, 1]))
    hy = q[:, 1] - table_y

    # The brick: points well above the table, the biggest clump of them.
    high = (h > 8.0) & (h < BRICK_HEIGHT + 8.0)
    if high.sum() < 50:
        raise CalibrationError(
            "no reference brick on the grid surface: put a 2x2 brick on the origin "
            "and capture again")
    hp = q[high]
    centre = np.median(hp[:, [0, 2]], axis=0)
    near = np.hypot(hp[:, 0] - centre[0], hp[:, 2] - centre[1]) < 1.2 * BRICK_SIDE
    if near.sum() < 0.9 * len(hp):
        raise CalibrationError(
            f"more than the reference brick stands on the grid surface ({100 * (1 - near.mean()):.0f} % "
            f"of what rises above it lies away from the brick): leave only the 2x2 brick there "
            f"and capture again")
    hp = hp[near]
    centre = np.median(hp[:, [0, 2]], axis=0)

    # The grid surface: the median height of the surface around the brick
    # (a plate on the table, or the table itself), clear of the brick.
    r_xz = np.hypot(q[:, 0] - centre[0], q[:, 2] - centre[1])
    around = (r_xz > 0.9 * BRICK_SIDE) & (r_xz < 2.5 * BRICK_SIDE)
    surface = 0.0
    for half in (6.0, 4.0):
        sel = around & (np.abs(hy - surface) < half)
        if sel.sum() > 100:
            surface = float(np.median(hy[sel]))
    plate = surface if surface > 0.5 else 0.0
    top_h = float(np.median(h[sel])) + BRICK_HEIGHT if sel.sum() > 100 else BRICK_HEIGHT

    hb = h[high][near]
    top = hp[np.abs(hb - top_h) < 1.5]
    if len(top) < 30:
        raise CalibrationError(
            "the reference brick's top face is not seen: use a 2x2 brick without "
            "anything on it, in full view")
    x0, x1 = np.percentile(top[:, 0], [0.5, 99.5])
    if not 0.75 * BRICK_SIDE <= x1 - x0 <= 1.25 * BRICK_SIDE:
        raise CalibrationError(
            f"the brick on the grid surface is {x1 - x0:.0f} mm wide, not a 2x2 ({BRICK_SIDE:.1f} mm): "
            f"use a 2x2 brick, its side facing the Kinect, and capture again")
    xc = 0.5 * (x0 + x1)
    # Front face: below the top face, within the brick's x-extent, the nearest points.
    front = (hb > top_h - BRICK_HEIGHT + 4.0) & (hb < top_h - 4.0) & (np.abs(hp[:, 0] - xc) < 0.35 * BRICK_SIDE)
    fz = hp[front, 2]
    if len(fz) < 20:
        raise CalibrationError("the reference brick's front face is not seen: turn it to face the Kinect")
    zf = float(np.median(fz))
    zc = zf + 0.5 * BRICK_SIDE

    bx, bz = brick
    model_centre = np.array([(bx + 1) * DX, 0.0, (bz + 1) * DZ])
    surface_y = table_y + surface
    origin_q = np.array([xc, surface_y, zc]) - model_centre
    o = -(r.T @ origin_q) + np.array([0.0, 0.0, DEFAULT_PUSH])
    cap = capture.with_changes(tilt=round(tilt, 3), ox=round(float(o[0]), 2),
                               oy=round(float(o[1]), 2), oz=round(float(o[2]), 2))
    return Calibration(cap, roll, float(-surface_y), int(inl.sum()), int(len(hp)), plate)


def calibrate(xyz, rgb, capture=None, brick=DEFAULT_BRICK):
    """Calibrate from one percept: -> CaptureSettings with tilt, ox, oy, oz found.

    See :func:`calibrate_full` (which also reports roll, camera height and
    counts).
    """
    return calibrate_full(xyz, rgb, capture, brick).capture
