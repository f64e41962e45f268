"""Simulated scans for the vision tests (steps I and II), cached per session.

The capture engineer's simulator (duplog.kinect.simulator) renders the frames;
duplog.kinect.camera turns them into percepts in camera coordinates, as fnect
does.  ``bin_scores`` rates found bins against the assembly.
"""

from functools import lru_cache

from duplog.kinect.camera import frame_points
from duplog.kinect.simulator import SimOptions, Simulator, simulate_calibration
from duplog.representation import occupied_bins, parse_blocks
from duplog.visibility import visibility


def options(preset="default", **changes):
    return SimOptions.preset(preset, **changes)


@lru_cache(maxsize=16)
def _scan(assembly, preset, items):
    opt = SimOptions.preset(preset, **dict(items))
    blocks = parse_blocks(assembly)
    frames = Simulator(blocks, opt).scan()
    views = {v: frame_points(f.depth, f.rgb) for v, f in frames.items()}
    return views, opt


def sim_scan(assembly, preset="default", **changes):
    """(views: view -> (xyz camera mm, rgb), SimOptions) of an assembly (facts text)."""
    return _scan(assembly, preset, tuple(sorted(changes.items())))


@lru_cache(maxsize=8)
def _calibration(preset, colour, items):
    opt = SimOptions.preset(preset, **dict(items))
    f = simulate_calibration(opt, colour)
    return frame_points(f.depth, f.rgb), opt


def sim_calibration(preset="default", colour="r", **changes):
    """((xyz, rgb) of a calibration percept, SimOptions)."""
    return _calibration(preset, colour, tuple(sorted(changes.items())))


def visible_bins(blocks):
    return visibility(blocks).visible_bins()


def bin_scores(bins, blocks, visible=None):
    """(precision, recall, colour accuracy) of found Bin records against an assembly.

    A found bin is right when some block occupies it (hidden bins count as
    right too); recall is over the visible bins (duplog.visibility: a face at
    least half seen); colour accuracy over the right bins.
    """
    visible = visible_bins(blocks) if visible is None else visible
    occ = occupied_bins(blocks)
    found = {(b.x, b.z, b.y): b.c for b in bins}
    tp = [k for k in found if k in occ]
    precision = len(tp) / len(found) if found else 0.0
    recall = len(set(found) & set(visible)) / len(visible) if visible else 1.0
    colour = sum(found[k] == occ[k] for k in tp) / len(tp) if tp else 0.0
    return precision, recall, colour
