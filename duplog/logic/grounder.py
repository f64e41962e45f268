"""A grounder for the knowledge bases' ProbLog: ground programs of the same meaning as ProbLog's.

ProbLog's own grounder (engine_stack) spends about 0.1 ms on each call it
makes; the nine-block scene's first sight makes thousands.  This grounder
evaluates the same clauses, parsed by ProbLog's parser, top-down and tabled:
each call pattern (its bound arguments) is answered once per query with
every ground atom it matches and that atom's literal in the formula (0 true,
a node number, negative for a negation).  A derived atom is the disjunction
of its derivations, a derivation the conjunction of its body's literals, a
probabilistic fact an atom node, a probabilistic clause ``P :: h :- body``
the conjunction of its body and an atom named ``h`` of probability P (as
ProbLog's ``choice`` atom).  ``\\+ G`` is the negation of the disjunction of
G's answers.  So the formula is a different graph than ProbLog's but the
same Boolean function of the same probabilistic facts, which is all that
problog_max reads (tests/test_grounder.py checks it against ProbLog's own
ground programs).

What it covers: facts and clauses with conjunctions, ``\\+`` (or ``not/1``), probabilistic
facts and clauses, ``is/2`` with ProbLog's own arithmetic functions,
``< > =< >= =:= =\\=``, ``= \\= == \\==``, ``between/3``, ``true``, ``fail``;
calls to predicates with no clauses fail (ProbLog's UNKNOWN_FAIL).  Anything
else raises :class:`Unsupported` (when compiling or grounding), and the
caller grounds that query with ProbLog: disjunctions in bodies, findall
and the other builtins (ProbLog has no cut: ``!`` fails in both), ProbLog's library predicates, directives,
annotated disjunctions, strings, a call that recurs into itself (ProbLog
breaks such cycles), an arithmetic or instantiation error (ProbLog reports
it), an answer that is not ground.

Terms inside: ints and floats, atoms as their name (str), compounds as
tuples (functor, arg, ...), the same values duplog.logic.engine names facts
with; a clause's variables are ``_Var`` slots of an environment list.
"""

import math
import operator

from duplog.logic.engine import Ground


class Unsupported(Exception):
    """The program or the query is outside what this grounder covers: ground it with ProbLog."""


class _Var:
    __slots__ = ("i",)

    def __init__(self, i):
        self.i = i

    def __repr__(self):
        return f"_V{self.i}"


_UNBOUND = object()
_FREE = object()        # a call argument left unbound


# --- compiling ProbLog's parsed program ---------------------------------------------

def _unquote(name):
    return name[1:-1] if len(name) > 1 and name[0] == "'" == name[-1] else name


def _div(a, b):
    return (a - a % b) // b


def _sign(x):
    return 1 if x > 0 else -1 if x < 0 else 0


# Arithmetic as ProbLog evaluates it (problog.logic's function table: Python's operators
# and math; "rem" is Python's %, "div" floors, "round" is Python's round): checked against
# ProbLog's table by tests/test_grounder.py.  A function not here is ProbLog's to compute.
FUNCTIONS = {
    ("+", 2): operator.add, ("-", 2): operator.sub, ("*", 2): operator.mul,
    ("/", 2): operator.truediv, ("//", 2): operator.floordiv, ("mod", 2): operator.mod,
    ("rem", 2): operator.mod, ("div", 2): _div, ("**", 2): operator.pow, ("^", 2): operator.pow,
    ("/\\", 2): operator.and_, ("\\/", 2): operator.or_, ("xor", 2): operator.xor,
    ("<<", 2): operator.lshift, (">>", 2): operator.rshift,
    ("+", 1): operator.pos, ("-", 1): operator.neg, ("\\", 1): operator.invert,
    ("abs", 1): abs, ("min", 2): min, ("max", 2): max, ("sign", 1): _sign,
    ("integer", 1): int, ("float", 1): float, ("truncate", 1): lambda x: int(math.trunc(x)),
    ("floor", 1): lambda x: int(math.floor(x)), ("ceiling", 1): lambda x: int(math.ceil(x)),
    ("round", 1): lambda x: int(round(x)), ("atan2", 2): math.atan2, ("atan", 2): math.atan2,
    ("exp", 2): math.pow, ("pi", 0): lambda: math.pi, ("e", 0): lambda: math.e,
}
FUNCTIONS.update({(name, 1): getattr(math, name) for name in
                  ("exp", "log", "log10", "sqrt", "sin", "cos", "tan", "asin", "acos", "atan")})

_COMPARISONS = {
    "<": lambda a, b: a < b, ">": lambda a, b: a > b,
    "=<": lambda a, b: a <= b, ">=": lambda a, b: a >= b,
    "=:=": lambda a, b: a == b, "=\\=": lambda a, b: a != b,
}


class _Clause:
    __slots__ = ("index", "head", "body", "prob", "nvars")

    def __init__(self, index, head, body, prob, nvars):
        self.index, self.head, self.body, self.prob, self.nvars = index, head, body, prob, nvars


class Program:
    """A ProbLog program (the statements of a prepared knowledge base), compiled for grounding.

    ``statements``: ProbLog terms and clauses as ProbLog's parser gives
    them; ``builtins``: the signatures ("name/arity") ProbLog's engine
    implements natively; ``defined(functor, arity)``: whether ProbLog's
    clause database has clauses for a predicate the statements do not
    define (its library's).  Unsupported if a statement is outside the
    covered language.  A Program holds no ProbLog objects: to_json and
    from_json keep it between processes.
    """

    def __init__(self, statements=(), builtins=(), defined=None):
        self._builtins = set(builtins)
        self.clauses = {}           # (functor, arity) -> [_Clause] in program order
        self.facts = {}             # (functor, arity) -> [(args, prob or None, order)] of ground facts
        self.unknown = set()        # predicates called, not defined: data (a call fails without any)
        self._kept = {}             # deterministic answers of data-free calls, kept between queries
        self._pure = {}             # (sig, data sigs) -> whether a call reads no data
        order = 0
        for stmt in statements:
            order += 1
            self._add(stmt, order)
        for clauses in list(self.clauses.values()):
            for c in clauses:
                for goal in c.body:
                    sig = goal[1] if goal[0] in ("call", "not") else None
                    if sig is not None and not self.defines(sig):
                        if defined is not None and defined(*sig):
                            raise Unsupported(f"it calls the library predicate {sig[0]}/{sig[1]}")
                        self.unknown.add(sig)

    def to_json(self):
        """The compiled program as a JSON value (what the store keeps; see from_json)."""
        def goal(g):
            if g[0] == "cmp":
                return ["cmp", _COMPARISON_NAMES[g[1]], _enc(g[2]), _enc(g[3])]
            if g[0] in ("call", "not"):
                return [g[0], list(g[1]), [_enc(a) for a in g[2]]]
            return [g[0]] + [_enc(a) for a in g[1:]]
        return {"clauses": [[list(sig), [[c.index, [_enc(a) for a in c.head], [goal(g) for g in c.body],
                                          _enc(c.prob), c.nvars] for c in cs]]
                            for sig, cs in self.clauses.items()],
                "facts": [[list(sig), [[[_enc(a) for a in args], p, order] for args, p, order in rows]]
                          for sig, rows in self.facts.items()],
                "unknown": [list(sig) for sig in sorted(self.unknown)]}

    @classmethod
    def from_json(cls, value):
        """A Program from to_json's value, or None if it does not read."""
        def goal(g):
            if g[0] == "cmp":
                return ("cmp", _COMPARISONS[g[1]], _dec(g[2]), _dec(g[3]))
            if g[0] in ("call", "not"):
                return (g[0], (g[1][0], g[1][1]), tuple(_dec(a) for a in g[2]))
            return (g[0],) + tuple(_dec(a) for a in g[1:])
        try:
            p = cls()
            for sig, cs in value["clauses"]:
                p.clauses[(sig[0], sig[1])] = [
                    _Clause(i, tuple(_dec(a) for a in head), tuple(goal(g) for g in body), _dec(prob), n)
                    for i, head, body, prob, n in cs]
            for sig, rows in value["facts"]:
                p.facts[(sig[0], sig[1])] = [(tuple(_dec(a) for a in args), p_, order) for args, p_, order in rows]
            p.unknown = {(sig[0], sig[1]) for sig in value["unknown"]}
        except (KeyError, TypeError, ValueError, IndexError):
            return None
        return p

    def _add(self, stmt, order):
        from problog.logic import AnnotatedDisjunction, Clause, Or, Term

        if isinstance(stmt, (AnnotatedDisjunction, Or)):
            raise Unsupported("it has an annotated disjunction")
        if isinstance(stmt, Clause):
            head, body = stmt.head, stmt.body
            if head.functor == "_directive":
                raise Unsupported("it has a directive")
        elif type(stmt) is Term:
            head, body = stmt, None
        else:
            raise Unsupported(f"it has a statement of kind {type(stmt).__name__}")
        names = {}
        h = tuple(self._term(a, names) for a in head.args)
        prob = head.probability
        if prob is not None:
            prob = self._term(prob, names) if not _is_number(prob) else float(prob.compute_value())
        goals = self._body(body, names) if body is not None else ()
        sig = (head.functor, len(head.args))
        if not goals and not names and (prob is None or isinstance(prob, float)):
            self.facts.setdefault(sig, []).append((h, prob, order))
        else:
            self.clauses.setdefault(sig, []).append(_Clause(order, h, goals, prob, len(names)))

    def _term(self, t, names):
        from problog.logic import Constant, Var

        if isinstance(t, Var):
            if t.name == "_":
                names[object()] = len(names)           # each _ is a variable of its own
                return _Var(len(names) - 1)
            if t.name not in names:
                names[t.name] = len(names)
            return _Var(names[t.name])
        if isinstance(t, Constant):
            v = t.value
            if isinstance(v, bool) or not isinstance(v, (int, float)):
                raise Unsupported("it has a string")
            return v
        if t.probability is not None:
            raise Unsupported("it has a probability inside a term")
        if not t.args:
            return t.functor
        return (t.functor,) + tuple(self._term(a, names) for a in t.args)

    def _body(self, body, names):
        from problog.logic import And, Not, Or, Var

        goals = []
        todo = [body]
        while todo:
            g = todo.pop(0)
            if isinstance(g, And):
                todo[:0] = [g.op1, g.op2]
                continue
            if isinstance(g, Or) or isinstance(g, Var):
                raise Unsupported("a body has a disjunction (;) or a variable as a goal")
            not1 = not isinstance(g, (Not, Var)) and g.functor == "not" and len(g.args) == 1
            if isinstance(g, Not) or not1:         # ProbLog reads not(G) as \+ G
                inner = g.args[0] if not1 else g.child
                if isinstance(inner, (And, Or, Not, Var)) or inner.probability is not None:
                    raise Unsupported("it negates a conjunction or disjunction")
                sig = (inner.functor, len(inner.args))
                if self._builtin(sig):
                    raise Unsupported("it negates a builtin")
                goals.append(("not", sig, tuple(self._term(a, names) for a in inner.args)))
                continue
            if g.probability is not None:
                raise Unsupported("a body has a probability")
            name, args = _unquote(g.functor), g.args
            if len(args) == 2 and name in _COMPARISONS:
                goals.append(("cmp", _COMPARISONS[name], self._term(args[0], names), self._term(args[1], names)))
            elif len(args) == 2 and name == "is":
                goals.append(("is", self._term(args[0], names), self._term(args[1], names)))
            elif len(args) == 2 and name in ("=", "\\=", "==", "\\=="):
                goals.append((name, self._term(args[0], names), self._term(args[1], names)))
            elif len(args) == 3 and name == "between":
                goals.append(("between",) + tuple(self._term(a, names) for a in args))
            elif not args and name in ("true", "fail", "false"):
                if name != "true":
                    goals.append(("fail",))
            else:
                sig = (g.functor, len(args))
                if self._builtin(sig):
                    raise Unsupported(f"it calls the builtin {name}/{len(args)}")
                goals.append(("call", sig, tuple(self._term(a, names) for a in args)))
        return tuple(goals)

    def _builtin(self, sig):
        return f"{sig[0]}/{sig[1]}" in self._builtins or f"{_unquote(sig[0])}/{sig[1]}" in self._builtins

    def defines(self, sig):
        """Whether the program has clauses or facts for sig (functor, arity)."""
        return sig in self.clauses or sig in self.facts

    def fails(self, sig):
        """A call to sig, with no clauses in the program nor data, fails: a data predicate the
        query does not give.  Unsupported for a predicate the program never calls (the goal)."""
        if sig not in self.unknown:
            raise Unsupported(f"{sig[0]}/{sig[1]} is not the program's")

    def pure(self, sig, data_sigs):
        """Whether a call to sig reads no data facts (so its deterministic answers hold for every query)."""
        key = (sig, data_sigs)
        out = self._pure.get(key)
        if out is None:
            self._pure[key] = False             # while looking (recursion): not pure
            out = sig not in data_sigs and self.defines(sig)
            for c in self.clauses.get(sig, ()) if out else ():
                for goal in c.body:
                    if goal[0] in ("call", "not") and not self.pure(goal[1], data_sigs):
                        out = False
                        break
                if not out:
                    break
            self._pure[key] = out
        return out

    def rows(self, functor, args):
        """The answers (arg tuples) of a deterministic predicate given no data; ``args``: values, None
        where free.  Unsupported if an answer rests on a probabilistic fact."""
        pattern = tuple(_FREE if a is None else a for a in args)
        table = _evaluated(lambda: _Query(self, ()).table((functor, len(args)), pattern))
        if any(lit != 0 for _, lit in table):
            raise Unsupported("a probabilistic predicate")
        return [a for a, _ in table]

    def ground(self, goal, data):
        """The Ground of 0-ary ``goal`` given data facts [(functor, args)]; Unsupported if outside."""
        q = _Query(self, data)
        lit = _evaluated(lambda: q.answer((goal, 0), ()))
        return q.formula.ground(lit)


def _evaluated(evaluate):
    """evaluate(), with Python's errors of evaluating a program (too deep a recursion, arithmetic
    and type errors, which ProbLog reports in its terms) as Unsupported."""
    try:
        return evaluate()
    except RecursionError:
        raise Unsupported("recursion too deep") from None
    except (TypeError, ValueError, ArithmeticError, OverflowError):
        raise Unsupported("a query raises an error") from None


def _is_number(t):
    from problog.logic import Constant
    return isinstance(t, Constant) and isinstance(t.value, (int, float)) and not isinstance(t.value, bool)


# --- a query ---------------------------------------------------------------------------

class _Formula:
    """Nodes of one query's ground program, hash-consed; literals as in duplog.logic.engine.Ground."""

    def __init__(self):
        self.nodes = []
        self._index = {}
        self._atoms = {}            # identity -> node
        self._names = {}            # (functor, args) -> identity

    def atom(self, identity, p, name):
        node = self._atoms.get(identity)
        if node is None:
            if self._names.setdefault(name, identity) != identity:
                from duplog.errors import KnowledgeBaseError
                raise KnowledgeBaseError(
                    f"the knowledge base derives the probabilistic fact {name[0]}{name[1]} from two "
                    f"clauses: give each probabilistic fact one clause")
            self.nodes.append(("a", p, name[0], name[1]))
            node = self._atoms[identity] = len(self.nodes)
        return node

    def _node(self, kind, kids):
        key = (kind, kids)
        node = self._index.get(key)
        if node is None:
            self.nodes.append(key)
            node = self._index[key] = len(self.nodes)
        return node

    def conj(self, lits):
        kids = []
        for c in lits:
            if c is None:
                return None
            if c != 0 and c not in kids:
                kids.append(c)
        if not kids:
            return 0
        if len(kids) == 1:
            return kids[0]
        return self._node("c", tuple(kids))

    def disj(self, lits):
        kids = []
        for c in lits:
            if c == 0:
                return 0
            if c is not None and c not in kids:
                kids.append(c)
        if not kids:
            return None
        if len(kids) == 1:
            return kids[0]
        return self._node("d", tuple(kids))

    def ground(self, query):
        """The Ground of the nodes ``query`` reaches, renumbered in order."""
        if query is None or query == 0:
            return Ground((), query)
        reach = set()
        todo = [abs(query)]
        while todo:
            n = todo.pop()
            if n in reach:
                continue
            reach.add(n)
            node = self.nodes[n - 1]
            if node[0] != "a":
                todo.extend(abs(c) for c in node[1])
        new = {}
        out = []
        for n in sorted(reach):
            node = self.nodes[n - 1]
            if node[0] != "a":
                node = (node[0], tuple(new[c] if c > 0 else -new[-c] for c in node[1]))
            out.append(node)
            new[n] = len(out)
        return Ground(tuple(out), new[query] if query > 0 else -new[-query])


class _Query:
    def __init__(self, program, data):
        self.p = program
        self.formula = _Formula()
        self.data = {}
        for functor, args in data:
            self.data.setdefault((functor, len(args)), []).append(tuple(args))
        self.data_sigs = frozenset(self.data)
        self._tables = {}           # (sig, pattern) -> [(args, lit)]
        self._busy = set()
        self._indexes = {}          # (sig, mask) -> {bound values: [(args, lit)]}

    # A table: every ground atom of sig matching pattern (a tuple of values and _FREE),
    # with its literal (never None: false atoms are left out).
    def table(self, sig, pattern):
        key = (sig, pattern)
        out = self._tables.get(key)
        if out is not None:
            return out
        kept = self.p._kept.get(key)
        if kept is not None and self.p.pure(sig, self.data_sigs):
            self._tables[key] = kept
            return kept
        if key in self._busy:
            raise Unsupported(f"{sig[0]}/{sig[1]} calls itself with the same pattern")
        self._busy.add(key)
        try:
            out = self._compute(sig, pattern)
        finally:
            self._busy.discard(key)
        self._tables[key] = out
        if all(lit == 0 for _, lit in out) and self.p.pure(sig, self.data_sigs):
            self.p._kept[key] = out
        return out

    def _compute(self, sig, pattern):
        f = self.formula
        derivations = {}            # args -> [lit]
        order = []
        for args, lit in self._facts(sig, pattern):
            if args not in derivations:
                derivations[args] = []
                order.append(args)
            derivations[args].append(lit)
        clauses = self.p.clauses.get(sig, ())
        if not clauses and not derivations and sig not in self.data and sig not in self.p.facts:
            self.p.fails(sig)
        for c in clauses:
            env = [_UNBOUND] * c.nvars
            ok = True
            for h, v in zip(c.head, pattern):
                if v is not _FREE and not _unify(h, v, env):
                    ok = False
                    break
            if not ok:
                continue
            for env2, lits in self._solve(c.body, 0, env, ()):
                args = tuple(_resolve(h, env2) for h in c.head)
                for a in args:
                    if not _ground(a):
                        raise Unsupported("a non-ground answer")
                if c.prob is not None:
                    p = c.prob if isinstance(c.prob, float) else _resolve(c.prob, env2)
                    if isinstance(p, bool) or not isinstance(p, (int, float)):
                        raise Unsupported("a probability that is not a number")
                    ident = ("c", c.index, args, tuple(env2))
                    lits = lits + (f.atom(ident, float(p), (sig[0], args)),)
                lit = f.conj(lits)
                if lit is None:
                    continue
                if args not in derivations:
                    derivations[args] = []
                    order.append(args)
                derivations[args].append(lit)
        out = []
        for args in order:
            lit = f.disj(derivations[args])
            if lit is not None and _matches(args, pattern):
                out.append((args, lit))
        return out

    def _facts(self, sig, pattern):
        """Ground facts of sig (the program's and the query's data) matching the bound part of pattern."""
        mask = tuple(i for i, v in enumerate(pattern) if v is not _FREE)
        key = (sig, mask)
        index = self._indexes.get(key)
        if index is None:
            index = {}
            f = self.formula
            for args, prob, order in self.p.facts.get(sig, ()):
                lit = 0 if prob is None else f.atom(("f", order), prob, (sig[0], args))
                index.setdefault(tuple(args[i] for i in mask), []).append((args, lit))
            for args in self.data.get(sig, ()):
                index.setdefault(tuple(args[i] for i in mask), []).append((args, 0))
            self._indexes[key] = index
        return index.get(tuple(pattern[i] for i in mask), ())

    def answer(self, sig, args):
        """The literal of a ground atom (None: false)."""
        for a, lit in self.table(sig, args):
            return lit
        return None

    def _solve(self, goals, i, env, lits):
        """Solutions of goals[i:] from env: (env, the literals they rest on)."""
        if i == len(goals):
            yield env, lits
            return
        g = goals[i]
        kind = g[0]
        if kind == "call":
            pattern, free = _pattern(g[2], env)
            for args, lit in self.table(g[1], pattern):
                if free:
                    env2 = env[:]
                    if not all(_unify(a, v, env2) for a, v in zip(g[2], args)):
                        continue
                else:
                    env2 = env
                yield from self._solve(goals, i + 1, env2, lits + (lit,) if lit != 0 else lits)
        elif kind == "not":
            pattern, free = _pattern(g[2], env)
            table = self.table(g[1], pattern)
            if free:            # \+ p(X, X): only the answers a variable repeated in it allows
                table = [(a, lit) for a, lit in table if _unify_all(g[2], a, env)]
            lit = self.formula.disj([lit for _, lit in table])
            if lit == 0:
                return
            if lit is not None:
                lits = lits + (-lit,)
            yield from self._solve(goals, i + 1, env, lits)
        elif kind == "cmp":
            a, b = self._value(g[2], env), self._value(g[3], env)
            if g[1](a, b):
                yield from self._solve(goals, i + 1, env, lits)
        elif kind == "is":
            v = self._value(g[2], env)
            env2 = env[:]
            if _unify(g[1], v, env2):
                yield from self._solve(goals, i + 1, env2, lits)
        elif kind == "between":
            lo, hi = _resolve(g[1], env), _resolve(g[2], env)     # integers, not evaluated
            if lo.__class__ is not int or hi.__class__ is not int:
                raise Unsupported("between/3 of non-integers")
            x = _resolve(g[3], env)
            if x.__class__ is _Var:
                for n in range(lo, hi + 1):
                    env2 = env[:]
                    env2[x.i] = n
                    yield from self._solve(goals, i + 1, env2, lits)
            elif isinstance(x, int) and not isinstance(x, bool):
                if lo <= x <= hi:
                    yield from self._solve(goals, i + 1, env, lits)
            else:
                raise Unsupported("between/3 of a non-integer")
        elif kind == "=":
            a, b = _resolve(g[1], env), _resolve(g[2], env)
            if _ground(b):
                t, v = g[1], b
            elif _ground(a):
                t, v = g[2], a
            else:               # X = f(Y) with both open: variables bound to variables
                raise Unsupported("= of two terms with unbound variables")
            env2 = env[:]
            if _unify(t, v, env2):
                yield from self._solve(goals, i + 1, env2, lits)
        elif kind == "\\=":
            a, b = _resolve(g[1], env), _resolve(g[2], env)
            if not (_ground(a) and _ground(b)):
                raise Unsupported("\\= of unbound terms")
            if not _same(a, b):
                yield from self._solve(goals, i + 1, env, lits)
        elif kind in ("==", "\\=="):
            a, b = _resolve(g[1], env), _resolve(g[2], env)
            if not (_ground(a) and _ground(b)):
                raise Unsupported(f"{kind} of unbound terms")
            if _same(a, b) == (kind == "=="):
                yield from self._solve(goals, i + 1, env, lits)
        elif kind == "fail":
            return
        else:
            raise Unsupported(kind)

    def _value(self, t, env):
        """The arithmetic value of a term (ProbLog's functions); Unsupported if unbound or not arithmetic."""
        t = _resolve(t, env)
        if isinstance(t, (int, float)) and not isinstance(t, bool):
            return t
        if isinstance(t, tuple):
            fn = FUNCTIONS.get((_unquote(t[0]), len(t) - 1))
            if fn is not None:
                return fn(*[self._value(a, env) for a in t[1:]])
        elif isinstance(t, str):
            fn = FUNCTIONS.get((_unquote(t), 0))
            if fn is not None:
                return fn()
        raise Unsupported("arithmetic on a term that is not a number")


_COMPARISON_NAMES = {f: name for name, f in _COMPARISONS.items()}


def _enc(t):
    """A compiled term as JSON: numbers as they are, ["a", atom], ["v", slot], ["t", functor, args]."""
    c = t.__class__
    if c is _Var:
        return ["v", t.i]
    if c is tuple:
        return ["t", t[0], [_enc(a) for a in t[1:]]]
    if c is str:
        return ["a", t]
    return t


def _dec(v):
    if isinstance(v, list):
        if v[0] == "v":
            return _Var(int(v[1]))
        if v[0] == "a":
            return str(v[1])
        if v[0] == "t":
            return (str(v[1]),) + tuple(_dec(a) for a in v[2])
        raise ValueError(v)
    if v is None or (isinstance(v, (int, float)) and not isinstance(v, bool)):
        return v
    raise ValueError(v)


def _pattern(args, env):
    """A call's pattern (its arguments' values, _FREE where unbound) and whether any is free."""
    pattern, free = [], False
    for a in args:
        v = _resolve(a, env)
        if v.__class__ is _Var:
            pattern.append(_FREE)
            free = True
        elif not _ground(v):
            raise Unsupported("a call with a partly bound compound")
        else:
            pattern.append(v)
    return tuple(pattern), free


def _resolve(t, env):
    """t with env's bindings substituted (an unbound variable stays a _Var)."""
    c = t.__class__
    if c is _Var:
        v = env[t.i]
        return t if v is _UNBOUND else v
    if c is tuple:
        return (t[0],) + tuple(_resolve(a, env) for a in t[1:])
    return t


def _ground(v):
    c = v.__class__
    if c is _Var:
        return False
    if c is tuple:
        return all(_ground(a) for a in v[1:])
    return True


def _unify(t, v, env):
    """Unify clause term t with ground value v, binding t's variables in env (in place).

    (Never a value holding a variable: a variable bound to one would stay
    unresolved.)"""
    c = t.__class__
    if c is _Var:
        b = env[t.i]
        if b is _UNBOUND:
            env[t.i] = v
            return True
        return _same(b, v)
    if c is tuple:
        return (v.__class__ is tuple and len(v) == len(t) and v[0] == t[0]
                and all(_unify(a, b, env) for a, b in zip(t[1:], v[1:])))
    if v.__class__ is _Var:
        raise Unsupported("unification of two unbound terms")
    return _same(t, v)


def _same(a, b):
    """Equality of ground values as Prolog terms (1 and 1.0 differ)."""
    if a.__class__ is tuple:
        return (b.__class__ is tuple and len(a) == len(b) and a[0] == b[0]
                and all(_same(x, y) for x, y in zip(a[1:], b[1:])))
    if isinstance(a, str) or isinstance(b, str):
        return a == b
    return a == b and type(a) is type(b)


def _unify_all(terms, values, env):
    env2 = env[:]
    return all(_unify(t, v, env2) for t, v in zip(terms, values))


def _matches(args, pattern):
    return all(p is _FREE or _same(a, p) for a, p in zip(args, pattern))
