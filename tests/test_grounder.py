"""duplog.logic.grounder makes the ground programs ProbLog's grounder makes, as Boolean functions.

The oracle is ProbLog's own engine: every query steps III and IV ask on
random scenes (assemblies of set D, scattered bins, groups at the grid's
edge, blocks of earlier colours, evidence from free space, more 2x2 blocks
than set D makes, floating ones, SR1 lifted) is grounded by both, and the two
formulas must use the same probabilistic facts with the same probabilities
and be true for the same assignments of them: all assignments where there
are few facts, else assignments drawn by the facts' probabilities, each
formula's best explanations and every one-fact change of them.  Then the
language's edges: what the grounder leaves to ProbLog is grounded by ProbLog
with ProbLog's answer or error.
"""

import itertools
import math
import os
import random

import pytest

from duplog.errors import KnowledgeBaseError
from duplog.evaluation.generate import generate
from duplog.logic import assembly_grouping, block_grouping
from duplog.logic.engine import KB_DIR, KnowledgeBase, best_explanations
from duplog.representation import Evidence

from test_logic import visible_bins
from test_logic_memo import random_bins, random_evidence

OPEN_DOMAIN = os.path.join(KB_DIR, "domain_open.pl")
# LANGUAGE below uses == and \\== on purpose, which ProbLog's parser warns of
pytestmark = pytest.mark.filterwarnings("ignore:The use of")


def evaluate(g, true):
    """The truth of Ground g when exactly the probabilistic facts named in ``true`` hold."""
    if g.query is None or g.query == 0:
        return g.query == 0
    values = []

    def lit(k):
        if k == 0:
            return True
        if k is None:
            return False
        return values[k - 1] if k > 0 else not values[-k - 1]
    for node in g.nodes:
        if node[0] == "a":
            values.append((node[2], node[3]) in true)
        elif node[0] == "c":
            values.append(all(lit(k) for k in node[1]))
        else:
            values.append(any(lit(k) for k in node[1]))
    return lit(g.query)


def facts(g):
    return {(n[2], n[3]): n[1] for n in g.nodes if n[0] == "a"}


def assert_same_function(ours, theirs, rng):
    """ours and theirs: the same facts (ours may leave out facts the query does not reach) with
    the same probabilities, true for the same assignments."""
    fo, ft = facts(ours), facts(theirs)
    assert set(fo) <= set(ft)
    for name, p in fo.items():
        assert ft[name] == pytest.approx(p, rel=1e-12), name
    names = sorted(ft, key=repr)
    if len(names) <= 10:
        tries = [{n for n, bit in zip(names, bits) if bit} for bits in itertools.product((0, 1), repeat=len(names))]
    else:
        tries = [{n for n in names if rng.random() < min(0.95, max(0.05, ft[n] or 0.5))} for _ in range(200)]
        for g in (ours, theirs):
            for e in best_explanations([(g, None)], k=3):
                best = set(e.facts)
                tries.append(best)
                tries += [best ^ {n} for n in names]
    for true in tries:
        assert evaluate(ours, true) == evaluate(theirs, true), sorted(true, key=repr)
    # and so the same optima
    bo, bt = best_explanations([(ours, None)], k=3), best_explanations([(theirs, None)], k=3)
    assert [round(math.log(e.probability), 9) for e in bo] == [round(math.log(e.probability), 9) for e in bt]


def scene_evidence(rng, blocks):
    """Evidence from free space as a scan gives it, roughly: the empty bins of G up to two rows
    over the top seen empty (some unknown or faint instead), the filled bins that show no face
    unknown."""
    from duplog.grid import N
    from duplog.representation import occupied_bins
    occ = occupied_bins(blocks)
    seen = {(b.x, b.z, b.y) for b in visible_bins(blocks)}
    top = max((y for _, _, y in occ), default=-1) + 2
    empty, unknown, faint = set(), {c for c in occ if c not in seen}, {}
    for cell in itertools.product(range(-N, N), range(-N, N), range(top + 1)):
        if cell in occ:
            continue
        r = rng.random()
        if r < 0.8:
            empty.add(cell)
        elif r < 0.9:
            unknown.add(cell)
        else:
            faint[cell] = rng.choice("rgby")
    return Evidence(frozenset(empty), frozenset(unknown), faint)


class Recording(KnowledgeBase):
    """A knowledge base that grounds with both grounders and records the pairs."""

    def __init__(self, *a, **kw):
        super().__init__(*a, memo=True, store=False, **kw)
        self.pairs = []

    def _ground(self, goal, data):
        self._load()
        program = self._compiled()
        assert program is not None, "the grounder must cover the shipped knowledge bases"
        ours = program.ground(goal, data)
        self.pairs.append((goal, data, ours, self._ground_problog(goal, data)))
        return ours


@pytest.fixture(scope="module")
def recorded():
    """Pairs of ground programs of queries steps III and IV ask on random scenes."""
    rng = random.Random(13)
    kb3 = Recording(os.path.join(KB_DIR, "block_grouping.pl"))
    kb4 = Recording(os.path.join(KB_DIR, "assembly_grouping.pl"))
    kb4o = Recording(os.path.join(KB_DIR, "assembly_grouping.pl"), domain=OPEN_DOMAIN)
    for seed in range(24):
        scene = generate(rng.randint(1, 9), seed=500 + seed)
        bins = visible_bins(scene) if seed % 4 else random_bins(rng) + random_bins(rng) + random_bins(rng)
        evidence = None
        if seed % 2 and bins:
            evidence = random_evidence(rng, bins, bins[0].y // 2, bins[0].c)
        elif seed % 3 == 0:
            evidence = scene_evidence(rng, scene)
        blocks, _ = block_grouping.run(kb3, bins, evidence=evidence)
        try:
            assembly_grouping.run(kb4, blocks)
        except Exception:       # more blocks than set D: refused before step IV asks
            pass
        assembly_grouping.run(kb4o, blocks)
    # floating, clashing and surplus 2x2 blocks, as hand-written input
    from duplog.representation import Block
    for seed in range(12):
        r = random.Random(seed)
        cubes = sorted({Block("d22", r.randrange(-5, 4), r.randrange(-5, 4), r.randint(0, 3), r.choice("rgby"))
                        for _ in range(r.randint(2, 9))})
        for kb in (kb4, kb4o):
            try:
                assembly_grouping.run(kb, cubes)
            except Exception:
                pass
    return kb3.pairs + kb4.pairs + kb4o.pairs


def test_the_grounder_covers_hundreds_of_queries(recorded):
    goals = {g for g, *_ in recorded}
    assert len(recorded) >= 300
    assert {"grouping", "arrangement", "within_set"} <= goals


def test_ground_programs_are_problogs_as_boolean_functions(recorded):
    rng = random.Random(5)
    for goal, data, ours, theirs in recorded:
        if theirs.query is None or theirs.query == 0:
            assert ours.query == theirs.query, (goal, data)
            continue
        assert_same_function(ours, theirs, rng)


def test_the_formulas_are_acyclic_and_smaller(recorded):
    total_ours = total_theirs = 0
    for _goal, _data, ours, theirs in recorded:
        for i, node in enumerate(ours.nodes, 1):
            if node[0] != "a":
                assert all(c is not None and c != 0 and 0 < abs(c) < i for c in node[1])
        total_ours += len(ours.nodes)
        total_theirs += len(theirs.nodes)
    assert total_ours < total_theirs


# --- the language's edges ------------------------------------------------------------

def kb_of(tmp_path, text, name="kb.pl"):
    path = tmp_path / name
    path.write_text(text)
    return KnowledgeBase(str(path), domain=None, store=False)


def both(kb, goal, data=()):
    """(ours or None where it leaves the query to ProbLog, ProbLog's)."""
    from duplog.logic.grounder import Unsupported
    kb._load()
    program = kb._compiled()
    try:
        ours = program.ground(goal, tuple(data)) if program is not None else None
    except Unsupported:
        ours = None
    return ours, kb._ground_problog(goal, tuple(data))


LANGUAGE = r"""
0.6::a(1). 0.3::a(2). 0.8::b(2). 0.5::b(3).
P::c(X) :- d(X, N), P is 0.1 * N.
e(X) :- a(X), \+ b(X).
f :- a(X), \+ g(X, _).
g(X, Y) :- d(X, Y), Y > 1.
h(X) :- between(1, 3, X), X =\= 2, X =< 3.
k :- h(X), a(X), c(X).
m(X, Y) :- d(X, Y), d(Y, X).
n :- m(X, X), X == 1.
o :- d(X, Y), X \= Y, f(X) = f(X), c(Y).
w3 :- f(X) = f(1), a(X), g(Y) = g(2), a(Y).
sy :- a(2), \+ dd(Z, Z).
sz :- a(2), \+ d(Z, Z).
q :- e(1) ; e(2).
"""


@pytest.mark.parametrize("goal", ["k", "n", "o", "f", "sy", "sz", "w3"])
def test_the_language_it_covers(tmp_path, goal):
    kb = kb_of(tmp_path, LANGUAGE.replace("q :- e(1) ; e(2).\n", ""))
    data = [("d", (1, 1)), ("d", (2, 3)), ("d", (3, 2)), ("dd", (1, 2)), ("dd", (3, 4))]
    ours, theirs = both(kb, goal, data)
    assert ours is not None
    if goal in ("sy", "sz"):        # \+ with a repeated variable: no dd(Z, Z), but a d(1, 1)
        assert (ours.query not in (None, 0)) == (goal == "sy")
    if theirs.query in (None, 0):
        assert ours.query == theirs.query
    else:
        assert_same_function(ours, theirs, random.Random(1))


def test_what_it_does_not_cover_is_grounded_by_problog(tmp_path):
    # a disjunction in a body: the whole KB is ProbLog's
    kb = kb_of(tmp_path, LANGUAGE)
    assert both(kb, "q")[0] is None
    assert kb._compiled() is None
    got = kb.explain("q", [("d", (1, 1))])
    assert got and got[0].facts == (("a", (1,)),)
    assert kb.problog_groundings == 1
    # a builtin it does not know (findall) and a cycle: those queries are ProbLog's
    kb = kb_of(tmp_path, "0.5::a(1). 0.4::a(2).\nr :- findall(X, d(X), L), L = [_|_], a(1).\n"
                         "0.3::p(1). s(X) :- p(X). s(X) :- t(X). t(X) :- s(X).\nu :- t(1).\n"
                         "w2 :- X = f(Y), Y = 1, X == f(1), a(Y).\n", "kb2.pl")
    for goal, data in (("r", [("d", (1,))]), ("u", []), ("w2", [])):
        ours, theirs = both(kb, goal, data)
        assert ours is None and theirs.query not in (None, 0)
        assert kb.explain(goal, data)[0].facts in ((("a", (1,)),), (("p", (1,)),))
    assert kb.problog_groundings == 3


@pytest.mark.parametrize("goal", ["eq", "neq", "nu"])
def test_term_comparisons_tell_an_int_from_a_float_inside_a_compound(tmp_path, goal):
    # f(1) and f(1.0) are different terms, as 1 and 1.0 are
    kb = kb_of(tmp_path, "0.5::a.\neq :- f(1) == f(1.0), a.\nneq :- f(1) \\== f(1.0), a.\n"
                         "nu :- f(X) = f(1), f(X) \\= f(1.0), a.\n")
    ours, theirs = both(kb, goal)
    assert ours is not None and ours.query == theirs.query


def test_between_takes_integers_not_expressions(tmp_path):
    # ProbLog's between/3 does not evaluate its bounds: between(1, 1+2, X) is its type error
    kb = kb_of(tmp_path, "0.5::a(1). 0.5::a(3).\nw :- between(1, 1+2, X), a(X).\n")
    assert both_raises(kb, "w")
    with pytest.raises(KnowledgeBaseError, match="cannot answer w"):
        kb.explain("w", [])


@pytest.mark.parametrize("goal", ["nb", "nf", "nr"])
def test_not_is_negation(tmp_path, goal):
    # ProbLog reads a body's not(G) as \+ G, not as a call to a predicate not/1
    kb = kb_of(tmp_path, "0.5::a(1). 0.4::b(2). 0.3::b(3).\nnb :- not(b(2)), a(1).\nnf :- not(b(_)), a(1).\n"
                         "nr :- a(X), not(b(X)).\n")
    ours, theirs = both(kb, goal)
    assert ours is not None and theirs.query not in (None, 0)
    assert_same_function(ours, theirs, random.Random(1))


def test_problogs_errors_stay_problogs(tmp_path):
    kb = kb_of(tmp_path, "0.5::a(1).\nw :- a(X), Y is X + Z, Y > 0.\n")
    assert both_raises(kb, "w")
    with pytest.raises(KnowledgeBaseError, match="cannot answer w"):
        kb.explain("w", [])


def both_raises(kb, goal):
    from duplog.logic.grounder import Unsupported
    kb._load()
    try:
        kb._compiled().ground(goal, ())
    except Unsupported:
        return True
    return False


def test_a_probabilistic_fact_from_two_clauses_is_refused_by_both(tmp_path):
    kb = kb_of(tmp_path, "0.5::a(X) :- d(X).\n0.4::a(X) :- e(X).\nz :- a(1).\n")
    with pytest.raises(KnowledgeBaseError, match="from two clauses"):
        kb.explain("z", [("d", (1,)), ("e", (1,))])
    kb = kb_of(tmp_path, "0.5::a(X) :- d(X).\n0.4::a(X) :- e(X).\nz :- a(1).\n", "kb3.pl")
    with pytest.raises(KnowledgeBaseError, match="from two clauses"):
        kb._ground_problog("z", (("d", (1,)), ("e", (1,))))


def test_data_predicates_a_query_does_not_give_fail(tmp_path):
    kb = kb_of(tmp_path, "0.5::a(1).\nv :- a(1), \\+ d(1).\nx :- d(1).\n")
    ours, theirs = both(kb, "v")
    assert ours is not None and facts(ours) == facts(theirs) == {("a", (1,)): 0.5}
    ours, theirs = both(kb, "x")
    assert ours is not None and ours.query is None and theirs.query is None


def test_the_environment_chooses_the_grounder(monkeypatch, tmp_path):
    monkeypatch.setenv("DUPLOG_GROUNDER", "problog")
    kb = kb_of(tmp_path, LANGUAGE.replace("q :- e(1) ; e(2).\n", ""))
    assert kb._compiled() is None and kb.explain("k", [("d", (1, 5))]) and kb.problog_groundings == 1
    monkeypatch.setenv("DUPLOG_GROUNDER", "prolog")
    with pytest.raises(KnowledgeBaseError, match="DUPLOG_GROUNDER='prolog' is not a grounder"):
        kb_of(tmp_path, "a.\n", "kb4.pl")


def test_the_predicates_python_asks_answer_as_with_problog():
    """facts() and holds() (tiles, set D, worth/1, worth_seen/5 for every count) by the grounder
    equal ProbLog's engine.query on the same clause database."""
    from duplog.logic.engine import _py, _term
    from problog.logic import Term
    kb3 = KnowledgeBase(os.path.join(KB_DIR, "block_grouping.pl"), store=False)
    kb4 = KnowledgeBase(os.path.join(KB_DIR, "assembly_grouping.pl"), store=False)

    def problog_rows(kb, functor, arity):
        return sorted(tuple(_py(a) for a in ans) for ans in kb._engine.query(kb._db, Term(functor, *[None] * arity)))
    for kb, functor, arity in ((kb3, "worth", 1), (kb4, "tile", 3), (kb4, "kind", 4), (kb4, "in_set", 3),
                               (kb4, "fixed_set", 0), (kb3, "param", 2), (kb4, "levels", 1)):
        kb._load()
        ours = kb._rows(functor, (None,) * arity)
        assert ours is not None and sorted(ours) == problog_rows(kb, functor, arity) and ours
    held = 0
    for counts in itertools.product(range(9), range(9), range(9), range(3), range(3)):
        if sum(counts[:4]) > 8:
            continue
        ours = kb3._rows("worth_seen", counts)
        assert ours is not None
        theirs = kb3._engine.query(kb3._db, _term("worth_seen", counts))
        assert bool(ours) == bool(theirs), counts
        held += bool(ours)
    assert held > 50


def test_the_arithmetic_is_problogs():
    """Every function of the grounder's table computes what ProbLog's own table does."""
    from problog.logic import _arithmetic_functions as theirs
    from duplog.logic.grounder import FUNCTIONS
    samples = {0: [()], 1: [(7,), (-7,), (2.5,), (-2.5,), (0.5,), (3.5,)],
               2: [(7, 2), (-7, 2), (7, -2), (7.5, 2), (2, 3), (2, -1), (0.5, 0.25), (9, 3)]}
    assert len(FUNCTIONS) > 30
    for (name, arity), f in FUNCTIONS.items():
        g = theirs[(name, arity)]
        for args in samples[arity]:
            try:
                want = g(*args)
            except (ValueError, TypeError, ZeroDivisionError, OverflowError) as exc:
                with pytest.raises(type(exc)):
                    f(*args)
                continue
            got = f(*args)
            assert type(got) is type(want) and got == pytest.approx(want), (name, args)


def test_the_compiled_program_kept_grounds_alike_and_spares_problogs_import(tmp_path, recorded):
    import json
    import subprocess
    import sys
    from duplog.logic.grounder import Program
    kb = KnowledgeBase(os.path.join(KB_DIR, "block_grouping.pl"), store=False)
    program = kb._compiled()
    again = Program.from_json(json.loads(json.dumps(program.to_json())))
    for goal, data, ours, _ in recorded[:150]:
        if goal == "grouping":
            assert again.ground(goal, data) == ours
    # a fresh process whose store holds the KB (from an earlier scan) grounds a new query without ProbLog
    store = str(tmp_path / "cache")
    first = KnowledgeBase(os.path.join(KB_DIR, "block_grouping.pl"), store=store)
    block_grouping.run(first, visible_bins(generate(3, seed=3)))
    code = ("import sys; from duplog.logic import block_grouping; from duplog.logic.engine import KnowledgeBase;"
            "from duplog.representation import Bin;"
            f"kb = KnowledgeBase({os.path.join(KB_DIR, 'block_grouping.pl')!r}, store={store!r});"
            "bins = [Bin(x, z, y, 'g') for x in (2, 3) for z in (0, 1) for y in (0, 1)][:7];"
            "print(block_grouping.run(kb, bins)[0], kb.groundings, 'problog' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    *_, grounded, imported = out.split()
    assert int(grounded) > 0 and imported == "False" and "d22" in out
