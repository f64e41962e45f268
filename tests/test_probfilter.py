"""tools/probfilter: the thesis's pipes, --explain, and bad input, through real processes."""

import os
import subprocess

import pytest

from duplog.sim.demo import demo_blocks
from duplog.representation import Bin, format_facts, occupied_bins, parse_blocks, parse_facts

from conftest import ROOT, tool_path

KB3 = os.path.join(ROOT, "kb", "block_grouping.pl")
KB4 = os.path.join(ROOT, "kb", "assembly_grouping.pl")


def visible_bins(blocks):
    occ = occupied_bins(blocks)
    return sorted(Bin(x, z, y, c) for (x, z, y), c in occ.items()
                  if any(n not in occ for n in ((x + 1, z, y), (x - 1, z, y), (x, z + 1, y), (x, z - 1, y), (x, z, y + 1))))


def test_pipes_through_the_register(register, tmp_path):
    """filter's bin text | form | probfilter III | str --set s1 -, then s1 | form | probfilter IV | str --set s2 -."""
    for s in ("s1", "s2"):
        register.create(s, "string")
    bins = tmp_path / "bins.txt"
    bins.write_text(format_facts(visible_bins(demo_blocks())))
    t = tool_path
    step3 = f"{t('form')} < {bins} | {t('probfilter')} {KB3} | {t('str')} --set s1 -"
    step4 = f"{t('str')} --get s1 | {t('form')} | {t('probfilter')} {KB4} | {t('str')} --set s2 -"
    for cmd in (step3, step4):
        out = subprocess.run(["bash", "-o", "pipefail", "-c", cmd], capture_output=True, text=True, timeout=120)
        assert out.returncode == 0, out.stderr
    s1 = parse_facts(register.string("s1").read())
    assert all(b.kind == "d22" for b in s1) and len(s1) == 11
    s2 = parse_blocks(register.string("s2").read())
    assert sorted(s2) == sorted(demo_blocks())


def test_explain_gives_probabilities_and_alternatives(run_tool):
    blocks = parse_blocks("d22(0,0,0,y). d22(2,0,0,y). d22(-4,-4,0,b).")
    queries = run_tool("form", input=format_facts(blocks), check=True).stdout
    plain = run_tool("probfilter", KB4, input=queries, check=True).stdout
    expl = run_tool("probfilter", KB4, "--explain", "3", input=queries, check=True).stdout
    comments = [line for line in expl.splitlines() if line.startswith("%")]
    assert comments[0].startswith("% assembly: P = ")
    assert len([c for c in comments if "next P = " in c]) == 2
    # The chosen interpretation is the most probable: every alternative is less probable.
    best = float(comments[0].split("P = ")[1])
    for c in comments[1:]:
        assert float(c.split("next P = ")[1].split()[0]) <= best
    # Comments keep the output a fact text; the facts are the plain answer.
    assert parse_facts(expl) == parse_facts(plain)
    assert sorted(parse_facts(plain)) == sorted(parse_blocks("d42(0,0,0,y). d22(-4,-4,0,b)."))


@pytest.mark.parametrize("kb,text,needle", [
    (KB3, "grouping(0, r).\nbin(0,0,0,r)). halt.\n", "not a fact"),
    (KB3, ":- initialization(halt).\n", "query text starts with a query"),
    (KB3, "grouping(0, r).\n:- halt.\n", "not a fact"),
    (KB3, "grouping(0, r).\nbin(0,0,0,r) :- true.\n", "not a fact"),
    (KB3, "grouping(0, r).\nbin(0,0,0,r), halt.\n", "not a fact"),
    (KB3, "bin(0,0,0,r).\n", "query text starts with a query"),
    (KB3, "grouping(0, purple).\n", "unknown colour"),
    (KB3, "grouping(0, r).\nbin(0,0,0,q).\n", "unknown colour"),
    (KB3, "grouping(0, r).\nbin(0,0,2,r).\n", "is not of grouping(0, r)"),
    (KB3, "grouping(0, r).\nbin(5,0,0,r).\n", "outside grid"),
    (KB3, "assembly.\nd22(0,0,0,r).\n", "does not answer assembly"),
    (KB4, "assembly.\nd42(0,0,0,r).\n", "takes the block representation"),
    ("kb/none.pl", "assembly.\n", "no knowledge base"),
])
def test_bad_queries_one_line_exit_2(run_tool, kb, text, needle):
    out = run_tool("probfilter", kb, input=text)
    assert out.returncode == 2, out.stderr
    assert out.stdout == ""
    assert len(out.stderr.strip().splitlines()) == 1 and needle in out.stderr, out.stderr
    assert "Traceback" not in out.stderr


def test_broken_knowledge_base_is_one_line(run_tool, tmp_path):
    kb = tmp_path / "broken.pl"
    kb.write_text("grouping :- (.\n")
    out = run_tool("probfilter", kb, input="grouping(0, r).\nbin(0,0,0,r).\n")
    assert out.returncode == 2 and "does not load" in out.stderr
    assert len(out.stderr.strip().splitlines()) == 1


def test_domain_file_widens_the_grid(run_tool):
    text = "grouping(0, g).\n" + "".join(f"bin({x},{z},{y},g).\n" for x in (20, 21) for z in (30, 31) for y in (0, 1))
    refused = run_tool("probfilter", KB3, input=text)
    assert refused.returncode == 2 and "outside grid" in refused.stderr
    wide = run_tool("probfilter", KB3, "--domain", os.path.join(ROOT, "kb", "domain_open.pl"), input=text, check=True)
    assert parse_facts(wide.stdout) == parse_facts("d22(20,30,0,g).")


# --- inputs step IV cannot explain with set D (issue 12 item 7) ---------------------
# A subprocess timeout is the failure mode: before, the first two gave no answer in
# 100 and 400 s (the solver's weight splitting), the last ran for 17 minutes.

RED_7 = ["d22(-5,-5,0,r).", "d22(-5,-3,0,r).", "d22(-5,-1,0,r).", "d22(-5,1,0,r).", "d22(-5,3,0,r).",
         "d22(-3,-5,0,r).", "d22(-3,-3,0,r)."]


@pytest.mark.parametrize("cubes,left_out", [(RED_7, 2), (RED_7 + ["d22(-3,-1,0,r)."], 3)])
def test_more_red_2x2_than_set_d_makes_answer_with_the_rest_left_out(run_tool, cubes, left_out):
    from duplog.assembly import violations
    out = run_tool("probfilter", KB4, input="assembly.\n" + "\n".join(cubes) + "\n", timeout=60)
    assert out.returncode == 0, out.stderr
    got = parse_blocks(out.stdout)
    assert violations(got) == []                  # SR1 included: one red 2x2, two red 2x4
    assert sum(b.size[0] * b.size[1] // 4 for b in got) == len(cubes) - left_out
    assert f"{left_out} of {len(cubes)} 2x2 blocks left out as noise" in out.stderr
    assert len(out.stderr.strip().splitlines()) == 1


def test_far_more_blocks_than_set_d_are_refused_at_once(run_tool):
    layer = "".join(f"d22({x},{z},0,r).\n" for x in range(-5, 5, 2) for z in range(-5, 5, 2))
    mixed = "".join(f"d22({x},{z},{y},{'rgby'[(x + z + y) % 4]}).\n"
                    for y in range(6) for x in range(-5, 5, 2) for z in range(-5, 5, 2))
    for text in (layer, mixed):
        out = run_tool("probfilter", KB4, input="assembly.\n" + text, timeout=60)
        assert out.returncode == 2 and out.stdout == ""
        assert "no assembly of set D explains these blocks" in out.stderr
        assert "(probfilter --domain kb/domain_open.pl)" in out.stderr      # the tool's way out
        assert len(out.stderr.strip().splitlines()) == 1 and "Traceback" not in out.stderr
    # without SR1 the full layer is an assembly: 25 2x2 blocks
    out = run_tool("probfilter", KB4, "--domain", os.path.join(ROOT, "kb", "domain_open.pl"),
                   input="assembly.\n" + layer, timeout=120)
    assert out.returncode == 0 and len(parse_blocks(out.stdout)) == 25


def test_explain_k_is_capped(run_tool):
    layer = "grouping(0, r).\n" + "".join(f"bin({x},{z},{y},r).\n"
                                         for x in range(-5, 5) for z in range(-5, 5) for y in (0, 1))
    out = run_tool("probfilter", KB3, "--explain", "1000000", input=layer, timeout=60)
    assert out.returncode == 2 and out.stdout == ""
    assert "at most 20" in out.stderr and len(out.stderr.strip().splitlines()) == 1


def test_a_kb_outside_the_grounders_language_is_answered_by_problog_and_said(tmp_path):
    """A KB changed with a disjunction in a body: ProbLog grounds it, the answer is the same, and
    probfilter says why it is slower."""
    kb = open(os.path.join(ROOT, "kb", "block_grouping.pl")).read()
    rule = "explained(X, Z, L, C) :- noise(X, Z, L, C).\n"
    assert rule in kb
    path = tmp_path / "or.pl"
    path.write_text(kb.replace(rule, "explained(X, Z, L, C) :- noise(X, Z, L, C) ; fail.\n"))
    bins = "grouping(0, r).\n" + "".join(f"bin({x},{z},{y},r). " for x in (0, 1) for z in (0, 1) for y in (0, 1))
    env = dict(os.environ, DUPLOG_CACHE="off")
    got = {}
    for name, p in (("shipped", os.path.join(ROOT, "kb", "block_grouping.pl")), ("or", str(path))):
        out = subprocess.run([tool_path("probfilter"), p], input=bins, capture_output=True, text=True,
                             env=env, timeout=120)
        assert out.returncode == 0, out.stderr
        got[name] = out
    assert got["or"].stdout == got["shipped"].stdout == "d22(0,0,0,r).\n"
    assert "grounded by ProbLog's grounder" in got["or"].stderr and "disjunction (;)" in got["or"].stderr
    assert "ProbLog's grounder" not in got["shipped"].stderr
