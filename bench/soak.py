"""Soak test of the register: writers, readers and tools at once, for a given time.

    .venv/bin/python bench/soak.py [--seconds 30] [--writers 2] [--readers 4] [--waiters 1]
                                   [--tools 2] [--points 200000] [--kill-every 0]

Starts a register of its own (soak<pid>) with a point cloud ``p`` and a
string ``s``, and runs, each in a process of its own, until the time is up:

- writers: write ``p`` again and again, each cloud one value throughout (the
  writer's id in the colours, a counter in the coordinates), of a random size
  between half and all of ``--points``;
- readers: read ``p`` as fast as they can and check that every point of a
  copy holds the same value (a mixed read would show two writes in one copy);
- waiters: block in ``wait`` (as a viewer does) and read each new version;
- tools: run ``str --set s``, ``str --get s``, ``pc show p`` and
  ``datalab --list`` in turn, as a user at a console would;
- with ``--kill-every S``: every S seconds a writer is SIGKILLed (often in
  the middle of a write) and a new one started; readers then see the cloud
  torn until the next write, which is counted, not an error.

Prints, per role: operations and their rate, versions seen, mixed reads
(must be 0), torn reads, errors by kind; tools: runs, failures (must be 0)
and median run time.  Exit status 1 when anything went wrong.
"""

import argparse
import json
import os
import random
import signal
import statistics
import subprocess
import sys
import time
from collections import Counter

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))

TOOL_RUNS = (("str", "--set", "s", "soak text"), ("str", "--get", "s"), ("pc", "show", "p"),
             ("datalab", "--list"))


def _worker(role, register, seconds, ident, points):
    """One process of the soak; prints its counters as one JSON line at the end."""
    import numpy as np

    from duplog.errors import DuplogError, TornWriteError
    from duplog.register import Register

    deadline = time.monotonic() + seconds
    stats = Counter()
    versions = set()
    stop = []
    signal.signal(signal.SIGTERM, lambda *_: stop.append(1))
    h = Register.attach(register).cloud("p")
    rng = np.random.default_rng(ident)
    if role == "writer":
        n_max = points
        xyz = np.empty((n_max, 3), np.float32)
        rgb = np.empty((n_max, 3), np.uint8)
        k = 0
        while time.monotonic() < deadline and not stop:
            n = int(rng.integers(n_max // 2, n_max + 1))
            k += 1
            xyz[:n] = float(k % 1_000_000)
            rgb[:n] = (ident % 256, k % 256, 7)
            try:
                h.write(xyz[:n], rgb[:n])
                stats["writes"] += 1
            except DuplogError as exc:
                stats[f"error {type(exc).__name__}"] += 1
    else:
        v = h.version
        while time.monotonic() < deadline and not stop:
            try:
                if role == "waiter":
                    v = h.wait(v, timeout=0.5)
                xyz, rgb = h.read()
                stats["reads"] += 1
                versions.add(h.version)
                if len(xyz) and not ((xyz == xyz[0, 0]).all() and (rgb == rgb[0]).all()):
                    stats["mixed"] += 1
            except TornWriteError:
                stats["torn"] += 1
                time.sleep(0.001)
            except DuplogError as exc:
                stats[f"error {type(exc).__name__}"] += 1
        stats["versions"] = len(versions)
    print(json.dumps(stats), flush=True)


def _tools(register, seconds, ident):
    env = dict(os.environ, DUPLOG_REGISTER=register)
    deadline = time.monotonic() + seconds
    stats, times = Counter(), []
    k = ident
    while time.monotonic() < deadline:
        args = TOOL_RUNS[k % len(TOOL_RUNS)]
        k += 1
        t0 = time.perf_counter()
        r = subprocess.run([os.path.join(ROOT, "tools", args[0]), *args[1:]], env=env,
                           capture_output=True, text=True, timeout=120)
        times.append(time.perf_counter() - t0)
        stats["runs"] += 1
        if r.returncode == 0:
            continue
        if "torn" in r.stderr:
            stats["torn"] += 1
        else:
            stats["failures"] += 1
            stats[f"failed: {r.stderr.strip()[:80]}"] += 1
    stats["median_ms"] = round(1000 * statistics.median(times), 1) if times else 0
    return stats


def _spawn(role, register, seconds, ident, points):
    return subprocess.Popen([sys.executable, os.path.abspath(__file__), "--worker", role, register,
                             str(seconds), str(ident), str(points)],
                            stdin=subprocess.DEVNULL, stdout=subprocess.PIPE, text=True)


def _collect(procs):
    out = Counter()
    per = []
    for p in procs:
        line = p.communicate(timeout=120)[0].strip().splitlines()
        if p.returncode == 0 and line:
            c = Counter(json.loads(line[-1]))
            per.append(c)
            out.update(c)
    return out, per


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seconds", type=float, default=30.0)
    ap.add_argument("--writers", type=int, default=2)
    ap.add_argument("--readers", type=int, default=4)
    ap.add_argument("--waiters", type=int, default=1)
    ap.add_argument("--tools", type=int, default=2, help="console tool loops")
    ap.add_argument("--points", type=int, default=200_000, help="largest cloud a writer writes")
    ap.add_argument("--kill-every", type=float, default=0.0, metavar="S",
                    help="SIGKILL a writer every S seconds and start another (0: never)")
    ap.add_argument("--worker", nargs=5, help=argparse.SUPPRESS)
    a = ap.parse_args()
    if a.worker:
        role, register, seconds, ident, points = a.worker
        _worker(role, register, float(seconds), int(ident), int(points))
        return 0

    from concurrent.futures import ThreadPoolExecutor

    from duplog.register import admin
    name = f"soak{os.getpid()}"
    reg, _ = admin.start(name)
    try:
        reg.create("p", "pointcloud")
        reg.create("s", "string")
        t0 = time.monotonic()
        writers = [_spawn("writer", name, a.seconds, 1 + i, a.points) for i in range(a.writers)]
        readers = [_spawn("reader", name, a.seconds, 100 + i, a.points) for i in range(a.readers)]
        waiters = [_spawn("waiter", name, a.seconds, 200 + i, a.points) for i in range(a.waiters)]
        with ThreadPoolExecutor(max(1, a.tools)) as pool:
            tool_jobs = [pool.submit(_tools, name, a.seconds, i) for i in range(a.tools)]
            killed = mid_write = 0
            rng = random.Random(0)
            watch = reg.cloud("p")
            if a.kill_every > 0:
                while time.monotonic() - t0 + a.kill_every < a.seconds:
                    time.sleep(a.kill_every)
                    k = rng.randrange(len(writers))
                    writers[k].kill()
                    writers[k].communicate()
                    killed += 1
                    mid_write += watch.is_torn()
                    left = a.seconds - (time.monotonic() - t0)
                    writers[k] = _spawn("writer", name, left, 1000 + killed, a.points)
            w, _ = _collect(writers)
            r, rper = _collect(readers)
            q, qper = _collect(waiters)
            tools = Counter()
            for j in tool_jobs:
                c = j.result()
                med = c.pop("median_ms")
                tools.update(c)
                tools["median_ms"] = max(tools["median_ms"], med)
        wall = time.monotonic() - t0
        final = reg.cloud("p")
        torn_at_end = final.is_torn()
    finally:
        admin.stop(name)

    def errors(c):
        e = {k: v for k, v in c.items() if k.startswith("error ") or k.startswith("failed:")}
        return ", ".join(f"{k} x{v}" for k, v in e.items()) or "none"

    def vers(per):
        vs = [c["versions"] for c in per]
        return f"{min(vs)} / {statistics.median(vs):.0f}" if vs else "-"

    print(f"soak of {wall:.0f} s, register {name}: clouds of {a.points // 2} to {a.points} points"
          + (f", a writer SIGKILLed every {a.kill_every:g} s ({killed} kills, {mid_write} of them "
             f"mid-write)" if a.kill_every else ""))
    print(f"  writers {a.writers}: {w['writes']} writes ({w['writes'] / wall:.0f}/s"
          + (", not counting those of killed writers" if killed else "") + f"), errors {errors(w)}")
    print(f"  readers {a.readers}: {r['reads']} reads ({r['reads'] / wall:.0f}/s), versions seen per "
          f"reader min / median {vers(rper)}, mixed {r['mixed']}, torn {r['torn']}, errors {errors(r)}")
    print(f"  waiters {a.waiters}: {q['reads']} reads ({q['reads'] / wall:.0f}/s), versions seen "
          f"min / median {vers(qper)}, mixed {q['mixed']}, torn {q['torn']}, errors {errors(q)}")
    print(f"  tools {a.tools}: {tools['runs']} runs ({tools['runs'] / wall:.1f}/s), failures "
          f"{tools['failures']}, torn {tools['torn']}, slowest loop's median {tools['median_ms']:.0f} ms"
          + (f"; {errors(tools)}" if tools["failures"] else ""))
    bad = (r["mixed"] + q["mixed"] + tools["failures"]
           + sum(v for c in (w, r, q) for k, v in c.items() if k.startswith("error ")))
    expected_torn = a.kill_every > 0
    if not expected_torn and (r["torn"] + q["torn"] + tools["torn"] or torn_at_end):
        bad += 1
    print("soak: " + ("OK" if not bad else f"{bad} problems"))
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
