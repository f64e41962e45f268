"""Accuracy benchmark: generated assemblies, simulated from four sides, scanned, scored.

    .venv/bin/python bench/accuracy.py [--count 216] [--jobs 2] [--seed 1]
                                       [--levels clean,default,hard] [--out bench/results/accuracy]

For each of ``--count`` assemblies (number of blocks 1 to 9 in turn, seeded by
duplog.evaluation.generate) and each simulator preset in turn (clean: an
ideal sensor in fixed light; default: a real Kinect v1 in a room, whose lamp
of 3000 to 6500 K stands 35 to 75 degrees high, white balance off by up to
15 % per channel and exposure by 25 % per capture; hard: noisier, dimmer,
2700 K and worse white balance; or numbers scaling the default), the
simulated Kinect renders the four views, the scan pipeline (duplog.scan)
runs steps I to IV in-process, and duplog.evaluation.score compares the
assembly representation with the truth on the visible outside.  Each scan
is also scored step by step, to tell which step fails: step II's bins
against the truth's well-visible bins, step III's 2x2 blocks against the
truth split into 2x2 halves.

On the same bins (step II's medians), steps III and IV run again with other
qualitative colours: o1's colours picked (duplog.scan.simulated_colours) in
a colour calibration under another room's light (another seed's lamp, white
balance and exposure), and the thesis's nearest-RGB rule (o1 colour_rule=rgb)
with the default and with the picked colours.

Writes ``OUT.md`` (tables by preset, by light, by number of blocks, by error
class, which step failed first), ``OUT.png`` and ``OUT.json`` (one row per
scan); prints the head of the tables.  The work is spread over ``--jobs``
processes.
"""

import argparse
import json
import os
import statistics
import sys
import time
from collections import Counter, defaultdict


from duplog.evaluation.score import CLASS_TITLES, ERROR_CLASSES  # noqa: E402
from duplog.files import write_atomic  # noqa: E402


# --- one scan, in a worker ---------------------------------------------------

# Colour variants on the same bins: (name, colour rule, picked colours).
VARIANTS = (("picked", "chroma", True), ("rgb", "rgb", False), ("rgb_picked", "rgb", True))
PICK_SEED = 100003          # the colour calibration's room: another seed's light


def run_one(task, emit=None):
    """Simulate, scan and score one assembly; returns a JSON-able row.

    ``emit(row)`` is called with the row of the scan itself before the colour
    variants run (so a variant that never ends loses only itself).
    """
    from duplog.evaluation.generate import generate
    from duplog.scan import sim_options, simulate_and_scan, simulated_colours
    from duplog.evaluation.score import score, set_score, split_d22
    from duplog.evaluation.visibility import visibility
    from duplog.representation import Bin, order_key
    from duplog.settings import OctreeSettings
    from duplog.sim import Simulator
    from duplog.vision import freespace
    from duplog.vision.segmentation import qualitative, segment_arrays

    k, seed, level = task["k"], task["seed"], task["level"]
    truth = generate(k, seed=seed)
    options = sim_options(level, seed=seed)
    t0 = time.perf_counter()
    result = simulate_and_scan(truth, seed=seed, level=level, options=options)
    seconds = time.perf_counter() - t0
    light = Simulator([], options).light
    vis = visibility(truth)
    s = score(truth, result.assembly, vis=vis)
    seen_bins = {(x, z, y, c) for (x, z, y), c in _occ(vis.visible_blocks()).items()
                 if vis.bins.get((x, z, y), 0.0) >= vis.min_fraction}
    found_bins = {(b.x, b.z, b.y, b.c) for b in result.bins}
    occ = _occ(truth)
    wrong_bins = sum(1 for b in result.bins if (b.x, b.z, b.y) in occ and occ[(b.x, b.z, b.y)] != b.c)
    bp, br, _ = set_score(seen_bins, found_bins)
    d22_truth = set(split_d22(vis.visible_blocks()))
    sp, sr, _ = set_score(d22_truth, set(result.blocks))
    # The thesis's way in the same run: step III's first optimum, then step IV.
    from duplog import logic
    plain = score(truth, logic.group_assembly(logic.group_blocks(result.bins)), vis=vis)
    # Jointly, without the evidence from free space (every missing bin P_fn, as before it).
    blind = score(truth, logic.group_jointly(result.bins)[1], vis=vis)
    step, iv_alone = None, None
    if not s.exact:
        step, iv_alone = first_failing_step(truth, vis, result)
    tied = undecidable(vis)
    row = {
        "k": k, "seed": seed, "level": level,
        "truth": [b.fact() for b in truth],
        "scanned": [b.fact() for b in result.assembly],
        "all_visible": s.all_visible, "hidden": len(s.hidden),
        "exact": s.exact, "tp": s.tp, "fp": s.fp, "fn": s.fn,
        "failures": [[f.cls, f.reason] for f in s.failures],
        "bin_precision": bp, "bin_recall": br, "wrong_bins": wrong_bins,
        "d22_precision": sp, "d22_recall": sr,
        "failing_step": step, "iv_alone": iv_alone, "undecidable": tied,
        "first_exact": plain.exact, "first_tp": plain.tp, "first_fp": plain.fp, "first_fn": plain.fn,
        "no_free_space": {"exact": blind.exact, "tp": blind.tp, "fp": blind.fp, "fn": blind.fn,
                          "failures": [[f.cls, f.reason] for f in blind.failures]},
        "temperature": light.temperature, "elevation": light.elevation, "azimuth": light.azimuth,
        "face_ratio": face_ratio(options, light),
        "seconds": seconds, "steps": result.times,
    }
    if emit is not None:
        emit(dict(row))
    # The same bins named otherwise: colours picked under another room's light, the thesis's rule.
    t1 = time.perf_counter()
    pick_options = sim_options(level, seed=seed + PICK_SEED)
    picked, refused = simulated_colours(pick_options, force=True)
    row["pick_temperature"] = Simulator([], pick_options).light.temperature
    row["pick_refused"] = sorted(refused)
    seg = segment_arrays(result.cloud[0], result.cloud[1], OctreeSettings())   # the same bins
    for name, rule, use_picked in VARIANTS:
        o = (picked if use_picked else OctreeSettings()).with_changes(colour_rule=rule)
        bins = sorted((Bin(int(x), int(z), int(y), str(c)) for (x, z, y), c in
                       zip(seg.keys.tolist(), qualitative(seg.median, o).tolist()) if c), key=order_key)
        _, assembly = logic.group_jointly(bins, freespace.evidence(result.space, result.cloud, bins, o))
        v = score(truth, assembly, vis=vis)
        wrong = sum(1 for b in bins if (b.x, b.z, b.y) in occ and occ[(b.x, b.z, b.y)] != b.c)
        row[name] = {"exact": v.exact, "tp": v.tp, "fp": v.fp, "fn": v.fn, "wrong_bins": wrong,
                     "bins": len(bins)}
    row["variant_seconds"] = time.perf_counter() - t1
    return row


def face_ratio(options, light):
    """How much brighter a horizontal face is than the camera-facing one (cosine law)."""
    import math
    a = options.ambient
    el, az = math.radians(light.elevation), math.radians(light.azimuth)
    top = a + (1 - a) * math.sin(el)
    front = a + (1 - a) * max(0.0, math.cos(el) * math.cos(az))
    return top / front


def first_failing_step(truth, vis, result):
    """Which step went wrong first in a failed scan, and could step IV alone have made it?

    II: a bin of the wrong colour, or three or more bins outside every truth
    block (fewer, step III reads as noise);
    III: step III's 2x2 blocks differ from the visible truth split into 2x2
    halves (hidden blocks found or not both count as right);
    IV: otherwise.  ``iv_alone``: step IV, given the true 2x2 halves of the
    visible blocks, returns the visible truth exactly.
    """
    from duplog import logic
    from duplog.evaluation.score import split_d22
    occ = _occ(truth)
    wrong = sum(1 for b in result.bins if (b.x, b.z, b.y) in occ and occ[(b.x, b.z, b.y)] != b.c)
    stray = sum(1 for b in result.bins if (b.x, b.z, b.y) not in occ)
    if wrong or stray >= 3:
        step = "II"
    else:
        visible = set(split_d22(vis.visible_blocks()))
        every = set(split_d22(truth))
        found = set(result.blocks)
        step = "III" if (visible - found) or (found - every) else "IV"
    want = sorted(vis.visible_blocks())
    iv_alone = sorted(logic.group_assembly(sorted(split_d22(want)))) == want
    return step, iv_alone


def undecidable(vis):
    """Whether the visible truth is an assembly ambiguity (thesis 8.1.4) that no scan can decide.

    Step IV, given the visible truth's own 2x2 halves, finds two or more
    assemblies of equal probability (a 2x4 beside a 2x2 of its colour, turned
    either way over three halves): their surfaces are the same, so the pick
    among them is a coin's.
    """
    from duplog.evaluation.score import split_d22
    from duplog.logic import assembly_grouping, knowledge_base
    halves = sorted(split_d22(vis.visible_blocks()))
    _, expl = assembly_grouping.run(knowledge_base(assembly_grouping.KB_NAME), halves, k=2)
    return len(expl) > 1 and expl[1].probability >= expl[0].probability * (1 - 1e-9)


def _occ(blocks):
    from duplog.representation import occupied_bins
    return occupied_bins(blocks)


# --- the report --------------------------------------------------------------

def _f1(rows):
    tp = sum(r["tp"] for r in rows)
    fp = sum(r["fp"] for r in rows)
    fn = sum(r["fn"] for r in rows)
    return 2 * tp / (2 * tp + fp + fn) if tp + fp + fn else 1.0


def _variant_cell(results):
    return (f"{_rate(results):.1%}, {_f1(results):.3f}, "
            f"{sum(r.get('wrong_bins', 0) for r in results)}")


LIGHT_BANDS = (("3000-4000 K", lambda r: r["temperature"] < 4000),
               ("4000-5000 K", lambda r: 4000 <= r["temperature"] < 5000),
               ("5000-6500 K", lambda r: r["temperature"] >= 5000),
               ("face ratio < 1.3", lambda r: r["face_ratio"] < 1.3),
               ("face ratio 1.3-1.7", lambda r: 1.3 <= r["face_ratio"] < 1.7),
               ("face ratio >= 1.7", lambda r: r["face_ratio"] >= 1.7))


def _rate(rows, key="exact"):
    return sum(bool(r[key]) for r in rows) / len(rows) if rows else float("nan")


def table(rows, key, label):
    """Markdown table of accuracy grouped by ``key``."""
    groups = defaultdict(list)
    for r in rows:
        groups[r[key]].append(r)
    out = [f"| {label} | scans | exact | exact (all visible) | block F1 | bin recall | "
           f"bin precision | 2x2 recall | failures |",
           "|---|---|---|---|---|---|---|---|---|"]
    for g in sorted(groups, key=_level_key if key == "level" else None):
        rs = groups[g]
        vis = [r for r in rs if r["all_visible"]]
        fails = Counter(c for r in rs for c, _ in r["failures"])
        out.append(
            f"| {g} | {len(rs)} | {_rate(rs):.1%} | "
            f"{_rate(vis):.1%} ({len(vis)}) | {_f1(rs):.3f} | "
            f"{statistics.fmean(r['bin_recall'] for r in rs):.3f} | "
            f"{statistics.fmean(r['bin_precision'] for r in rs):.3f} | "
            f"{statistics.fmean(r['d22_recall'] for r in rs):.3f} | "
            + (", ".join(f"{c} {n}" for c, n in sorted(fails.items())) or "-") + " |")
    return out


def class_table(rows):
    out = ["| error class | failures | scans with it |", "|---|---|---|"]
    for c in ERROR_CLASSES:
        n = sum(1 for r in rows for f, _ in r["failures"] if f == c)
        m = sum(1 for r in rows if any(f == c for f, _ in r["failures"]))
        out.append(f"| {CLASS_TITLES[c]} | {n} | {m} |")
    return out


def plot(rows, path):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    levels = sorted({r["level"] for r in rows}, key=_level_key)
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2))
    ax = axes[0]
    for lv in levels:
        ks = sorted({r["k"] for r in rows if r["level"] == lv})
        ex = [_rate([r for r in rows if r["level"] == lv and r["k"] == k]) for k in ks]
        f1 = [_f1([r for r in rows if r["level"] == lv and r["k"] == k]) for k in ks]
        line, = ax.plot(ks, ex, "o-", label=f"exact, {lv}")
        ax.plot(ks, f1, "s--", color=line.get_color(), alpha=0.6, label=f"block F1, {lv}")
    ax.set_xlabel("blocks in the assembly")
    ax.set_ylabel("accuracy")
    ax.set_ylim(0, 1.05)
    ax.set_title("by number of blocks")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    ax = axes[1]
    ex = [_rate([r for r in rows if r["level"] == lv]) for lv in levels]
    exv = [_rate([r for r in rows if r["level"] == lv and r["all_visible"]]) for lv in levels]
    f1 = [_f1([r for r in rows if r["level"] == lv]) for lv in levels]
    xs = range(len(levels))
    ax.plot(xs, ex, "o-", label="exact match")
    ax.plot(xs, exv, "^-", label="exact, every block shows a face")
    ax.plot(xs, f1, "s--", label="block F1")
    ax.set_xticks(list(xs), [str(lv) for lv in levels])
    ax.set_xlabel("noise level (simulator preset)")
    ax.set_ylim(0, 1.05)
    ax.set_title("by noise level")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    import io
    png = io.BytesIO()
    fig.savefig(png, format="png", dpi=110)
    write_atomic(path, png.getvalue())
    plt.close(fig)


def report(rows, args, wall):
    rows = sorted(rows, key=lambda r: (_level_key(r["level"]), r["k"], r["seed"]))
    times = [r["seconds"] for r in rows]
    lines = ["# DupLog accuracy benchmark", "",
             f"{len(rows)} scans of generated assemblies (seed {args.seed}), "
             f"{wall:.0f} s wall time on {args.jobs} processes; median scan "
             f"{statistics.median(times):.2f} s (simulation included).", "",
             "Exact: the assembly representation equals the truth on the visible outside "
             "(duplog.evaluation.score). *All visible*: the scans whose every block shows a face. "
             "Goals: default >= 97% exact and block F1 >= 0.99, with the default o1 and with colours "
             "picked under other light; hard >= 90% exact. Bin recall and "
             "precision: step II's bins against the truth's well-visible bins; 2x2 recall: "
             "step III's blocks against the visible truth split into 2x2 halves.", ""]
    for lv in sorted({r["level"] for r in rows}, key=_level_key):
        rs = [r for r in rows if r["level"] == lv]
        vis = [r for r in rs if r["all_visible"]]
        lines.append(f"- noise level {lv}: exact {_rate(rs):.1%} of {len(rs)}; "
                     f"all visible: exact {_rate(vis):.1%} of {len(vis)}, block F1 "
                     f"{_f1(vis):.3f}; all scans block F1 {_f1(rs):.3f}")
    lines += ["", "Steps III and IV run jointly: step III's tied groupings are judged by step IV "
              "(duplog.logic.group_jointly). The thesis's way, step III's first optimum then "
              "step IV, on the same bins in the same run:", ""]
    for lv in sorted({r["level"] for r in rows}, key=_level_key):
        rs = [r for r in rows if r["level"] == lv]
        first = [{"tp": r["first_tp"], "fp": r["first_fp"], "fn": r["first_fn"]} for r in rs]
        lines.append(f"- noise level {lv}: first optimum: exact "
                     f"{sum(r['first_exact'] for r in rs) / len(rs):.1%}, block F1 {_f1(first):.3f}; "
                     f"joint: exact {_rate(rs):.1%}, block F1 {_f1(rs):.3f}")
    lines += ["", "Undecidable: scans whose visible truth is an assembly ambiguity (8.1.4) that step IV, "
              "given the truth's own 2x2 halves, ties with another assembly of the same surface "
              "(the simulator renders a 2x4 and two 2x2 side by side alike, so no scan can tell them "
              "apart; step IV takes the first):", ""]
    for lv in sorted({r["level"] for r in rows}, key=_level_key):
        rs = [r for r in rows if r["level"] == lv and "undecidable" in r]
        if rs:
            tied = [r for r in rs if r["undecidable"]]
            rest = [r for r in rs if not r["undecidable"]]
            lines.append(f"- noise level {lv}: {len(tied)} of {len(rs)} undecidable, "
                         f"{sum(not r['exact'] for r in tied)} of them lost; on the others: exact "
                         f"{_rate(rest):.1%}, block F1 {_f1(rest):.3f}")
    lines += ["", "Without the evidence from free space (steps III and IV jointly, every missing "
              "bin of a block a false negative P_fn, as before it), on the same bins in the same run:", ""]
    for lv in sorted({r["level"] for r in rows}, key=_level_key):
        rs = [r for r in rows if r["level"] == lv and "no_free_space" in r]
        if rs:
            blind = [r["no_free_space"] for r in rs]
            fails = Counter(c for b in blind for c, _ in b.get("failures", ()))
            lines.append(f"- noise level {lv}: exact {_rate(blind):.1%}, block F1 {_f1(blind):.3f}; "
                         f"with it {_rate(rs):.1%}, {_f1(rs):.3f}; failures without it: "
                         + (", ".join(f"{c} {n}" for c, n in sorted(fails.items())) or "-"))
    lines += ["", "## Colours: rules and picks on the same bins", "",
              "Default o1: the chroma rule with o1's default colours (no colorpick). Picked: o1's "
              "colours and spreads from a colour calibration (duplog.scan.simulated_colours) under "
              "another room's light. Thesis rgb: o1 colour_rule=rgb, the nearest colour by squared "
              "RGB distance. Wrong bins: bins of a block named another colour.", "",
              "| preset | default o1: exact, F1, wrong bins | picked under other light | "
              "thesis rgb, default o1 | thesis rgb, picked | picks refused |",
              "|---|---|---|---|---|---|"]
    for lv in sorted({r["level"] for r in rows}, key=_level_key):
        rs = [r for r in rows if r["level"] == lv]
        cells = [_variant_cell([{"exact": r["exact"], "tp": r["tp"], "fp": r["fp"], "fn": r["fn"],
                                 "wrong_bins": r.get("wrong_bins", 0)} for r in rs])]
        cells += [_variant_cell([r[name] for r in rs]) for name, _, _ in VARIANTS]
        refused = sum(len(r.get("pick_refused", [])) for r in rs)
        lines.append(f"| {lv} | " + " | ".join(cells) + f" | {refused} of {4 * len(rs)} |")
    lines += ["", "## By light", "",
              "The room's lamp per scan: colour temperature, and how much brighter horizontal faces "
              "are than the camera-facing ones (cosine law; *face ratio*). Exact with the default o1, "
              "with colours picked under other light, and with the thesis's rule.", "",
              "| preset | light | scans | exact, default o1 | exact, picked | exact, thesis rgb | "
              "block F1, default o1 |", "|---|---|---|---|---|---|---|"]
    for lv in sorted({r["level"] for r in rows}, key=_level_key):
        rs = [r for r in rows if r["level"] == lv]
        for label, pred in LIGHT_BANDS:
            sub = [r for r in rs if pred(r)]
            if not sub:
                continue
            lines.append(f"| {lv} | {label} | {len(sub)} | {_rate(sub):.1%} | "
                         f"{_rate([r['picked'] for r in sub]):.1%} | {_rate([r['rgb'] for r in sub]):.1%} | "
                         f"{_f1(sub):.3f} |")
    lines += ["", "## By noise level", ""] + table(rows, "level", "noise level")
    for lv in sorted({r["level"] for r in rows}, key=_level_key):
        lines += ["", f"## By number of blocks, noise level {lv}", ""]
        lines += table([r for r in rows if r["level"] == lv], "k", "blocks")
    lines += ["", "## Error classes (thesis 8.1; rules in duplog/score.py)", ""] + class_table(rows)
    lines += ["", "## Which step fails first (failed scans)", "",
              "II: a bin of a wrong colour, or 3 or more bins outside every block; III: step III's 2x2 blocks "
              "differ from the visible truth's 2x2 halves; IV: step III was right. *IV alone*: "
              "step IV given the true 2x2 halves returns the truth.", "",
              "| noise level | failed | first failing step II | III | IV | IV alone right |",
              "|---|---|---|---|---|---|"]
    for lv in sorted({r["level"] for r in rows}, key=_level_key):
        bad = [r for r in rows if r["level"] == lv and not r["exact"]]
        c = Counter(r.get("failing_step") for r in bad)
        ok = sum(1 for r in bad if r.get("iv_alone"))
        lines.append(f"| {lv} | {len(bad)} | {c.get('II', 0)} | {c.get('III', 0)} | "
                     f"{c.get('IV', 0)} | {ok} of {len(bad)} |")
    steps = defaultdict(list)
    for r in rows:
        for name, t in (r.get("steps") or {}).items():
            steps[name].append(t)
    if steps:
        lines += ["", "## Median time per step, s", "", "| step | median |", "|---|---|"]
        lines += [f"| {name} | {statistics.median(ts):.3f} |" for name, ts in steps.items()]
    slow = [r for r in rows if r.get("timeout")]
    if slow:
        lines += ["", "## Timeouts", "", f"More than {args.timeout:g} s (killed, counted as failed; "
                  "the scan itself when its row has no light, else its colour variants):", ""]
        lines += [f"- {r['level']}, {r['k']} blocks, seed {r['seed']}: "
                  + ("the scan" if r.get("failing_step") == "timeout" else "the colour variants")
                  for r in slow]
    bad = [r for r in rows if not r["exact"]][:25]
    if bad:
        lines += ["", "## Some failures", ""]
        for r in bad:
            lines.append(f"- level {r['level']}, {r['k']} blocks, seed {r['seed']}, "
                         f"step {r.get('failing_step')} first: "
                         + "; ".join(f"{c}: {why}" for c, why in r["failures"]))
    lines += ["", f"![accuracy]({os.path.basename(args.out)}.png)", ""]
    return lines


def _level(text):
    text = text.strip()
    try:
        return float(text)
    except ValueError:
        return text


LEVEL_ORDER = {"clean": 0, "default": 1, "hard": 2}


def _level_key(lv):
    return (0, LEVEL_ORDER.get(lv, 9), "") if isinstance(lv, str) else (1, lv, "")


# --- the workers ---------------------------------------------------------------

def _serve(conn):
    """A worker: run the tasks the pipe brings, send ("main", row) then ("done", row)."""
    while True:
        task = conn.recv()
        if task is None:
            return
        row = run_one(task, emit=lambda r: conn.send(("main", r)))
        conn.send(("done", row))


def _timed_out(task, row, seconds):
    """The row of a task that ran out of time: a failed scan, or its variants failed."""
    if row is None:
        from duplog.evaluation.generate import generate
        from duplog.evaluation.visibility import visibility
        truth = generate(task["k"], seed=task["seed"])
        fn = len(visibility(truth).visible_blocks())
        row = {"k": task["k"], "seed": task["seed"], "level": task["level"],
               "truth": [b.fact() for b in truth], "scanned": [], "all_visible": True, "hidden": 0,
               "exact": False, "tp": 0, "fp": 0, "fn": fn, "failures": [["noise", "timeout"]],
               "bin_precision": 0.0, "bin_recall": 0.0, "wrong_bins": 0, "d22_precision": 0.0,
               "d22_recall": 0.0, "failing_step": "timeout", "iv_alone": None, "first_exact": False,
               "first_tp": 0, "first_fp": 0, "first_fn": fn, "temperature": float("nan"),
               "elevation": float("nan"), "azimuth": float("nan"), "face_ratio": float("nan"),
               "seconds": seconds, "steps": {}}
    row = dict(row)
    row["timeout"] = True
    for name, _, _ in VARIANTS:
        row.setdefault(name, {"exact": False, "tp": 0, "fp": 0, "fn": row["tp"] + row["fn"],
                              "wrong_bins": 0, "bins": 0, "timeout": True})
    row.setdefault("pick_refused", [])
    return row


def run_tasks(tasks, jobs, timeout):
    """Yield each task's row, ``jobs`` worker processes at a time.

    A worker whose scan (or whose colour variants) runs longer than
    ``timeout`` seconds is killed and replaced; its task counts as failed
    (``timeout`` in the row).
    """
    import multiprocessing as mp
    from multiprocessing.connection import wait
    ctx = mp.get_context("forkserver")
    pending = list(reversed(tasks))
    workers = {}        # conn -> [process, task, main row, started]

    def start():
        a, b = ctx.Pipe()
        proc = ctx.Process(target=_serve, args=(b,), daemon=True)
        proc.start()
        b.close()
        return a, proc

    def assign(conn, proc):
        if pending:
            task = pending.pop()
            conn.send(task)
            workers[conn] = [proc, task, None, time.monotonic()]
        else:
            conn.send(None)
            proc.join()
            conn.close()

    for _ in range(max(1, min(jobs, len(tasks)))):
        assign(*start())
    while workers:
        ready = wait(list(workers), timeout=5.0)
        for conn in ready:
            proc, task, main, _ = workers[conn]
            try:
                kind, row = conn.recv()
            except EOFError:
                del workers[conn]
                yield _timed_out(task, main, 0.0)
                assign(*start())
                continue
            if kind == "main":
                workers[conn][2] = row
                workers[conn][3] = time.monotonic()
                continue
            del workers[conn]
            yield row
            assign(conn, proc)
        now = time.monotonic()
        for conn, (proc, task, main, started) in list(workers.items()):
            if now - started > timeout:
                proc.kill()
                proc.join()
                conn.close()
                del workers[conn]
                yield _timed_out(task, main, now - started)
                assign(*start())


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--count", type=int, default=216,
                   help="scans in all, spread over the levels; blocks cycle 1 to 9")
    p.add_argument("--jobs", type=int, default=2, help="worker processes")
    p.add_argument("--seed", type=int, default=1, help="first seed")
    p.add_argument("--levels", default="clean,default,hard",
                   help="simulator presets (clean, default, hard) or numbers (0 ideal, 1 default), "
                        "comma separated")
    p.add_argument("--out", default=os.path.join(os.path.dirname(os.path.abspath(__file__)),
                                                 "results", "accuracy"))
    p.add_argument("--timeout", type=float, default=300.0,
                   help="seconds a scan (or its colour variants) may take before it counts as failed")
    args = p.parse_args(argv)
    levels = [_level(x) for x in args.levels.split(",")]
    # Spread the count over levels, more at the default level; k cycles 1..9.
    tasks = []
    for i in range(args.count):
        lv = levels[i % len(levels)] if len(levels) > 1 else levels[0]
        k = 1 + (i // len(levels)) % 9
        tasks.append({"k": k, "seed": args.seed + i, "level": lv})
    os.makedirs(os.path.dirname(args.out) or ".", exist_ok=True)
    from tqdm import tqdm
    bar = tqdm(total=len(tasks), unit="scan", file=sys.stderr)
    rows = []
    t0 = time.monotonic()
    for row in run_tasks(tasks, args.jobs, args.timeout):
        rows.append(row)
        bar.set_postfix_str(f"exact {_rate(rows):.0%}", refresh=False)
        bar.update()
    bar.close()
    wall = time.monotonic() - t0
    lines = report(rows, args, wall)
    write_atomic(args.out + ".md", "\n".join(lines))
    write_atomic(args.out + ".json", json.dumps(rows, indent=1))
    plot(rows, args.out + ".png")
    head = lines[:lines.index("## By noise level") + 4 + len(levels)]
    steps_at = lines.index("## Which step fails first (failed scans)")
    print("\n".join(head + [""] + lines[steps_at:steps_at + 6 + len(levels)]))
    print(f"wrote {args.out}.md, .png, .json")
    return 0


if __name__ == "__main__":
    sys.exit(main())
