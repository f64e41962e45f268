"""What a viewer draws: pyvista meshes built from DupLog data, and the Scene holding them.

Display coordinates
    VTK's world is right-handed; DupLog's model and camera coordinates are
    left-handed (x right, y up, z away from the viewer).  Every mesh is built
    in display coordinates ``(x, y, -z)`` (mm), so that the front view looks
    as the Kinect sees it rather than mirrored.  The Duplo bricks are
    symmetric in z, so their meshes are placed, not mirrored.

Frames
    ``"model"``: model coordinates of grid G in mm (p1 is stored in octree
    coordinates, y times ``Y_SCALE``; :func:`cloud_points` undoes that so that
    points, bins and bricks share one true-to-size scene).  ``"camera"``: a
    percept (f, l, b, r) in camera coordinates, seen from the camera.

Meshes (functions, no plotter): :func:`cloud_mesh`, :func:`cubes_mesh` (bins
as boxes), :func:`bricks_mesh` (blocks as LDraw Duplo bricks with studs),
:func:`plane_mesh` and :func:`plane_lines` (the grid surface),
:func:`cube_grid` (the thesis's "Display Cubes"), :func:`outline_mesh`
(blocks as box outlines), :func:`origin_marker`.  :class:`Scene` puts them
in a pyvista Plotter and keeps the content actor for in-place updates.

Around the content (visualization settings ``axes`` and ``legend``): an
axes triad in the lower left corner that turns with the camera, a marker
at the origin of grid G (model frame), and a legend in the upper right
corner saying what is shown (the structure, counts, colours).  Camera
presets (duplog.viewer.cameras.CAMERAS): front (the Kinect's side, the default), left,
back, right, top, iso.  Against a known assembly (:meth:`Scene.set_truth`)
missing blocks are drawn as outlines in their colour and extra blocks get a
magenta frame.
"""

import math
import os
import time

import numpy as np

from duplog.bricks import block_origin, brick_mesh
from duplog.grid import BINS_PER_LAYER, COLOUR_NAMES, COLOURS, DX, DY, DZ, N
from duplog.grid import Y_SCALE
from duplog.settings import DEFAULT_CAMERA_DISTANCE, OctreeSettings, VisualizationSettings
from duplog.viewer.cameras import CAMERAS

FLIP = np.array([1.0, 1.0, -1.0], np.float32)


# Display colours of the bricks (LDraw's Duplo red, green, blue, yellow).
BRICK_RGB = {"r": (201, 26, 9), "g": (35, 120, 65), "b": (0, 85, 191), "y": (242, 205, 55)}
PLANE_RGB = (205, 205, 200)
LINE_RGB = (140, 140, 140)
CUBE_LINE_RGB = (90, 90, 90)

# Helpers reach this many block layers up (the cube grid).
CUBE_GRID_LAYERS = 6

# The default view of the model frame: elevation (degrees) and distance (mm).
VIEW_ELEVATION = 32.0
VIEW_DISTANCE = 380.0

# Axes (the triad and the origin marker) in model x, y, z; extra blocks' frame.
AXIS_RGB = {"x": (215, 30, 30), "y": (30, 160, 30), "z": (30, 60, 215)}
ORIGIN_RGB = (20, 20, 20)
AXES_VIEWPORT = (0.0, 0.0, 0.2, 0.2)          # the triad's corner of the window (x0, y0, x1, y1)
EXTRA_RGB = (255, 0, 255)
OUTLINE_WIDTH = 3
LEGEND_FONT = 13
LEGEND_LINE = 17

# Attempts to open a window before giving up on the X server.
WINDOW_RETRIES = 4

# Level of detail of clouds.  Software OpenGL (Mesa llvmpipe) draws only a
# few million points a second, so a live viewer draws an even subset whose
# size adapts to keep each redraw within FRAME_BUDGET seconds: between
# MIN_POINTS and the cap (max_points; 0 = no cap).  A cloud that stops
# changing is redrawn once at full detail (up to the cap).
DEFAULT_MAX_POINTS = 0
START_POINTS = 60000
MIN_POINTS = 5000
FRAME_BUDGET = 1.0 / 25

# --- coordinates --------------------------------------------------------------

def to_display(xyz):
    """(n, 3) model or camera coordinates (mm) -> (n, 3) float32 display coordinates."""
    return np.asarray(xyz, np.float32) * FLIP


def cloud_points(xyz, octree_coords):
    """(n, 3) float32 cloud (mm) -> display coordinates; undo Y_SCALE for p1-like clouds."""
    scale = np.array([1.0, 1.0 / Y_SCALE if octree_coords else 1.0, -1.0], np.float32)
    return np.asarray(xyz, np.float32) * scale


def subset(n, max_points):
    """Indices of an even subset of at most ``max_points`` of ``n`` points (None: all)."""
    if not max_points or n <= max_points:
        return None
    return np.linspace(0, n - 1, max_points).astype(np.int64)


# --- meshes ------------------------------------------------------------------

def cloud_mesh(points, rgb):
    """Points (n, 3) float32 display mm with point array "rgb" (n, 3) uint8."""
    import pyvista as pv
    mesh = pv.PolyData(np.ascontiguousarray(points, np.float32))
    mesh.point_data["rgb"] = np.ascontiguousarray(rgb, np.uint8)
    return mesh


def _boxes(lower, size, rgb, shrink=1.0):
    """Axis-aligned boxes: lower corners (n, 3) display mm, size (3,) mm, rgb (n, 3)."""
    import pyvista as pv
    lower = np.asarray(lower, np.float64).reshape(-1, 3)
    size = np.asarray(size, np.float64)
    n = len(lower)
    corner = np.array([[i, j, k] for i in (0, 1) for j in (0, 1) for k in (0, 1)], np.float64)
    pad = (1.0 - shrink) / 2.0
    corner = pad + corner * shrink
    pts = (lower[:, None, :] + corner[None, :, :] * size).reshape(-1, 3)
    # Faces of the unit cube on corners numbered i*4 + j*2 + k.
    quads = np.array([[0, 1, 3, 2], [4, 6, 7, 5], [0, 4, 5, 1],
                      [2, 3, 7, 6], [0, 2, 6, 4], [1, 5, 7, 3]], np.int64)
    idx = quads[None, :, :] + 8 * np.arange(n)[:, None, None]
    faces = np.concatenate([np.full((n * 6, 1), 4, np.int64), idx.reshape(-1, 4)], axis=1)
    mesh = pv.PolyData(pts.astype(np.float32), faces.ravel())
    mesh.cell_data["rgb"] = np.repeat(np.asarray(rgb, np.uint8).reshape(-1, 3), 6, axis=0)
    return mesh


def cubes_mesh(bins, colours=None, size=(DX, DY, DZ), shrink=0.96):
    """Bins as boxes in their qualitative colours.

    bins: records with x, z, y (bins) and c; colours: code -> (r, g, b)
    (default: the octree settings' default qualitative colours); size: the
    bin (dx, dy, dz) in model mm.  Returns a PolyData of quads, cell array
    "rgb", or None for no bins.
    """
    bins = list(bins)
    if not bins:
        return None
    colours = colours or OctreeSettings().colours()
    sx, sy, sz = size
    cells = np.array([(b.x, b.y, b.z) for b in bins], np.float64)
    # Model box [x, x+sx) x [y, y+sy) x [z, z+sz) -> display z from -(z+sz) to -z.
    lower = np.stack([cells[:, 0] * sx, cells[:, 1] * sy, -(cells[:, 2] + 1) * sz], axis=1)
    rgb = np.array([colours[b.c] for b in bins], np.uint8)
    return _boxes(lower, (sx, sy, sz), rgb, shrink)


def bricks_mesh(blocks, colours=None):
    """Blocks as Duplo bricks with studs (triangles, cell array "rgb"), or None for none."""
    import pyvista as pv
    blocks = list(blocks)
    if not blocks:
        return None
    colours = colours or BRICK_RGB
    all_pts, all_tris, all_rgb, offset = [], [], [], 0
    for b in blocks:
        pts, tris = brick_mesh(b.kind)
        tris = tris.astype(np.int64)
        cx, cy, cz = block_origin(b)
        all_pts.append(pts + np.array([cx, cy, -cz]))
        all_tris.append(tris + offset)
        all_rgb.append(np.tile(np.asarray(colours[b.c], np.uint8), (len(tris), 1)))
        offset += len(pts)
    tris = np.concatenate(all_tris)
    faces = np.concatenate([np.full((len(tris), 1), 3, np.int64), tris], axis=1).ravel()
    mesh = pv.PolyData(np.concatenate(all_pts).astype(np.float32), faces)
    mesh.cell_data["rgb"] = np.concatenate(all_rgb)
    return mesh


def plane_mesh(n=N, size=(DX, DZ)):
    """The grid surface: a square of 2n x 2n bins at y = 0 (display mm)."""
    import pyvista as pv
    sx, sz = size
    return pv.Plane(center=(0.0, -0.3, 0.0), direction=(0.0, 1.0, 0.0),
                    i_size=2 * n * sx, j_size=2 * n * sz, i_resolution=1, j_resolution=1)


def plane_lines(n=N, size=(DX, DZ)):
    """The bin boundaries on the grid surface as line segments (display mm)."""
    import pyvista as pv
    sx, sz = size
    k = np.arange(-n, n + 1, dtype=np.float64)
    segs = []
    for v in k:
        segs.append(((v * sx, 0.0, -n * sz), (v * sx, 0.0, n * sz)))
        segs.append(((-n * sx, 0.0, v * sz), (n * sx, 0.0, v * sz)))
    return pv.line_segments_from_points(np.array(segs, np.float32).reshape(-1, 3))


def block_boxes(blocks):
    """Lower corners (n, 3) and sizes (n, 3), display mm, of the blocks' boxes (studs excluded)."""
    lower, size = [], []
    for b in blocks:
        w, d = b.size
        lower.append((b.x * DX, b.y * BINS_PER_LAYER * DY, -(b.z + d) * DZ))
        size.append((w * DX, BINS_PER_LAYER * DY, d * DZ))
    return np.array(lower, np.float64).reshape(-1, 3), np.array(size, np.float64).reshape(-1, 3)


def outline_mesh(blocks, rgb=None, grow=0.0):
    """Blocks as box outlines (quads to draw as wireframe, cell array "rgb"), or None for none.

    rgb: one colour for all, or None for each block's brick colour; grow:
    mm added on every side (a frame around a drawn brick).
    """
    import pyvista as pv
    blocks = list(blocks)
    if not blocks:
        return None
    lower, size = block_boxes(blocks)
    colours = np.array([rgb or BRICK_RGB[b.c] for b in blocks], np.uint8)
    meshes = [_boxes(lo - grow, sz + 2 * grow, c[None, :]) for lo, sz, c in zip(lower, size, colours)]
    return pv.merge(meshes, merge_points=False) if len(meshes) > 1 else meshes[0]


def origin_marker(length=DX):
    """The origin of grid G: a dark ball and short lines along model x, y, z (point array "rgb")."""
    import pyvista as pv
    ball = pv.Sphere(radius=2.0, center=(0.0, 0.0, 0.0), theta_resolution=12, phi_resolution=12)
    ball.point_data["rgb"] = np.tile(np.uint8(ORIGIN_RGB), (ball.n_points, 1))
    parts = [ball]
    for axis, tip in (("x", (length, 0, 0)), ("y", (0, length, 0)), ("z", (0, 0, length))):
        line = pv.Line((0.0, 0.0, 0.0), to_display([tip])[0])
        line.point_data["rgb"] = np.tile(np.uint8(AXIS_RGB[axis]), (line.n_points, 1))
        parts.append(line)
    return pv.merge(parts, merge_points=False)   # each line keeps its own colour


def camera_pose(preset, frame="model"):
    """(position, focal point, view up) in display mm of a camera preset in a frame."""
    if preset not in CAMERAS:
        from duplog.errors import ValidationError
        raise ValidationError(f"unknown camera {preset!r}: use {', '.join(CAMERAS)}")
    azimuth, elevation = CAMERAS[preset]
    if frame == "camera":
        # Around the point the Kinect looks at; "front" is the Kinect's own view.
        target, distance = np.array([0.0, 0.0, -DEFAULT_CAMERA_DISTANCE]), DEFAULT_CAMERA_DISTANCE
        elevation = 0.0 if elevation is None else elevation
    else:
        target, distance = np.array([0.0, 5.0, 0.0]), VIEW_DISTANCE
        elevation = VIEW_ELEVATION if elevation is None else elevation
    a, e = math.radians(azimuth), math.radians(elevation)
    direction = np.array([math.sin(a) * math.cos(e), math.sin(e), math.cos(a) * math.cos(e)])
    up = (0.0, 1.0, 0.0) if abs(elevation) < 89.0 else (-math.sin(a), 0.0, -math.cos(a))
    return tuple(target + distance * direction), tuple(target), up


def cube_grid(n=N, layers=CUBE_GRID_LAYERS, size=(DX, DY, DZ)):
    """The cube grid of bins (the thesis's "Display Cubes"): every bin edge, as lines."""
    import pyvista as pv
    sx, sy, sz = size
    xs = np.arange(-n, n + 1) * sx
    ys = np.arange(0, layers * BINS_PER_LAYER + 1) * sy
    zs = np.arange(-n, n + 1) * sz
    return pv.RectilinearGrid(xs, ys, zs).extract_all_edges()


# --- the scene -----------------------------------------------------------------

class Scene:
    """A pyvista Plotter showing one content (cloud, bins or bricks) and the helpers.

    ``settings``: a VisualizationSettings record (window size, background,
    plane, cubes, point size).  ``frame``: "model" or "camera" (see the
    module docstring).  ``offscreen``: render to memory (call
    :func:`duplog.viewer.backend.choose` first).  ``plotter``: draw into this
    pyvista plotter instead (one embedded in a window, pyvistaqt's
    QtInteractor: its owner sizes it, the settings' width and height do not).
    """

    def __init__(self, settings=None, frame="model", offscreen=True,
                 max_points=DEFAULT_MAX_POINTS, bin_size=(DX, DY, DZ), budget=None, camera="front",
                 plotter=None):
        self.settings = settings or VisualizationSettings()
        self.frame = frame
        camera_pose(camera)                     # an unknown preset fails before a window opens
        self.camera = camera
        self.caption = None                     # the legend's title: what is shown (a name)
        self.truth = None                       # blocks of a known assembly, or None
        self.truth_name = "the truth"
        self._overlays = {}                     # truth outlines: name -> actor
        self._legend = []                       # its actors
        self._legend_key = None
        self._counts = []                       # legend lines of the content: (text, rgb)
        self._axes = None
        self.max_points = max_points            # cap on points drawn (0: none)
        self.budget = budget                    # seconds per redraw to adapt to (None: fixed)
        self.lod = START_POINTS if budget else 0    # points drawn now, at most (0: all)
        if max_points and self.lod:
            self.lod = min(self.lod, max_points)
        self._full = False                      # draw the next cloud at full detail
        self._cloud = None                      # the last cloud shown (xyz, rgb, octree_coords)
        self.bin_size = tuple(bin_size)
        self.embedded = plotter is not None
        self.plotter = plotter if self.embedded else self._open(offscreen)
        self.plotter.ren_win.SetMultiSamples(0)     # software OpenGL: MSAA costs more than it shows
        self.legend_lines = []      # the legend as drawn: (text, rgb or None)
        self.kind = None            # "cloud", "bins", "blocks" or None
        self.mesh = None
        self.actor = None
        self.shown_points = 0       # points of the cloud drawn (after subsetting)
        self._subset = (None, None, None)
        self._helpers = {}
        self._message = None
        self.apply(self.settings, force=True)
        self.reset_camera()

    def _open(self, offscreen):
        import pyvista as pv
        size = (self.settings.width, self.settings.height)
        plotter = pv.Plotter(off_screen=offscreen, window_size=size)
        attempts = 1
        while not offscreen and plotter.ren_win.GetClassName() != "vtkXOpenGLRenderWindow":
            # VTK could not reach the X server and fell back to an invisible
            # window; a busy server may answer the next time.
            plotter.close()
            if attempts < WINDOW_RETRIES:
                attempts += 1
                time.sleep(0.5)
                plotter = pv.Plotter(off_screen=offscreen, window_size=size)
                continue
            from duplog.errors import ViewerError
            raise ViewerError(
                f"cannot open a window on display {os.environ.get('DISPLAY', '')!r}: no X server "
                f"answers there; start one (Xvfb :99 & export DISPLAY=:99)")
        return plotter

    # -- settings and helpers ------------------------------------------------
    def apply(self, settings, force=False):
        """Take a (changed) VisualizationSettings record: size, background, helpers, points."""
        old = self.settings
        self.settings = settings
        if not self.embedded and (force or (settings.width, settings.height) != (old.width, old.height)):
            self.plotter.window_size = (settings.width, settings.height)
        self.plotter.set_background([c / 255.0 for c in settings.background])
        self._set_helper("plane", settings.plane and self.frame == "model",
                         lambda: plane_mesh(size=(self.bin_size[0], self.bin_size[2])),
                         dict(color=[c / 255.0 for c in PLANE_RGB], ambient=0.3))
        self._set_helper("lines", settings.plane and self.frame == "model",
                         lambda: plane_lines(size=(self.bin_size[0], self.bin_size[2])),
                         dict(color=[c / 255.0 for c in LINE_RGB], line_width=1, lighting=False))
        self._set_helper("cubes", settings.cubes and self.frame == "model",
                         lambda: cube_grid(size=self.bin_size),
                         dict(color=[c / 255.0 for c in CUBE_LINE_RGB], line_width=1,
                              opacity=0.5, lighting=False))
        self._set_helper("origin", settings.axes and self.frame == "model", origin_marker,
                         dict(scalars="rgb", rgb=True, line_width=2, lighting=False,
                              show_scalar_bar=False))
        self._set_axes(settings.axes)
        if self.kind == "cloud" and self.actor is not None:
            self.actor.prop.point_size = settings.point_size
        self._draw_legend()

    def _set_axes(self, on):
        """The axes triad in the lower left corner (model x, y, z; it turns with the camera)."""
        if on and self._axes is None:
            rgb = {k: [c / 255.0 for c in v] for k, v in AXIS_RGB.items()}
            self._axes = self.plotter.add_axes(interactive=False, viewport=AXES_VIEWPORT,
                                               xlabel="x", ylabel="y", zlabel="z", line_width=3,
                                               x_color=rgb["x"], y_color=rgb["y"], z_color=rgb["z"])
            from vtkmodules.vtkCommonTransforms import vtkTransform
            flip = vtkTransform()
            flip.Scale(1.0, 1.0, -1.0)                  # display z is model -z
            self._axes.SetUserTransform(flip)
        elif not on and self._axes is not None:
            self.plotter.hide_axes()
            self._axes = None

    def _set_helper(self, name, on, build, style):
        actor = self._helpers.get(name)
        if on and actor is None:
            self._helpers[name] = self.plotter.add_mesh(build(), name=f"helper-{name}",
                                                        reset_camera=False, pickable=False, **style)
        elif not on and actor is not None:
            self.plotter.remove_actor(actor, render=False)
            del self._helpers[name]

    def set_frame(self, frame, bin_size=None):
        """Switch between the "model" and "camera" frames (helpers and camera follow)."""
        changed = frame != self.frame or (bin_size is not None and tuple(bin_size) != self.bin_size)
        if not changed:
            return
        self.frame = frame
        if bin_size is not None and tuple(bin_size) != self.bin_size:
            self.bin_size = tuple(bin_size)
            for name in list(self._helpers):
                self.plotter.remove_actor(self._helpers.pop(name), render=False)
        self.apply(self.settings)
        self.reset_camera()

    def helpers(self):
        """Names of the helpers shown: some of "plane", "lines", "cubes", "origin", "axes"."""
        return sorted(list(self._helpers) + (["axes"] if self._axes is not None else []))

    def set_camera(self, preset):
        """Look from a camera preset (CAMERAS: front, left, back, right, top, iso)."""
        camera_pose(preset, self.frame)
        self.camera = preset
        self.reset_camera()

    def reset_camera(self):
        """The camera preset's view: of the Kinect's percept (camera frame) or of grid G (model).

        The model frame's front view looks from above the Kinect's default
        set-up, close enough that the grid (2n bins wide) and a few layers
        fill the window; the camera frame's front view is the Kinect's own.
        """
        cam = self.plotter.camera
        position, focal, up = camera_pose(self.camera, self.frame)
        cam.focal_point = focal
        cam.position = position
        cam.up = up
        if self.frame == "camera":
            cam.view_angle = 2 * math.degrees(math.atan(240.0 / 591.04))
            cam.clipping_range = (50.0, 10000.0)
        else:
            cam.view_angle = 40.0
            cam.clipping_range = (10.0, 5000.0)

    # -- content -----------------------------------------------------------------
    def _replace(self, kind, mesh, **style):
        if self.actor is not None:
            self.plotter.remove_actor(self.actor, render=False)
        self.kind, self.mesh, self.actor = kind, mesh, None
        if mesh is not None:
            self.actor = self.plotter.add_mesh(mesh, name="content", reset_camera=False, **style)

    def show_cloud(self, xyz, rgb, octree_coords=None):
        """Draw a point cloud: xyz (n, 3) float32 mm, rgb (n, 3) uint8.

        ``octree_coords`` (default: frame == "model") undoes p1's y scale.
        Points are updated in place when the number drawn stays the same.
        """
        if octree_coords is None:
            octree_coords = self.frame == "model"
        xyz = np.asarray(xyz, np.float32).reshape(-1, 3)
        rgb = np.asarray(rgb, np.uint8).reshape(-1, 3)
        self._cloud = (xyz, rgb, octree_coords)
        n = len(xyz)
        limit = self.limit()
        if self._subset[:2] != (n, limit):
            self._subset = (n, limit, subset(n, limit))
        idx = self._subset[2]
        if idx is not None:
            xyz, rgb = xyz[idx], rgb[idx]
        pts = cloud_points(xyz, octree_coords)
        self.shown_points = len(pts)
        n_all = len(self._cloud[0])
        mean = tuple(int(v) for v in self._cloud[1].mean(axis=0)) if n_all else None
        drawn = f" ({len(pts)} drawn)" if len(pts) < n_all else ""
        where = "camera mm" if self.frame == "camera" else "model mm"
        self._set_counts([(f"{_many(n_all, 'point')}{drawn}, {where}", mean)])
        self._show_truth_outlines()
        if len(pts) == 0:
            self._replace("cloud", None)
            return
        if self.kind == "cloud" and self.mesh is not None and self.mesh.n_points == len(pts):
            self.mesh.points[...] = pts
            self.mesh.point_data["rgb"][...] = rgb
            self.mesh.GetPoints().Modified()
            self.mesh.GetPointData().GetArray("rgb").Modified()
            self.mesh.Modified()
            return
        if self.kind == "cloud" and self.mesh is not None:
            # Another number of points: new arrays into the same mesh, same actor.
            self.mesh.shallow_copy(cloud_mesh(pts, rgb))
            return
        self._replace("cloud", cloud_mesh(pts, rgb), scalars="rgb", rgb=True,
                      point_size=self.settings.point_size, lighting=False,
                      show_scalar_bar=False)

    def limit(self):
        """Points drawn at most now: the adaptive level of detail within the cap (0: all)."""
        if self._full or not self.lod:
            return self.max_points
        return min(self.lod, self.max_points) if self.max_points else self.lod

    def subsampled(self):
        """True when the cloud shown is a subset of what full detail would draw."""
        if self.kind != "cloud" or self._cloud is None:
            return False
        n = len(self._cloud[0])
        full = min(n, self.max_points) if self.max_points else n
        return self.shown_points < full

    def full_detail(self):
        """Redraw the last cloud with every point (up to the cap); True if that changed it."""
        if not self.subsampled():
            return False
        self._full = True
        try:
            self.show_cloud(*self._cloud)
        finally:
            self._full = False
        return True

    def adapt(self, seconds):
        """Take the time a live redraw of the cloud took; size the next subset to the budget."""
        if not self.budget or self.kind != "cloud" or not self.shown_points:
            return
        ratio = self.budget / max(seconds, 1e-6)
        if 0.85 <= ratio <= 1.15:
            return
        drawn = self.shown_points
        if ratio > 1 and drawn < self.lod:
            return                  # the whole cloud is drawn already: nothing to gain
        lod = int(drawn * min(max(ratio, 0.5), 1.25))
        cap = self.max_points or 10 ** 9
        self.lod = int(min(max(lod, MIN_POINTS), cap))

    def show_bins(self, bins, colours=None, size=None):
        """Draw bins as boxes (the octree view); colours: code -> rgb (octree settings)."""
        bins = list(bins)
        colours = colours or OctreeSettings().colours()
        mesh = cubes_mesh(bins, colours, size or self.bin_size)
        self._replace("bins", mesh, scalars="rgb", rgb=True, preference="cell",
                      show_edges=True, edge_color=[0.2, 0.2, 0.2], show_scalar_bar=False)
        self._set_counts([(_many(len(bins), "bin"), None)] + [
            (f"{COLOUR_NAMES[c]}: {n}", colours[c]) for c, n in _by_colour(bins)])
        self._show_truth_outlines()

    def show_blocks(self, blocks, colours=None):
        """Draw blocks as Duplo bricks on the grid surface.

        Against a known assembly (:meth:`set_truth`) the blocks it lacks are
        drawn as outlines in their colours and those it does not have get a
        magenta frame.
        """
        blocks = list(blocks)
        mesh = bricks_mesh(blocks, colours)
        self._replace("blocks", mesh, scalars="rgb", rgb=True, preference="cell",
                      smooth_shading=False, show_scalar_bar=False)
        colours = colours or BRICK_RGB
        lines = [(_many(len(blocks), "block"), None)]
        for c, n in _by_colour(blocks):
            kinds = sorted({b.kind for b in blocks if b.c == c})
            detail = ", ".join(f"{k} {sum(1 for b in blocks if b.c == c and b.kind == k)}" for k in kinds)
            lines.append((f"{COLOUR_NAMES[c]}: {n} ({detail})", colours[c]))
        if self.truth is None:
            self._set_overlays({})
            self._set_counts(lines)
            return
        scanned, truth = set(blocks), set(self.truth)
        missing = [b for b in self.truth if b not in scanned]
        extra = [b for b in blocks if b not in truth]
        self._set_overlays({"missing": outline_mesh(missing),
                            "extra": outline_mesh(extra, EXTRA_RGB, grow=1.5)})
        self._set_counts(lines[:1] + [
            (f"right: {len(blocks) - len(extra)} of {len(self.truth)} in {self.truth_name}", None),
            (f"missing: {len(missing)} (outlined in their colours)", None),
            (f"extra: {len(extra)} (magenta frame)", EXTRA_RGB if extra else None)])

    def set_truth(self, blocks, name="the truth"):
        """Compare what is shown with a known assembly (Blocks; ``name`` for the legend), or stop (None)."""
        self.truth = None if blocks is None else list(blocks)
        self.truth_name = name
        if self.truth is None:
            self._set_overlays({})

    def _show_truth_outlines(self):
        """For content that is not blocks (a cloud, bins): the truth's blocks as outlines."""
        if self.truth is None:
            self._set_overlays({})
            return
        if set(self._overlays) != {"truth"}:
            self._set_overlays({"truth": outline_mesh(self.truth)})
        self._counts.append((f"{self.truth_name}: {_many(len(self.truth), 'block')} (outlined)",
                             (120, 120, 120)))
        self._draw_legend()

    def _set_overlays(self, overlays):
        """Draw these outlines (name -> mesh, None for nothing) instead of the ones drawn."""
        for name in list(self._overlays):
            self.plotter.remove_actor(self._overlays.pop(name), render=False)
        for name, mesh in overlays.items():
            if mesh is not None:
                self._overlays[name] = self.plotter.add_mesh(
                    mesh, name=f"overlay-{name}", scalars="rgb", rgb=True, preference="cell",
                    style="wireframe", line_width=OUTLINE_WIDTH, lighting=False,
                    reset_camera=False, pickable=False, show_scalar_bar=False)

    def overlays(self):
        """Names of the truth outlines drawn: some of "missing", "extra", "truth"."""
        return sorted(self._overlays)

    # -- the legend ----------------------------------------------------------------
    def set_caption(self, text):
        """The legend's first line: what is shown (e.g. "s2", "p1 (point cloud)")."""
        self.caption = text
        self._draw_legend()

    def _set_counts(self, lines):
        self._counts = list(lines)
        self._draw_legend()

    def _draw_legend(self):
        """The legend in the upper right corner: caption, then the content's lines with colour chips."""
        from vtkmodules.vtkRenderingCore import vtkTextActor
        lines = ([(self.caption, None)] if self.caption else []) + self._counts
        if not self.settings.legend or self.kind is None and not self.caption:
            lines = []
        w, h = self.settings.width, self.settings.height
        dark = sum(self.settings.background) < 3 * 128
        key = (tuple(lines), w, h, dark)
        if key == self._legend_key:
            return
        self._legend_key = key
        for a in self._legend:
            self.plotter.renderer.RemoveActor(a)
        self._legend = []
        self.legend_lines = lines
        for i, (text, rgb) in enumerate(lines):
            y = h - 6 - (i + 1) * LEGEND_LINE
            label = vtkTextActor()
            label.SetInput(text)
            tp = label.GetTextProperty()
            tp.SetFontSize(LEGEND_FONT)
            tp.SetColor(*((0.95,) * 3 if dark else (0.05,) * 3))
            tp.SetJustificationToRight()
            label.SetDisplayPosition(w - 26, y)
            self.plotter.renderer.AddActor(label)
            self._legend.append(label)
            if rgb is not None:
                chip = vtkTextActor()
                chip.SetInput("   ")
                cp = chip.GetTextProperty()
                cp.SetFontSize(LEGEND_FONT)
                cp.SetBackgroundColor(*[c / 255.0 for c in rgb])
                cp.SetBackgroundOpacity(1.0)
                chip.SetDisplayPosition(w - 20, y)
                self.plotter.renderer.AddActor(chip)
                self._legend.append(chip)

    def clear(self):
        self._replace(None, None)
        self._set_overlays({})
        self._counts = []
        self._draw_legend()

    def message(self, text):
        """A line of text in the upper left corner (None removes it)."""
        if self._message is not None:
            self.plotter.remove_actor(self._message, render=False)
            self._message = None
        if text:
            bg = self.settings.background
            dark = sum(bg) < 3 * 128
            self._message = self.plotter.add_text(text, position="upper_left", font_size=10,
                                                  color="white" if dark else "black",
                                                  name="message", render=False)

    # -- output --------------------------------------------------------------------
    def render(self):
        if self.embedded:
            self.plotter.render()           # through its owner (a Qt widget repaints)
        else:
            self.plotter.ren_win.Render()

    def image(self):
        """Render and return the frame: (height, width, 3) uint8."""
        from vtkmodules.vtkRenderingCore import vtkWindowToImageFilter
        from vtkmodules.util.numpy_support import vtk_to_numpy
        self.render()
        f = vtkWindowToImageFilter()
        f.SetInput(self.plotter.ren_win)
        f.SetInputBufferTypeToRGB()
        f.ReadFrontBufferOff()
        f.Update()
        img = f.GetOutput()
        w, h, _ = img.GetDimensions()
        arr = vtk_to_numpy(img.GetPointData().GetScalars()).reshape(h, w, 3)
        return np.ascontiguousarray(arr[::-1])

    def save(self, path):
        """Render and write a PNG (atomically, duplog.files: a reader never sees half a file)."""
        from duplog.files import write_atomic
        write_atomic(path, png_bytes(self.image()))

    def project(self, xyz_model):
        """Pixels (n, 2) (column, row of image()) of model-mm points (n, 3), as drawn now."""
        pts = to_display(np.asarray(xyz_model, np.float64).reshape(-1, 3)).astype(np.float64)
        w, h = self.plotter.window_size
        ren = self.plotter.renderer
        m = ren.GetActiveCamera().GetCompositeProjectionTransformMatrix(w / h, -1, 1)
        mat = np.array([[m.GetElement(i, j) for j in range(4)] for i in range(4)])
        hom = np.concatenate([pts, np.ones((len(pts), 1))], axis=1) @ mat.T
        ndc = hom[:, :3] / hom[:, 3:4]
        col = (ndc[:, 0] + 1.0) / 2.0 * w
        row = (1.0 - (ndc[:, 1] + 1.0) / 2.0) * h
        return np.stack([col, row], axis=1)

    def close(self):
        self.plotter.close()


def _many(n, word):
    return f"{n} {word}{'' if n == 1 else 's'}"


def _by_colour(records):
    """(colour code, count) in the thesis's order r, g, b, y, for the colours present."""
    counts = {}
    for r in records:
        counts[r.c] = counts.get(r.c, 0) + 1
    return [(c, counts[c]) for c in COLOURS if c in counts]


def png_bytes(img):
    """(h, w, 3) uint8 -> the bytes of a PNG file, encoded in memory by VTK's writer."""
    from vtkmodules.vtkIOImage import vtkPNGWriter
    from vtkmodules.vtkCommonDataModel import vtkImageData
    from vtkmodules.util.numpy_support import numpy_to_vtk, vtk_to_numpy
    h, w, _ = img.shape
    data = vtkImageData()
    data.SetDimensions(w, h, 1)
    arr = numpy_to_vtk(np.ascontiguousarray(img[::-1]).reshape(-1, 3), deep=True)
    arr.SetNumberOfComponents(3)
    data.GetPointData().SetScalars(arr)
    writer = vtkPNGWriter()
    writer.WriteToMemoryOn()
    writer.SetInputData(data)
    writer.Write()
    out = vtk_to_numpy(writer.GetResult()).tobytes()
    if not out.startswith(b"\x89PNG"):
        from duplog.errors import ViewerError
        raise ViewerError("VTK's PNG writer made no PNG")
    return out
