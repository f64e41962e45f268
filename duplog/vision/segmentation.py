"""Step II: octree segmentation of the combined cloud into bins of grid G (thesis 4.2).

The combined cloud p1 is in *octree coordinates* (see :mod:`duplog.vision.integration`):
model coordinates in mm with y multiplied by ``Y_SCALE = DX / DY``, so that a
bin of the default octree settings is a cube of 15.85 mm.  A bin of settings
``o`` spans ``o.dx`` x ``o.dy * Y_SCALE`` x ``o.dz`` octree units; bin
(bx, bz, by) holds the points with ``floor(x / dx) = bx``, ``floor(z / dz) = bz``
and ``floor(y / (dy * Y_SCALE)) = by``.

A bin counts when it lies within CR1 (``-n <= bx, bz < n``, ``0 <= by < MAX_LAYERS``)
and holds at least ``t_minpoints`` points, of which at least ``t_minpoints / 4``
(UPPER_SHARE) lie in the top third of the bin (above 6.4 mm): the *stud rule*.
The studs rise 4.4 mm above a block's top face into the bin above; after the
push of step I's offsets (4 mm along the optical axis, so 1.5 mm down) their
points fill only the lowest 3 mm of that bin (plus noise), while a bin of a
block's own has face points over its whole height (or its top face, at 8 mm).
So studs never make a bin above a block, while every seen bin of a block
keeps its points; a calibration off by up to 3 mm in height is tolerated.

A bin's colour is that of its median point, the points ordered by the key
``r << 16 | g << 8 | b`` (the element of rank ``count // 2``, counting from
0).  Its qualitative colour follows o1's ``colour_rule``:

* ``chroma`` (the default, beyond the thesis): by what the room's light does
  not change.  The median colour is decoded to linear RGB and judged by its
  CIELAB hue and chroma at a fixed lightness (duplog.colour.chromaticity: a
  face in shadow or a brighter exposure scale R, G, B alike and keep both);
  brightness is handled apart.  A bin darker than ``t_dark`` (L*) or of less
  chroma than ``t_chroma`` (grey: the grid, the table, a highlight) has no
  colour; else it takes the qualitative colour whose hue (that of o1's colour)
  is nearest, in units of that colour's hue ``spread`` plus LIGHT_SPREAD,
  unless even that one is more than ``t_hue`` degrees away.
* ``rgb`` (the thesis, 4.2.1): the qualitative colour at the smallest squared
  RGB distance; a bin farther than ``t_color`` from every one is left out.

Numpy binning, not an octree: the leaves of an octree of depth k over a cube
of 2^k bins are exactly these bins, and a flat bin index is all step II needs
(``bench/vision.py`` measures both ways).  The median is exact without
sorting the cloud: a 256-way histogram per bin finds the median's red value,
then its green value among the points of that red, then its blue value.
"""

import warnings
from dataclasses import dataclass

import numpy as np

from duplog.cloud import check_cloud, drop_nan, require_points
from duplog.colour import hue_difference, lightness, srgb8_chromaticity
from duplog.errors import EmptyCloudError, NotInGridError
from duplog.grid import Y_SCALE
from duplog.representation import Bin, order_key
from duplog.settings import OctreeSettings

# Bins at or above this bin layer are not considered (all nine blocks stacked
# are 18 bins high).
MAX_LAYERS = 32

# Points per chunk of the bin computation (its temporaries stay in the cache).
CHUNK = 16384

# The stud rule: a bin is split in y into SUBS parts, and needs UPPER_SHARE
# of t_minpoints in its top part.
SUBS = 3
UPPER_SHARE = 0.25


def upper_min(octree):
    """Points a bin needs in its top part (the stud rule): UPPER_SHARE * t_minpoints."""
    return int(np.ceil(UPPER_SHARE * octree.t_minpoints))


@dataclass(frozen=True)
class Segmentation:
    """Step II's result in arrays, for the tools, the viewer and colorpick.

    keys: (m, 3) int32 bins (bx, bz, by) that count (t_minpoints, stud rule).
    counts: (m,) int64 points per bin.
    median: (m, 3) uint8 colour of each bin's median point.
    codes: (m,) '<U1' qualitative colour, '' where none is within t_color.
    inside: points that fell in any bin inside the bounds (before t_minpoints).
    dropped_nan: points dropped for NaN coordinates.
    """

    keys: np.ndarray
    counts: np.ndarray
    median: np.ndarray
    codes: np.ndarray
    inside: int
    dropped_nan: int

    def bins(self):
        """The coloured bins as Bin records, in the representations' order (order_key)."""
        out = [Bin(int(x), int(z), int(y), str(c))
               for (x, z, y), c in zip(self.keys.tolist(), self.codes.tolist()) if c]
        out.sort(key=order_key)
        return out


def _grid_shape(octree):
    """Extended grid: (2n + 2) x (2n + 2) x (MAX_LAYERS + 2) cells, a border of one cell
    on every side collecting the points outside the bounds."""
    we = 2 * octree.n + 2
    return we, MAX_LAYERS + 2


def cell_index(xyz, octree, y_scale=Y_SCALE):
    """Sub-cell of the extended grid per point: (n,) intp.

    xyz: (n, 3) float32 octree coordinates.  Each cell of the extended grid
    is split in y into SUBS parts: sub-cell = cell * SUBS + part (0 the
    lowest), where cell = (bx + n + 1) * WE * LE + (bz + n + 1) * LE + (by + 1),
    WE = 2n + 2, LE = MAX_LAYERS + 2.  Points outside CR1, below y = 0 or
    above MAX_LAYERS are clamped into the border, so every point gets a valid
    index and no mask is needed.
    """
    we, le = _grid_shape(octree)
    inv = np.array([1.0 / octree.dx, SUBS / (octree.dy * y_scale), 1.0 / octree.dz], np.float32)
    off = np.array([octree.n + 1, SUBS, octree.n + 1], np.float32)
    # Just below the upper border's top, so that truncation stays in the border.
    hi = np.array([we, SUBS * le, we], np.float32) - np.float32(0.5)
    w = np.array([we * SUBS * le, 1, SUBS * le], np.float32)
    n = len(xyz)
    out = np.empty(n, np.intp)
    flat = np.ascontiguousarray(xyz).reshape(-1)
    # In chunks whose temporaries stay in the cache, on the flat (3n,) array
    # with the per-axis constants tiled: numpy broadcasts a (3,) operand over
    # (n, 3) one row at a time, several times slower than flat operands.
    c = min(n, CHUNK)
    it, ot, ht = np.tile(inv, c), np.tile(off, c), np.tile(hi, c)
    buf = np.empty(3 * c, np.float32)
    cell = np.empty(c, np.float32)
    for s in range(0, n, c):
        e = min(s + c, n)
        m = 3 * (e - s)
        f = buf[:m]
        np.multiply(flat[3 * s:3 * e], it[:m], out=f)
        np.add(f, ot[:m], out=f)
        # Clamped to [0, border]; then truncation is floor (all values >= 0).
        np.maximum(f, np.float32(0), out=f)
        np.minimum(f, ht[:m], out=f)
        np.trunc(f, out=f)
        np.matmul(f.reshape(-1, 3), w, out=cell[:e - s])
        out[s:e] = cell[:e - s]
    return out


def _interior(octree):
    """(cells,) bool: the cells of the extended grid inside the bounds."""
    we, le = _grid_shape(octree)
    inside = np.zeros((we, we, le), bool)
    inside[1:-1, 1:-1, 1:-1] = True
    return inside.ravel()


def _cell_bins(cells, octree):
    """Extended-grid cells -> (m, 3) int32 bins (bx, bz, by)."""
    we, le = _grid_shape(octree)
    bx = cells // (we * le) - octree.n - 1
    bz = (cells // le) % we - octree.n - 1
    by = cells % le - 1
    return np.stack([bx, bz, by], axis=1).astype(np.int32)


def _select_rank(hist, rank):
    """Per row, the value whose cumulative count first exceeds rank, and the rank within it."""
    cum = np.cumsum(hist, axis=1)
    val = np.argmax(cum > rank[:, None], axis=1)
    rows = np.arange(len(hist))
    return val, rank - (cum[rows, val] - hist[rows, val])


def _median_in_cells(sub, rgb, ncell, tmin, tupper, interior):
    """Counts and key-median colours per kept cell, in three histogram passes.

    sub: (k,) intp sub-cell per point (cell * SUBS + part).  A cell is
    kept when it is interior, holds >= tmin points and >= tupper of them in
    its top part.  The key r<<16|g<<8|b orders points lexicographically by
    (r, g, b): the median's r comes from a 256-bin histogram of r per kept cell,
    its g from a histogram of g among the cell's points of that r, its b
    likewise.  Returns (kept cells (m,), counts (m,), median (m, 3) uint8,
    points inside the bounds).
    """
    parts = np.bincount(sub, minlength=SUBS * ncell).reshape(ncell, SUBS)
    counts_all = parts.sum(axis=1)
    inside = int(counts_all[interior].sum())
    kept = np.flatnonzero((counts_all >= tmin) & (parts[:, -1] >= tupper) & interior)
    m = len(kept)
    counts = counts_all[kept]
    median = np.zeros((m, 3), np.uint8)
    if m == 0:
        return kept, counts, median, inside
    # Group of each point: 1 + its kept cell's index, 0 for the rest (a
    # small table gathered per point, so the histograms are small too).
    lut = np.zeros(SUBS * ncell, np.intp)
    for j in range(SUBS):
        lut[SUBS * kept + j] = np.arange(1, m + 1)
    gid = lut[sub]
    r = np.ascontiguousarray(rgb[:, 0])
    hist = np.bincount(gid * 256 + r, minlength=(m + 1) * 256).reshape(m + 1, 256)[1:]
    val, rank = _select_rank(hist, counts // 2)
    median[:, 0] = val
    # The points of a kept cell whose red is the cell's median red.
    want = np.full(m + 1, -1, np.int16)
    want[1:] = val
    sel = np.flatnonzero(want[gid] == r)
    gid = gid[sel] - 1
    for ch in (1, 2):
        c = rgb[sel, ch]
        h = np.bincount(gid * 256 + c, minlength=m * 256).reshape(m, 256)
        val, rank = _select_rank(h, rank)
        median[:, ch] = val
        if ch == 1:
            keep = val[gid] == c
            sel, gid = sel[keep], gid[keep]
    return kept, counts, median, inside


# The chroma rule adds this to every colour's hue spread (degrees): a pick made
# under one light must hold under another, whose white balance is off by up to
# 15 % per channel (yellow's hue moves by up to about 15 degrees).
LIGHT_SPREAD = 8.0


def qualitative(median, octree):
    """(m, 3) uint8 colours -> (m,) '<U1' qualitative colour by o1's colour_rule, '' for none."""
    if octree.colour_rule == "rgb":
        return nearest_rgb(median, octree)
    return nearest_hue(median, octree)


def nearest_rgb(median, octree):
    """The thesis's rule: nearest qualitative colour by squared RGB distance, '' beyond t_color."""
    table = octree.colours()
    codes = np.array(list(table), dtype="<U1")
    ref = np.array([table[c] for c in codes], np.int64)
    d = ((median.astype(np.int64)[:, None, :] - ref[None, :, :]) ** 2).sum(axis=2)
    best = np.argmin(d, axis=1) if len(median) else np.zeros(0, np.intp)
    out = codes[best] if len(median) else np.zeros(0, "<U1")
    far = d[np.arange(len(median)), best] > octree.t_color
    out = out.copy()
    out[far] = ""
    return out


def hue_distances(hue, octree):
    """(m,) hues (deg) -> (codes (k,), |hue difference| (m, k) deg, in spreads (m, k))."""
    table = octree.colours()
    codes = np.array(list(table), dtype="<U1")
    centre, _, _ = srgb8_chromaticity(np.array([table[c] for c in codes]))
    spread = np.array([octree.spreads()[c] for c in codes], np.float64) + LIGHT_SPREAD
    d = np.abs(hue_difference(np.asarray(hue)[:, None], centre[None, :]))
    return codes, d, d / spread[None, :]


def nearest_hue(median, octree):
    """The chroma rule (see the module): (m, 3) uint8 -> (m,) '<U1', '' for grey, dark or far."""
    if len(median) == 0:
        return np.zeros(0, "<U1")
    hue, chroma, y = srgb8_chromaticity(median)
    codes, d, z = hue_distances(hue, octree)
    best = np.argmin(z, axis=1)
    rows = np.arange(len(median))
    out = codes[best].copy()
    out[(chroma < octree.t_chroma) | (lightness(y) < octree.t_dark) | (d[rows, best] > octree.t_hue)] = ""
    return out


def segment_arrays(xyz, rgb, octree=None, y_scale=Y_SCALE, require_inside=True, stud_rule=True):
    """Step II in arrays: a cloud in octree coordinates -> Segmentation.

    xyz: (n, 3) float32 octree coordinates (p1); rgb: (n, 3) uint8.
    Raises EmptyCloudError for an empty cloud, NotInGridError when no point
    lies inside grid G (with ``require_inside``).  NaN points are dropped
    (counted in ``dropped_nan``).  Without ``stud_rule`` a bin needs only
    t_minpoints points.
    """
    octree = octree or OctreeSettings()
    xyz, rgb = check_cloud(xyz, rgb, "the cloud", allow_nan=True)
    require_points(xyz)
    xyz, rgb, dropped = drop_nan(xyz, rgb)
    if len(xyz) == 0:
        raise EmptyCloudError(f"the cloud holds only NaN points ({dropped}): capture again")
    sub = cell_index(xyz, octree, y_scale)
    we, le = _grid_shape(octree)
    kept, counts, median, inside = _median_in_cells(
        sub, rgb, we * we * le, octree.t_minpoints, upper_min(octree) if stud_rule else 0, _interior(octree))
    if inside == 0 and require_inside:
        raise NotInGridError(
            "no point of the cloud lies inside grid G: calibrate the camera "
            "(tools/calibrate) or check the capture settings (tilt, ox, oy, oz)")
    keys = _cell_bins(kept, octree)
    return Segmentation(keys, counts.astype(np.int64), median, qualitative(median, octree),
                        inside, dropped)


def segment(xyz, rgb, octree=None, y_scale=Y_SCALE):
    """Step II: a cloud in octree coordinates -> list of Bin (the bin representation).

    xyz: (n, 3) float32 octree coordinates (p1, mm with y scaled by Y_SCALE);
    rgb: (n, 3) uint8; octree: OctreeSettings (o1; defaults when None).
    NaN points are dropped with a warning; an empty cloud or one with no point
    inside grid G raises a VisionError.
    """
    seg = segment_arrays(xyz, rgb, octree, y_scale)
    if seg.dropped_nan:
        warnings.warn(f"dropped {seg.dropped_nan} points with NaN coordinates", stacklevel=2)
    return seg.bins()


def median_colour(rgb):
    """The colour of the median point of a set of points by key r<<16|g<<8|b; (3,) uint8."""
    rgb = np.asarray(rgb, np.uint8)
    if len(rgb) == 0:
        raise EmptyCloudError("no points to take a colour from")
    sub = np.full(len(rgb), SUBS - 1, np.intp)
    _, _, median, _ = _median_in_cells(sub, rgb, 1, 1, 0, np.ones(1, bool))
    return median[0]
