"""The per-user store of ground programs (duplog.logic.store): kept between processes,
keyed by the knowledge base's content, and never read from a place another user can write."""

import json
import os
import subprocess
import sys

import pytest

from duplog.logic import block_grouping
from duplog.logic.engine import KB_DIR, KnowledgeBase
from duplog.logic.store import Store
from duplog.representation import Bin, Block

from conftest import ROOT

KB3 = os.path.join(KB_DIR, "block_grouping.pl")
CUBE = [Bin(x, z, y, "r") for y in (0, 1) for x in (0, 1) for z in (0, 1)]

SCAN = """
import sys
from duplog.logic import group_assembly, group_blocks
from duplog.representation import format_facts, parse_facts
blocks = group_blocks(parse_facts(sys.stdin.read()))
print(format_facts(group_assembly(blocks)), end="")
print("problog imported:", "problog" in sys.modules)
"""


def run_scan(cache, bins):
    env = dict(os.environ, DUPLOG_CACHE=str(cache))
    out = subprocess.run([sys.executable, "-c", SCAN], input="".join(b.fact() + "\n" for b in bins),
                         capture_output=True, text=True, env=env, cwd=ROOT, timeout=120, check=True)
    return out.stdout


def test_a_fresh_process_answers_from_the_store_without_problog(tmp_path):
    bins = CUBE + [Bin(x + 2, z, y, "r") for x in (0, 1) for z in (0, 1) for y in (0, 1)]
    first = run_scan(tmp_path / "cache", bins)
    assert first == "d42(0,0,0,r).\nproblog imported: True\n"
    again = run_scan(tmp_path / "cache", bins)
    assert again == "d42(0,0,0,r).\nproblog imported: False\n"
    assert oct(os.stat(tmp_path / "cache").st_mode & 0o777) == "0o700"
    for f in os.listdir(tmp_path / "cache"):
        assert oct(os.stat(tmp_path / "cache" / f).st_mode & 0o777) == "0o600"


def test_a_changed_knowledge_base_is_not_answered_from_the_old_one(tmp_path):
    store = str(tmp_path / "cache")
    three = CUBE[:3]
    kb = KnowledgeBase(KB3, store=store)
    assert block_grouping.run(kb, three)[0] == [Block("d22", 0, 0, 0, "r")]
    changed = tmp_path / "noisy.pl"
    changed.write_text(open(KB3).read().replace("param(p_fp, 0.02).", "param(p_fp, 0.2)."))
    noisy = KnowledgeBase(str(changed), store=store)
    assert block_grouping.run(noisy, three)[0] == []        # three bins are noise with P_fp 0.2
    assert noisy.groundings > 0 and noisy.digest != kb.digest
    # the first knowledge base's entries are still there, and answer a new process
    again = KnowledgeBase(KB3, store=store)
    assert block_grouping.run(again, three)[0] == [Block("d22", 0, 0, 0, "r")]
    assert again.groundings == 0


def test_store_in_a_directory_others_can_write_is_not_used(tmp_path):
    d = tmp_path / "shared"
    d.mkdir(mode=0o777)
    os.chmod(d, 0o777)
    assert Store.open("x" * 40, str(d)) is None
    kb = KnowledgeBase(KB3, store=str(d))
    block_grouping.run(kb, CUBE)
    assert kb.groundings > 0 and os.listdir(d) == []        # nothing read, nothing written


@pytest.mark.parametrize("damage", ["mode 0644", "another owner", "a symlink", "a FIFO"])
def test_store_file_others_could_have_written_is_not_read(tmp_path, damage):
    d = tmp_path / "cache"
    kb = KnowledgeBase(KB3, store=str(d))
    block_grouping.run(kb, CUBE)
    path = d / f"kb-{kb.digest}.jsonl"
    assert path.exists()
    if damage == "mode 0644":
        os.chmod(path, 0o644)
    elif damage == "another owner":
        if os.geteuid() != 0:
            pytest.skip("changing a file's owner needs root")
        os.chown(path, 65534, 65534)
    elif damage == "a symlink":
        target = tmp_path / "elsewhere.jsonl"
        os.replace(path, target)
        os.symlink(target, path)
    else:
        os.remove(path)
        os.mkfifo(path, 0o600)
    again = KnowledgeBase(KB3, store=str(d))
    assert again._store is None
    assert block_grouping.run(again, CUBE)[0] == [Block("d22", 0, 0, 0, "r")]
    assert again.groundings > 0


def test_torn_and_foreign_lines_are_skipped(tmp_path):
    d = tmp_path / "cache"
    kb = KnowledgeBase(KB3, store=str(d))
    block_grouping.run(kb, CUBE)
    path = d / f"kb-{kb.digest}.jsonl"
    with open(path, "a") as f:
        f.write('{"k": "a:deadbeef", "v": [[1.0, [["block", [9, 9, 9, "r"]]]]]}\n{"k": "torn", "v": [1, ')
    again = KnowledgeBase(KB3, store=str(d))
    assert block_grouping.run(again, CUBE)[0] == [Block("d22", 0, 0, 0, "r")]
    assert again.groundings == 0
    lines = path.read_text().splitlines()
    assert all(json.loads(line) for line in lines[:-1])


def test_store_off(tmp_path, monkeypatch):
    monkeypatch.setenv("DUPLOG_CACHE", "off")
    kb = KnowledgeBase(KB3)
    assert kb._store is None
    assert block_grouping.run(kb, CUBE)[0] == [Block("d22", 0, 0, 0, "r")]


def test_the_static_answers_are_kept_and_give_the_same_ground_programs(tmp_path, monkeypatch):
    store = str(tmp_path / "cache")
    query = ("grouping", tuple(block_grouping.query_facts("r", [(0, CUBE[:5])], worth=None)))
    alone = KnowledgeBase(KB3, store=False)._ground(*query)
    KnowledgeBase(KB3, store=store)._load()             # answers static/2's predicates, keeps them
    asked = []
    monkeypatch.setattr(KnowledgeBase, "_static_answers", lambda self: asked.append(1) or [])
    again = KnowledgeBase(KB3, store=store)
    assert again._ground(*query) == alone and not asked
    assert again.facts("worth", 1) == KnowledgeBase(KB3, store=False).facts("worth", 1)
