"""The simulator as a capture source: ``sim``, ``sim:demo``, ``sim:FILE[;FIELD=VALUE...]``.

A ``sim:FILE`` source watches its file: when the file's modification time,
size or inode change, the next frame re-reads it and renders the new
assembly (so a live scan can be tested by editing the file).  A file that no
longer reads or parses leaves the last assembly in view and says why in
``SimSource.problem`` until it reads again.
"""

import os
import time

from duplog.errors import DuplogError, FileFormatError, RepresentationError, UsageError, ValidationError
from duplog.grid import N, check_view
from duplog.sim.options import SimOptions
from duplog.sim.render import JITTER_VARIANTS, Simulator

# An assembly file is a few kilobytes of facts (a full grid of 2x2 blocks: about 20 kB).
ASSEMBLY_MAX = 1 << 20


def load_assembly(spec):
    """Blocks of a sim source's assembly: "" or "demo" -> the demo, else a file of facts
    (a regular file of at most ASSEMBLY_MAX bytes: a FIFO or a device is refused unread)."""
    from duplog.representation import parse_blocks
    if spec in ("", "demo"):
        from duplog.sim.demo import demo_blocks
        return demo_blocks()
    from duplog.files import read_capped
    try:
        text = read_capped(spec, ASSEMBLY_MAX, "an assembly file (sim:FILE)").decode("utf-8")
    except FileFormatError as exc:
        raise FileFormatError(f"{exc}: use sim:demo or sim:FILE with d22/d24/d42 facts") from None
    except UnicodeDecodeError:
        raise FileFormatError(f"assembly file {spec} is not text: write d22/d24/d42 facts") from None
    try:
        return parse_blocks(text, n=N)
    except RepresentationError as exc:
        raise type(exc)(f"assembly file {spec}: {exc}") from None


def parse_options(assignments, base=None):
    """SimOptions from ``FIELD=VALUE`` texts (``preset=NAME`` picks the base preset first)."""
    opts = SimOptions() if base is None else base
    rest = []
    for text in assignments:
        text = text.strip()
        if not text:
            continue
        key, eq, value = text.partition("=")
        if key.strip() == "preset" and eq:
            opts = SimOptions.preset(value.strip(), seed=opts.seed)
        else:
            rest.append(text)
    for text in rest:
        opts = opts.set_text(text)
    return opts


def read_spec(source, options=None):
    """A simulator source string ``sim[:ASSEMBLY][;FIELD=VALUE...]`` -> (blocks, SimOptions).

    Reads and checks the assembly file and the options (``options``, if
    given, is the base) without rendering anything.
    """
    kind, _, rest = str(source).partition(":")
    if kind != "sim":
        raise UsageError(f"{source!r} is not a simulator source: use sim:demo or sim:FILE")
    spec, *fields = rest.split(";")
    return load_assembly(spec), parse_options(fields, options)


_ONE_SHOT = {}


def one_shot_simulator(blocks, options):
    """The Simulator of (blocks, options) that this process's one-shot sources share.

    A scan's four captures then build one scene and its caches, not four (the
    frames are the same: a Simulator's frames do not depend on what it rendered
    before).  Only the last assembly's is held.
    """
    key = (tuple(blocks), options)
    sim = _ONE_SHOT.get(key)
    if sim is None:
        _ONE_SHOT.clear()
        sim = _ONE_SHOT[key] = Simulator(key[0], options)
    return sim


def _stamp(path):
    """What tells a changed file: (mtime ns, size, inode), or None when it cannot be read."""
    try:
        st = os.stat(path)
    except OSError:
        return None
    return (st.st_mtime_ns, st.st_size, st.st_ino)


class SimSource:
    """A capture source of simulated frames (``sim``, ``sim:demo``, ``sim:FILE``).

    ``frame()`` returns the next Frame of the current ``view`` (noise re-drawn
    per frame), paced to at most ``fps`` frames per second like a live
    Kinect; ``close()`` ends it.  The view may be changed between frames.
    ``path``: the assembly file to watch (re-read when it changes), or None.
    ``keep``: frames are kept between processes (duplog.sim.kept), and the
    scene is built only when a frame is not kept (a one-shot capture).
    """

    kind = "sim"

    def __init__(self, blocks, options=None, view="f", fps=30.0, path=None, keep=False):
        if not (0 < fps <= 1000):
            raise ValidationError(f"frame rate {fps} is out of range: use 0 < fps <= 1000")
        check_view(view)
        self.keep = keep
        self.blocks = tuple(blocks)
        self.options = SimOptions() if options is None else options
        self._simulator = None if keep else Simulator(self.blocks, self.options)
        self.view = view
        self.fps = float(fps)
        self.count = 0
        self._next = None
        self.closed = False
        self.path = path
        self.problem = None
        self.reloads = 0
        self._stamp = _stamp(path) if path else None
        self._scene, self._fresh = None, 0      # (assembly reloads, view) rendered, frames of it

    @property
    def simulator(self):
        """The Simulator of the current assembly (built on first use when frames are kept, and
        shared with the process's next one-shot source of the same assembly and options)."""
        if self._simulator is None:
            self._simulator = one_shot_simulator(self.blocks, self.options)
        return self._simulator

    @classmethod
    def from_spec(cls, source, options=None, **kw):
        """From a capture source string: ``sim[:ASSEMBLY][;FIELD=VALUE...]``.

        ASSEMBLY is ``demo`` (the default) or a file of facts; the fields set
        SimOptions (``preset=hard`` first picks a preset): ``sim:demo;seed=3``,
        ``sim:tower.pl;preset=hard;noise=2``.  ``options``, if given, is the base.
        """
        blocks, opts = read_spec(source, options)
        spec = str(source).partition(":")[2].split(";")[0]
        return cls(blocks, opts, path=None if spec in ("", "demo") else spec, **kw)

    @classmethod
    def from_settings(cls, capture, options=None, **kw):
        """From CaptureSettings whose source is sim[:ASSEMBLY]."""
        return cls.from_spec(capture.source, options, **kw)

    def frame(self):
        """The next simulated Frame (blocks until its time at ``fps``)."""
        if self.closed:
            raise UsageError("the simulator source is closed: open a new one")
        now = time.monotonic()
        if self._next is not None and now < self._next:
            time.sleep(self._next - now)
            now = self._next
        self._next = now + 1.0 / self.fps
        if self.path is not None:
            self._watch()
        view = check_view(self.view)
        if (self.reloads, view) != self._scene:
            self._scene, self._fresh = (self.reloads, view), 0
        # A new assembly or view: its first frames hold to one ray-jitter variant (one ray
        # cast, not four, before a window of frames of it is there); then they cycle.
        variant = 0 if self._fresh < JITTER_VARIANTS else None
        if self.keep:
            from duplog.sim import kept
            f = kept.render(self.blocks, self.options, view, self.count, variant=variant,
                            simulator=lambda: self.simulator)
        else:
            f = self.simulator.render(view, self.count, variant=variant)
        self._fresh += 1
        self.count += 1
        return f

    def _watch(self):
        """Re-read the assembly file if it changed since it was last read."""
        stamp = _stamp(self.path)
        if stamp == self._stamp:
            return
        self._stamp = stamp
        try:
            blocks = load_assembly(self.path)
        except DuplogError as exc:
            self.problem = f"{exc} (the last assembly stays in view)"
            return
        self.blocks = tuple(blocks)
        self._simulator = None if self.keep else Simulator(self.blocks, self.options)
        self.problem = None
        self.reloads += 1

    def close(self):
        self.closed = True

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
        return False
