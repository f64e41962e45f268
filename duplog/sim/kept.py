"""Simulated frames kept between processes: a per-user cache of what the simulator rendered.

A rendered Frame is a function of the assembly, the SimOptions, the view,
the frame number, the placement and the ray-jitter variant, and of the code
that renders it: the simulator's modules (every ``duplog/sim/*.py``, so a
change of its light or noise counts), the DupLog modules they use, the
LDraw meshes, and the versions of numpy and embreex (which casts the rays).
The key of a kept frame is a digest of all of these, so a frame is only
ever read for exactly what would render it again.

Where: ``frames/`` in the per-user cache directory of the logic store
(``$DUPLOG_CACHE``, ``off`` turns both off; else ``$XDG_CACHE_HOME/duplog``
or ``~/.cache/duplog``), a directory only this user may use (0700, checked
as the logic store checks its own).  One file a frame, ``<key>.frame``: a
JSON header line, then the depth (uint16) and RGB (uint8) bytes: reading one
runs no code (no pickle).  A file that is not this user's regular file
without group or other permissions (they are written 0600), or whose header or size does not match, is not read (the frame is
rendered again).  At most MAX_FRAMES files are kept (about 1.5 MB each), the
oldest removed first.  Used by one-shot captures of a simulator source and
the demo's calibration percept (``tools/scan --demo`` renders nothing the
second time); streaming sources (a live scan) do not keep their frames.
"""

import functools
import hashlib
import json
import os

from duplog.files import digest_files, kept_directory, read_kept, write_kept

# Frames kept at most (each 480 x 640 x 5 bytes and a header line).
MAX_FRAMES = 20
FORMAT = "duplog-frame-1"
# DupLog modules the simulator renders with, besides duplog/sim itself.
_USED = ("bricks.py", "grid.py", "settings.py", "representation.py", "errors.py", "kinect/camera.py")
_ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def code_files():
    """The files whose content a rendered frame depends on: duplog/sim/*.py, the modules
    it uses, the LDraw meshes."""
    from duplog.bricks import LDRAW_DIR

    sim = os.path.join(_ROOT, "sim")
    paths = sorted(os.path.join(sim, n) for n in os.listdir(sim) if n.endswith(".py"))
    paths += [os.path.join(_ROOT, p) for p in _USED]
    if os.path.isdir(LDRAW_DIR):
        paths += sorted(os.path.join(LDRAW_DIR, n) for n in os.listdir(LDRAW_DIR))
    return paths


def package_versions(*dists):
    """The installed versions of distributions ("-" for one that is not installed)."""
    import importlib.metadata
    out = []
    for dist in dists:
        try:
            out.append(importlib.metadata.version(dist))
        except importlib.metadata.PackageNotFoundError:
            out.append("-")
    return " ".join(out)


@functools.lru_cache(maxsize=1)
def code_digest():
    """A digest of the code and data a frame is rendered with (see the module docstring)."""
    return digest_files(code_files(), FORMAT, package_versions("numpy", "embreex"))


def frame_key(blocks, options, view, number, placement=True, variant=None):
    """The key of one rendered frame: a hex digest of everything it is rendered from."""
    what = [code_digest(), sorted(b.fact() for b in blocks), options.to_dict(), view, int(number),
            bool(placement), variant]
    return hashlib.sha256(json.dumps(what, sort_keys=True).encode()).hexdigest()[:40]


def render(blocks, options, view, number=0, placement=True, variant=None, simulator=None):
    """The Frame the simulator renders for these arguments: kept, else rendered and kept.

    ``simulator``: a callable returning the Simulator of (blocks, options) to
    render with when the frame is not kept (default: a new one), so that a
    frame that is kept costs no scene (nor embreex's import).
    """
    d = kept_directory("frames")
    key = frame_key(blocks, options, view, number, placement, variant)
    got = _frame(read_kept(d, key + ".frame", 1 << 22), key) if d else None
    if got is not None:
        return got
    if simulator is None:
        from duplog.sim.render import Simulator
        sim = Simulator(blocks, options)
    else:
        sim = simulator()
    f = sim.render(view, number, placement=placement, variant=variant)
    if d:
        head = json.dumps({"format": FORMAT, "key": key, "tilt": f.tilt, "timestamp": f.timestamp,
                           "accel": None if f.accel is None else [int(a) for a in f.accel]})
        write_kept(d, key + ".frame", [head.encode() + b"\n", f.depth.astype("<u2").tobytes(), f.rgb.tobytes()],
                   MAX_FRAMES)
    return f


def calibration():
    """The simulated calibration percept (duplog.sim.render.simulate_calibration with its defaults), kept."""
    from duplog.sim.options import SimOptions
    from duplog.sim.render import calibration_blocks
    return render(calibration_blocks(), SimOptions(), "f", 0, placement=False)


def _frame(data, key):
    """The Frame of a kept file's bytes, or None when they are not a whole frame of ``key``."""
    import numpy as np

    from duplog.kinect.camera import HEIGHT, WIDTH, Frame
    if data is None:
        return None
    end = data.find(b"\n")
    npix = HEIGHT * WIDTH
    if end < 0 or len(data) != end + 1 + npix * 5:
        return None
    try:
        head = json.loads(data[:end])
        if head.get("format") != FORMAT or head.get("key") != key:
            return None
        body = memoryview(data)[end + 1:]
        depth = np.frombuffer(body[:npix * 2], "<u2").reshape(HEIGHT, WIDTH).astype(np.uint16)
        rgb = np.frombuffer(body[npix * 2:], np.uint8).reshape(HEIGHT, WIDTH, 3).copy()
        accel = head["accel"]
        return Frame(depth=depth, rgb=rgb, accel=None if accel is None else tuple(accel),
                     tilt=head["tilt"], timestamp=head["timestamp"])
    except (ValueError, KeyError, TypeError, AttributeError):
        return None
