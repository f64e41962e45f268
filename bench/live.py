"""Benchmark: tools/scan --live on the nine-block assembly, the simulator streaming at 30 fps.

    .venv/bin/python bench/live.py [--seconds S] [--trials N] [--preset P] [--no-viewer] [--no-flicker]
    .venv/bin/python bench/live.py --interpret [--preset P]

Starts its own register with the default structures, calibrates f1 on the
simulator's reference brick (as scan --demo does), writes bench/logic.py's
nine-block assembly (duplog.evaluation.generate(9, seed=1)) to a file and sets
f1's source to ``sim:FILE`` (30 fps).  Then, with ``tools/scan --live`` as a
separate process (standard input not a terminal: the view in front alone):

1. viewer baseline: a viewer of s2 (v4, off-screen, the dvis loop made to
   render every pass as while a user turns the view) alone, redraws/s;
2. steady: S seconds with nothing changing: interpretations a second (the
   status line the live scan keeps in f1's annex), CPU of the live
   process and its children (/proc), s2 writes that changed it (flicker);
3. changes, with the viewer of s2 beside it: N times the top block
   d42(0,-2,2,r) taken off the file and put back; the time from the file's
   replacement to s2 without it / holding it (median, worst), the
   interpretations a second over the status interval after each change,
   CPU, the viewer's redraws/s;
4. four views: f, l, b, r taken (tools/scan --take), then S seconds steady
   with all four and the front live again: interpretations a second, CPU.

Flicker without the live process (``--no-flicker`` skips it): the same
front-view frames rendered unpaced, interpreted every third frame (10 a
second at 30 fps) with several windows and holds, counting how often s2
would change while nothing changes, and how many interpretations a change
(the block put on) takes to show.  Figures are medians; the machine may be
shared.

``--interpret`` (offline, no register): steps I b and II of one
interpretation (duplog.steps.interpret) of the nine-block assembly with
l, b, r taken and the front live (a new frame each time), with the cache that levels and
refines a taken view once (as the live scan does) and without it, the two
interleaved in one run: median ms of each and their ratio; then the same
with the evidence from free space (duplog.steps.free_space, weighed against
the interpretation's bins) added, without and with the cache that traces a
taken view's rays once, and the free space's own ms.
"""

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))

from duplog.evaluation.generate import generate  # noqa: E402
from duplog.representation import Block, format_facts, parse_blocks  # noqa: E402

NINE_SEED = 1
TOGGLED = Block("d42", 0, -2, 2, "r")       # the top block: nothing rests on it
TOOLS = os.path.join(ROOT, "tools")
SETTLE = 10                                 # offline: interpretations not counted at the start

VIEWER = r"""
import sys, time
from duplog.register import Register
from duplog.viewer.live import Viewer
reg = Register.attach({reg!r})
v = Viewer(reg, "v4")
times = []
t0 = time.monotonic()
while time.monotonic() - t0 < {seconds}:
    if not v.poll():
        v.scene.render()
    times.append(time.monotonic())
v.close()
print(" ".join(f"{{t - t0:.4f}}" for t in times))
"""


def tool(name, *args, check=True, **kw):
    return subprocess.run([os.path.join(TOOLS, name), *map(str, args)], capture_output=True, text=True,
                          check=check, **kw)


def cpu_seconds(pid):
    """CPU seconds (user + system) of process ``pid`` and its living descendants."""
    tick = os.sysconf("SC_CLK_TCK")
    total, todo = 0.0, [pid]
    while todo:
        p = todo.pop()
        try:
            with open(f"/proc/{p}/stat") as fh:
                f = fh.read().rsplit(")", 1)[1].split()
            total += (int(f[11]) + int(f[12])) / tick
            with open(f"/proc/{p}/task/{p}/children") as fh:
                todo += [int(c) for c in fh.read().split()]
        except (OSError, IndexError, ValueError):
            pass
    return total


def per_second(times):
    """Median over whole seconds of events per second, from event times in seconds."""
    if len(times) < 2:
        return 0.0
    counts = {}
    for t in times:
        counts[int(t - times[0])] = counts.get(int(t - times[0]), 0) + 1
    full = [counts.get(s, 0) for s in range(int(times[-1] - times[0]))]
    return float(statistics.median(full)) if full else 0.0


class Live:
    """The scan --live process and what the bench reads of it."""

    def __init__(self, reg, *args):
        from duplog.live import parse_status
        self.reg = reg
        self.parse_status = parse_status
        self.proc = subprocess.Popen([os.path.join(TOOLS, "scan"), "--live", *args],
                                     stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                                     stderr=subprocess.PIPE, text=True)
        self.f1 = reg.settings("f1")
        self.s2 = reg.string("s2")
        self.samples = []           # (time, interpretations) whenever the status changed

    def status(self):
        st = self.parse_status(self.f1.read_annex())
        if st is not None:
            n = int(st["interpretations"])
            if not self.samples or self.samples[-1][1] != n:
                self.samples.append((time.monotonic(), n))
        return st

    def wait(self, test, timeout=120.0):
        """Poll (status, s2) until test(s2 blocks) holds; returns the time it did."""
        deadline = time.monotonic() + timeout
        v = None
        while time.monotonic() < deadline:
            if self.proc.poll() is not None:
                raise SystemExit(f"scan --live ended: {self.proc.stderr.read()}")
            self.status()
            if self.s2.version != v:
                v = self.s2.version
                if test(set(parse_blocks(self.s2.read()))):
                    return time.monotonic()
            self.s2.wait(v, timeout=0.02)
        raise SystemExit("scan --live did not get there within 120 s")

    def steady(self, seconds):
        """(interpretations/s, CPU cores, s2 changes) over ``seconds`` with nothing changing."""
        text = self.s2.read()
        changes = 0
        t0, c0 = time.monotonic(), cpu_seconds(self.proc.pid)
        st0 = self.status()
        while time.monotonic() - t0 < seconds:
            self.status()
            v = self.s2.version
            self.s2.wait(v, timeout=0.05)
            if self.s2.version != v and self.s2.read() != text:
                changes += 1
                text = self.s2.read()
        st1 = self.status()
        wall, cpu = time.monotonic() - t0, cpu_seconds(self.proc.pid) - c0
        rate = (int(st1["interpretations"]) - int(st0["interpretations"])) / wall
        return rate, cpu / wall, changes

    def rate_after(self, t):
        """Interpretations a second between the status samples around [t, t + 1 s]."""
        before = [s for s in self.samples if s[0] <= t]
        after = [s for s in self.samples if s[0] >= t + 1.0]
        if not before or not after:
            return None
        (ta, na), (tb, nb) = before[-1], after[0]
        return (nb - na) / (tb - ta)

    def stop(self):
        tool("scan", "--stop", "--register", self.reg.name)
        self.proc.wait(timeout=60)
        self.f1.close()
        self.s2.close()


def viewer(reg_name, seconds):
    code = VIEWER.format(reg=reg_name, seconds=seconds)
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True,
                         cwd=ROOT)
    times = [float(x) for x in out.stdout.split()]
    return per_second([t for t in times if t >= 1.0])     # the first second warms up


def flicker(blocks, preset, frames=300, stride=3):
    """Offline: s2 changes while nothing changes, and interpretations until a change shows.

    Each grouping as the live scan's: the held bins with the evidence from
    free space of the front view's rays (duplog.steps.free_space).

    Returns [(window, hold, stay, s2 changes in the steady interpretations
    after the first SETTLE, those interpretations, interpretations from the
    change to s2 holding it)].
    """
    from duplog.capture.acquisition import percept
    from duplog.live import BinHold
    from duplog.steps import free_space, group, interpret
    from duplog.settings import OctreeSettings
    from duplog.sim import SimOptions, Simulator
    opts = SimOptions.preset(preset)
    cap = opts.true_capture_settings()
    octree = OctreeSettings()
    before = [b for b in blocks if b != TOGGLED]
    with_it, without = Simulator(blocks, opts), Simulator(before, opts)
    steady = [with_it.render("f", i) for i in range(frames)]
    change = [(without if i < 30 else with_it).render("f", i) for i in range(90)]   # put on at 30
    out = []
    for window, hold, stay in ((1, 1, 1.0), (3, 1, 1.0), (1, 2, 0.5), (3, 1, 0.5), (3, 2, 0.5),
                               (5, 2, 0.5), (3, 3, 0.5)):
        def run(seq, stop=None):
            h = BinHold(hold)
            shown, changes, n = None, 0, 0
            for i in range(window - 1, len(seq), stride):
                p = percept(seq[i - window + 1:i + 1], cap.threshold, average_colour=False)
                it = interpret({"f": p}, cap, octree, front="f", stay=stay)
                n += 1
                if h.update(it.bins, it.kept) or shown is None:
                    held = sorted(h.held)   # grouped with the evidence, as the live scan does
                    _, evidence = free_space({"f": p}, cap, octree, it, bins=held)
                    _, assembly = group(held, evidence=evidence)
                    if n > SETTLE and set(assembly) != set(shown or ()):
                        changes += 1
                    shown = assembly
                if stop is not None and i >= 30 and stop(shown):
                    return (i - 30) // stride + 1
            return changes, n
        changes, n = run(steady)
        shows = run(change, stop=lambda a: TOGGLED in a)
        out.append((window, hold, stay, changes, n - SETTLE,
                    shows if isinstance(shows, int) else None))
    return out


def interpret_costs(blocks, preset, fronts=9, rounds=3):
    """Median ms of an interpretation on four views, a new front each: {kind: ms}.

    Kinds: "I b + II" without and with the cache of taken views
    (steps.interpret), "+ free space" without and with the caches of both
    (steps.free_space too), and "free space" alone of those two.
    """
    from duplog.capture.acquisition import percept
    from duplog.settings import OctreeSettings
    from duplog.sim import SimOptions, Simulator
    from duplog.steps import free_space, interpret
    from duplog.live import STAY_SHARE
    opts = SimOptions.preset(preset)
    cap = opts.true_capture_settings()
    octree = OctreeSettings()
    sim = Simulator(blocks, opts)
    taken = {v: percept([sim.render(v, 0)], cap.threshold) for v in "flbr"}
    new = [percept([sim.render("f", i + 1)], cap.threshold) for i in range(fronts)]
    times = {}

    def one(views, cache, rays, record):
        t = time.perf_counter()
        it = interpret(views, cap, octree, front="f", stay=STAY_SHARE, cache=cache)
        t1 = time.perf_counter()
        if rays is not False:
            free_space(views, cap, octree, it, cache=rays)
        t2 = time.perf_counter()
        if record:
            times.setdefault(record, []).append((t2 - t) * 1000)
            if rays is not False:
                times.setdefault(record.replace("+ free space", "free space"), []).append((t2 - t1) * 1000)

    kinds = {"I b + II, without the cache": (None, False), "I b + II, with it": ({}, False),
             "+ free space, without the caches": (None, None), "+ free space, with them": ({}, {})}
    for _ in range(rounds):
        for kind, (cache, rays) in kinds.items():
            cache = None if cache is None else {}
            rays = rays if rays is None or rays is False else {}
            one({**taken, "f": new[0]}, cache, rays, None)
            for f in new[1:]:
                one({**taken, "f": f}, cache, rays, kind)
    return {k: statistics.median(v) for k, v in times.items()}


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=15.0, help="seconds of each steady phase")
    ap.add_argument("--trials", type=int, default=20, help="times the block is taken off and put back")
    ap.add_argument("--preset", default="default", help="simulator preset (clean, default, hard)")
    ap.add_argument("--no-viewer", action="store_true", help="no viewer of s2 beside the live scan")
    ap.add_argument("--no-flicker", action="store_true", help="skip the offline flicker table")
    ap.add_argument("--interpret", action="store_true",
                    help="only steps I b and II of an interpretation with four views, with the "
                         "cache of taken views and without (offline)")
    a = ap.parse_args()
    if a.interpret:
        costs = interpret_costs(generate(9, seed=NINE_SEED), a.preset)
        print(f"one interpretation, four views (l, b, r taken, the front live: a new frame each), "
              f"{a.preset} preset, load {os.getloadavg()[0]:.1f}, medians:")
        for kind, m in costs.items():
            print(f"  {kind}: {m:.1f} ms")
        a_, b_ = costs["I b + II, without the cache"], costs["I b + II, with it"]
        c_, d_ = costs["+ free space, without the caches"], costs["+ free space, with them"]
        print(f"  steps I b and II: {a_ / b_:.1f}x with the cache; with free space: {c_ / d_:.1f}x "
              f"with the caches, {d_ / b_:.2f}x the cost of I b + II alone with the cache")
        return

    from duplog.register import Register
    from duplog.scan import calibrate_frame
    from duplog.settings import CaptureSettings
    from duplog.sim import SimOptions, simulate_calibration
    nine = generate(9, seed=NINE_SEED)
    assert TOGGLED in nine
    reg_name = f"bench_live_{os.getpid()}"
    tool("datalab", "--register", reg_name, "--start")
    tmp = tempfile.mkdtemp(prefix="bench_live_")
    asm = os.path.join(tmp, "nine.pl")
    try:
        tool("datalab", "--register", reg_name, "-c", os.path.join(ROOT, "setup.sh"))
        reg = Register.attach(reg_name)
        write(asm, nine)
        source = f"sim:{asm};preset={a.preset}"
        cap = calibrate_frame(simulate_calibration(SimOptions.preset(a.preset)),
                              CaptureSettings(source=source))
        with reg.settings("f1") as h:
            h.write(cap)
        print(f"live benchmark: nine blocks ({format_facts(nine, ' ')}), {source}, 30 fps; "
              f"{os.cpu_count()} cores, load {os.getloadavg()[0]:.1f}")

        if not a.no_viewer:
            base = viewer(reg_name, a.seconds / 2)
            print(f"  viewer of s2 alone: {base:.0f} redraws/s")

        live = Live(reg, "--register", reg_name)
        t_start = time.monotonic()
        live.wait(lambda s2: TOGGLED in s2)
        print(f"  first s2 holding the top block after {time.monotonic() - t_start:.1f} s "
              f"(start-up: imports, the simulator's scene, the knowledge bases, the first grouping)")
        rate, cores, changes = live.steady(a.seconds)
        print(f"  steady, front view: {rate:.1f} interpretations/s (goal >= 5), CPU {cores:.2f} cores "
              f"(goal <= 1.5), s2 changed {changes} times in {a.seconds:.0f} s")

        vproc = None
        if not a.no_viewer:
            secs = a.trials * 6
            vproc = subprocess.Popen([sys.executable, "-c", VIEWER.format(reg=reg_name, seconds=secs)],
                                     stdout=subprocess.PIPE, text=True, cwd=ROOT)
        gains, losses, rates = [], [], []
        t0, c0 = time.monotonic(), cpu_seconds(live.proc.pid)
        without = [b for b in nine if b != TOGGLED]
        for _ in range(a.trials):
            for blocks, lst, test in ((without, losses, lambda s2: TOGGLED not in s2),
                                      (nine, gains, lambda s2: TOGGLED in s2)):
                t = write(asm, blocks)
                lst.append(live.wait(test) - t)
                settle = time.monotonic() + 1.2
                while time.monotonic() < settle:
                    live.status()
                    time.sleep(0.02)
                r = live.rate_after(t)
                if r is not None:
                    rates.append(r)
        wall, cpu = time.monotonic() - t0, cpu_seconds(live.proc.pid) - c0
        print(f"  changes ({a.trials} x off and on): s2 holds the block {ms(gains)} after the file "
              f"(goal: median < 1 s, worst < 2 s); loses it {ms(losses)}")
        print(f"    in order, ms: on {' '.join(f'{g * 1000:.0f}' for g in gains)}; "
              f"off {' '.join(f'{g * 1000:.0f}' for g in losses)}")
        print(f"    without the first off and on (states grounded for the first time): "
              f"on {ms(gains[1:])}; off {ms(losses[1:])}")
        print(f"    interpretations/s over the second after a change: median {statistics.median(rates):.1f}, "
              f"lowest {min(rates):.1f} (goal >= 2); CPU {cpu / wall:.2f} cores")
        if vproc is not None:
            out, _ = vproc.communicate(timeout=a.trials * 6 + 120)
            times = [float(x) for x in out.split()]
            print(f"    viewer of s2 beside it: {per_second([t for t in times if t >= 1.0]):.0f} "
                  f"redraws/s (goal >= 20)")

        t = time.monotonic()
        for _ in range(4):
            tool("scan", "--take", "--register", reg_name, timeout=120)
        live.wait(lambda s2: True)
        print(f"  four views taken in {time.monotonic() - t:.1f} s (each waits for 3 fresh frames of "
              f"the next view, rendered anew)")
        rate, cores, changes = live.steady(a.seconds)
        print(f"  steady, four views: {rate:.1f} interpretations/s, CPU {cores:.2f} cores, "
              f"s2 changed {changes} times; s2: {format_facts(sorted(set(parse_blocks(live.s2.read()))), ' ')}")
        live.stop()
        reg.stop()
    finally:
        tool("datalab", "--register", reg_name, "--stop", check=False)
        for f in os.listdir(tmp):
            os.unlink(os.path.join(tmp, f))
        os.rmdir(tmp)

    if not a.no_flicker:
        for preset in ("default", "hard"):
            print(f"  flicker offline, front view, {preset} preset, every 3rd of 300 frames "
                  f"(window, hold, stay: s2 changes with nothing changing; interpretations until "
                  f"the block put on shows):")
            for window, hold, stay, changes, n, shows in flicker(nine, preset):
                print(f"    window {window}, hold {hold}, stay {stay:.1f}: {changes:3d} changes in {n} "
                      f"interpretations; the change shows after {shows} interpretations")


def ms(values):
    return f"median {statistics.median(values) * 1000:.0f} ms, worst {max(values) * 1000:.0f} ms"


def write(path, blocks):
    """Replace the assembly file in one step; returns the time it was replaced."""
    with open(path + ".new", "w") as fh:
        fh.write(format_facts(blocks))
    os.replace(path + ".new", path)
    return time.monotonic()


if __name__ == "__main__":
    main()
