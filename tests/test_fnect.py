"""fnect against a real register: one-shot captures, -r / -s across processes, bad input."""

import os
import subprocess
import sys
import time

import numpy as np
import pytest

from duplog.capture.acquisition import percept
from duplog.kinect import camera, recording

from capture_frames import assert_same_frames
from conftest import tool_path


def plane_frames(n, seed=3):
    """Frames of a noisy plane about 800 mm away (valid depth everywhere)."""
    rng = np.random.default_rng(seed)
    base = camera.mm_to_raw(np.full((480, 640), 800.0)).astype(np.int32)
    out = []
    for _ in range(n):
        depth = (base + rng.integers(-3, 4, base.shape)).astype(np.uint16)
        depth[rng.random(base.shape) < 0.02] = camera.NO_DATA
        rgb = rng.integers(0, 256, (480, 640, 3), dtype=np.uint8)
        out.append(camera.Frame(depth=depth, rgb=rgb))
    return out


@pytest.fixture
def setup(register, tmp_path):
    for c in ("f", "l", "b", "r"):
        register.create(c, "pointcloud")
    register.create("f1", "capture")
    d = tmp_path / "rec"
    recording.write_recording(d, plane_frames(3), fps=10)   # slow enough that no frame drops under load
    return register, d


def versions(reg, *names):
    return {n: reg.open(n).version for n in names}


def test_one_shot_capture_from_a_replay(setup, run_tool):
    reg, d = setup
    out = run_tool("fnect", "--capture", "f1", "--into", "l", "--source", f"replay:{d}")
    assert out.returncode == 0, out.stderr
    xyz, rgb = reg.cloud("l").read()
    want_xyz, want_rgb = percept(recording.read_recording(d)[:1], 1100.0)
    assert np.array_equal(xyz, want_xyz) and np.array_equal(rgb, want_rgb)
    assert abs(float(np.median(xyz[:, 2])) - 800.0) < 3.0
    # The average of three frames, as f1's frames field says.
    assert run_tool("fnect", "f1", "--set", f"source=replay:{d}", "frames=3").returncode == 0
    out = run_tool("fnect", "--capture", "f1", "--into", "b")
    assert out.returncode == 0, out.stderr
    xyz3, _ = reg.cloud("b").read()
    want3, _ = percept(recording.read_recording(d), 1100.0)
    assert np.array_equal(xyz3, want3)
    assert np.std(xyz3[:, 2]) < np.std(want_xyz[:, 2])      # averaging lowers the noise


def test_one_shot_capture_from_the_simulator(setup, run_tool):
    reg, _ = setup
    out = run_tool("fnect", "--capture", "f1", "--into", "r", "--source", "sim:demo")
    assert out.returncode == 0, out.stderr
    xyz, rgb = reg.cloud("r").read()
    from duplog.sim.demo import demo_blocks
    from duplog.sim import simulate_view
    want_xyz, want_rgb = percept([simulate_view(demo_blocks(), "r")], 1100.0)
    assert np.array_equal(xyz, want_xyz) and np.array_equal(rgb, want_rgb)


def test_run_and_stop_across_processes(setup, run_tool):
    reg, d = setup
    frames = recording.read_recording(d)
    expected = [percept([f], 1100.0)[0] for f in frames]
    cloud = reg.cloud("f")
    v0 = cloud.version
    runner = subprocess.Popen([tool_path("fnect"), "-r", "f1", "--source", f"replay:{d}"],
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        seen, v = 0, v0
        deadline = time.monotonic() + 60
        while seen < 5 and time.monotonic() < deadline:
            nv = cloud.wait(v, timeout=1.0)
            if nv != v:
                v = nv
                xyz, _ = cloud.read()
                # every percept the reader sees is one of the recording's frames
                assert any(len(xyz) == len(e) and np.array_equal(xyz, e) for e in expected)
                seen += 1
        assert seen == 5                              # the replay loops: more than 3 percepts
        s = reg.settings("f1").read()
        assert s.running and reg.settings("f1").read_annex() == f"pid {runner.pid}\n"
        out = run_tool("fnect", "-s", "f1")
        assert out.returncode == 0, out.stderr
        assert runner.wait(timeout=30) == 0           # -s returns when the runner has stopped
    finally:
        if runner.poll() is None:
            runner.kill()
    s = reg.settings("f1").read()
    assert not s.running and s.fps > 0
    assert reg.settings("f1").read_annex() == ""
    v_end = cloud.version
    time.sleep(0.2)
    assert cloud.version == v_end                     # nothing writes after the stop
    out = run_tool("fnect", "-s", "f1")
    assert out.returncode == 0 and "no capture was running" in out.stderr


def test_run_with_count_and_refuses_a_second_runner(setup, run_tool):
    reg, d = setup
    out = run_tool("fnect", "-r", "f1", "--source", f"replay:{d}", "--count", "4")
    assert out.returncode == 0, out.stderr
    assert "4 percepts" in out.stderr
    assert not reg.settings("f1").read().running
    h = reg.settings("f1")
    h.update(running=True)
    h.write_annex(f"pid {os.getpid()}\n")          # a live process claims f1
    before = versions(reg, "f", "f1")
    out = run_tool("fnect", "-r", "f1", "--source", f"replay:{d}")
    assert out.returncode == 2 and "fnect -s f1" in out.stderr
    assert versions(reg, "f", "f1") == before
    # A flag left by a killed runner does not block the next one.
    dead = subprocess.Popen(["true"])
    dead.wait()
    h.write_annex(f"pid {dead.pid}\n")
    out = run_tool("fnect", "-r", "f1", "--source", f"replay:{d}", "--count", "1")
    assert out.returncode == 0, out.stderr
    assert not h.read().running and h.read_annex() == ""


def _bad(run_tool, reg, *args, match):
    before = versions(reg, "f", "l", "b", "r", "f1")
    out = run_tool("fnect", *args)
    assert out.returncode == 2, out
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and match in lines[0] and "Traceback" not in out.stderr, out.stderr
    assert versions(reg, "f", "l", "b", "r", "f1") == before


def test_bad_input_writes_nothing(setup, run_tool, tmp_path):
    reg, d = setup
    _bad(run_tool, reg, "--capture", "f1", "--into", "f", "--source", f"replay:{tmp_path}/none",
         match="does not exist")
    (tmp_path / "empty").mkdir()
    _bad(run_tool, reg, "-r", "f1", "--source", f"replay:{tmp_path}/empty", match="no INDEX.txt")
    names = (d / "INDEX.txt").read_text().splitlines()
    depth = next(n for n in names if n.startswith("d"))
    data = (d / depth).read_bytes()
    (d / depth).write_bytes(b"P2 640 480 65535\n" + data[17:])
    _bad(run_tool, reg, "--capture", "f1", "--into", "f", "--source", f"replay:{d}", match="wrong PGM header")
    (d / depth).write_bytes(data[:5000])
    _bad(run_tool, reg, "-r", "f1", "--source", f"replay:{d}", match="truncated")
    _bad(run_tool, reg, "--capture", "f1", "--into", "f", "--source", "webcam:0", match="unknown capture source")
    _bad(run_tool, reg, "--capture", "f1", "--into", "nocloud", "--source", "sim:demo", match="nocloud")
    _bad(run_tool, reg, "-r", "f1", "--source", "kinect", match="no Kinect v1 camera on USB")
    _bad(run_tool, reg, "--tilt", "40", match="--tilt 40: out of range")   # the user's sign, not the motor's
    _bad(run_tool, reg, "--led", "purple", match="unknown LED colour")
    _bad(run_tool, reg, "--capture", "f1", "--source", "sim:demo", match="--into")
    _bad(run_tool, reg, "--capture", "f1", "--into", "f", "--count", "3", match="--count goes with")
    _bad(run_tool, reg, "-r", "f1", "--frames", "3", match="--frames goes with --capture")
    _bad(run_tool, reg, "f1", "--set", "source=webcam", match="unknown capture source")
    _bad(run_tool, reg, "f1", "--set", "registration=nosuch", match="unknown registration model 'nosuch'")
    _bad(run_tool, reg, "f1", "--set", "registration=factory", match="needs a live Kinect")
    assert run_tool("fnect", "f1", "--set", "registration=burrus").returncode == 0
    assert reg.settings("f1").read().registration == "burrus"
    reg.settings("f1").update(registration="auto")
    target = reg.settings("f1").read().target
    reg.settings("f1").update(target="f1")            # a target that is no point cloud
    try:
        _bad(run_tool, reg, "-r", "f1", "--source", "sim:demo", match="f1's target: structure 'f1' is a capture")
    finally:
        reg.settings("f1").update(target=target)


def test_usb_verbs_without_a_kinect(run_tool):
    out = run_tool("fnect", "--list")
    assert out.returncode == 0 and "no Kinect v1 on USB" in out.stdout
    for verb in (("--tilt", "22"), ("--state",)):
        out = run_tool("fnect", *verb)
        assert out.returncode == 2 and "no Kinect v1" in out.stderr and "\n" not in out.stderr.strip()
    # the registration in use is said first, a Kinect or not
    assert out.stdout.startswith("registration: kinect model") and "no factory registration" in out.stdout


def test_settings_verbs_and_files(setup, run_tool, tmp_path):
    reg, _ = setup
    assert run_tool("fnect", "f1", "--set", "tilt=20.5", "threshold=900").returncode == 0
    assert run_tool("fnect", "f1", "--get", "tilt").stdout.strip() == "20.5"
    path = tmp_path / "f1.toml"
    assert run_tool("fnect", "f1", "--save", path).returncode == 0
    assert run_tool("fnect", "f1", "--reset").returncode == 0
    assert reg.settings("f1").read().tilt == 22.0
    assert run_tool("fnect", "f1", "--load", path).returncode == 0
    s = reg.settings("f1").read()
    assert (s.tilt, s.threshold) == (20.5, 900.0)
    shown = run_tool("fnect", "f1").stdout
    assert "tilt = 20.5" in shown and "running = no" in shown


def test_record_any_source(setup, run_tool, tmp_path):
    reg, d = setup
    out = run_tool("fnect", "f1", "--record", tmp_path / "again", "--count", "2", "--source", f"replay:{d}")
    assert out.returncode == 0, out.stderr
    assert_same_frames(recording.read_recording(d)[:2], recording.read_recording(tmp_path / "again"))
    out = run_tool("fnect", "f1", "--record", tmp_path / "again", "--count", "1", "--source", f"replay:{d}")
    assert out.returncode == 2 and "already" in out.stderr
    out = run_tool("fnect", "f1", "--record", tmp_path / "none", "--count", "0", "--source", f"replay:{d}")
    assert out.returncode == 2 and "at least one frame" in out.stderr and not (tmp_path / "none").exists()
    # A simulator records the view f1's target names, as fnect -r renders it.
    for target in ("f", "l"):
        reg.settings("f1").update(target=target)
        out = run_tool("fnect", "f1", "--record", tmp_path / f"sim_{target}", "--count", "1", "--source", "sim:demo")
        assert out.returncode == 0, out.stderr
    reg.settings("f1").update(target="f")
    from duplog.sim import SimSource
    for target in ("f", "l"):
        want = SimSource.from_spec("sim:demo", view=target, fps=1000).frame()
        assert_same_frames([want], recording.read_recording(tmp_path / f"sim_{target}"))


def test_fnect_light_verbs_import_no_numpy(run_tool):
    code = ("import runpy, sys; sys.argv = ['fnect', '--list']\n"
            "try:\n    runpy.run_path(%r, run_name='__main__')\nexcept SystemExit:\n    pass\n"
            "assert 'numpy' not in sys.modules, 'numpy imported'\nprint('light')") % tool_path("fnect")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert out.returncode == 0 and "light" in out.stdout, out.stderr
