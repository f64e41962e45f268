"""Steps III and IV: ProbLog knowledge bases turn bins into blocks and blocks into an assembly.

* :mod:`duplog.logic.engine` - ProbLog 2 with a knowledge base loaded once; the
  most probable explanation (problog_max) of a query; ground programs kept;
* :mod:`duplog.logic.store` - what a knowledge base computes once, kept
  between processes in a per-user store;
* :mod:`duplog.logic.block_grouping` - step III, algorithm 1 around kb/block_grouping.pl;
* :mod:`duplog.logic.assembly_grouping` - step IV around kb/assembly_grouping.pl;
* :mod:`duplog.logic.joint` - steps III and IV jointly: step III's tied
  groupings judged by the joint probability of steps III and IV (the scan's default);
* :mod:`duplog.logic.queries` - the query text that form writes and probfilter reads;
* :mod:`duplog.formats.facts_json` - form's other rewrites (JSON, LDraw via duplog.formats.ldraw);
* :mod:`duplog.logic.probfilter` - what tools/probfilter prints, --explain included.

``group_blocks(bins)``, ``group_assembly(blocks)`` and ``group_jointly(bins)``
run the steps in process with the default knowledge bases (loaded once per
process; what they ground and answer is kept, so a long-running process that
calls them again and again grounds only what is new).  Importing this
package imports no ProbLog; the first query that nothing keeps does.
"""

import os

from duplog.logic.engine import DEFAULT_DOMAIN, KB_DIR

_LOADED = {}


def knowledge_base(name_or_path, domain=DEFAULT_DOMAIN):
    """A KnowledgeBase for a kb/ file name or a path, loaded once per process."""
    path = name_or_path if os.sep in name_or_path else os.path.join(KB_DIR, name_or_path)
    key = (os.path.abspath(path), domain and os.path.abspath(domain))
    kb = _LOADED.get(key)
    if kb is None:
        from duplog.logic.engine import KnowledgeBase
        kb = _LOADED[key] = KnowledgeBase(path, domain=domain)
    return kb


def group_blocks(bins, kb=None, evidence=None):
    """Step III: bins -> the block representation, a sorted list of d22 Blocks.

    ``evidence``: the scan's Evidence from free space (duplog.vision.freespace), or None.
    """
    from duplog.logic import block_grouping
    blocks, _ = block_grouping.run(kb or knowledge_base(block_grouping.KB_NAME), bins, evidence=evidence)
    return blocks


def group_assembly(blocks, kb=None):
    """Step IV: d22 blocks -> the assembly representation, a sorted list of Blocks."""
    from duplog.logic import assembly_grouping
    assembly, _ = assembly_grouping.run(kb or knowledge_base(assembly_grouping.KB_NAME), blocks)
    return assembly


def group_jointly(bins, evidence=None):
    """Steps III and IV, step III's ties judged by step IV: (blocks, assembly); see duplog.logic.joint."""
    from duplog.logic.joint import group_jointly as joint
    return joint(bins, evidence=evidence)
