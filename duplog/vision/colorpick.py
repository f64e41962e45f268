"""Colour calibration: learn a colour from the blocks in view (thesis 4.2.1, 7.2.3).

The user puts one or more blocks of one colour on the grid surface and
captures a percept.  The percept is aligned like a front view (step I), so
the table and the grid surface fall below y = 0 and are dropped, and only
points inside grid G (CR1) remain; these are segmented like step II (bins of
at least t_minpoints points, each with its median colour).

Each bin is named by its *family*: step II's chroma rule with the default
colours (OctreeSettings()), which hold under the room light's range
(docs/design.md 8), or grey.  A pick is refused (ColourPickError, one line)
when no bin is of the colour asked for (nothing of it in view, or only the
grid and the table: grey), when the bins of other colours are more than
MIXED_SHARE of the coloured ones (several colours in view), when the learned
colour itself is not of the family, or when its bins' hues spread more than
MAX_SPREAD degrees; ``force`` takes it anyway.  What is learned: the centre,
the per-channel median of the family's bin colours (the statistic step II
compares), and the spread, the robust standard deviation (1.4826 median
absolute deviation) of their hues about the centre's hue, in degrees.

:func:`pick_colour` returns the Pick; :func:`store_colour` puts it into
octree settings as one qualitative colour and its spread.
"""

from collections import Counter
from dataclasses import dataclass, field

import numpy as np

from duplog.colour import hue_difference, srgb8_chromaticity
from duplog.errors import ColourPickError, VisionError
from duplog.grid import COLOUR_NAMES, COLOURS
from duplog.settings import COLOUR_FIELDS, CaptureSettings, OctreeSettings
from duplog.vision.integration import align
from duplog.vision.segmentation import nearest_hue, segment_arrays

# More than this share of the coloured bins of other colours: several colours in view.
MIXED_SHARE = 0.25
# A spread of the bins' hues above this (degrees): not one colour (one colour
# stays under 8 in the simulator's rooms; red beside yellow gives 25 and more).
MAX_SPREAD = 15


@dataclass(frozen=True)
class Pick:
    """A picked colour: rgb (r, g, b) ints, its hue (deg) and hue spread (deg), the bins and
    points it was learned from, the families of all bins in view (code or "" for grey ->
    count), and why it would have been refused (empty if not; set only with force)."""

    rgb: tuple
    hue: float
    spread: int
    bins: int
    points: int
    families: dict = field(default_factory=dict)
    forced: str = ""


def families(median, octree=None):
    """(m, 3) uint8 bin colours -> (m,) '<U1' family: the default colours' chroma rule, '' grey."""
    base = OctreeSettings()
    if octree is not None:
        base = base.with_changes(t_chroma=octree.t_chroma, t_dark=octree.t_dark)
    return nearest_hue(np.asarray(median, np.uint8), base)


def describe_families(counts):
    """{code: n} -> 'red 12, grey 3' (most first)."""
    return ", ".join(f"{COLOUR_NAMES.get(c, 'grey')} {n}" for c, n in counts.most_common())


def pick_colour(xyz, rgb, capture=None, octree=None, view="f", code=None, force=False):
    """Learn colour ``code`` from the blocks in a percept: -> Pick.

    xyz: (n, 3) camera coordinates, mm; rgb: (n, 3) uint8; capture:
    CaptureSettings (f1) to align it; octree: OctreeSettings (o1) for the
    bins and t_minpoints; code: "r", "g", "b" or "y" (None: learn whatever
    is in view, unchecked).  Raises NotInGridError when no point falls inside
    grid G (not calibrated), VisionError when no bin holds enough points (no
    block in view) and ColourPickError as the module says (unless ``force``).
    """
    capture = capture or CaptureSettings()
    octree = octree or OctreeSettings()
    p, c = align(xyz, rgb, capture, view)
    seg = segment_arrays(p, c, octree)
    if len(seg.keys) == 0:
        raise VisionError(
            f"no block in view: no bin inside grid G holds {octree.t_minpoints} points; "
            f"put blocks of the colour on the grid surface and capture again")
    fam = families(seg.median, octree)
    counts = Counter(fam.tolist())
    name = COLOUR_NAMES.get(code, "the colour")
    refusal = ""
    use = np.ones(len(fam), bool) if code is None else fam == code
    if code is not None:
        coloured = sum(n for c_, n in counts.items() if c_)
        if not use.any():
            what = "only grey (the grid, the table)" if not coloured else describe_families(counts)
            refusal = (f"nothing {name} in view: the bins are {what}: put {name} blocks on the "
                       f"grid surface and capture again")
        elif coloured - counts[code] > MIXED_SHARE * coloured:
            refusal = (f"several colours in view ({describe_families(counts)}): leave only "
                       f"{name} blocks on the grid and capture again")
    if refusal and not force:
        raise ColourPickError(refusal + " (--force to pick anyway)")
    if not use.any():
        use = np.ones(len(fam), bool)
    med = seg.median[use]
    colour = tuple(int(round(v)) for v in np.median(med.astype(np.float64), axis=0))
    hue, _, _ = srgb8_chromaticity(np.array(colour))
    hues, _, _ = srgb8_chromaticity(med)
    spread = float(1.4826 * np.median(np.abs(hue_difference(hues, hue))))
    if code is not None and not refusal:
        own = families(np.array([colour]), octree)[0]
        if own != code:
            refusal = (f"the colour in view ({','.join(map(str, colour))}) is "
                       f"{COLOUR_NAMES.get(own, 'grey')}, not {name}")
        elif spread > MAX_SPREAD:
            refusal = (f"the {name} bins' hues spread {spread:.0f} degrees (more than "
                       f"{MAX_SPREAD}): several colours or mixed light; capture again")
        if refusal and not force:
            raise ColourPickError(refusal + " (--force to pick anyway)")
    return Pick(colour, float(hue), max(1, int(round(spread))), int(use.sum()),
                int(seg.counts[use].sum()), dict(counts), refusal)


def check_code(code):
    if code not in COLOURS:
        raise VisionError(
            f"unknown qualitative colour {code!r}: use one of {', '.join(COLOURS)} "
            f"({', '.join(COLOUR_NAMES[c] for c in COLOURS)})")
    return code


def store_colour(octree, code, colour, spread=None):
    """A copy of octree settings with qualitative colour ``code`` set to ``colour`` (and its
    hue spread, degrees, clipped to the field's range, if given)."""
    changes = {COLOUR_FIELDS[check_code(code)]: tuple(int(v) for v in colour)}
    if spread is not None:
        s = list(octree.spread)
        s[COLOURS.index(code)] = int(min(max(round(spread), 1), 90))
        changes["spread"] = tuple(s)
    return octree.with_changes(**changes)


def read_as(octree, code, colour):
    """What step II's rule of ``octree`` names ``colour`` ('' for none): a check after a pick."""
    from duplog.vision.segmentation import qualitative
    return str(qualitative(np.array([colour], np.uint8), octree)[0])
