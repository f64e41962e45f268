"""ProbLog 2 with a knowledge base loaded once, answering problog_max queries.

The thesis asked ProbLog 1 for ``problog_max(Goal, P, F)``: the single most
probable explanation of a goal, F the probabilistic facts it uses and P the
product of their probabilities (docs/design.md 6).  ProbLog 2 has no problog_max;
this module keeps its meaning:

* the knowledge base (a .pl file, after the shared domain facts) is parsed and
  prepared by ``DefaultEngine().prepare`` once; every query extends that clause
  database with its data facts (``ClauseDB.extend``), so the rules are never
  parsed or prepared again;
* the query goal is grounded into a propositional formula, kept as a
  :class:`Ground` (the ground program): by duplog.logic.grounder, which
  evaluates the KB's parsed clauses itself, or by ProbLog's grounder for a
  KB or query outside what that covers ($DUPLOG_GROUNDER=problog: always).
  The knowledge bases are written so that it has no cycles (each node refers
  to earlier nodes only); a formula with cycles (a KB recursing through
  probabilistic facts, grounded by ProbLog) is first given to ProbLog's
  cycle breaking, so that recursive rules keep their least-model meaning;
* the explanation is the set of probabilistic facts S that makes the goal true
  and has the largest product of probabilities of the facts in S; facts outside
  S cost nothing (unlike ProbLog 2's ``mpe``, which also multiplies 1 - p of
  every false fact).  That is a weighted MaxSAT problem: the formula's Tseitin
  clauses are hard, every probabilistic fact f is a soft clause "not f" of
  weight -ln p(f).  It is solved exactly, in process, by RC2 (python-sat) with
  stratification by weight (plain RC2 splits weights core by core, and on
  SR1's counting with more blocks than it allows needs a number of cores that
  grows with the weights themselves).  ProbLog's own route, the bundled
  ``maxsatz`` binary, costs a process start per query and gives the same
  optimum (tests/test_logic.py);
* the k next best explanations (``--explain``) come from blocking each found
  set of facts and solving again, as ProbLog's k-best search does.

Ties are broken by the solver's first optimum, as the thesis took the first.

A query is ``(goal, data)``: a 0-ary goal of the KB and data facts
(functor, args) built here as ProbLog terms from validated records; no text a
user wrote is ever parsed by ProbLog (see duplog.logic.queries).  Ground
programs and answers are kept by query, in memory and in the per-user store
(duplog.logic.store), together with the KB's static answers: a process whose
queries have all been asked before never imports ProbLog, nor does one that
grounds new queries with the KB's compiled program kept (duplog.logic.grounder:
ProbLog parses and prepares a KB the store has not seen).  That is sound
because a ground program depends on the knowledge base's text (the store's
key) and the query alone; callers make recurring queries equal by giving data
relative to the query's own origin (the KBs' rule on positions).
"""

import functools
import hashlib
import math
import os
import re
from dataclasses import dataclass

from duplog.errors import KnowledgeBaseError

KB_DIR = os.path.join(os.path.dirname(os.path.abspath(__file__)), "kb")   # package data; ./kb links here
DEFAULT_DOMAIN = os.path.join(KB_DIR, "domain.pl")

# Soft-clause weights are integers: -ln p scaled by this (1e-6 relative resolution).
_WEIGHT_SCALE = 1_000_000
# The version of what the store keeps (Ground's layout); part of every store key.
FORMAT = "ground-1"
# Ground programs kept in memory per knowledge base (a long-running process).
MEMORY_LIMIT = 50_000


@dataclass(frozen=True)
class Explanation:
    """One explanation of a query: its probability and the probabilistic facts it uses.

    ``facts`` are (functor, args) pairs, args a tuple of ints and strings, sorted.
    """

    probability: float
    facts: tuple

    def with_functor(self, functor):
        """The args of the facts of one predicate, in order."""
        return [args for f, args in self.facts if f == functor]


@dataclass(frozen=True)
class Ground:
    """A ground program: the propositional formula ProbLog grounds one query into.

    ``nodes[i - 1]`` is node i: ``("a", p, functor, args)`` a probabilistic
    fact of probability p (None: a free atom), ``("c", kids)`` a conjunction,
    ``("d", kids)`` a disjunction; kids are literals: node numbers, negative
    for a negation, 0 for true and None for false (ProbLog's LogicFormula
    conventions).  ``query`` is the goal's literal (0 true, None false).
    A fact is named by its head alone: a KB derives each probabilistic fact
    from one clause (checked when the program is made).
    """

    nodes: tuple
    query: object

    @classmethod
    def of_formula(cls, lf, query):
        nodes = []
        heads = set()
        for _i, node, ntype in lf:
            if ntype == "atom":
                p = node.probability
                p = None if p is None or p is True else float(p)
                functor, args = _fact_of(node.name)
                if (functor, args) in heads:
                    raise KnowledgeBaseError(
                        f"the knowledge base derives the probabilistic fact {functor}{args} from two "
                        f"clauses: give each probabilistic fact one clause")
                heads.add((functor, args))
                nodes.append(("a", p, functor, args))
            else:
                nodes.append(("c" if ntype == "conj" else "d", tuple(node.children)))
        return cls(tuple(nodes), query)

    def to_json(self):
        return {"q": self.query,
                "n": [[n[0], n[1], n[2], list(n[3])] if n[0] == "a" else [n[0], list(n[1])] for n in self.nodes]}

    @classmethod
    def from_json(cls, value):
        nodes = tuple(("a", n[1], n[2], tuple(n[3])) if n[0] == "a" else (n[0], tuple(n[1]))
                      for n in value["n"])
        return cls(nodes, value["q"])


def _py(term):
    """A ground ProbLog term's argument as int, float or str."""
    from problog.logic import Constant

    if isinstance(term, Constant):
        v = term.value
        return v if isinstance(v, (int, float)) else str(v)
    if term.args:
        return (str(term.functor),) + tuple(_py(a) for a in term.args)
    return str(term.functor)


def _fact_of(name):
    """(functor, args) of a ground probabilistic atom's name.

    A probabilistic clause ``P::h :- body`` grounds to an atom named
    ``choice(Id, 0, h, ...)``; a plain probabilistic fact to ``h`` itself.
    """
    if name.functor == "choice" and len(name.args) >= 3:
        name = name.args[2]
    return str(name.functor), tuple(_py(a) for a in name.args)


def _term(functor, args):
    from problog.logic import Constant, Term

    return Term(functor, *[Constant(a) if isinstance(a, (int, float)) else Term(a) for a in args])


_CONSULT = re.compile(r"^:-\s*consult\(\s*'([^']+)'\s*\)\s*\.\s*$", re.M)


def _read_program(path, texts, seen):
    """Append the text of a .pl file to ``texts``, the files it consults first, in place.

    ``:- consult('FILE').`` (FILE relative to the consulting file) is read
    here rather than by ProbLog, so that the static predicates and the
    store's key cover every file; each file is read once.
    """
    path = os.path.abspath(path)
    if path in seen:
        return
    seen.add(path)
    try:
        with open(path, encoding="utf-8") as f:
            text = f.read()
    except OSError as exc:
        raise KnowledgeBaseError(
            f"cannot read knowledge base {path}: {exc.strerror}: give an existing .pl file") from None
    except UnicodeDecodeError:
        raise KnowledgeBaseError(f"knowledge base {path} is not UTF-8 text") from None
    pos = 0
    for m in _CONSULT.finditer(text):
        texts.append(text[pos:m.start()])
        _read_program(os.path.join(os.path.dirname(path), m.group(1)), texts, seen)
        pos = m.end()
    texts.append(text[pos:])


def _package_version(name, module):
    """A package's version file, read without importing the package (ProbLog's import takes 0.1 s)."""
    import importlib.util
    spec = importlib.util.find_spec(name)
    if spec is None or not spec.submodule_search_locations:
        raise KnowledgeBaseError(f"{name} is not installed: run ./setup.sh install")
    try:
        with open(os.path.join(list(spec.submodule_search_locations)[0], module), encoding="utf-8") as f:
            return f.read()
    except OSError:
        return "?"


def _digest(texts):
    """The store's key of a knowledge base: its texts, the versions of ProbLog (the grounder)
    and python-sat (the solver, which breaks ties), and the source of duplog.logic (which
    makes the queries, the Ground programs and the answers)."""
    here = os.path.dirname(os.path.abspath(__file__))
    own = b""
    for name in sorted(os.listdir(here)):
        if name.endswith(".py"):
            with open(os.path.join(here, name), "rb") as f:
                own += f.read()
    versions = _package_version("problog", "version.py") + _package_version("pysat", "__init__.py")
    h = hashlib.sha256(f"{FORMAT}\0{grounder_name()}\0{versions}\0".encode() + own + b"\0")
    for t in texts:
        h.update(t.encode("utf-8") + b"\0")
    return h.hexdigest()[:40]


def grounder_name():
    """Which grounder makes ground programs: ``duplog`` (duplog.logic.grounder, ProbLog's where it
    does not cover a KB or query) or ``problog`` (ProbLog's always); $DUPLOG_GROUNDER chooses."""
    name = os.environ.get("DUPLOG_GROUNDER", "duplog")
    if name not in ("duplog", "problog"):
        raise KnowledgeBaseError(f"DUPLOG_GROUNDER={name!r} is not a grounder: give duplog or problog")
    return name


def _key(goal, data):
    return hashlib.sha256(repr((goal, data)).encode()).hexdigest()[:32]


class KnowledgeBase:
    """A ProbLog knowledge base (domain facts + rules), loaded and prepared once.

    ``path`` is the .pl file of the rules; ``domain`` the facts file loaded
    before it (default kb/domain.pl).  KnowledgeBaseError if either cannot be
    read or parsed.  ``memo``: remember answers and ground programs in the
    process; ``store``: keep ground programs and static answers between
    processes (duplog.logic.store; True: the per-user store, or a directory).
    ProbLog is imported and the KB prepared when something the store does
    not keep needs it (the KB's compiled program, a static answer, a query
    the grounder leaves to ProbLog), and at once when the store has never
    seen this KB load.
    """

    def __init__(self, path, domain=DEFAULT_DOMAIN, memo=True, store=True):
        self.path = path
        self.domain = domain
        texts = []
        for p in ([domain] if domain else []) + [path]:
            _read_program(p, texts, set())
        self._texts = texts
        self.digest = _digest(texts)
        # Answers by (goal, data facts, k) and ground programs by (goal, data):
        # a query's explanations depend on nothing else.
        self._memo = {} if memo else None
        self._grounds = {} if memo else None
        self._store = None
        if memo and store:
            from duplog.logic.store import Store
            self._store = Store.open(self.digest, None if store is True else store)
        self._engine = self._db = None
        self._statements = ()        # the prepared program's statements
        self._program = None         # the KB compiled for duplog.logic.grounder (False: not covered)
        self._static = {}            # the KB's facts asked by Python (duplog.logic's steps)
        self.groundings = 0          # queries grounded in this process
        self.problog_groundings = 0  # ... of them by ProbLog's grounder
        self.uncovered = None        # why duplog.logic.grounder left the KB or a query to ProbLog
        if self._store is None or "loaded" not in self._store.entries:
            self._load()
            if self._store is not None:
                self._store.add("loaded", True)

    # --- ProbLog, on demand --------------------------------------------------------

    def _load(self):
        if self._db is not None:
            return
        from problog.engine import DefaultEngine
        from problog.program import PrologString

        # A query may bring no facts of a data predicate (no overlapping input,
        # say): calls to predicates without clauses fail instead of raising.
        self._engine = DefaultEngine(unknown=DefaultEngine.UNKNOWN_FAIL)
        try:
            program = PrologString("\n".join(self._texts))
            kept = self._store.entries.get(STATIC_KEY) if self._store is not None else None
            answers = _decoded(kept) if kept is not None else None
            if answers is None:
                self._db = self._engine.prepare(program)
                answers = self._static_answers()
                value = _encoded(answers)
                if self._store is not None and value is not None:
                    self._store.add(STATIC_KEY, value)
            if answers or self._db is None:
                program = self._with_answers(program, answers)
                self._db = self._engine.prepare(program)
            _builtins_read(self._db)
            self._statements = list(program)
        except KnowledgeBaseError:
            raise
        except Exception as exc:  # ProbLog's parse errors are of many types
            self._db = None
            raise KnowledgeBaseError(f"knowledge base {self.path} does not load: {exc}") from None

    def _static_answers(self):
        """The answers of the KB's static predicates: [((name, arity), [args])], sorted by name.

        A knowledge base names with ``static(Name, Arity)`` the deterministic
        predicates that do not depend on a query's data (probabilities computed
        from the named parameters, say).  They are answered once, and their
        clauses replaced by the answers (:meth:`_with_answers`), so that no
        query grounds them again; their meaning is unchanged.  The answers are
        kept in the store, so that a fresh process prepares the rules once.
        """
        from problog.logic import Term

        static = {(str(f), int(a)) for f, a in self._query_rows("static", 2) or ()}
        return [(sig, self._engine.query(self._db, Term(sig[0], *([None] * sig[1])))) for sig in sorted(static)]

    def _with_answers(self, program, answers):
        """The program with its static predicates' clauses replaced by their answers."""
        from problog.logic import Clause, Term
        from problog.program import SimpleProgram

        static = {sig for sig, _ in answers}
        out = SimpleProgram()
        for stmt in program:
            head = stmt.head if isinstance(stmt, Clause) else stmt
            sig = (str(getattr(head, "functor", "")), len(getattr(head, "args", ())))
            if sig in static:
                if getattr(head, "probability", None) is not None:
                    raise KnowledgeBaseError(f"static predicate {sig[0]}/{sig[1]} must be deterministic")
                continue
            out.add_statement(stmt)
        for (f, _), rows in answers:
            for args in rows:
                out.add_fact(Term(f, *args))
        return out

    def _query_rows(self, functor, arity):
        """The answers of a deterministic predicate, None if the KB has no clauses for it."""
        from problog.logic import Term

        rows = self._rows(functor, (None,) * arity)
        if rows is not None:
            return rows
        self._load()
        if self._db.find(Term(functor, *([None] * arity))) is None:
            return None
        out = self._engine.query(self._db, Term(functor, *([None] * arity)))
        return [tuple(_py(a) for a in ans) for ans in out]

    def _rows(self, functor, args):
        """The answers of a deterministic predicate the program defines (args: values, None
        where free) by duplog.logic.grounder, or None where it leaves them to ProbLog."""
        program = self._compiled()
        if program is None or not program.defines((functor, len(args))):
            return None
        from duplog.logic.grounder import Unsupported
        try:
            return program.rows(functor, args)
        except Unsupported:
            return None

    def _kept(self, key, compute):
        """A value computed once per KB: kept in the process and the store, else computed."""
        if key in self._static:
            return self._static[key]
        if self._store is not None and key in self._store.entries:
            value = self._store.entries[key]
        else:
            value = compute()
            if self._store is not None:
                self._store.add(key, value)
        self._static[key] = value
        return value

    # --- the KB's facts ------------------------------------------------------------

    def defines(self, functor, arity=0):
        """Whether the knowledge base has clauses for functor/arity."""
        def from_kb():
            from problog.logic import Term
            self._load()
            return self._db.find(Term(functor, *([None] * arity))) is not None
        return bool(self._kept(f"defines:{functor}/{arity}", from_kb))

    def facts(self, functor, arity):
        """The ground answers of a deterministic predicate of the KB, as arg tuples ([] if undefined)."""
        rows = self._kept(f"facts:{functor}/{arity}", lambda: self._query_rows(functor, arity) or [])
        return [tuple(r) for r in rows]

    def holds(self, functor, args):
        """Whether a deterministic predicate of the KB holds for the ground ``args`` (kept like facts())."""
        args = tuple(args)

        def ask():
            rows = self._rows(functor, args)
            if rows is None:
                self._load()
                rows = self._engine.query(self._db, _term(functor, args))
            return bool(rows)
        return bool(self._kept(f"holds:{functor}{args!r}", ask))

    # --- queries -------------------------------------------------------------------

    def ground(self, goal, data):
        """The Ground of a query: kept in memory and in the store, else grounded (_ground)."""
        data = tuple(data)
        key = _key(goal, data)
        if self._grounds is not None and key in self._grounds:
            return self._grounds[key]
        if self._store is not None and key in self._store.entries:
            g = Ground.from_json(self._store.entries[key])
        else:
            g = self._ground(goal, data)
            if self._store is not None:
                self._store.add(key, g.to_json())
        if self._grounds is not None:
            if len(self._grounds) >= MEMORY_LIMIT:
                self._grounds.clear()
            self._grounds[key] = g
        return g

    def explain(self, goal, data, k=1):
        """The k most probable explanations of ``goal`` given data facts.

        ``goal`` is a 0-ary predicate name of the KB; ``data`` an iterable of
        (functor, args) facts added to the clause database for this query only.
        Returns up to k Explanations, most probable first; [] if the goal
        cannot be made true.
        """
        data = tuple(data)
        return self.answer(("explain", goal, data, k),
                           lambda: best_explanations([(self.ground(goal, data), None)], k))

    def answer(self, key, compute):
        """Explanations remembered by ``key``, else ``compute()`` (a list of Explanations).

        ``key`` is made of tuples, ints and strings and names everything the
        answer depends on besides the KB (the query's data, k).  Kept in the
        process and in the store, so that a repeated query is neither grounded
        nor solved again.
        """
        if self._memo is None:
            return compute()
        if key in self._memo:
            return self._memo[key]
        skey = "a:" + _key("answer", key)
        if self._store is not None and skey in self._store.entries:
            out = [Explanation(p, tuple((f, tuple(a)) for f, a in facts))
                   for p, facts in self._store.entries[skey]]
        else:
            out = compute()
            if self._store is not None:
                self._store.add(skey, [[e.probability, [[f, list(a)] for f, a in e.facts]] for e in out])
        if len(self._memo) >= 4096:
            self._memo.clear()
        self._memo[key] = out
        return out

    def clear_memo(self):
        """Forget remembered answers and ground programs of this process (benchmarks).

        The store is left as it is; a KnowledgeBase made with store=False
        grounds and solves every new query.
        """
        if self._memo is not None:
            self._memo.clear()
            self._grounds.clear()

    def _ground(self, goal, data):
        """A query's Ground: by duplog.logic.grounder where it covers the KB and the query, else by ProbLog."""
        program = self._compiled()
        if program is not None:
            from duplog.logic.grounder import Unsupported
            try:
                g = program.ground(goal, data)
            except Unsupported as exc:
                self.uncovered = str(exc)
            else:
                self.groundings += 1
                return g
        self.problog_groundings += 1
        return self._ground_problog(goal, data)

    def _compiled(self):
        """The KB compiled for duplog.logic.grounder (kept in the store: a process that finds it
        there imports no ProbLog to ground), or None where it is not covered (or
        $DUPLOG_GROUNDER is ``problog``)."""
        if self._program is None and grounder_name() == "duplog":
            from duplog.logic.grounder import Program, Unsupported
            kept = self._store.entries.get(PROGRAM_KEY) if self._store is not None else None
            program = None
            if isinstance(kept, dict) and isinstance(kept.get("uncovered"), str):
                program, self.uncovered = False, kept["uncovered"]
            elif kept is not None:
                program = Program.from_json(kept)
            if program is None:
                self._load()
                if not self._statements:        # loading: the static answers are asked of ProbLog
                    return None
                try:
                    program = Program(self._statements, self._engine.get_builtins(), self._library)
                except Unsupported as exc:
                    program, self.uncovered = False, str(exc)
                if self._store is not None and PROGRAM_KEY not in self._store.entries:
                    self._store.add(PROGRAM_KEY, program.to_json() if program else {"uncovered": self.uncovered})
            self._program = program
        return self._program or None

    def _library(self, functor, arity):
        """Whether ProbLog's clause database has clauses for a predicate the program does not define
        (ProbLog's libraries; a predicate only called, such as a data predicate, has an empty node)."""
        from problog.logic import Term

        i = self._db.find(Term(functor, *([None] * arity)))
        return i is not None and self._db.get_node(i) != ()

    def _ground_problog(self, goal, data):
        import gc

        from problog.cycles import break_cycles
        from problog.formula import LogicDAG, LogicFormula
        from problog.logic import Term

        self._load()
        db = self._db.extend()
        for functor, args in data:
            db.add_fact(_term(functor, args))
        # Grounding makes many short-lived objects and no cycles worth collecting.
        enabled = gc.isenabled()
        gc.disable()
        try:
            lf = self._engine.ground(db, Term(goal), target=_keeping_names(LogicFormula)(), label="query")
        except Exception as exc:
            raise KnowledgeBaseError(f"{os.path.basename(self.path)} cannot answer {goal}: {exc}") from None
        finally:
            if enabled:
                gc.enable()
        self.groundings += 1
        node = dict((str(n), i) for n, i, _ in lf.labeled()).get(goal)
        if node is not None and node != 0 and not _acyclic(lf):
            lf = break_cycles(lf, _keeping_names(LogicDAG)())
            node = dict((str(n), i) for n, i, _ in lf.labeled()).get(goal)
        if node is None or node == 0:
            return Ground((), node)
        return Ground.of_formula(lf, node)


# The store's entry of the static predicates' answers (KnowledgeBase._static_answers).
STATIC_KEY = "static-answers"
# ... and of the KB compiled for duplog.logic.grounder (False: it does not cover the KB).
PROGRAM_KEY = "grounder-program"


def _encoded(answers):
    """Static answers as JSON values ([[name, arity], [[term, ...], ...]] each), or None if a term
    is not a number, a string or a compound of them (then they are computed in every process)."""
    from problog.logic import Constant, Term

    def term(t):
        if isinstance(t, Constant):
            if isinstance(t.value, bool) or not isinstance(t.value, (int, float, str)):
                raise ValueError
            return ["c", t.value]
        if type(t) is Term and t.probability is None:
            return ["t", str(t.functor), [term(a) for a in t.args]]
        raise ValueError
    try:
        return [[list(sig), [[term(a) for a in args] for args in rows]] for sig, rows in answers]
    except ValueError:
        return None


def _decoded(value):
    """Static answers from their JSON values (see _encoded), or None if they do not read."""
    from problog.logic import Constant, Term

    def term(v):
        if v[0] == "c":
            return Constant(v[1])
        if v[0] == "t":
            return Term(v[1], *[term(a) for a in v[2]])
        raise ValueError
    try:
        return [((str(f), int(a)), [tuple(term(t) for t in args) for args in rows]) for (f, a), rows in value]
    except (ValueError, TypeError, IndexError, KeyError):
        return None


def _builtins_read(db):
    """Record in a prepared clause database that ProbLog's library(builtin) is read.

    It is (the database was made with its clauses), but ClauseDB.createFrom
    replaces the list of files read with the program's, so every
    ``extend()``, once per query, parsed and added the library again (about
    1.3 ms a query).  A child database finds the clauses in its parent.
    """
    from problog.logic import Term

    path = db.resolve_filename(Term("library", Term("builtin")))
    if path is not None and path not in db.source_files:
        db.source_files.append(path)
        db.source_parent.append(None)


@functools.lru_cache(maxsize=None)
def _keeping_names(formula_class):
    """A formula class whose labels never rename a node: ProbLog gives an atom
    that is the query itself the query's name, and the fact would be lost."""
    class Keeping(formula_class):
        def add_name(self, name, key, label=None, keep_name=False):
            return super().add_name(name, key, label, keep_name=True)
    return Keeping


def _acyclic(lf):
    """Whether a ground formula has no cycles: every node refers to earlier nodes only.

    A formula grounded from rules without recursion through it (kb/*.pl as
    written) is; then LogicDAG's cycle breaking would only copy it.
    """
    for i, node, ntype in lf:
        if ntype != "atom":
            for c in node.children:
                if c is not None and abs(c) >= i:
                    return False
    return True


def moved(origin, positions):
    """A rename (functor, args) -> (functor, args) that moves facts by origin (x, z, layer).

    ``positions``: {functor: index of x in args} (z and the layer follow it);
    other facts are left as they are.  Turns the answer of a query given
    relative to ``origin`` into the grid's coordinates.
    """
    ox, oz, ol = origin

    def rename(functor, args):
        i = positions.get(functor)
        if i is None:
            return functor, args
        return functor, args[:i] + (args[i] + ox, args[i + 1] + oz, args[i + 2] + ol) + args[i + 3:]
    return rename


def best_explanations(parts, k=1):
    """The k best explanations of the conjunction of ground programs.

    ``parts``: [(Ground, rename)]; ``rename`` maps a fact (functor, args) of
    that program to the name it has in the answer (None: as it is).  Facts of
    the same name in several parts are one fact, so independent queries that
    share facts (step IV's groups and its count over all of them) are solved
    as one program.  Returns up to k Explanations, best first; [] if the
    conjunction cannot be true.
    """
    hard, soft, facts = [], [], {}
    named = {}      # answer name -> var
    top = 0
    for g, rename in parts:
        if g.query is None:
            return []
        if g.query == 0:
            continue
        var = [0] * (len(g.nodes) + 1)
        for i, node in enumerate(g.nodes, 1):
            if node[0] == "a":
                name = (node[2], node[3]) if rename is None else rename(node[2], node[3])
                v = named.get(name)
                if v is None:
                    top += 1
                    v = named[name] = top
                    p = node[1]
                    if p is not None and p < 1.0:
                        if p <= 0.0:
                            hard.append([-v])
                        else:
                            facts[v] = (p, name)
                            soft.append((v, max(1, round(-math.log(p) * _WEIGHT_SCALE))))
                elif v in facts and node[1] is not None and not math.isclose(facts[v][0], node[1]):
                    raise KnowledgeBaseError(f"fact {name[0]}{name[1]} has two probabilities")
                var[i] = v
            else:
                top += 1
                var[i] = top
                _encode(node[0], node[1], top, var, hard)
        q = g.query
        hard.append([var[q] if q > 0 else -var[-q]])
    return _solve(hard, soft, facts, top, k)


def _encode(ntype, children, v, var, hard):
    """Tseitin clauses of node v <-> and/or(children) (children as ProbLog literals)."""
    kids = []
    for c in children:
        if c == 0:                      # TRUE
            if ntype == "d":
                hard.append([v])
                return
            continue
        if c is None:                   # FALSE
            if ntype == "c":
                hard.append([-v])
                return
            continue
        kids.append(var[c] if c > 0 else -var[-c])
    if not kids:
        hard.append([v] if ntype == "c" else [-v])
    elif ntype == "c":                  # v <-> and(kids)
        for c in kids:
            hard.append([-v, c])
        hard.append([v] + [-c for c in kids])
    else:                               # v <-> or(kids)
        for c in kids:
            hard.append([v, -c])
        hard.append([-v] + kids)


def _optimum(wcnf):
    """A model of least weight of a weighted CNF (RC2, stratified), or None if its hard part has none."""
    from pysat.examples.rc2 import RC2Stratified
    with RC2Stratified(wcnf, solver="g3") as rc2:
        return rc2.compute()


def _model(clauses):
    """A model of clauses with nothing to weigh (every fact's probability 0 or 1: RC2 needs a
    soft clause), or None."""
    from pysat.solvers import Solver
    with Solver(name="g3", bootstrap_with=clauses) as s:
        return s.get_model() if s.solve() else None


def _solve(hard, soft, facts, top, k):
    from pysat.formula import WCNF

    out = []
    blocked = []
    while len(out) < k:
        wcnf = WCNF()
        for c in hard:
            wcnf.append(c)
        for c in blocked:
            wcnf.append(c)
        for v, w in soft:
            wcnf.append([-v], weight=w)
        if wcnf.nv < top:
            wcnf.nv = top
        model = _optimum(wcnf) if soft else _model(hard + blocked)
        if model is None:
            break
        true = [v for v in model if v > 0 and v in facts]
        prob = 1.0
        for v in true:
            prob *= facts[v][0]
        out.append(Explanation(prob, tuple(sorted(facts[v][1] for v in true))))
        if not true:
            break
        blocked.append([-v for v in true])
    return out
