"""Evidence from free space (duplog.vision.freespace): this tree's rays against another tree's, in one run.

    .venv/bin/python bench/freespace.py --before /work/main      # about a minute
    .venv/bin/python bench/freespace.py --before DIR --rounds 31

Scenes: the nine-block assembly of bench/logic.py and bench/scan.py
(duplog.evaluation.generate(9, seed=1)) at the simulator's default and hard
presets, four VGA views (table included) refined by step I b
(duplog.steps.interpret).  DIR's duplog/vision/freespace.py is imported
beside this tree's (with this tree's other modules), and both are timed in
the same process, in rounds that alternate their order:

* four views: free_space with nothing kept, every view's rays traced (the
  batch scan, `tools/scan --replay`);
* live: l, b and r kept in the cache, a new front percept each time (the
  live scan; the front's rays traced);
* + evidence: the four views and the Evidence with the faint bins
  (duplog.steps.free_space's work).

Before timing, both must give the same passes, hits and evidence on every
scene (the run stops otherwise).  Also printed: this tree's transforms of
the four views alone (freespace._rays: T, R, K, C_i), which no traversal
saves.  Medians; the ratio this tree / DIR of the same rounds; the load
(1-minute average) before and after.
"""

import argparse
import importlib.util
import os
import statistics
import time

import numpy as np

NINE_SEED = 1


def load_before(directory):
    """DIR's duplog/vision/freespace.py as a module of its own."""
    path = os.path.join(directory, "duplog", "vision", "freespace.py")
    if not os.path.isfile(path):
        raise SystemExit(f"--before {directory}: no duplog/vision/freespace.py there: give a checkout of DupLog")
    spec = importlib.util.spec_from_file_location("before_freespace", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def scene(preset, fronts):
    """(views, new front percepts, capture, octree, Interpretation) of the nine-block assembly."""
    from duplog.capture.acquisition import percept
    from duplog.evaluation.generate import generate
    from duplog.grid import VIEWS
    from duplog.settings import OctreeSettings
    from duplog.sim import SimOptions, Simulator
    from duplog.steps import interpret
    opts = SimOptions.preset(preset, seed=0)
    cap, octree = opts.true_capture_settings(), OctreeSettings()
    sim = Simulator(generate(9, seed=NINE_SEED), opts)
    views = {v: percept([sim.render(v, 0)], cap.threshold) for v in VIEWS}
    new = [percept([sim.render("f", i + 1)], cap.threshold) for i in range(fronts)]
    return views, new, cap, octree, interpret(views, cap, octree)


def same(a, b, it, octree):
    """Whether two FreeSpaces give the same counts and evidence."""
    from duplog.vision.freespace import evidence
    return (np.array_equal(a.passes, b.passes) and np.array_equal(a.hits, b.hits)
            and evidence(a, it.cloud, it.bins, octree) == evidence(b, it.cloud, it.bins, octree))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--before", metavar="DIR", required=True, help="the checkout of DupLog to compare with")
    ap.add_argument("--rounds", type=int, default=15, help="rounds of each variant (default 15)")
    a = ap.parse_args(argv)
    if a.rounds < 1:
        ap.error("--rounds must be at least 1")
    from duplog.vision import freespace as this
    before = load_before(os.path.abspath(a.before))
    load0 = os.getloadavg()[0]
    print(f"load {load0:.2f}; simulating the scenes ...", flush=True)
    scenes = {p: scene(p, a.rounds) for p in ("default", "hard")}
    for preset, (views, new, cap, octree, it) in scenes.items():
        ours = this.free_space(views, cap, octree, it.corrections)
        theirs = before.free_space(views, cap, octree, it.corrections)
        if not same(ours, theirs, it, octree):
            raise SystemExit(f"{preset}: this tree's free space differs from DIR's: not timed")
        print(f"  {preset}: the same passes ({int(ours.passes.sum())} rays through bins), hits and evidence")

    def four(module, views, cap, octree, it):
        module.free_space(views, cap, octree, it.corrections)

    def with_evidence(module, views, cap, octree, it):
        module.evidence(module.free_space(views, cap, octree, it.corrections), it.cloud, it.bins, octree)

    times = {}
    for preset, (views, new, cap, octree, it) in scenes.items():
        caches = {"this": {}, "DIR": {}}
        modules = {"this": this, "DIR": before}
        for m, module in modules.items():            # the taken views traced once, as the live scan does
            module.free_space(views, cap, octree, it.corrections, cache=caches[m])
        for r in range(a.rounds):
            order = ("this", "DIR") if r % 2 == 0 else ("DIR", "this")
            for kind, fn in (("four views", four), ("+ evidence", with_evidence)):
                for m in order:
                    t = time.perf_counter()
                    fn(modules[m], views, cap, octree, it)
                    times.setdefault((preset, kind, m), []).append(time.perf_counter() - t)
            live = dict(views, f=new[r])
            for m in order:
                t = time.perf_counter()
                modules[m].free_space(live, cap, octree, it.corrections, cache=caches[m])
                times.setdefault((preset, "live (front traced)", m), []).append(time.perf_counter() - t)
        rays = []
        for _ in range(a.rounds):
            t = time.perf_counter()
            for v, (xyz, rgb) in views.items():
                this._rays(xyz, rgb, cap, v, it.corrections[v])
            rays.append(time.perf_counter() - t)
        times[(preset, "transforms alone", "this")] = rays
    load1 = os.getloadavg()[0]
    print(f"\nmedians of {a.rounds} rounds, ms (load {load0:.2f} before, {load1:.2f} after; DIR = {a.before})")
    print(f"  {'scene':8s} {'what':22s} {'DIR':>8s} {'this':>8s}  this / DIR")
    for preset in scenes:
        for kind in ("four views", "live (front traced)", "+ evidence", "transforms alone"):
            ms = {m: 1000 * statistics.median(times[(preset, kind, m)])
                  for m in ("this", "DIR") if (preset, kind, m) in times}
            if "DIR" in ms:
                print(f"  {preset:8s} {kind:22s} {ms['DIR']:8.1f} {ms['this']:8.1f}  {ms['this'] / ms['DIR']:.3f}")
            else:
                print(f"  {preset:8s} {kind:22s} {'':8s} {ms['this']:8.1f}")


if __name__ == "__main__":
    main()
