"""Issue 12, item 10: nothing left behind by a killed writer, no LDraw line injected.

- a writer killed while it grows a structure: right after switching to the
  new data segment and before unlinking the old one (placed exactly with
  strace's fault injection: SIGKILL at its first unlink), or while filling
  the new segment (found from /proc/PID/maps): the next write removes what
  it left;
- a SIGKILLed replay's $TMPDIR/duplog-replay-* stage is removed by the next
  replay;
- a killed ``dvis --live``'s temporary PNG is removed by the next screenshot;
- ``form --to ldr --name $'x\\n1 16 ...'`` cannot inject an LDraw line.
"""

import glob
import os
import signal
import subprocess
import threading
import time

from .faults import assert_one_line_error, shm_entries, shm_maps, strace_kill, tool_argv, wait_for


def segments(reg, name):
    """The /dev/shm segments of structure ``name`` of the register (root and data)."""
    found = [e for e in shm_entries(reg.name) if f".{name}." in e]
    assert found, f"no /dev/shm segment names structure {name} of {reg.name}: the layout changed"
    return found


def test_a_kill_after_the_switch_leaves_no_old_segment(mreg, bg):
    assert mreg.run("datalab", "--add", "string", "k_switch").rc == 0
    base = segments(mreg, "k_switch")
    p = bg.start(None, argv=strace_kill("unlink,unlinkat") + tool_argv("str", "--set", "k_switch", "-"),
                 register=mreg.name, stdin=subprocess.PIPE)
    p.stdin.write(b"x" * 5000)
    p.stdin.close()
    assert bg.wait(p, 60)
    assert len(segments(mreg, "k_switch")) == len(base) + 1     # killed: the old segment is still there
    for text in ("mended", "again"):                            # later complete writes (they fit)
        assert mreg.run("str", "--set", "k_switch", text).rc == 0
    assert mreg.run("str", "--get", "k_switch").out == "again"
    left = segments(mreg, "k_switch")
    assert len(left) == len(base), f"the killed growth left {left}"


def test_a_kill_while_filling_the_new_segment_leaves_nothing(mreg, bg):
    assert mreg.run("datalab", "--add", "string", "k_fill").rc == 0
    base = set(segments(mreg, "k_fill"))
    p = bg.start("str", "--set", "k_fill", "-", register=mreg.name, stdin=subprocess.PIPE)
    data = b"y" * (64 << 20)           # 64 MB: the fill of the new segment takes tens of milliseconds

    def feed():
        try:
            p.stdin.write(data)
            p.stdin.close()
        except BrokenPipeError:
            pass
    t = threading.Thread(target=feed, daemon=True)
    t.start()
    killed = False
    deadline = time.monotonic() + 60
    while p.poll() is None and time.monotonic() < deadline:
        if {m for m in shm_maps(p.pid) if ".k_fill." in m} - base:
            os.kill(p.pid, signal.SIGKILL)
            killed = True
            break
        time.sleep(0.0003)
    p.wait(timeout=10)
    t.join(timeout=10)
    assert killed, "the writer finished before it could be killed mid-fill"
    assert len(segments(mreg, "k_fill")) == len(base) + 1
    assert mreg.run("str", "--set", "k_fill", "mended").rc == 0     # a complete write that fits
    assert mreg.run("str", "--get", "k_fill").out == "mended"
    left = segments(mreg, "k_fill")
    assert len(left) == len(base), f"the killed growth left {left}"


def test_a_killed_replay_leaves_no_stage(mreg, bg, tmp_path):
    rec = tmp_path / "rec"
    assert mreg.run("fnect", "f1", "--record", rec, "--count", "2", timeout=180).rc == 0
    tmp = tmp_path / "tmp"
    tmp.mkdir()
    env = {"TMPDIR": str(tmp)}

    def stages():
        return [d for d in os.listdir(tmp) if d.startswith("duplog-replay-")]

    # A replay of two frames can end (and remove its stage) between seeing the
    # stage and the kill: then try again, until a kill leaves a stage behind.
    for _ in range(10):
        p = bg.start("fnect", "--capture", "f1", "--into", "f", "--source", f"replay:{rec}",
                     register=mreg.name, env=env)
        assert wait_for(stages, 60, 0.002), f"no stage appeared: {bg.result(p)!r}"
        os.kill(p.pid, signal.SIGKILL)
        p.wait(timeout=10)
        for pid in os.listdir("/proc"):    # its worker, found by the stage on its command line
            if pid.isdigit():
                try:
                    with open(f"/proc/{pid}/cmdline", "rb") as fh:
                        if str(tmp).encode() in fh.read():
                            os.kill(int(pid), signal.SIGKILL)
                except OSError:
                    pass
        if stages():
            break
    assert stages(), "no kill of ten left a stage"
    r = mreg.run("fnect", "--capture", "f1", "--into", "f", "--source", f"replay:{rec}", env=env, timeout=120)
    assert r.rc == 0, r
    left = stages()
    assert not left, f"the killed replay left {left} in TMPDIR"


def test_a_killed_live_screenshot_leaves_no_temporary(mreg, bg, tmp_path):
    png = tmp_path / "live.png"
    p = bg.start(None, argv=strace_kill("rename,renameat,renameat2")
                 + tool_argv("dvis", "v4", "--screenshot", png, "--live"), register=mreg.name)
    assert bg.wait(p, 120), "dvis --live was not killed at its rename"
    assert glob.glob(f"{png}.*"), "no temporary PNG to clean up (the writer did not rename?)"
    r = mreg.run("dvis", "v4", "--screenshot", png, timeout=120)   # a later, complete screenshot
    assert r.rc == 0, r
    left = sorted(os.path.basename(f) for f in glob.glob(f"{png}.*"))
    assert not left, f"the killed dvis --live left {left}"
    assert open(png, "rb").read(4) == b"\x89PNG"


def test_form_ldr_name_cannot_inject_a_line(mreg):
    evil = "1 16 0 0 0 1 0 0 0 1 0 0 0 1 evil.dat"
    r = mreg.run("form", "--to", "ldr", "--name", "x\n" + evil, input="d22(0,0,0,r).\n")
    assert not [ln for ln in r.out.splitlines() if ln.strip() == evil], r.out
    assert_one_line_error(r, rc=2)
    r = mreg.run("form", "--to", "ldr", "--name", "my model", input="d22(0,0,0,r).\n")
    assert r.rc == 0 and "0 Name: my model" in r.out.splitlines(), r
