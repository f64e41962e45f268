"""A faithful Kinect v1 simulator: assembly representation -> RGB-D frames (issue 3).

The set-up is the thesis's (figure 6.1) with our default measures
(settings.py): the Kinect 600 mm in front of the grid centre, tilted 22 deg
down, looking at the grid centre 647.1 mm away.  World coordinates are mm with
the origin at the centre of the grid surface's top, x right, y up, z away from
the camera; a camera point p_cam (our camera axes) lies at
``p_world = R(tilt) (p_cam + o)``, so the true capture settings are
(tilt, ox, oy, oz) = (tilt, o + (0, 0, push)).  View i renders the assembly
turned by alpha_i (world = C_i^T model, grid.view_rotation), plus a small
misplacement per view (the user turns the assembly by hand).

The Kinect model (duplog.kinect.camera for intrinsics and the disparity fit):

* depth: one ray per depth pixel (with sub-pixel jitter: lateral noise),
  first hit by Embree ray casting (duplog.sim.scene); camera z -> raw 11-bit
  disparity through Burrus's fit, with Gaussian noise added in disparity and rounded
  (quantisation); neighbouring pixels share their error (the Kinect matches
  its dot pattern in windows of about 9 x 9 pixels: options.noise_patch).
  The noise's standard deviation in depth is Nguyen, Izadi & Lovell's (2012)
  axial model ``sigma_z = noise * (1.2 mm + 1.9 mm/m^2 (z - 0.4 m)^2 +
  0.1 mm / sqrt(z / 1 m) * theta^2 / (pi/2 - theta)^2)`` with theta the
  incidence angle (capped at 70 deg): 1.32 mm at 0.65 m, 1.88 mm at 1 m.
* missing pixels (NO_DATA = 2047): points not lit by the IR projector (75 mm
  to the depth camera's right, +x, beyond the RGB camera: a second ray cast
  from the projector; the shadow band falls LEFT of near edges in the image,
  as in libfreenect's unmirrored images), grazing incidence at the camera or
  the projector, random dropout, and depth outside 450 mm .. 4 m.
* colour: rendered from the RGB camera's own pose (the ``kinect``
  registration model of duplog.kinect.camera: 24 mm at +x, Burrus's rotation
  and RGB intrinsics), so camera.register_colour maps it back, with the real
  parallax at edges; the room's light of duplog.sim.light (see there).

Frames: ``render(view, frame)``; a view's ray casting is cached (frame k uses
ray-jitter variant k mod JITTER_VARIANTS), so a live stream of one view
re-draws only the disparity noise, dropout and sensor noise after its first
frames.  Every random draw comes from numpy generators seeded by
(options.seed, purpose, view, frame or variant): the same options give
identical frames, whatever was rendered before.

A Frame's ``tilt`` is the motor's report (libfreenect: degrees, up > 0, so
-22 for the default set-up) and ``accel`` the accelerometer counts at rest in
our camera axes (see accel_counts).  The true pose: options.camera_pose(),
options.true_capture_settings() (push included, as CaptureSettings' oz) and
options.assembly_pose(view).
"""

import math
from functools import lru_cache

import numpy as np

from duplog.errors import ValidationError
from duplog.grid import VIEW_ANGLES, VIEWS, view_rotation
from duplog.kinect import camera
from duplog.kinect.camera import (DEFAULT_REGISTRATION, DEPTH, HEIGHT, NO_DATA, PROJECTOR_MM, RAW_A, RAW_B,
                                  RAW_MAX_VALID, REGISTRATIONS, WIDTH)
from duplog.colour import srgb_to_linear
from duplog.sim.light import (BACKGROUND, BRICK_SRGB, LINE_SRGB, LUT_N, PLATE_SRGB, SRGB_LUT, TABLE_SRGB,
                              blur121, capture_gains, room_light)
from duplog.sim.options import (COLOURS, FIELD, FRAME, JITTER, LIGHT, SimOptions, accel_counts,
                                clipped_normal, rng_for, view_index)
from duplog.sim.scene import MAT_LINE, MAT_NONE, MAT_PLATE, MAT_TABLE, AssemblyScene, EnvironmentScene, \
    plate_material

MIN_RANGE = 450.0           # mm: nearer, the Kinect v1 sees no dot pattern
MAX_RANGE = 4000.0          # mm
# Nguyen, Izadi & Lovell 2012 (3DIMPVT, doi:10.1109/3DIMPVT.2012.84), axial noise:
# sigma_z = AXIAL_MM + AXIAL_GROWTH * (z - AXIAL_Z0)^2 (mm, z in m), plus an incidence term.
AXIAL_MM, AXIAL_GROWTH, AXIAL_Z0 = 1.2, 1.9, 0.4
RGB_CAMERA = REGISTRATIONS[DEFAULT_REGISTRATION]      # the simulated Kinect's RGB camera
GRAZING_RAMP = 8.0          # deg: depth loss rises from grazing - ramp to grazing
GLOSS_EXPONENT = 12.0       # Blinn-Phong exponent of the bricks' plastic
SHADOW_LIGHT = 0.25         # share of direct light left in a cast shadow (soft room light)
JITTER_VARIANTS = 4         # frames cycle through this many ray-jitter variants of a view
_CACHE_SIZE = 8             # ray-cast views a simulator keeps (a live stream re-uses one)
_FIELD_PAD = 61             # the noise field is this much larger than a frame

def axial_sigma_mm(z_mm):
    """Nguyen et al.'s axial depth noise at normal incidence: z (mm) -> sigma_z (mm)."""
    z = np.asarray(z_mm) / 1000.0
    return AXIAL_MM + AXIAL_GROWTH * (z - AXIAL_Z0) ** 2


# Small-matrix products by hand: numpy's matmul hands (n, 3) @ (3, 3) to BLAS,
# whose worker threads spin and double the CPU time on a shared machine.

def _dot(a, b):
    """Dot products over the last axis of (..., 3) arrays (b may be one (3,) vector)."""
    return a[..., 0] * b[..., 0] + a[..., 1] * b[..., 1] + a[..., 2] * b[..., 2]


def _rotate(R, a):
    """(..., 3) vectors a -> R a, i.e. a @ R.T, float32 for float32 input."""
    R = np.asarray(R, a.dtype)
    out = np.empty(a.shape, a.dtype)
    for k in range(3):
        out[..., k] = a[..., 0] * R[k, 0] + a[..., 1] * R[k, 1] + a[..., 2] * R[k, 2]
    return out


@lru_cache(maxsize=2)
def _noise_field(seed):
    """(H + pad, W + pad, 3) float32 standard normals of a seed (shared by its simulators)."""
    field = rng_for(seed, FIELD).standard_normal(
        (HEIGHT + _FIELD_PAD, WIDTH + _FIELD_PAD, 3), dtype=np.float32)
    field.setflags(write=False)
    return field


@lru_cache(maxsize=2)
def _depth_noise_field(seed, patch):
    """(H + pad, W + pad) float32 unit-variance noise, correlated over about +-patch pixels.

    The Kinect matches its dot pattern in windows of about 9 x 9 pixels, so
    neighbouring depth pixels share their error: white noise smoothed by a box
    of 2 patch + 1 pixels twice along each axis, rescaled to unit variance.
    """
    f = rng_for(seed, FIELD, 1).standard_normal((HEIGHT + _FIELD_PAD, WIDTH + _FIELD_PAD))
    for axis in (0, 1, 0, 1):
        f = _box(f, 2 * patch + 1, axis)
    f = (f - f.mean()) / f.std()
    f = f.astype(np.float32)
    f.setflags(write=False)
    return f


def _box(a, width, axis):
    """Running mean of ``width`` samples along ``axis`` (edges: fewer samples)."""
    a = np.moveaxis(a, axis, 0)
    c = np.concatenate([np.zeros((1,) + a.shape[1:]), np.cumsum(a, axis=0)])
    n = a.shape[0]
    h = width // 2
    hi = np.minimum(np.arange(n) + h + 1, n)
    lo = np.maximum(np.arange(n) - h, 0)
    out = (c[hi] - c[lo]) / (hi - lo).reshape((-1,) + (1,) * (a.ndim - 1))
    return np.moveaxis(out, 0, axis)


_ENV = None


def _environment():
    global _ENV
    if _ENV is None:
        _ENV = EnvironmentScene()
    return _ENV


class Simulator:
    """A simulated Kinect v1 looking at one assembly: build once, render views and frames.

    blocks: sequence of duplog.representation.Block (model coordinates: grid G);
    options: SimOptions; pose: a CameraPose to use instead of options.camera_pose()
    (e.g. a camera straight above the grid, for tests).
    """

    def __init__(self, blocks, options=None, pose=None):
        self.options = SimOptions() if options is None else options
        if not isinstance(self.options, SimOptions):
            raise ValidationError("simulator options must be a SimOptions record")
        self.blocks = tuple(blocks)
        self.scene = AssemblyScene(self.blocks)
        self.env = _environment()
        self.pose = self.options.camera_pose() if pose is None else pose
        self._albedo = self._albedo_table()
        o = self.options
        self.light = room_light(o, rng_for(o.seed, LIGHT))      # the room's lamp, for the whole scan
        self.light_dir = self.light.direction()
        # auto exposure: the horizontal surfaces (table, plate: most of the image) at shading 1
        top = max(0.2, float(self.light_dir[1]))
        self._gain = 1.0 / (o.ambient + (1.0 - o.ambient) * top)
        self._rgb_dirs = None
        self._field = None
        self._cache = {}

    # -- geometry ----------------------------------------------------------
    def assembly_transform(self, view, placement=True):
        """(M (3, 3), m (3,)): world = M model + m for view ``view`` (misplacement if placement)."""
        view_index(view)
        ci = view_rotation(VIEW_ANGLES[view])
        dx, dz, beta = self.options.assembly_pose(view) if placement else (0.0, 0.0, 0.0)
        rb = view_rotation(beta)
        return rb.T @ ci.T, np.array([dx, 0.0, dz])

    def _world_corners(self, transform):
        """(8, 3) world corners of the assembly's bounding box, or None."""
        corners = self.scene.corners()
        if corners is None:
            return None
        M, m = transform
        return corners @ M.T + m

    def _pixel_rect(self, corners_w, eye_cam, intr, margin=3, axes=None):
        """Pixel rectangle (v0, v1, u0, u1) that holds the box seen from ``eye_cam`` (camera mm).

        axes: (3, 3) rotation from depth-camera axes to the seeing camera's (None: the same).
        """
        q = self.pose.to_camera(corners_w) - eye_cam
        if axes is not None:
            q = q @ np.asarray(axes).T
        if np.any(q[:, 2] < 1.0):                 # part of the box behind the camera: cast all
            return 0, HEIGHT, 0, WIDTH
        u = intr.fx * q[:, 0] / q[:, 2] + intr.cx
        v = -intr.fy * q[:, 1] / q[:, 2] + intr.cy
        u0 = int(np.clip(np.floor(u.min()) - margin, 0, WIDTH))
        u1 = int(np.clip(np.ceil(u.max()) + margin + 1, 0, WIDTH))
        v0 = int(np.clip(np.floor(v.min()) - margin, 0, HEIGHT))
        v1 = int(np.clip(np.ceil(v.max()) + margin + 1, 0, HEIGHT))
        return v0, v1, u0, u1

    def _cast(self, eye_cam, d_cam, transform, intr, axes=None):
        """First hits of camera rays from ``eye_cam`` ((3,) camera mm) along d_cam (H, W, 3).

        d_cam is in depth-camera axes; ``axes`` rotates those into the axes of
        the camera whose pixels d_cam are (intrinsics ``intr``), None for the depth camera.

        Returns t (H, W) in units of d_cam, material (H, W) int32 and unit normals
        (H, W, 3) in world axes, facing the camera.  Only the pixels whose rays can
        meet the assembly's bounding box are cast against the bricks.
        """
        R = self.pose.rotation().astype(np.float32)
        origin = self.pose.to_world(eye_cam[None])[0].astype(np.float32)
        dirs = _rotate(R, d_cam)
        he = self.env.cast(origin, dirs)
        t, mat, n = he.t, he.material, he.normal
        corners = self._world_corners(transform)
        if corners is not None:
            v0, v1, u0, u1 = self._pixel_rect(corners, eye_cam, intr,
                                              margin=3 + int(math.ceil(3 * self.options.edge_jitter)),
                                              axes=axes)
            if v1 > v0 and u1 > u0:
                M, m = transform
                sub = np.ascontiguousarray(dirs[v0:v1, u0:u1])
                M32 = M.astype(np.float32)
                ha = self.scene.cast(((origin - m) @ M).astype(np.float32), _rotate(M32.T, sub))
                nearer = ha.t < t[v0:v1, u0:u1]
                if nearer.any():
                    na = _rotate(M32, ha.normal[nearer])
                    flip = _dot(na, sub[nearer]) > 0
                    na[flip] *= -1
                    t[v0:v1, u0:u1][nearer] = ha.t[nearer]
                    mat[v0:v1, u0:u1][nearer] = ha.material[nearer]
                    n[v0:v1, u0:u1][nearer] = na
        return t, mat, n, dirs

    def _blocked(self, points_w, dirs_w, tfar, candidates, transform):
        """(n,) bool: do the bricks block the way from points along dirs (0 < t < tfar)?

        Only ``candidates`` (a bool mask, (n,)) are tested; the rest are free.
        """
        out = np.zeros(len(points_w), bool)
        idx = np.flatnonzero(candidates)
        if len(idx) == 0:
            return out
        M, m = transform
        M32 = M.astype(np.float32)
        p = _rotate(M32.T, np.take(points_w, idx, axis=0) - m.astype(np.float32))
        d = _rotate(M32.T, np.take(np.broadcast_to(dirs_w, points_w.shape), idx, axis=0))
        out[idx] = self.scene.occluded(p, d, tfar)
        return out

    # -- rendering ---------------------------------------------------------
    def render(self, view="f", frame=0, placement=True, variant=None):
        """One Frame of view ``view`` ("f", "l", "b", "r"); ``frame`` re-draws the noise.

        placement=False renders the assembly exactly on the grid (no misplacement).
        ``variant``: the ray-jitter variant to use (0 .. JITTER_VARIANTS - 1;
        default ``frame % JITTER_VARIANTS``): a stream may hold to a variant
        already cast while a new scene's first frames are wanted soon.
        """
        vi = view_index(view)
        frame = int(frame)
        if frame < 0:
            raise ValidationError(f"frame number {frame} must not be negative")
        variant = frame % JITTER_VARIANTS if variant is None else int(variant) % JITTER_VARIANTS
        rng = rng_for(self.options.seed, FRAME, vi, frame)
        depth = self._depth_frame(self._geometry(view, placement, variant), rng)
        rgb = self._rgb_frame(self._geometry(view, placement, None), rng)
        return camera.Frame(depth=depth, rgb=rgb, accel=accel_counts(self.pose.tilt),
                            tilt=-round(self.pose.tilt * 2) / 2, timestamp=frame / 30.0)

    def _geometry(self, view, placement, variant):
        """The ray-cast part of a view, cached: depth geometry of one jitter variant
        (variant 0 .. JITTER_VARIANTS - 1), or the noise-free RGB image (variant None)."""
        key = (view, bool(placement), variant)
        g = self._cache.pop(key, None)
        if g is None:
            vi = view_index(view)
            transform = self.assembly_transform(view, placement)
            if variant is None:
                g = self._render_rgb(transform, vi)
            else:
                g = self._depth_geometry(transform, rng_for(self.options.seed, JITTER, vi, variant))
            while len(self._cache) >= _CACHE_SIZE:
                self._cache.pop(next(iter(self._cache)))
        self._cache[key] = g                      # most recently used last
        return g

    def _depth_geometry(self, transform, rng):
        """Depth pixels of one jitter variant: (idx, mean raw, sigma raw) of the pixels the
        Kinect can measure (lit by the projector, not grazing, in range)."""
        o = self.options
        rays = camera.pixel_rays(DEPTH)
        d_cam = np.empty((HEIGHT, WIDTH, 3), np.float32)
        d_cam[..., :2] = rays
        if o.edge_jitter > 0:
            jit = self._normals(rng, 2)
            d_cam[..., 0] += jit[..., 0] * np.float32(o.edge_jitter / DEPTH.fx)
            d_cam[..., 1] += jit[..., 1] * np.float32(o.edge_jitter / DEPTH.fy)
        d_cam[..., 2] = 1.0
        z, mat, n, dirs = self._cast(np.zeros(3), d_cam, transform, DEPTH)  # t = camera z
        valid = (z >= MIN_RANGE) & (z <= MAX_RANGE)       # inf (no hit) fails too
        idx = np.flatnonzero(valid)
        zv = z.reshape(-1)[idx]
        dv = np.take(dirs.reshape(-1, 3), idx, axis=0)
        nv = np.take(n.reshape(-1, 3), idx, axis=0)
        dc = np.take(d_cam.reshape(-1, 3), idx, axis=0)
        cos_c = -_dot(nv, dv) / np.sqrt(_dot(dc, dc))
        keep = self._incidence_keep(cos_c, rng)
        if o.shadows:
            # the IR projector must light the point too
            q = dc * zv[:, None] - PROJECTOR_MM.astype(np.float32)   # camera axes, from projector
            R = self.pose.rotation().astype(np.float32)
            to_hit = _rotate(R, q)                                          # world axes
            cos_p = np.abs(_dot(nv, to_hit)) / np.sqrt(_dot(q, q))
            keep &= self._incidence_keep(cos_p, rng)
            corners = self._world_corners(transform)
            if corners is not None:
                qc = self.pose.to_camera(corners) - PROJECTOR_MM
                if np.all(qc[:, 2] > 1.0):
                    rx, ry = qc[:, 0] / qc[:, 2], qc[:, 1] / qc[:, 2]
                    px, py = q[:, 0] / q[:, 2], q[:, 1] / q[:, 2]
                    cand = (px >= rx.min() - 1e-3) & (px <= rx.max() + 1e-3) \
                        & (py >= ry.min() - 1e-3) & (py <= ry.max() + 1e-3)
                else:
                    cand = np.ones(len(q), bool)
                proj_w = self.pose.to_world(PROJECTOR_MM[None])[0]
                keep &= ~self._blocked(np.broadcast_to(proj_w, to_hit.shape), to_hit,
                                       1.0 - 2e-3, cand & keep, transform)
        # noise in disparity: sigma_raw = sigma_z |d raw / d z|
        theta = np.arccos(np.clip(cos_c, 0.0, 1.0))
        theta = np.minimum(theta, np.float32(math.radians(70.0)))
        sigma_z = axial_sigma_mm(zv) \
            + 0.1 / np.sqrt(zv / 1000.0) * theta ** 2 / (math.pi / 2 - theta) ** 2
        raw = (1000.0 / zv - RAW_B) / RAW_A
        sigma_raw = o.noise * sigma_z * 1000.0 / (abs(RAW_A) * zv ** 2)
        return (idx[keep], raw[keep].astype(np.float32), sigma_raw[keep].astype(np.float32))

    def _depth_frame(self, geometry, rng):
        """(480, 640) uint16 raw depth of one frame: disparity noise, rounding, dropout."""
        o = self.options
        idx, raw, sigma_raw = geometry
        if o.noise > 0:
            if o.noise_patch > 0:
                field = _depth_noise_field(o.seed, o.noise_patch)
                dv, du = rng.integers(0, _FIELD_PAD, size=2)
                sign = np.float32(1.0 if rng.random() < 0.5 else -1.0)
                e = np.take(field[dv:dv + HEIGHT, du:du + WIDTH].reshape(-1), idx) * sign
            else:
                e = rng.standard_normal(len(idx), dtype=np.float32)
            raw = raw + sigma_raw * e
        raw = np.rint(raw)
        keep = (raw >= 0) & (raw <= RAW_MAX_VALID)
        if o.dropout > 0:
            keep &= rng.random(len(idx), dtype=np.float32) >= np.float32(o.dropout)
        depth = np.full(HEIGHT * WIDTH, NO_DATA, np.uint16)
        depth[idx[keep]] = raw[keep].astype(np.uint16)
        return depth.reshape(HEIGHT, WIDTH)

    def _incidence_keep(self, cos_i, rng):
        """(n,) bool: pixels kept at incidence cos_i; loss ramps up to options.grazing."""
        g = self.options.grazing
        lo, hi = math.cos(math.radians(g - GRAZING_RAMP)), math.cos(math.radians(g))
        keep = cos_i >= lo
        ramp = np.flatnonzero(~keep & (cos_i > hi))
        if len(ramp):
            ang = np.degrees(np.arccos(np.clip(cos_i[ramp], 0.0, 1.0)))
            p_loss = (ang - (g - GRAZING_RAMP)) / GRAZING_RAMP
            keep[ramp] = rng.random(len(ramp), dtype=np.float32) >= p_loss
        return keep

    def _albedo_table(self):
        """(k, 3) linear albedo; row 0..3 = MAT_NONE..MAT_TABLE (offset 4), then one per block."""
        rng = rng_for(self.options.seed, COLOURS)
        rows = [None] * 4
        rows[MAT_NONE + 4], rows[MAT_LINE + 4] = BACKGROUND, srgb_to_linear(LINE_SRGB)
        rows[MAT_PLATE + 4], rows[MAT_TABLE + 4] = srgb_to_linear(PLATE_SRGB), srgb_to_linear(TABLE_SRGB)
        for b in self.blocks:
            base = srgb_to_linear(BRICK_SRGB[b.c])
            var = np.exp(self.options.colour_variation * clipped_normal(rng, 3))
            rows.append(np.clip(base * var, 0.0, 1.0))
        return np.asarray(rows, np.float32)

    def _render_rgb(self, transform, vi):
        """(480, 640, 3) float32 sRGB levels of a view before sensor noise."""
        o = self.options
        d_cam = self._rgb_rays()
        eye = RGB_CAMERA.centre()
        t, mat, n, dirs = self._cast(eye, d_cam, transform, RGB_CAMERA.intr, RGB_CAMERA.to_rgb_axes())
        hit = np.isfinite(t)
        origin = self.pose.to_world(eye[None])[0].astype(np.float32)
        pts = origin + dirs * np.where(hit, t, np.float32(0.0))[..., None]
        mat = plate_material(pts, mat)
        albedo = np.take(self._albedo, mat + 4, axis=0)
        L = self.light_dir.astype(np.float32)
        lam = np.clip(_dot(n, L), 0.0, None)
        lit = lam > 0
        if o.cast_shadows:
            self._cast_shadows(pts, n, lam, hit, transform)
        awb, exposure = capture_gains(o, self.light, rng_for(o.seed, LIGHT, vi))   # this capture's
        level = o.light * exposure
        s = np.float32(o.ambient) + np.float32(1.0 - o.ambient) * lam
        s *= np.float32(self._gain * level)
        lin = albedo * s[..., None]
        if o.gloss > 0:
            lin += self._highlights(dirs, n, mat, lam, lit)[..., None] * np.float32(level)
        lin[~hit] = np.asarray(BACKGROUND, np.float32) * np.float32(level)
        lin *= self.light.rgb().astype(np.float32)          # the sensor sees the light's colour ...
        np.minimum(lin, np.float32(1.0), out=lin)           # ... and clips
        lin *= awb.astype(np.float32)                       # the camera's white balance
        np.minimum(lin, np.float32(1.0), out=lin)
        lin *= np.float32(LUT_N - 1)
        lin += np.float32(0.5)
        return blur121(np.take(SRGB_LUT, lin.astype(np.int32)))

    def _rgb_frame(self, img, rng):
        """(480, 640, 3) uint8 RGB of one frame: the view's image plus sensor noise."""
        if self.options.rgb_noise > 0:
            img = img + self._normals(rng, 3) * np.float32(self.options.rgb_noise)
        else:
            img = img.copy()
        img += np.float32(0.5)
        np.clip(img, 0.0, 255.0, out=img)
        return img.astype(np.uint8)

    def _normals(self, rng, channels):
        """(H, W, channels) float32 standard normal draws for one frame.

        A window at a random offset into a larger field drawn once per
        simulator (drawing 0.9 M normals per frame costs more than a view's
        ray casting); the values of a pixel differ from frame to frame.
        """
        if self._field is None:
            self._field = _noise_field(self.options.seed)
        dv, du, c = rng.integers(0, _FIELD_PAD), rng.integers(0, _FIELD_PAD), rng.integers(0, 3)
        sign = np.float32(1.0 if rng.random() < 0.5 else -1.0)
        w = self._field[dv:dv + HEIGHT, du:du + WIDTH]
        chans = [(c + k) % 3 for k in range(channels)]
        return w[..., chans] * sign

    def _rgb_rays(self):
        """(H, W, 3) float32 rays of the RGB camera's pixels, in depth-camera axes."""
        if self._rgb_dirs is None:
            d = np.empty((HEIGHT, WIDTH, 3), np.float32)
            d[..., :2] = camera.pixel_rays(RGB_CAMERA.intr)
            d[..., 2] = 1.0
            # p_rgb = A p_depth, so a ray d_rgb is A^T d_rgb in depth axes
            self._rgb_dirs = _rotate(RGB_CAMERA.to_rgb_axes().T, d)
        return self._rgb_dirs

    def _highlights(self, dirs, n, mat, lam, lit):
        """(H, W) float32 specular light (Blinn-Phong) on the bricks' glossy plastic.

        Where a cast shadow dimmed the direct light (lam below its unshadowed
        value), the highlight dims alike.
        """
        idx = np.flatnonzero((mat >= 0) & lit)
        out = np.zeros(mat.shape, np.float32)
        if len(idx) == 0:
            return out
        d = np.take(dirs.reshape(-1, 3), idx, axis=0)
        nn = np.take(n.reshape(-1, 3), idx, axis=0)
        view = -d / np.sqrt(_dot(d, d))[:, None]
        h = view + self.light_dir.astype(np.float32)
        h /= np.sqrt(_dot(h, h))[:, None]
        spec = np.clip(_dot(nn, h), 0.0, 1.0) ** np.float32(GLOSS_EXPONENT)
        full = np.clip(_dot(nn, self.light_dir.astype(np.float32)), 1e-6, None)
        shade = np.take(lam.reshape(-1), idx) / full          # 1 lit, SHADOW_LIGHT in shadow
        out.reshape(-1)[idx] = np.float32(self.options.gloss * self._gain) * spec * shade
        return out

    def _cast_shadows(self, pts, n, lam, hit, transform):
        """Dim ``lam`` (in place) where the bricks stand between a point and the light."""
        corners = self._world_corners(transform)
        if corners is None:
            return
        L = self.light_dir
        e1 = np.cross(L, [0.0, 0.0, 1.0])
        e1 /= np.linalg.norm(e1)
        e2 = np.cross(L, e1)
        ca, cb, ch = corners @ e1, corners @ e2, corners @ L
        a = _dot(pts, e1.astype(np.float32))
        cand = hit & (lam > 0) & (a >= ca.min()) & (a <= ca.max())
        b = _dot(pts, e2.astype(np.float32))
        cand &= (b >= cb.min()) & (b <= cb.max())
        cand &= _dot(pts, L.astype(np.float32)) < ch.max()
        idx = np.flatnonzero(cand)
        p = np.take(pts.reshape(-1, 3), idx, axis=0) + np.float32(0.05) * np.take(
            n.reshape(-1, 3), idx, axis=0)
        shade = self._blocked(p, L.astype(np.float32), np.inf, np.ones(len(idx), bool), transform)
        flat = lam.reshape(-1)
        flat[idx[shade]] *= np.float32(SHADOW_LIGHT)

    def scan(self, frame=0, placement=True):
        """The four views: {"f", "l", "b", "r"} -> Frame."""
        return {v: self.render(v, frame, placement) for v in VIEWS}


def simulate_view(blocks, view="f", options=None, frame=0):
    """One simulated percept (Frame) of the assembly ``blocks`` in view ``view``."""
    return Simulator(blocks, options).render(view, frame)


def simulate_scan(blocks, options=None, frame=0):
    """All four views of an assembly: {view: Frame}; the scene is built once."""
    return Simulator(blocks, options).scan(frame)


def calibration_blocks(colour="r"):
    """The reference brick of a calibration percept: a 2x2 centred on the grid origin."""
    from duplog.representation import Block
    return [Block("d22", -1, -1, 0, colour)]


def simulate_calibration(options=None, colour="r", frame=0):
    """A percept of the grid surface with a reference 2x2 brick placed exactly at the origin.

    Front view, no misplacement (the brick is put on the centre with care); the
    camera pose is options' jittered one: options.true_capture_settings() is
    the answer a calibration should find.
    """
    return Simulator(calibration_blocks(colour), options).render("f", frame, placement=False)
