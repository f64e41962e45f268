"""Scans from recordings: `tools/scan --replay DIR` in fresh processes, against the scan as it was.

    .venv/bin/python bench/scan.py              # about 3 to 5 minutes
    .venv/bin/python bench/scan.py --runs 3     # fewer rounds
    .venv/bin/python bench/scan.py --demo       # only tools/scan --demo (about a minute)

Two --replay directories are written with the simulator (default preset,
seed 0): a nine-block assembly of set D (duplog.evaluation.generate(9,
seed=1), the scene of bench/logic.py) and the demo assembly.  Each is scanned
by fresh processes into a private register, in rounds that interleave the
variants so that all of them see the same machine load:

* before: the views read through fakenect worker processes, and every query
  of steps III and IV grounded and solved (no store): what `scan --replay`
  did before (the frames are the same ones);
* first scan: the views read directly, the store of ground programs empty
  (the first scan of this recording by this user);
* other scans kept: the store holding what scans of other simulated
  assemblies left (recurring groups of bins and blocks);
* again: the store holding this recording's earlier scan;
* with ``--before DIR`` (another checkout of DupLog, say the tree before a
  change): its ``tools/scan --replay`` in the same rounds, the store empty
  and again.

`tools/scan --demo` (which simulates its views) runs in the same rounds: with
nothing kept, and again with what the first run kept (ground programs and
the simulated frames, duplog.sim.kept); also DIR's with ``--before``.  With
``--demo`` only these run (no recordings are written).  The load average is
printed at the start, the end and per round (its range).

Modules are compiled once into a temporary bytecode cache, as setup.sh
compiles them for an installed DupLog (this machine sets
PYTHONDONTWRITEBYTECODE, which would make every process compile DupLog's
modules again: about 0.05 s of CPU).  Also printed: the largest imports of
a scan (`python -X importtime`).
"""

import argparse
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
TOOLS = os.path.join(ROOT, "tools")
PYTHON = os.path.join(ROOT, ".venv", "bin", "python")

# The scan as it was: frames through fakenect, the store off (see --help).
BEFORE = """
import sys
import duplog.scan as scan
from duplog.capture.sources import open_source
from duplog.errors import RecordingError

def through_fakenect(recording, count=1):
    with open_source(f"replay:{recording}", count=count) as src:
        got = list(src.frames(count))
    if not got:
        raise RecordingError(f"recording {recording} holds no frames")
    return got

scan.replay_frames = through_fakenect
from duplog.cli import scan as cli
sys.exit(cli.main(sys.argv[1:]))
"""


def tool(name):
    return os.path.join(TOOLS, name)


def write_scenes(directory, others):
    """The two --replay directories and a store filled by scans of ``others`` other assemblies."""
    from duplog.evaluation.generate import generate
    from duplog.scan import simulate_and_scan, sim_options, write_replay
    from duplog.sim.demo import demo_blocks

    scenes = {"nine blocks": generate(9, seed=1), "demo": demo_blocks()}
    dirs = {}
    for name, blocks in scenes.items():
        d = os.path.join(directory, name.replace(" ", "_"))
        write_replay(d, blocks, sim_options("default", seed=0))
        dirs[name] = d
    other_store = os.path.join(directory, "store_others")
    os.environ["DUPLOG_CACHE"] = other_store
    for i in range(others):
        simulate_and_scan(generate(1 + i % 9, seed=700 + i), seed=i)
    return dirs, other_store


def run(argv, env, cwd=ROOT):
    t = time.perf_counter()
    before = os.times()
    out = subprocess.run(argv, capture_output=True, text=True, env=env, cwd=cwd, timeout=600)
    after = os.times()
    if out.returncode != 0:
        raise SystemExit(f"{' '.join(argv)} failed: {out.stderr.strip()}")
    cpu = (after.children_user - before.children_user) + (after.children_system - before.children_system)
    return time.perf_counter() - t, cpu, out.stdout


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--runs", type=int, default=7, help="rounds (default 7; medians are quoted)")
    ap.add_argument("--others", type=int, default=12, help="other assemblies scanned into the store first (12)")
    ap.add_argument("--before", metavar="DIR", help="also time this checkout's tools/scan in the same rounds")
    ap.add_argument("--demo", action="store_true", help="only tools/scan --demo (no recordings)")
    a = ap.parse_args(argv)
    before_env = {}
    if a.before:
        a.before = os.path.abspath(a.before)
        if not os.path.isfile(os.path.join(a.before, "tools", "scan")):
            raise SystemExit(f"--before {a.before}: no tools/scan there: give a checkout of DupLog")
        before_env = {"PYTHONPATH": a.before, "DUPLOG_PYTHON": PYTHON}
    work = tempfile.mkdtemp(prefix="duplog_bench_scan_")
    register = f"bench_scan_{os.getpid()}"
    base_env = dict(os.environ, DUPLOG_REGISTER=register, PYTHONPYCACHEPREFIX=os.path.join(work, "pyc"))
    base_env.pop("PYTHONDONTWRITEBYTECODE", None)
    try:
        print(f"load average at the start: {os.getloadavg()[0]:.1f} ({os.cpu_count()} CPUs, shared)")
        t = time.perf_counter()
        if a.demo:
            dirs, other_store = {}, None
        else:
            dirs, other_store = write_scenes(work, a.others)
            print(f"recordings and {a.others} other scans written in {time.perf_counter() - t:.0f} s")
        run([tool("datalab"), "-c", os.path.join(ROOT, "setup.sh")], base_env)
        variants = ["before", "first scan", "other scans kept", "again"]
        if a.before:
            variants += ["DIR: first scan", "DIR: again"]
        demo_variants = ["nothing kept", "run before"] + (["DIR: nothing kept", "DIR: run before"]
                                                          if a.before else [])
        times = {(s, v): [] for s in dirs for v in variants}
        times.update({("demo run", v): [] for v in demo_variants})
        answers = {}
        loads = []
        for r in range(a.runs + 1):                     # round 0 compiles the modules, not timed
            loads.append(os.getloadavg()[0])
            for scene, d in dirs.items():
                again_store = os.path.join(work, f"store_again_{scene[:4]}")
                for v in variants:
                    store = os.path.join(work, f"store_{r}_{scene[:4]}_{v[:9]}")
                    if v == "other scans kept":
                        shutil.copytree(other_store, store)
                    elif v.endswith("again"):
                        store = again_store + ("_dir" if v.startswith("DIR") else "")
                    env = dict(base_env, DUPLOG_CACHE="off" if v == "before" else store)
                    argv = ([PYTHON, "-c", BEFORE, "--replay", d] if v == "before"
                            else [tool("scan"), "--replay", d])
                    if v.startswith("DIR"):
                        env.update(before_env)
                        argv = [os.path.join(a.before, "tools", "scan"), "--replay", d]
                    wall, cpu, out = run(argv, env)
                    answers.setdefault(scene, set()).add(out)
                    if r > 0:
                        times[(scene, v)].append((wall, cpu))
            for v in demo_variants:
                store = os.path.join(work, f"demo_{r}" if v.endswith("nothing kept") else "demo_kept")
                env = dict(base_env, DUPLOG_CACHE=store + ("_dir" if v.startswith("DIR") else ""))
                argv = [tool("scan"), "--demo"]
                if v.startswith("DIR"):
                    env.update(before_env)
                    argv = [os.path.join(a.before, "tools", "scan"), "--demo"]
                wall, cpu, _ = run(argv, env)
                if r > 0:
                    times[("demo run", v)].append((wall, cpu))
        print(f"\n{'tools/scan --demo' if a.demo else 'tools/scan --replay DIR'}, fresh processes, "
              f"medians of {a.runs} rounds (wall s, CPU s); "
              f"load average {min(loads[1:]):.1f} to {max(loads[1:]):.1f} at the rounds' starts:")
        for scene in list(dirs) + ["demo run"]:
            vs = demo_variants if scene == "demo run" else variants
            base = statistics.median(w for w, _ in times[(scene, vs[0])])
            for v in vs:
                ws = [w for w, _ in times[(scene, v)]]
                cs = [c for _, c in times[(scene, v)]]
                m = statistics.median(ws)
                print(f"  {scene:12s} {v:17s} {m:5.2f} s wall ({min(ws):.2f} to {max(ws):.2f}), "
                      f"{statistics.median(cs):.2f} s CPU; {base / m:4.1f}x {vs[0]}")
            if scene in answers:
                print(f"  {scene:12s} same assembly printed by every variant and round: {len(answers[scene]) == 1}")
        print("  (tools/scan --demo: the demo scan; 'run before': the store and the frames its first run kept)")
        if a.demo:
            print(f"load average at the end: {os.getloadavg()[0]:.1f}")
            return
        env = dict(base_env, DUPLOG_CACHE=os.path.join(work, "store_again_nine"))
        imp = subprocess.run([PYTHON, "-X", "importtime", tool("scan"), "--replay", dirs["nine blocks"]],
                             capture_output=True, text=True, env=env, timeout=600).stderr
        rows, names = [], set()
        for line in imp.splitlines():
            parts = line.split("|")
            if len(parts) == 3 and parts[1].strip().isdigit():
                names.add(parts[2].strip().split(".")[0])
                if not parts[2].startswith("  "):            # imported by the scan itself
                    rows.append((int(parts[1]), parts[2].strip()))
        rows.sort(reverse=True)
        print("\nlargest imports of a scan (store warm), cumulative ms: "
              + ", ".join(f"{n} {us / 1000:.0f}" for us, n in rows[:8])
              + f"; ProbLog imported: {'problog' in names}, open3d: {'open3d' in names}")
        print(f"load average at the end: {os.getloadavg()[0]:.1f}")
    finally:
        subprocess.run([tool("datalab"), "--stop"], env=base_env, capture_output=True, timeout=60)
        shutil.rmtree(work, ignore_errors=True)


if __name__ == "__main__":
    main()
