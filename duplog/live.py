"""Live interpretation: the assembly representation follows the desk while the camera runs.

``LiveScan(reg, capture="f1").run()`` is ``tools/scan --live``:

* a reader thread takes frames from the capture settings' source (a live
  Kinect, a replay that loops, the simulator; ``source=`` overrides it) and
  keeps the newest ``window`` frames of the view in front of the camera;
* the main thread interprets again and again, at most ``rate`` times a
  second and only when a new frame came: the views taken so far (f, l, b, r:
  :meth:`LiveScan.take`, Enter at the console, ``scan --take`` from another
  console) with the window's per-pixel average (acquisition.percept) as the
  view in front; steps I b and II (duplog.steps.interpret) every time, the
  view in front left out when it shows nothing in grid G (a hand, an empty
  desk), saying why;
* a bin joins or leaves the held bins only when it has been seen, or missed,
  in ``hold`` interpretations in a row (:class:`BinHold`); steps III and IV
  (duplog.steps.group: logic.group_jointly, whose per-group memo grounds only
  the groups of bins that changed, and step IV's when the blocks are the
  same) run only when the held bins change, in a worker process
  (:class:`_Grouper`) while the interpretations go on, with the evidence
  from free space (duplog.steps.free_space: the rays of the views that
  interpretation used, a taken view's traced once) weighed against the
  held bins, made when they go to be grouped and not between; an interpretation
  whose held bins are those already grouped has their steps III and IV.
  A grouping done is an *update*: p1, o1's annex, s1 and s2 are written
  (steps.write_interpretation, s2 last) and ``on_update`` gets an
  :class:`Update` with what changed; then the newest held bins, if they
  changed meanwhile, are grouped.  Bins that steps III and IV refuse (more
  blocks of a colour than set D makes: a hand, extra bricks) are a desk
  condition like a hand before the camera: ``on_problem`` says why, nothing
  is written and the loop goes on;
* it stops when the capture settings' ``running`` is cleared (``fnect -s
  f1``, ``scan --stop``: :func:`duplog.capture.acquisition.stop_capture`),
  on SIGINT or SIGTERM, after ``count`` frames or when the source ends (a
  source that ends before ``hold`` interpretations has its latest one
  grouped, so that the run ends with an update); only
  between updates (a grouping under way is finished and written first; a
  second signal drops it), so s1 and s2 always hold one whole interpretation.  A
  source that fails stops the loop too, and its error is raised once the
  capture settings are let go.

Control goes through the capture settings' annex (duplog.register.runner):
its first line ``pid N`` names the runner (fnect -r on the same settings is
refused, and so is a second live scan on the register: both would write p1,
s1 and s2); the second is the status line ``live view=V taken=f,l ...``
(:func:`parse_status`); other processes append requests ``take [V]``
(:func:`request_take`), which the loop removes as it reads them.

Views: the one in front starts as f.  Taking view V stores the window's
percept as V (and writes it to cloud V), and the view in front becomes the
next of f, l, b, r (after r, f again: its live frames then stand for f
instead of the taken f).  Taking a view other than the one in front first
turns to it (the simulator renders it) and takes it once ``window`` fresh
frames of it came.  Units: percepts in camera mm, p1 in octree coordinates,
bins and blocks in bins (see duplog.scan).
"""

import collections
import os
import signal
import threading
import time
from dataclasses import dataclass, field

from duplog import steps
from duplog.errors import DuplogError, DeviceError, EndOfRecordingError, RegisterError, UsageError
from duplog.grid import VIEWS, check_view
from duplog.register import runner
from duplog.register.runner import pid_in

# Frames averaged per pixel for the view in front (see the README, Live scanning).
WINDOW = 3
# Interpretations in a row a bin must be seen (or missed) before the held bins change.
HOLD = 2
# A held bin stays while it holds this share of t_minpoints (and of the stud rule's count).
STAY_SHARE = 0.5
# Interpretations a second at most.
RATE = 10.0
# How often the status line in the capture settings' annex is renewed, s.
STATUS_SECONDS = 1.0
# How long scan --take waits for the live loop to take the view, s.
TAKE_TIMEOUT = 10.0

STATUS = runner.LIVE


@dataclass
class Update:
    """One update: the held bins changed and steps III and IV ran on them.

    number: 1, 2, ...; seconds: since the loop started; front: the view in
    front of the camera; views: the views interpreted (taken ones and the one
    in front); bins, blocks, assembly: lists of Bin / Block (s1 d22 blocks, s2
    blocks); added, removed: blocks of the assembly since the last update;
    grouping: seconds steps III and IV took.
    """

    number: int
    seconds: float
    front: str
    views: tuple
    bins: list
    blocks: list
    assembly: list
    added: list
    removed: list
    grouping: float = 0.0


@dataclass
class Summary:
    """What a live run did: counts, seconds, why it stopped, the last Update (or None).

    refusals: groupings whose bins steps III and IV refused (nothing written for them).
    """

    interpretations: int = 0
    updates: int = 0
    refusals: int = 0
    takes: int = 0
    frames: int = 0
    seconds: float = 0.0
    reason: str = ""
    last: Update = None
    taken: tuple = field(default_factory=tuple)


class BinHold:
    """Hysteresis on bins, in time and in points.

    ``update(seen, kept)`` takes one interpretation: ``seen`` the bins that
    count by step II's thresholds, ``kept`` those that would count with
    ``STAY_SHARE`` of t_minpoints (a superset).  A bin is *due* to join
    ``held`` once it has been seen ``hold`` interpretations in a row, and to
    leave once it has not even been kept ``hold`` interpretations in a row;
    so a bin whose points hover about t_minpoints does not come and go.  Due
    bins flip together, once no other bin is on its way (a block put on
    shows its bins over a few frames: one update, not one per bin), or at
    the latest ``hold`` interpretations after the first was due.  A bin that
    changes colour is one bin gone and one new.  Returns True when ``held``
    (a frozenset of Bin) changed.
    """

    def __init__(self, hold=HOLD):
        if hold < 1:
            raise UsageError(f"--hold {hold}: a change must hold for at least 1 interpretation")
        self.hold = int(hold)
        self.held = frozenset()
        self._runs = {}
        self._waited = 0

    @property
    def settled(self):
        """True when no bin is on its way to join or leave ``held``."""
        return not self._runs

    def update(self, seen, kept=None):
        seen = set(seen)
        kept = seen if kept is None else seen | set(kept)
        differ = (seen - self.held) | (self.held - kept)
        self._runs = {b: self._runs.get(b, 0) + 1 for b in differ}
        due = {b for b, n in self._runs.items() if n >= self.hold}
        if not due:
            self._waited = 0
            return False
        if len(due) < len(self._runs) and self._waited < self.hold:
            self._waited += 1
            return False
        self._waited = 0
        self.held = frozenset(self.held.symmetric_difference(due))
        for b in due:
            del self._runs[b]
        return True


class _Reader(threading.Thread):
    """Frames from a source into a window of the newest ``window`` frames of one view."""

    def __init__(self, source, window, count=None):
        super().__init__(name="live-source", daemon=True)
        self.source = source
        self.cond = threading.Condition()
        self.frames = collections.deque(maxlen=window)
        self.count = count
        self.view = "f"             # the view whose frames the window holds
        self.fresh = 0              # frames of that view since it was set
        self.seq = 0                # frames received in all
        self.ended = False
        self.error = None
        self.problem = None
        self.stopping = False

    def run(self):
        try:
            while not self.stopping and (self.count is None or self.seq < self.count):
                with self.cond:
                    view = self.view
                self.source.set_view(view)
                frame = self.source.frame()
                with self.cond:
                    if view == self.view:
                        self.frames.append(frame)
                        self.fresh += 1
                    self.seq += 1
                    self.problem = self.source.problem
                    self.cond.notify_all()
        except EndOfRecordingError:
            pass
        except DuplogError as exc:
            self.error = exc
        except Exception as exc:                # a library below the source failed
            self.error = DeviceError(f"the source {self.source.name} failed: {exc}")
        finally:
            with self.cond:
                self.ended = True
                self.cond.notify_all()

    def switch(self, view):
        """From now on keep frames of ``view`` (the ones of the old view are dropped)."""
        with self.cond:
            self.view = view
            self.frames.clear()
            self.fresh = 0

    def snapshot(self):
        """(frames of the window, fresh frames of the view, frames in all, ended, source problem)."""
        with self.cond:
            return list(self.frames), self.fresh, self.seq, self.ended, self.problem

    def wait(self, seq, timeout):
        """Wait up to ``timeout`` s for a frame after number ``seq`` (or the end)."""
        with self.cond:
            if self.seq == seq and not self.ended:
                self.cond.wait(timeout)


def parse_status(annex):
    """The live status of a capture settings' annex: {key: text} (with "pid"), or None."""
    lines = annex.split("\n")
    if len(lines) < 2 or not lines[1].startswith(STATUS + " ") or pid_in(annex) is None:
        return None
    out = {"pid": pid_in(annex)}
    for word in lines[1].split()[1:]:
        key, _, value = word.partition("=")
        out[key] = value
    return out


def _requests(annex):
    """The ``take [V]`` lines of an annex: [view or None]."""
    out = []
    for line in annex.split("\n")[2:]:
        words = line.split()
        if words and words[0] == "take":
            out.append(words[1] if len(words) > 1 else None)
    return out


def live_scans(reg):
    """[(capture settings name, pid)] of the live scans running on register ``reg``."""
    out = []
    for info in reg.list():
        if info.type != "capture":
            continue
        try:
            with reg.settings(info.name, "capture") as h:
                st = parse_status(h.read_annex())
        except RegisterError:
            continue
        if st is not None:
            out.append((info.name, st["pid"]))
    return out


def request_take(reg, capture="f1", view=None, timeout=TAKE_TIMEOUT):
    """Ask the live scan on ``capture`` to take the view in front (as ``view``, if given).

    Waits until it has; returns its status ({key: text}: ``took`` is
    ``V:POINTS``, ``view`` the view now in front).  UsageError when no live
    scan runs; RegisterError when it does not answer within ``timeout`` s.
    """
    if view is not None:
        check_view(view)
    with reg.settings(capture, "capture") as h:
        def ask(rec, annex):
            st = parse_status(annex)
            if st is None:
                raise UsageError(f"no live scan runs with {capture}: start one with tools/scan --live"
                                 + ("" if capture == "f1" else f" --capture {capture}"))
            return rec, annex.rstrip("\n") + f"\ntake {view or ''}".rstrip() + "\n"

        _, annex = h.modify(ask)
        before = int(parse_status(annex).get("takes", 0))
        deadline = time.monotonic() + timeout
        while True:
            st = parse_status(h.read_annex())
            if st is None:
                raise UsageError(f"the live scan with {capture} stopped before it took the view")
            if int(st.get("takes", 0)) > before:
                return st
            if time.monotonic() >= deadline:
                raise RegisterError(
                    f"the live scan with {capture} (pid {st['pid']}) did not take the view within "
                    f"{timeout:g} s: is its source still giving frames? (tools/scan --stop ends it)")
            h.wait(h.version, timeout=0.2)


def next_view(view):
    """The view after ``view`` in f, l, b, r (after r: f)."""
    return VIEWS[(VIEWS.index(view) + 1) % len(VIEWS)]


class LiveScan:
    """The live loop (see the module docstring).

    reg: an attached Register; capture, octree: settings names (f1, o1);
    cloud, blocks, assembly: where the interpretation goes (p1, s1, s2);
    source: a source string instead of the capture settings'; window: frames
    averaged; hold: interpretations a change must hold; rate: interpretations
    a second at most; count: stop after that many frames of the source;
    refine, joint, free_space: as for duplog.scan.run_steps.  Callbacks (called in the
    thread that runs :meth:`run`): on_start(source) once the source is open
    and the capture settings are claimed, on_update(Update), on_take(view,
    points, front), on_problem(text).
    """

    def __init__(self, reg, capture="f1", octree="o1", cloud="p1", blocks="s1", assembly="s2",
                 source=None, window=WINDOW, hold=HOLD, rate=RATE, count=None, refine=True,
                 joint=True, free_space=True, on_start=None, on_update=None, on_take=None, on_problem=None):
        if not 1 <= int(window) <= 300:
            raise UsageError(f"--frames {window}: average 1 to 300 frames")
        if not 0.1 <= float(rate) <= 1000:
            raise UsageError(f"--rate {rate:g}: interpret 0.1 to 1000 times a second")
        if count is not None and count < 1:
            raise UsageError(f"--count {count}: run for at least one frame")
        self.reg = reg
        self.names = dict(capture=capture, octree=octree, cloud=cloud, blocks=blocks, assembly=assembly)
        self.source_text = source
        self.window = int(window)
        self.hold = BinHold(hold)
        self.period = 1.0 / float(rate)
        self.count = count
        self.refine = refine
        self.joint = joint
        self.free_space = free_space
        self.on_update = on_update or (lambda u: None)
        self.on_start = on_start or (lambda source: None)
        self.on_take = on_take or (lambda view, points, front: None)
        self.on_problem = on_problem or (lambda text: None)
        self.front = "f"
        self.taken = {}                 # view -> (xyz, rgb) camera mm
        self._views_cache = {}          # what each view gives alone (integration.combine's cache)
        self._rays_cache = {}           # each view's rays (freespace.free_space's cache)
        self._grouped_taken = ()        # the views taken when held bins last went to be grouped
        self.summary = Summary()
        self._asked = collections.deque()   # takes asked in this process (Enter)
        self._pending = None            # a view to take once its window is fresh
        self._stop = None               # why the loop stops, once it must
        self._problem = None
        self._src_problem = None
        self._error = None
        self._last_take = "-"
        self._assembly = []
        self._asked_first = False       # the first held bins went to steps III and IV
        # (bins, cloud, views, front, (percepts, Interpretation, CaptureSettings, OctreeSettings)):
        self._latest = None             # the latest interpretation's bins seen
        self._want = self._sent = None  # held bins to group, being grouped
        self._abort = False             # a second signal: do not wait for the grouping
        self._finishing = False         # stopping, with a grouping under way
        self._status_at = 0.0
        self._rate = (0.0, 0)           # (time, interpretations) at the last status

    # -- what other threads may call ---------------------------------------------
    def take(self, view=None):
        """Take the view in front (as ``view``, if given) at the next interpretation; thread-safe."""
        if view is not None:
            check_view(view)
        self._asked.append(view)

    def stop(self, reason="stopped"):
        """End the loop after the interpretation at hand; thread-safe."""
        if self._stop is None:
            self._stop = reason

    # -- the loop ------------------------------------------------------------------
    def run(self):
        """Run until stopped; returns the Summary (raises the source's error if it failed)."""
        from duplog.capture.sources import open_source
        reg, n = self.reg, self.names
        handles = []
        try:
            self._cap = reg.settings(n["capture"], "capture")
            handles.append(self._cap)
            self._oct = reg.settings(n["octree"], "octree")
            handles.append(self._oct)
            self._targets = [reg.cloud(n["cloud"]), reg.string(n["blocks"]), reg.string(n["assembly"])]
            handles += self._targets
            settings = self._cap.read()
            if self.source_text is not None:
                settings = settings.with_changes(source=self.source_text)
            self._oct.read()
            busy = runner.refusal(self._cap, self._cap.read_annex())   # said before the source opens;
            if busy is not None:                                        # _claim checks again, atomically
                raise busy
            self._refuse_others()
            src = open_source(settings, view=self.front, loop=True, worker=True)
            try:
                self._claim()
                try:
                    self.on_start(settings.source)
                    self._loop(src)
                finally:
                    self._release()
            finally:
                src.close()
        finally:
            for h in handles:
                h.close()
        if self._error is not None:
            raise self._error
        return self.summary

    def _loop(self, src):
        # The grouping worker first: its start-up overlaps the simulator's first frames.
        self._grouper = _Grouper()
        reader = _Reader(src, self.window, self.count)
        self._reader = reader
        t0 = self._t0 = time.monotonic()
        saved = _stop_on_signals(self)
        reader.start()
        try:
            last_seq, last_start = -1, -self.period
            while self._stop is None:
                self._control()
                self._collect()
                if self._stop is not None:
                    break
                frames, fresh, seq, ended, problem = reader.snapshot()
                self._source_problem(problem)
                full = min(self.window, self.count or self.window)     # frames of a whole window
                if ended and (seq == last_seq or fresh < full or reader.error is not None):
                    self._error = reader.error
                    self.stop("the source failed" if reader.error else "the source ended")
                    if reader.error is None:
                        self._group_the_last()
                    break
                wait = last_start + self.period - time.monotonic()
                if seq == last_seq or fresh < full or wait > 0:
                    cap = 0.02 if self._grouper.busy else 0.1
                    reader.wait(seq, max(0.005, min(cap, wait)) if seq != last_seq else cap)
                    continue
                last_seq, last_start = seq, time.monotonic()
                if self._pending == self.front:
                    self._take_now(frames)
                    continue
                self._interpret(frames)
            # The grouping under way is finished and written (a second Ctrl-C drops it); the
            # status says so, and scan --stop waits for it (runner.finishing).
            if self._grouper.busy and not self._abort:
                self._say_finishing()
            while self._grouper.busy and not self._abort:
                self._collect(timeout=0.1)
        finally:
            reader.stopping = True
            self._grouper.close()
            reader.join(timeout=2.0)
            _restore_signals(saved)
            s = self.summary
            s.frames = reader.seq
            s.seconds = time.monotonic() - t0
            s.reason = self._stop or "stopped"
            s.taken = tuple(v for v in VIEWS if v in self.taken)

    # -- one interpretation ----------------------------------------------------------
    def _interpret(self, frames):
        from duplog.capture.acquisition import percept
        cap, octree = self._cap.read(), self._oct.read()
        views = dict(self.taken)
        # The newest frame's colour: step II takes a median colour per bin anyway.
        views[self.front] = percept(frames, cap.threshold, average_colour=False, registration=cap.registration)
        it = steps.interpret(views, cap, octree, self.refine, front=self.front, stay=STAY_SHARE,
                             cache=self._views_cache)
        self._note_problem(it.problem)
        self.summary.interpretations += 1
        from duplog.representation import in_order
        cloud, used = it.cloud, it.views
        rays = (views, it, cap, octree)
        self._latest = (in_order(it.bins), cloud, used, self.front, rays)
        changed = self.hold.update(it.bins, it.kept)
        # A view taken brings rays of its own: the held bins go again with the evidence of the
        # views now taken, once no bin is on its way (then the bins' change takes them along).
        taken = tuple(v for v in VIEWS if v in self.taken)
        retake = self._asked_first and taken != self._grouped_taken and self.hold.settled
        if not (changed or retake) and (self._asked_first or self.summary.interpretations < self.hold.hold):
            return
        self._asked_first = True
        self._grouped_taken = taken
        self._want = (in_order(self.hold.held), cloud, used, self.front, rays)
        self._submit()

    def _group_the_last(self):
        """The source ended before anything was grouped (fewer interpretations than ``hold``):
        the latest interpretation's bins go to steps III and IV, so the run ends with an update."""
        if self._asked_first or self._latest is None:
            return
        self._asked_first = True
        self._want = self._latest
        self._submit()

    def _submit(self):
        """Give the newest held bins to the grouping worker, unless it is busy."""
        if self._want is not None and not self._grouper.busy:
            self._grouper.send(self._want[0], self.joint, self._evidence(self._want))
            self._sent, self._want = self._want, None

    def _evidence(self, want):
        """The Evidence from free space for bins to be grouped: the rays of the views their
        interpretation used (a taken view's traced once), weighed against those bins; or None."""
        bins, _cloud, _used, _front, (percepts, it, cap, octree) = want
        if not self.free_space or it.cloud is None:
            return None
        used = {v: percepts[v] for v in it.views}
        return steps.free_space(used, cap, octree, it, cache=self._rays_cache, bins=bins)[1]

    def _collect(self, timeout=0.0):
        """A grouping that finished: write it (an update), then give the worker the newest bins."""
        got = self._grouper.receive(timeout)
        if got is None:
            return
        import numpy as np

        from duplog.representation import in_order
        blocks, assembly, grouping, refused = got
        bins, cloud, views, front, _rays = self._sent
        if refused is not None:
            # A scene the knowledge bases refuse (more blocks of a colour than set D makes: a
            # hand, extra bricks, phantom blocks) is a desk condition: said, and the last update stays.
            self.summary.refusals += 1
            self._note_problem(f"{refused}: s1 and s2 keep the last update (take away what is "
                               f"not set D's)")
            self._submit()
            return
        if cloud is None:
            cloud = (np.zeros((0, 3), np.float32), np.zeros((0, 3), np.uint8))
        steps.write_interpretation(self._targets, self._oct, cloud, bins, blocks, assembly)
        before, now = set(self._assembly), set(assembly)
        self._assembly = assembly
        s = self.summary
        s.updates += 1
        s.last = Update(s.updates, time.monotonic() - self._t0, front, views, bins, blocks, assembly,
                        in_order(now - before), in_order(before - now), grouping)
        self.on_update(s.last)
        self._submit()

    # -- views -------------------------------------------------------------------------
    def _take_now(self, frames):
        from duplog.capture.acquisition import percept
        view = self.front
        cap = self._cap.read()
        xyz, rgb = percept(frames, cap.threshold, registration=cap.registration)
        with self.reg.cloud(view) as h:
            h.write(xyz, rgb)
        self.taken[view] = (xyz, rgb)
        self._pending = None
        self.summary.takes += 1
        self._turn(next_view(view))
        self._last_take = f"{view}:{len(xyz)}"
        self._status_at = 0.0                  # tell scan --take at once
        self.on_take(view, len(xyz), self.front)

    def _turn(self, view):
        self.front = view
        self._reader.switch(view)

    def _ask(self, view):
        """A take request: turn to ``view`` first if another view is in front."""
        view = view or self.front
        check_view(view)
        if view != self.front:
            self._turn(view)
        self._pending = view

    # -- the register: claim, status, requests ------------------------------------------
    def _refuse_others(self):
        name = self.names["capture"]
        for other, pid in live_scans(self.reg):
            if other == name or pid == os.getpid():
                continue
            raise UsageError(f"a live scan with {other} runs on register {self.reg.name!r} already "
                             f"(pid {pid}) and writes p1, s1 and s2 too: stop it first "
                             f"(tools/scan --stop --capture {other})")

    def _status(self):
        now = time.monotonic()
        t, n = self._rate
        done = self.summary.interpretations
        rate = (done - n) / (now - t) if t and now > t else 0.0
        self._rate = (now, done)
        taken = ",".join(v for v in VIEWS if v in self.taken) or "-"
        s = self.summary
        return (f"{STATUS} view={self.front} taken={taken} interpretations={done} updates={s.updates} "
                f"takes={s.takes} took={self._last_take} rate={rate:.1f} "
                f"blocks={len(self._assembly)}" + (" finishing=1" if self._finishing else ""))

    def _say_finishing(self):
        """The status line says ``finishing=1``: a grouping under way is finished before the end."""
        self._finishing = True
        me = os.getpid()

        def say(rec, annex):
            if pid_in(annex) != me:
                return rec, annex
            return rec, f"pid {me}\n{self._status()}\n"
        try:
            self._cap.modify(say)
        except RegisterError:
            pass

    def _claim(self):
        """Take the capture settings (runner.claim, one step), then make sure no live scan runs
        on other capture settings of the register: two claiming at once both refuse, never both run."""
        self._rate = (time.monotonic(), 0)
        runner.claim(self._cap, self._status())
        try:
            self._refuse_others()
        except BaseException:
            self._release()
            raise
        self._seen = self._cap.version
        self._status_at = time.monotonic()

    def _control(self):
        """Every STATUS_SECONDS, or when the capture settings changed: status out, requests in."""
        while self._asked:
            self._ask(self._asked.popleft())
        now = time.monotonic()
        if self._cap.version == self._seen and now - self._status_at < STATUS_SECONDS:
            return
        me = os.getpid()
        got = {}

        def exchange(rec, annex):
            got["mine"] = pid_in(annex) == me
            got["running"] = rec.running
            if not got["mine"]:
                return rec, annex
            got["requests"] = _requests(annex)
            return rec, f"pid {me}\n{self._status()}\n"

        self._cap.modify(exchange)
        self._seen = self._cap.version
        self._status_at = now
        if not got["running"] or not got["mine"]:
            self.stop(f"{self.names['capture']}.running was cleared" if got["mine"] else
                      f"{self.names['capture']} was taken over by another process")
            return
        for view in got["requests"]:
            try:
                self._ask(view)
            except DuplogError as exc:
                self._note_problem(f"scan --take: {exc}")

    def _release(self):
        try:
            runner.release(self._cap)
        except RegisterError:
            pass                                # the register went away: nothing to let go

    # -- problems ----------------------------------------------------------------------------
    def _note_problem(self, text):
        if text is not None and text != self._problem:
            self.on_problem(text)
        self._problem = text

    def _source_problem(self, text):
        if text is not None and text != self._src_problem:
            self.on_problem(text)
        self._src_problem = text


_WORKER = "from duplog.live import _grouping_worker; _grouping_worker()"


class _Grouper:
    """Steps III and IV in a worker process, so that interpretations go on while ProbLog grounds.

    One worker for the whole run: the knowledge bases load once and their
    answer memo (duplog.logic.engine) lasts, so a grouping after a change
    grounds only the groups of bins that changed.  Messages are JSON lines
    (plain data, nothing unpickled): bins as [x, z, y, c] and the Evidence
    from free space (representation.Evidence.data, or null) out; d22 and
    assembly facts back, or why the knowledge bases refuse those bins.  Only
    a worker that dies ends the run.
    """

    def __init__(self):
        import subprocess

        from duplog import workers
        # Its own session: a Ctrl-C at the terminal is the live loop's to handle; the worker
        # ends when its standard input closes (the loop is done or died).
        self.proc, self._log = workers.start(_WORKER, stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                             start_new_session=True)
        self.busy = False

    def send(self, bins, joint, evidence=None):
        import json
        line = json.dumps({"bins": [[b.x, b.z, b.y, b.c] for b in bins], "joint": bool(joint),
                           "evidence": None if evidence is None else evidence.data()})
        try:
            self.proc.stdin.write(line.encode() + b"\n")
            self.proc.stdin.flush()
        except (BrokenPipeError, OSError):
            raise self._died() from None
        self.busy = True

    def receive(self, timeout=0.0):
        """(blocks, assembly, seconds, refused) of the grouping sent, once it is done; else None.

        ``refused``: None, or why steps III and IV refuse the bins (the scene, not the worker).
        """
        import json
        import select

        from duplog.representation import parse_blocks
        if not self.busy or not select.select([self.proc.stdout], [], [], timeout)[0]:
            return None
        line = self.proc.stdout.readline()
        if not line:
            raise self._died()
        self.busy = False
        got = json.loads(line)
        if "refused" in got:
            return [], [], got["seconds"], got["refused"]
        return (parse_blocks(got["blocks"], kinds=("d22",)), parse_blocks(got["assembly"]),
                got["seconds"], None)

    def _died(self):
        from duplog import workers
        from duplog.errors import KnowledgeBaseError
        return KnowledgeBaseError(f"the grouping worker of the live scan stopped: "
                                  f"{workers.last_words(self.proc, self._log)}; s1 and s2 hold "
                                  f"the last update: start the live scan again")

    def close(self):
        """End the worker (its standard input closes; a stuck one is killed)."""
        from duplog import workers
        workers.stop(self.proc, self._log, (self.proc.stdin, self.proc.stdout))


def _grouping_worker():
    """The worker's loop: a JSON line of bins and evidence in, steps III and IV, a JSON line out."""
    import json
    import sys

    from duplog.logic import knowledge_base
    from duplog.logic import assembly_grouping, block_grouping
    from duplog.representation import Bin, Evidence, format_facts
    from duplog.steps import group
    knowledge_base(block_grouping.KB_NAME)
    knowledge_base(assembly_grouping.KB_NAME)
    for line in sys.stdin:
        ask = json.loads(line)
        t = time.perf_counter()
        try:
            evidence = None if ask.get("evidence") is None else Evidence.from_data(ask["evidence"])
            blocks, assembly = group([Bin(*b) for b in ask["bins"]], ask["joint"], evidence=evidence)
            out = {"blocks": format_facts(blocks), "assembly": format_facts(assembly)}
        except DuplogError as exc:          # the scene's bins (the KBs loaded above)
            out = {"refused": str(exc)}
        out["seconds"] = round(time.perf_counter() - t, 4)
        sys.stdout.write(json.dumps(out) + "\n")
        sys.stdout.flush()


def _stop_on_signals(live):
    """SIGINT and SIGTERM end the loop between interpretations (main thread only)."""
    saved = {}
    if threading.current_thread() is not threading.main_thread():
        return saved
    def handler(signum, frame):
        if live._stop is not None:
            live._abort = True
        live.stop(f"signal {signal.Signals(signum).name}")
    for sig in (signal.SIGINT, signal.SIGTERM):
        saved[sig] = signal.signal(sig, handler)
    return saved


def _restore_signals(saved):
    for sig, handler in saved.items():
        signal.signal(sig, handler if handler is not None else signal.SIG_DFL)
