"""The scan end to end: the demo, a simulated recording replayed, outputs, bad input."""

import os
import re

import numpy as np
import pytest

from duplog.sim.demo import demo_blocks
from duplog.errors import RecordingError
from duplog.formats.facts_json import from_json
from duplog.formats.pointcloud import load_cloud, read_frame
from duplog.grid import Y_SCALE
from duplog.settings import OctreeSettings, save_settings
from duplog.representation import parse_blocks
from duplog.scan import VIEW_DIRS, read_replay, sim_options, simulate_and_scan, write_replay
from duplog.evaluation.score import score

SMALL = parse_blocks("d42(-2,-1,0,r). d22(-1,-1,1,g). d24(2,0,0,b).")


def setup_structures(run_tool):
    out = run_tool("datalab", "-c", os.path.join(os.path.dirname(__file__), "..", "setup.sh"))
    assert out.returncode == 0, out.stderr


def test_demo_scan_end_to_end(register, run_tool):
    out = run_tool("scan", "--demo", timeout=300)
    assert out.returncode == 0, out.stdout + out.stderr
    assert "exact match" in out.stdout
    assert "scan: calibrated f1 on the simulated reference brick: tilt" in out.stderr
    cal = register.settings("f1").read()
    assert cal.source == "sim:demo" and f"tilt {cal.tilt:.2f} deg" in out.stderr
    # the register holds the scan: s2 the assembly, s1 its 2x2 blocks, p1 the cloud
    s2 = parse_blocks(register.string("s2").read())
    assert sorted(s2) == sorted(demo_blocks())
    s1 = parse_blocks(register.string("s1").read(), kinds=("d22",))
    assert len(s1) >= len(demo_blocks())
    assert len(register.cloud("p1")) > 10000
    # the segmentation went into o1's annex as bin facts
    assert register.settings("o1").read_annex().startswith("bin(")


def test_demo_keeps_a_users_own_capture_settings(register, run_tool):
    setup_structures(run_tool)
    register.settings("f1").update(source="kinect", tilt=19.5, oz=-640.28)
    mine = register.settings("f1").read()
    out = run_tool("scan", "--demo", timeout=300)
    assert out.returncode == 0, out.stdout + out.stderr        # no Kinect needed: its own settings
    assert "exact match" in out.stdout
    assert "scan: kept f1 as it is (source kinect); the demo scans with its own settings" in out.stderr
    assert register.settings("f1").read() == mine


def test_library_scan_of_a_small_assembly():
    result = simulate_and_scan(SMALL, seed=5, level="default")
    assert sorted(result.assembly) == sorted(SMALL)
    assert all(b.kind == "d22" for b in result.blocks)
    assert {"I a simulation", "I b integration", "II segmentation", "III+IV joint"} <= set(result.times)
    assert score(SMALL, result.assembly).exact
    # the thesis's way, one step after the other, on the same percepts
    from duplog.scan import run_steps
    first = run_steps(result.percepts, result.capture, joint=False)
    assert {"III blocks", "IV assembly"} <= set(first.times)
    assert sorted(first.assembly) == sorted(SMALL)


def test_replay_of_a_simulated_recording(register, run_tool, tmp_path):
    setup_structures(run_tool)
    d = tmp_path / "scan"
    write_replay(str(d), SMALL, sim_options("default", seed=11))
    assert {p.name for p in d.iterdir()} >= set(VIEW_DIRS.values()) | {"capture.toml"}
    save_settings(OctreeSettings(), str(d / "octree.toml"))
    rep = read_replay(str(d))
    assert set(rep.views) == {"f", "l", "b", "r"} and rep.calibration and rep.octree == OctreeSettings()
    # The user's own calibration and colours: a replay scans with its own and leaves these.
    register.settings("f1").update(source="kinect", tilt=19.5, oz=-640.28)
    register.settings("o1").update(t_minpoints=55, red=(190, 20, 20))
    mine = register.settings("f1").read(), register.settings("o1").read()
    files = tmp_path / "out.ldr", tmp_path / "out.json", tmp_path / "p1.ply"
    out = run_tool("scan", "--replay", d, "--ldr", files[0], "--json", files[1],
                   "--ply", files[2], timeout=300)
    assert out.returncode == 0, out.stderr
    assert (register.settings("f1").read(), register.settings("o1").read()) == mine
    said = out.stderr
    for line in ("scan: reading calibration/ (1 of 5)", "scan: reading front/ (2 of 5)",
                 "scan: reading right/ (5 of 5)", "own settings: capture settings tilt",
                 "(calibrated on calibration/) and its octree settings; f1 and o1 left as they were",
                 "scan: step I b", "scan: step II", "scan: step II: free space",
                 "scan: steps III and IV"):
        assert line in said, (line, said)
    assert sorted(parse_blocks(out.stdout)) == sorted(SMALL)
    # step III on the bins alone, as the thesis: no rays traced, the same blocks here
    bare = run_tool("scan", "--replay", d, "--no-free-space", timeout=300)
    assert bare.returncode == 0 and "free space" not in bare.stderr, bare.stderr
    assert sorted(parse_blocks(bare.stdout)) == sorted(SMALL)
    assert sorted(parse_blocks(register.string("s2").read())) == sorted(SMALL)
    ldr = files[0].read_text()
    assert ldr.count("3011.dat") == 2 and ldr.count("3437.dat") == 1
    assert sorted(from_json(files[1].read_text())) == sorted(SMALL)
    xyz, _ = load_cloud(str(files[2]))
    p1 = register.cloud("p1").read()[0]
    assert len(xyz) == len(p1) > 0
    assert read_frame(str(files[2]))[0] == "model"                  # mm, as the README says
    np.testing.assert_allclose(xyz[:, 1], p1[:, 1] / Y_SCALE, rtol=1e-5, atol=1e-4)


def test_replay_with_more_frames_than_recorded(register, run_tool, tmp_path):
    """--frames 5 of one-frame recordings: refused (it averaged 1 frame, exit 0), nothing written."""
    setup_structures(run_tool)
    register.string("s2").write("d22(0,0,0,r).\n")
    d = tmp_path / "scan"
    write_replay(str(d), SMALL, sim_options("clean", seed=2), frames=1, calibration=False)
    before = {i.name: i.version for i in register.list()}
    out = run_tool("scan", "--replay", d, "--frames", "5", timeout=300)
    assert out.returncode == 2 and "Traceback" not in out.stderr
    errors = [x for x in out.stderr.splitlines() if ": error: " in x]
    assert errors == [out.stderr.rstrip("\n").splitlines()[-1]]
    assert "holds 1 frames, not 5: average fewer (--frames 1)" in errors[0]
    assert {i.name: i.version for i in register.list()} == before


def test_replay_bad_directories(register, run_tool, tmp_path):
    setup_structures(run_tool)
    register.string("s2").write("d22(0,0,0,r).\n")
    out = run_tool("scan", "--replay", tmp_path / "nowhere")
    assert out.returncode == 2 and out.stderr.count("\n") == 1
    assert "no such directory" in out.stderr
    (tmp_path / "front").mkdir()
    out = run_tool("scan", "--replay", tmp_path)
    assert out.returncode == 2 and "left/" in out.stderr and "Traceback" not in out.stderr
    assert register.string("s2").read() == "d22(0,0,0,r).\n"     # nothing changed
    with pytest.raises(RecordingError):
        read_replay(str(tmp_path))


def test_replay_of_a_capture_saved_with_factory_registration(register, run_tool, tmp_path):
    """A recording holds no Kinect's factory tables: the file that asks for them is named."""
    setup_structures(run_tool)
    register.string("s2").write("d22(0,0,0,r).\n")
    d = tmp_path / "scan"
    write_replay(str(d), SMALL, sim_options("clean", seed=2), frames=1, calibration=False)
    toml = d / "capture.toml"
    text = toml.read_text().replace('registration = "auto"', 'registration = "factory"')
    toml.write_text(re.sub(r'(?m)^source = .*$', 'source = "kinect"', text))     # saved from a live Kinect
    assert 'registration = "factory"' in toml.read_text()
    out = run_tool("scan", "--replay", d, timeout=300)
    assert out.returncode == 2 and out.stderr.count("\n") == 1, out.stderr
    assert f"{toml} asks for registration = factory" in out.stderr
    assert "set registration = kinect (or auto) there" in out.stderr
    assert register.string("s2").read() == "d22(0,0,0,r).\n"


def test_scan_without_register(run_tool, monkeypatch):
    monkeypatch.setenv("DUPLOG_REGISTER", "nosuchregister_x")
    out = run_tool("scan")
    assert out.returncode == 2 and "datalab" in out.stderr
    # output files are checked before anything else
    out = run_tool("scan", "--ldr", "/nonexistent/dir/a.ldr")
    assert out.returncode == 2 and "cannot write" in out.stderr and "Traceback" not in out.stderr
    out = run_tool("scan", "--frames", "0")
    assert out.returncode == 2 and out.stderr.count("\n") == 1


def test_replay_source_in_f1_points_to_replay_flag(register, run_tool):
    setup_structures(run_tool)
    from duplog.settings import CaptureSettings
    register.settings("f1").write(CaptureSettings(source="replay:/tmp/x"))
    from duplog.errors import ReplaySourceError
    from duplog.scan import capture_views
    with pytest.raises(ReplaySourceError, match="a scan takes four views") as exc:
        capture_views(register, "f1")
    assert "--" not in str(exc.value)              # the library's words; the tool adds its flag
    out = run_tool("scan")
    assert out.returncode == 2 and "scan a recorded scan with scan --replay DIR" in out.stderr
    assert len(out.stderr.strip().splitlines()) == 1


def test_joint_grouping_breaks_step_iii_ties_by_step_iv():
    from duplog.logic import block_grouping, knowledge_base
    from duplog.representation import Bin, Block
    from duplog.logic import group_jointly
    # a red 2x4 along z whose back half shows only its left column (the right
    # one hidden): step III sees two equally good windows for that half
    truth = Block("d24", 0, -4, 0, "r")
    seen = [c for c in truth.bins() if c[1] < -2 or c[0] == 0]
    bins = [Bin(x, z, y, "r") for x, z, y in seen]
    _, steps = block_grouping.run(knowledge_base(block_grouping.KB_NAME), bins, k=3)
    [(_, _, expl)] = steps
    assert len(expl) >= 2 and expl[1].probability == pytest.approx(expl[0].probability)
    blocks, assembly = group_jointly(bins)
    assert assembly == [truth]
    assert sorted(blocks) == sorted([Block("d22", 0, -4, 0, "r"), Block("d22", 0, -2, 0, "r")])


def test_live_kinect_missing_is_said_before_any_prompt(register, run_tool):
    setup_structures(run_tool)
    from duplog.settings import CaptureSettings
    register.settings("f1").write(CaptureSettings(source="kinect"))
    out = run_tool("scan", input="\n\n\n\n")
    assert out.returncode == 2 and "Kinect" in out.stderr
    assert "Turn" not in out.stderr and "press Enter" not in out.stderr
    assert register.string("s2").read() == ""
