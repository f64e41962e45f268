"""What tools/probfilter does: answer parsed queries with a knowledge base, as text.

The output is the representation as facts, one a line (the pipes' format).
With ``explain`` K > 0 it is preceded by ``%`` comment lines: per query the
probability of the chosen explanation and of up to K-1 next best, with the
facts in which they differ; and the probability of the whole interpretation
(the product over the queries).  Comments keep the output a valid fact text
for str, form and dvis.  K is at most MAX_EXPLAIN (each alternative is one
more solver run per query).  Step IV's 2x2 blocks that the best assembly
leaves out as noise are said in a note (for standard error), and so is a KB or
query that duplog.logic.grounder leaves to ProbLog's grounder.
"""

import re

from duplog.errors import KnowledgeBaseError
from duplog.grid import N
from duplog.representation import format_facts
from duplog.logic import assembly_grouping, block_grouping
from duplog.logic.engine import DEFAULT_DOMAIN

MAX_EXPLAIN = 20
_BOUND = re.compile(r"^\s*grid_bound\(\s*(\d+)\s*\)\s*\.", re.M)


def grid_bound_of(domain=None):
    """CR1's n as the domain file states it (grid_bound/1), without loading ProbLog."""
    path = domain or DEFAULT_DOMAIN
    try:
        with open(path, encoding="utf-8") as f:
            m = _BOUND.search(f.read())
    except OSError as exc:
        raise KnowledgeBaseError(f"cannot read domain file {path}: {exc.strerror}") from None
    return int(m.group(1)) if m else N


def _fmt_fact(functor, args):
    return f"{functor}({','.join(str(a) for a in args)})"


def _explain_lines(title, expl):
    if not expl:
        return [f"% {title}: no explanation satisfies the constraints"]
    best = set(expl[0].facts)
    lines = [f"% {title}: P = {expl[0].probability:.6g}"]
    for e in expl[1:]:
        mine = set(e.facts)
        diff = [("+", f) for f in sorted(mine - best)] + [("-", f) for f in sorted(best - mine)]
        ratio = expl[0].probability / e.probability if e.probability > 0 else float("inf")
        lines.append(f"%   next P = {e.probability:.6g} ({ratio:.3g}x less): "
                     + " ".join(f"{s}{_fmt_fact(*f)}" for s, f in diff))
    return lines


def answer(kb_path, queries, domain=None, explain=0, notes=None):
    """Answer queries (duplog.logic.queries.Query) with the KB at ``kb_path``; returns text.

    ``notes``: a list that gets one line per thing the user should know
    beside the answer (step IV's 2x2 blocks left out as noise).
    """
    from duplog.logic import knowledge_base

    if explain > MAX_EXPLAIN:
        raise KnowledgeBaseError(
            f"K = {explain} explanations asked: give K of at most {MAX_EXPLAIN} "
            f"(each alternative solves every query again)")
    goals = {q.goal for q in queries}
    if len(goals) > 1:
        raise KnowledgeBaseError("the queries mix grouping and assembly: give one step's queries")
    kb = knowledge_base(kb_path, domain=domain or DEFAULT_DOMAIN)
    if not queries:
        return ""
    goal = goals.pop()
    if not kb.defines(goal):
        other = "kb/block_grouping.pl" if goal == "grouping" else "kb/assembly_grouping.pl"
        raise KnowledgeBaseError(f"{kb_path} does not answer {goal} queries: use {other}")
    k = max(1, explain)
    lines = []
    if goal == "grouping":
        parts = [(q.layer, q.colour, q.records) for q in queries]
        blocks, steps = block_grouping.run_queries(kb, parts, k=k)
        total = 1.0
        for colour, layers, expl in steps:
            if explain:
                lines += _explain_lines(f"grouping of colour {colour}, layers {', '.join(map(str, layers))}", expl)
            total *= expl[0].probability if expl else 0.0
        if explain:
            lines.append(f"% block representation: P = {total:.6g} (product over {len(steps)} queries)")
        result = blocks
    else:
        blocks = [b for q in queries for b in q.records]
        result, expl = assembly_grouping.run(kb, blocks, k=k)
        if explain:
            lines += _explain_lines("assembly", expl)
        left = expl[0].with_functor("noise") if expl else []
        if left and notes is not None:
            notes.append(f"{len(left)} of {len(set(blocks))} 2x2 blocks left out as noise (no block of the "
                         f"assembly can hold them): " + " ".join(f"d22({x},{z},{y},{c})." for x, z, y, c in left))
    if kb.uncovered and kb.problog_groundings and notes is not None:
        notes.append(f"{kb.problog_groundings} of {kb.groundings} queries grounded by "
                     f"ProbLog's grounder, which is slower, because {kb.uncovered} (README: The grounder)")
    return ("\n".join(lines) + "\n" if lines else "") + format_facts(result)
