"""Steps III and IV: first sight, recurring groups, rescans, cold tools, scaling, hard inputs, a baseline.

    .venv/bin/python bench/logic.py            # about three minutes
    .venv/bin/python bench/logic.py --quick    # fewer repetitions, no 100-block scene

Scenes are seeded assemblies of duplog.evaluation.generate; their bins are the visible
surface (bins with a face open sideways or up), as a scan sees them.

* warm, first sight: steps III and IV in one process, KBs loaded, no store,
  every query grounded and solved (the process's memo cleared before each
  run); the same with ProbLog's grounder (DUPLOG_GROUNDER=problog) in the same
  run.  Recurring groups: the same with a store that holds what scans of
  other random assemblies left (a copy each run, never this scene's own
  entries).  Hot: the same scan again.  A scan after a change: one block
  taken off, the first scan's ground programs and answers kept in the process
  (as a long-running scanner has them); also with ProbLog's grounder.  First
  sight and the scan after a change also with evidence from free space as a
  scan gives it (step III's rays facts; scene_evidence), in the same run.
* cold: the whole pipe through the tools, form | probfilter III | form |
  probfilter IV, four processes, the store empty and warm.
* scaling: 1 to 9 blocks of set D; 25, 50, 100 blocks with SR1 lifted and the
  grid widened (kb/domain_open.pl); first sight.
* hard inputs (issue 12): more 2x2 blocks than set D makes, far more (refused),
  a full 200-bin layer for step III, also with 20 explanations; goal < 1 s each.
* baseline: the straightforward encoding, the whole scene as one ProbLog
  program (rules computing all geometry from the bins, no split, no static
  facts), parsed, grounded and solved at once by the same MaxSAT solver; and
  once by ProbLog's own route (CNF, bundled maxsatz) with problog_max weights.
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
from duplog.logic import assembly_grouping, block_grouping, knowledge_base  # noqa: E402
from duplog.logic.engine import KB_DIR, KnowledgeBase  # noqa: E402
from duplog.representation import Bin, Block, format_facts, occupied_bins  # noqa: E402

NINE_SEED = 1
OPEN_DOMAIN = os.path.join(KB_DIR, "domain_open.pl")


def visible_bins(blocks):
    occ = occupied_bins(blocks)
    return sorted(Bin(x, z, y, c) for (x, z, y), c in occ.items()
                  if any(n not in occ for n in ((x + 1, z, y), (x - 1, z, y), (x, z + 1, y),
                                                (x, z - 1, y), (x, z, y + 1))))


def median_ms(f, runs):
    ts = []
    for _ in range(runs):
        t = time.perf_counter()
        f()
        ts.append((time.perf_counter() - t) * 1e3)
    return statistics.median(ts)


def scene_evidence(blocks, rows_above=2):
    """Evidence from free space as a scan of ``blocks`` gives it: every bin of grid G up to
    ``rows_above`` rows over the top that no block fills seen empty, the filled bins that
    show no face (not in visible_bins) unknown."""
    from duplog.grid import N
    from duplog.representation import Evidence
    occ = occupied_bins(blocks)
    top = max((y for _, _, y in occ), default=-1) + rows_above
    seen = {(b.x, b.z, b.y) for b in visible_bins(blocks)}
    empty = frozenset((x, z, y) for x in range(-N, N) for z in range(-N, N) for y in range(top + 1)
                      if (x, z, y) not in occ)
    return Evidence(empty, frozenset(c for c in occ if c not in seen))


def steps(kb3, kb4, bins, memo=False, evidence=None):
    if not memo:
        kb3.clear_memo()
        kb4.clear_memo()
    blocks, _ = block_grouping.run(kb3, bins, evidence=evidence)
    assembly, _ = assembly_grouping.run(kb4, blocks)
    return blocks, assembly


# --- the baseline -----------------------------------------------------------------

BASELINE_III = r"""
param(p_block, 0.95). param(p_fn, 0.2). param(p_fp, 0.02).
colbin(X, Z, L, C) :- bin(X, Z, Y, C), L is Y // 2.
column(X, Z, L, C, 2) :- colbin(X, Z, L, C), Y0 is 2 * L, Y1 is Y0 + 1, bin(X, Z, Y0, C), bin(X, Z, Y1, C).
column(X, Z, L, C, 1) :- colbin(X, Z, L, C), Y0 is 2 * L, Y1 is Y0 + 1, bin(X, Z, Y0, C), \+ bin(X, Z, Y1, C).
column(X, Z, L, C, 1) :- colbin(X, Z, L, C), Y0 is 2 * L, Y1 is Y0 + 1, bin(X, Z, Y1, C), \+ bin(X, Z, Y0, C).
count(X, Z, L, C, N) :- column(X, Z, L, C, N).
count(X, Z, L, C, 0) :- \+ column(X, Z, L, C, _).
offset(0, 0). offset(1, 0). offset(0, 1). offset(1, 1).
window(QX, QZ, L, C) :- column(X, Z, L, C, _), offset(DX, DZ), QX is X - DX, QZ is Z - DZ.
held(QX, QZ, L, C, N) :- X1 is QX + 1, Z1 is QZ + 1, count(QX, QZ, L, C, A), count(X1, QZ, L, C, B),
    count(QX, Z1, L, C, D), count(X1, Z1, L, C, E), N is A + B + D + E.
candidate(QX, QZ, L, C, N) :- window(QX, QZ, L, C), held(QX, QZ, L, C, N),
    grid_bound(B), QX >= -B, QZ >= -B, QX + 2 =< B, QZ + 2 =< B.
P :: block(QX, QZ, L, C) :- candidate(QX, QZ, L, C, N), param(p_block, PB), param(p_fn, PF), P is PB * PF ** (8 - N).
P :: noise(X, Z, L, C) :- column(X, Z, L, C, N), param(p_fp, PN), P is PN ** N.
covered(X, Z, L, C) :- offset(DX, DZ), QX is X - DX, QZ is Z - DZ, block(QX, QZ, L, C).
explained(X, Z, L, C) :- noise(X, Z, L, C).
explained(X, Z, L, C) :- covered(X, Z, L, C).
unexplained :- column(X, Z, L, C, _), \+ explained(X, Z, L, C).
near(DX, DZ) :- between(-1, 1, DX), between(-1, 1, DZ), b(DX, DZ) \= b(0, 0).
overlapping :- block(X1, Z1, L, C1), near(DX, DZ), X2 is X1 + DX, Z2 is Z1 + DZ,
    block(X2, Z2, L, C2), b(X1, Z1, C1) @< b(X2, Z2, C2).
grouping :- \+ unexplained, \+ overlapping.
"""

BASELINE_IV_SR1 = r"""
too_many :- fixed_set, in_set(Brick, C, N), N1 is N + 1, chosen_at_least(N1, Brick, C, first).
chosen_at_least(0, _, _, _).
chosen_at_least(K, Brick, C, After) :-
    K > 0, kind(Kind, _, _, Brick), block(Kind, X, Z, L, C),
    B = b(Kind, X, Z, L), After @< B, K1 is K - 1, chosen_at_least(K1, Brick, C, B).
"""

BASELINE_IV_GEOMETRY = r"""
gap(K, X, Z, L, C) :- tile(K, DX, DZ), X2 is X + DX, Z2 is Z + DZ, \+ cube(X2, Z2, L, C).
fits(K, X, Z, L, C) :- cube(X, Z, L, C), kind(K, _, _, _), \+ gap(K, X, Z, L, C).
part(K, X, Z, L, C, PX, PZ) :- fits(K, X, Z, L, C), tile(K, DX, DZ), PX is X + DX, PZ is Z + DZ.
tiles_with(K, X, Z, L, C, PX, PZ, QX, QZ) :- part(K, X, Z, L, C, PX, PZ), part(K, X, Z, L, C, QX, QZ),
    b(QX, QZ) \= b(PX, PZ).
rests_on(X, Z, L, X2, Z2, L1) :- cube(X, Z, L, _), L > 0, L1 is L - 1, cube(X2, Z2, L1, _),
    abs(X - X2) < 2, abs(Z - Z2) < 2.
shares(K1, X1, Z1, C1, K2, X2, Z2, C2, L) :- part(K1, X1, Z1, L, C1, PX, PZ), part(K2, X2, Z2, L, C2, PX, PZ),
    b(K1, X1, Z1, C1) @< b(K2, X2, Z2, C2).
clash(X1, Z1, X2, Z2, L) :- cube(X1, Z1, L, C1), cube(X2, Z2, L, C2), b(X1, Z1, C1) @< b(X2, Z2, C2),
    abs(X1 - X2) < 2, abs(Z1 - Z2) < 2.
on_grid_surface(0).
"""


def baseline_solve(program_text, goal, maxsatz_timeout=None):
    """Parse, ground and solve one whole program; the true facts of the best explanation.

    Solved by RC2 (our solver, so that the comparison is of the encodings);
    with ``maxsatz_timeout`` also by ProbLog's own route (CNF in DIMACS, the
    bundled maxsatz), whose time is recorded in TIMES (None: timed out).
    """
    from problog.cnf_formula import CNF
    from problog.constraint import TrueConstraint
    from problog.engine import DefaultEngine
    from problog.evaluator import SemiringLogProbability
    from problog.formula import LogicDAG, LogicFormula
    from problog.logic import Term
    from problog.program import PrologString

    from duplog.logic.engine import Ground, best_explanations

    engine = DefaultEngine(unknown=DefaultEngine.UNKNOWN_FAIL)
    db = engine.prepare(PrologString(program_text))
    lf = engine.ground(db, Term(goal), target=LogicFormula(), label="query")
    dag = LogicDAG.create_from(lf)
    q = [i for _, i, _ in dag.labeled()][0]
    best = best_explanations([(Ground.of_formula(dag, q), None)], 1)[0]
    if maxsatz_timeout:
        class ExplanationWeights(SemiringLogProbability):
            def neg_value(self, a, key=None):
                return self.one()
        cnf = CNF.create_from(dag)
        cnf.add_constraint(TrueConstraint(q))
        from problog import root_path
        exe = root_path("problog", "bin", "linux", "maxsatz")
        # maxsatz appends to "resulttable" in its working directory: run it in
        # a temporary directory that goes away afterwards.
        with tempfile.TemporaryDirectory(prefix="duplog_bench_logic_") as tmp:
            path = os.path.join(tmp, "baseline.wcnf")
            with open(path, "w") as f:
                f.write(cnf.to_dimacs(weighted=int, semiring=ExplanationWeights()))
            t = time.perf_counter()
            try:
                subprocess.run([exe, path], capture_output=True, timeout=maxsatz_timeout, check=False, cwd=tmp)
                TIMES.append((time.perf_counter() - t) * 1e3)
            except subprocess.TimeoutExpired:
                TIMES.append(None)
    return [(f, a) for f, a in best.facts]


TIMES = []


def baseline(bins, blocks, maxsatz_timeout=None):
    """Steps III and IV the straightforward way; returns (d22 blocks, assembly)."""
    domain = open(os.path.join(KB_DIR, "domain.pl")).read()
    facts3 = "".join(f"bin({b.x},{b.z},{b.y},{b.c}).\n" for b in bins)
    found = baseline_solve(domain + BASELINE_III + facts3, "grouping", maxsatz_timeout)
    d22 = sorted(Block("d22", *args) for f, args in found if f == "block")
    kb4 = open(os.path.join(KB_DIR, "assembly_grouping.pl")).read()
    for static in ("static(kind_probability, 2).", "static(levels, 1).", "static(level_below, 2)."):
        kb4 = kb4.replace(static, "")
    # The SR1 count without Python's numbering of the candidates.
    kb4 = kb4[:kb4.index("too_many :-")] + BASELINE_IV_SR1 + kb4[kb4.index("% The query"):]
    facts4 = "".join(f"cube({b.x},{b.z},{b.y},{b.c}).\n" for b in d22)
    chosen = baseline_solve(domain + kb4 + BASELINE_IV_GEOMETRY + facts4, "assembly", maxsatz_timeout)
    assembly = sorted(Block(*args) for f, args in chosen if f == "block")
    return d22, assembly


# --- the runs ------------------------------------------------------------------------

def fresh_kbs(store=False, domain=None):
    kw = {"domain": domain} if domain else {}
    return (KnowledgeBase(os.path.join(KB_DIR, "block_grouping.pl"), store=store, **kw),
            KnowledgeBase(os.path.join(KB_DIR, "assembly_grouping.pl"), store=store, **kw))


def fill_store(store, count):
    """Scan the visible bins of ``count`` random assemblies (not the nine-block scene) into a store."""
    kb3, kb4 = fresh_kbs(store)
    for i in range(count):
        scene = generate(1 + i % 9, seed=10_000 + i)
        steps(kb3, kb4, visible_bins(scene), memo=True)


def on_copy(store, work):
    """KBs on a fresh copy of a store."""
    import shutil
    d = tempfile.mkdtemp(dir=work)
    shutil.rmtree(d)
    shutil.copytree(store, d)
    return fresh_kbs(d)


def hard_inputs():
    """(name, step, data): what issue 12 found slow, and the worst step III can give from grid G."""
    from duplog.representation import Block
    red7 = [Block("d22", x, z, 0, "r") for x, z in
            [(-5, -5), (-5, -3), (-5, -1), (-5, 1), (-5, 3), (-3, -5), (-3, -3)]]
    cells = [(x, z) for x in range(-5, 5, 2) for z in range(-5, 5, 2)]
    pairs = []
    for x0, z0 in ((-5, -5), (-5, -1), (-5, 3), (1, -5)):
        pairs += [Block("d22", x0, z0, 0, "r"), Block("d22", x0 + 2, z0, 0, "r")]
    import random
    rng = random.Random(3)
    colours = list("r" * 9 + "g" * 7 + "b" * 7 + "y" * 7)        # set D's tiles + 4 of each colour
    rng.shuffle(colours)
    worst = [Block("d22", cells[i % 25][0], cells[i % 25][1], i // 25, c) for i, c in enumerate(colours)]
    clutter = []
    for c in colours:
        while True:
            b = Block("d22", rng.randrange(-5, 4), rng.randrange(-5, 4), rng.randint(0, 5), c)
            if all((b.x, b.z, b.y) != (o.x, o.z, o.y) for o in clutter):
                break
        clutter.append(b)
    layer = [Block("d22", x, z, 0, "r") for x, z in cells]
    mixed = [Block("d22", x, z, y, "rgby"[(x + z + y) % 4]) for y in range(6) for x, z in cells]
    bins200 = [Bin(x, z, y, "r") for x in range(-5, 5) for z in range(-5, 5) for y in (0, 1)]
    return [("7 red 2x2 (issue 12's input: 2 left out)", "IV", red7),
            ("8 red 2x2 (3 left out)", "IV", red7 + [Block("d22", -3, -1, 0, "r")]),
            ("4 red pairs (3 left out)", "IV", pairs),
            ("30 2x2, set D's tiles + 4 of each colour, 2 layers", "IV", worst),
            ("30 2x2 of those colours scattered over 6 layers", "IV", clutter),
            ("25 red 2x2, a full layer (refused)", "IV", layer),
            ("150 mixed 2x2, six full layers (refused)", "IV", mixed),
            ("200 bins, a full layer of one colour", "III", bins200),
            ("the same, 20 explanations (the most --explain gives)", "III20", bins200)]


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="fewer repetitions, no 100-block scene")
    ap.add_argument("--others", type=int, default=150,
                    help="random assemblies scanned into the store for 'recurring groups' (150)")
    a = ap.parse_args(argv)
    runs = 3 if a.quick else 7
    work = tempfile.mkdtemp(prefix="duplog_bench_logic_")

    print(f"load average at the start: {os.getloadavg()[0]:.1f}")
    kb3, kb4 = fresh_kbs()
    nine = generate(9, seed=NINE_SEED)
    bins = visible_bins(nine)
    blocks, assembly = steps(kb3, kb4, bins)
    print(f"nine-block assembly (seed {NINE_SEED}): {len(bins)} visible bins -> {len(blocks)} 2x2 blocks"
          f" -> {len(assembly)} blocks, round trip {'ok' if sorted(assembly) == sorted(nine) else 'DIFFERS'}")

    t3 = median_ms(lambda: (kb3.clear_memo(), block_grouping.run(kb3, bins)), runs)
    t4 = median_ms(lambda: (kb4.clear_memo(), assembly_grouping.run(kb4, blocks)), runs)
    warm = median_ms(lambda: steps(kb3, kb4, bins), runs)
    hot = median_ms(lambda: steps(kb3, kb4, bins, memo=True), runs)
    print(f"warm, first sight (every query grounded and solved): step III {t3:.0f} ms, step IV {t4:.0f} ms,"
          f" both {warm:.0f} ms (goal < 150)")
    os.environ["DUPLOG_GROUNDER"] = "problog"       # the same, ProbLog's grounder for every query
    p3, p4 = fresh_kbs()
    warm_p = median_ms(lambda: steps(p3, p4, bins), runs)
    del os.environ["DUPLOG_GROUNDER"]
    print(f"  the same with ProbLog's grounder (DUPLOG_GROUNDER=problog): {warm_p:.0f} ms"
          f" ({warm_p / warm:.1f}x duplog.logic.grounder's)")
    ev = scene_evidence(nine)
    t3e = median_ms(lambda: (kb3.clear_memo(), block_grouping.run(kb3, bins, evidence=ev)), runs)
    warm_e = median_ms(lambda: steps(kb3, kb4, bins, evidence=ev), runs)
    print(f"  with evidence from free space ({len(ev.empty)} bins seen empty, {len(ev.unknown)} unknown):"
          f" step III {t3e:.0f} ms, both {warm_e:.0f} ms ({warm_e / warm:.2f}x)")
    t = time.perf_counter()
    others = os.path.join(work, "others")
    fill_store(others, a.others)
    print(f"  (store filled by scans of {a.others} other random assemblies in {time.perf_counter() - t:.0f} s)")
    recurring, counts = [], []
    for _ in range(runs):
        k3, k4 = on_copy(others, work)
        recurring.append(median_ms(lambda: steps(k3, k4, bins, memo=True), 1))
        counts.append((k3.groundings, k4.groundings))
    print(f"warm, recurring groups kept (that store): {statistics.median(recurring):.0f} ms (goal < 150);"
          f" grounded anew: step III {counts[0][0]} queries (columns), step IV {counts[0][1]}")
    print(f"warm, the same scan again (answers kept): {hot:.1f} ms")

    # A scan after a change: one block taken off (every way that leaves a valid
    # assembly), the first scan's ground programs and answers kept in the process.
    from duplog.assembly import violations
    changed = [nine[:i] + nine[i + 1:] for i in range(len(nine)) if not violations(nine[:i] + nine[i + 1:])]
    for grounder in ("duplog", "problog"):
        os.environ["DUPLOG_GROUNDER"] = grounder
        rescan, rescan_e = [], []
        for v in changed:
            vb = visible_bins(v)
            for out, first_ev, ev_v in ((rescan, None, None), (rescan_e, ev, scene_evidence(v))):
                k3, k4 = fresh_kbs()
                steps(k3, k4, bins, memo=True, evidence=first_ev)
                out.append(median_ms(lambda: steps(k3, k4, vb, memo=True, evidence=ev_v), 1))
        print(f"warm, a scan after one block is taken off ({len(changed)} ways; the first scan kept;"
              f" {'ProbLog' + chr(39) + 's grounder' if grounder == 'problog' else 'duplog.logic.grounder'}):"
              f" {statistics.median(rescan):.0f} ms (goal < 50);"
              f" with evidence from free space {statistics.median(rescan_e):.0f} ms")
    del os.environ["DUPLOG_GROUNDER"]

    bare = median_ms(lambda: subprocess.run([sys.executable, "-c", "pass"], check=True), 3)
    imp = median_ms(lambda: subprocess.run(
        [sys.executable, "-c", "import problog.engine, problog.program, problog.formula"], check=True), 3)
    tmp = os.path.join(work, "bins.txt")
    with open(tmp, "w") as f:
        f.write(format_facts(bins))
    t = lambda n: os.path.join(ROOT, "tools", n)  # noqa: E731
    pipe = (f"{t('form')} < {tmp} | {t('probfilter')} {KB_DIR}/block_grouping.pl | {t('form')} |"
            f" {t('probfilter')} {KB_DIR}/assembly_grouping.pl > /dev/null")
    cold_env = lambda store: dict(os.environ, DUPLOG_CACHE=store)  # noqa: E731
    cold_first = median_ms(lambda: subprocess.run(["bash", "-o", "pipefail", "-c", pipe], check=True,
                                                  env=cold_env(tempfile.mkdtemp(dir=work))), 3)
    warm_store = os.path.join(work, "pipe")
    subprocess.run(["bash", "-o", "pipefail", "-c", pipe], check=True, env=cold_env(warm_store))
    cold_again = median_ms(lambda: subprocess.run(["bash", "-o", "pipefail", "-c", pipe], check=True,
                                                  env=cold_env(warm_store)), 3)
    print(f"python start {bare:.0f} ms; ProbLog import {imp - bare:.0f} ms")
    print(f"cold pipe form | probfilter III | form | probfilter IV: store empty {cold_first:.0f} ms,"
          f" the same bins again {cold_again:.0f} ms (goal < 1000)")

    print("scaling, set D, first sight (blocks: ms for III + IV, ms per block):")
    for k in range(1, 10):
        scene = generate(k, seed=100 + k)
        sb = visible_bins(scene)
        ms = median_ms(lambda: steps(kb3, kb4, sb), max(1, runs // 2))
        print(f"  {k:3d}: {ms:6.0f} ms  {ms / k:5.1f} ms/block")
    print("scaling, SR1 lifted, grid n = 20 (kb/domain_open.pl), first sight:")
    kb3o, kb4o = fresh_kbs(domain=OPEN_DOMAIN)
    big = {(b, c): 1000 for b in ("2x2", "2x4") for c in "rgby"}
    for k in ((25, 50) if a.quick else (25, 50, 100)):
        scene = generate(k, seed=200 + k, n=20, block_set=big)
        sb = visible_bins(scene)
        got = {}
        ms = median_ms(lambda: got.setdefault("a", steps(kb3o, kb4o, sb)), 1)
        occ = occupied_bins(got["a"][1])
        missed = sum((b.x, b.z, b.y) not in occ for b in sb)
        invented = len(set(occ) - set(occupied_bins(scene)))
        print(f"  {k:3d}: {ms:6.0f} ms  {ms / k:5.1f} ms/block  ({len(sb)} visible bins: {missed} not covered,"
              f" {invented} bins invented)")
    print("  (without SR1 a 2x4 comes out as two d22: P_d22^2 > P_d24; a block whose visible bins fit two"
          " windows equally may come out shifted by one bin)")

    print("hard inputs, first sight (goal < 1000 ms each):")
    from duplog.errors import AssemblyError
    for name, step, data in hard_inputs():
        def one():
            kb3.clear_memo()
            kb4.clear_memo()
            try:
                if step == "IV":
                    return assembly_grouping.run(kb4, data)[0]
                return block_grouping.run(kb3, data, k=20 if step == "III20" else 1)[0]
            except AssemblyError:
                return "refused"
        got = {}
        ms = median_ms(lambda: got.setdefault("r", one()), max(1, runs // 2))
        what = got["r"] if got["r"] == "refused" else f"{len(got['r'])} blocks"
        print(f"  {name:52s} {ms:6.0f} ms  ({what})")
    red7 = "assembly.\n" + format_facts(hard_inputs()[0][2])
    cmd = [t("probfilter"), f"{KB_DIR}/assembly_grouping.pl"]
    red7_ms = median_ms(lambda: subprocess.run(cmd, input=red7, text=True, capture_output=True, check=True,
                                               env=cold_env(tempfile.mkdtemp(dir=work))), 3)
    print(f"  issue 12's command (7 red 2x2 | tools/probfilter), a cold process, store empty: {red7_ms:.0f} ms"
          f" (before: no answer in 100 s)")

    # The ratio: ours and the baseline alternate, so that both see the same machine load.
    ours_t, rec_t, base_t, base_got = [], [], [], {}
    for _ in range(1 if a.quick else 3):
        ours_t.append(median_ms(lambda: steps(kb3, kb4, bins), 1))
        k3, k4 = on_copy(others, work)
        rec_t.append(median_ms(lambda: steps(k3, k4, bins, memo=True), 1))
        base_t.append(median_ms(lambda: base_got.setdefault("r", baseline(bins, blocks)), 1))
    same = base_got["r"][1] == sorted(assembly)
    mo, mr, mb = statistics.median(ours_t), statistics.median(rec_t), statistics.median(base_t)
    print(f"baseline, whole scene as one ProbLog program, solved by the same solver: {mb:.0f} ms against ours"
          f" {mo:.0f} ms at first sight ({mb / mo:.1f}x) and {mr:.0f} ms with recurring groups kept"
          f" ({mb / mr:.1f}x) in the same rounds (same assembly: {same}; goal 30x)")
    TIMES.clear()
    baseline(bins, blocks, maxsatz_timeout=10)
    shown = ", ".join("> 10000 ms (killed)" if v is None else f"{v:.0f} ms" for v in TIMES)
    print(f"baseline solved with ProbLog's bundled maxsatz instead, solver time for III, IV: {shown}")
    print(f"load average at the end: {os.getloadavg()[0]:.1f} (2 cores shared with other work)")
    import shutil
    shutil.rmtree(work, ignore_errors=True)


if __name__ == "__main__":
    main()
