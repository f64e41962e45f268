"""Steps III and IV jointly: step III's equally probable groupings judged by step IV.

Why: the thesis takes the first of equally probable groupings and leaves
ambiguity to future work (3.4).  A block whose back half is hidden leaves step
III two windows with the same bins seen (the true one, and one shifted onto
visible empty space); the first is often the shifted one, and step IV then
finds it unsupported or unpairable and drops it as noise.  Here tied step-III
explanations are judged by the joint probability of steps III and IV,
P_III * P_IV: among groupings with the same P_III, the one whose assembly is
most probable.

Who decides: ProbLog computes every probability (kb/block_grouping.pl's and
kb/assembly_grouping.pl's best explanations, through duplog.logic.engine);
Python only combines the tied step-III explanations, multiplies and compares
the probabilities the knowledge bases give.  Without ties nothing changes:
the result is step III's first optimum followed by step IV, as in the thesis.

Shapes: bins are :class:`duplog.representation.Bin`; the result is (blocks,
assembly), sorted lists of :class:`duplog.representation.Block` (d22 blocks of
step III; d22/d24/d42 blocks of step IV).
"""

import itertools

from duplog.representation import Block, in_order
from duplog.logic import assembly_grouping, block_grouping, knowledge_base

# Step III's ties: how many explanations to ask per colour query, and how many
# combinations of tied explanations step IV may judge.
TIES = 3
MAX_COMBINATIONS = 16
# Two probabilities within this relative distance are equal (a tie).
_REL = 1e-9


def tied_groupings(steps):
    """Per step-III query, the groupings (lists of d22 Blocks) that tie with its best.

    ``steps``: block_grouping.run's [(colour, layers, [Explanation])].
    Queries without any explanation contribute nothing.
    """
    options = []
    for _colour, _layers, expl in steps:
        if not expl:
            continue
        best = expl[0].probability
        tied = [e for e in expl if e.probability >= best * (1.0 - _REL)]
        options.append([[Block("d22", x, z, y, c) for x, z, y, c in e.with_functor("block")]
                        for e in tied])
    return options


def group_jointly(bins, ties=TIES, max_combinations=MAX_COMBINATIONS, kb3=None, kb4=None, evidence=None):
    """Steps III and IV, step III's ties broken by step IV: (blocks, assembly).

    Step III is asked for its ``ties`` best explanations per colour query;
    the explanations that tie with the best (same probability) are combined,
    at most ``max_combinations`` combinations (in order, the first
    explanations first) are given to step IV, and the combination whose
    assembly is most probable wins, the first on a tie.  ``kb3``, ``kb4``:
    KnowledgeBases (default: kb/block_grouping.pl and kb/assembly_grouping.pl);
    ``evidence``: the scan's Evidence from free space, for step III (or None).
    """
    kb3 = kb3 or knowledge_base(block_grouping.KB_NAME)
    kb4 = kb4 or knowledge_base(assembly_grouping.KB_NAME)
    first, steps = block_grouping.run(kb3, bins, k=ties, evidence=evidence)
    options = tied_groupings(steps)
    if all(len(o) == 1 for o in options):
        return first, assembly_grouping.run(kb4, first)[0]
    chosen = None
    for combo in itertools.islice(itertools.product(*options), max_combinations):
        blocks = in_order(b for part in combo for b in part)
        assembly, expl = assembly_grouping.run(kb4, blocks)
        p = expl[0].probability if expl else 0.0
        if chosen is None or p > chosen[0] * (1.0 + _REL):
            chosen = (p, blocks, assembly)
    return chosen[1], chosen[2]
