"""scan --live end to end: a real register, real processes, the simulator's file changing under the loop.

No test here depends on timing: waits have generous deadlines and only
fail a test that would otherwise hang, and a run that ends with its source
groups what it saw however few frames it got.
"""

import contextlib
import os
import signal
import subprocess
import time

import pytest

from duplog.errors import UsageError
from duplog.live import BinHold, LiveScan, live_scans, next_view, parse_status
from duplog.representation import Bin, parse_bins, parse_blocks
from duplog.sim import SimOptions, SimSource

from conftest import WAIT, tool_path, wait_for

BASE = "d22(-1,-1,0,b).\n"
TOP = "d22(-1,-1,1,y).\n"          # stands on the blue block, in view of the front


# --- the pieces ----------------------------------------------------------------------

def test_bin_hold_in_time_and_in_points():
    a, b, c = Bin(0, 0, 0, "r"), Bin(0, 0, 1, "r"), Bin(1, 0, 0, "g")
    h = BinHold(hold=2)
    assert not h.update([a])                         # seen once: not yet
    assert not h.update([])                          # missed: the run starts again
    assert not h.update([a])
    assert h.update([a]) and h.held == {a}           # twice in a row: it holds
    # a held bin stays while it keeps STAY_SHARE of t_minpoints (kept), seen or not
    for _ in range(5):
        assert not h.update([], kept=[a])
    assert h.held == {a}
    assert not h.update([b], kept=[b])               # gone from both once
    assert h.update([b], kept=[b]) and h.held == {b}  # a left, b came, in the same update
    # a colour change is one bin gone and one new
    assert not h.update([c]) and h.update([c]) and h.held == {c}
    with pytest.raises(UsageError):
        BinHold(hold=0)


def test_bin_hold_flips_bins_on_their_way_together():
    a, b, c = Bin(0, 0, 0, "r"), Bin(0, 0, 1, "r"), Bin(3, 3, 0, "y")
    h = BinHold(hold=2)
    assert not h.update([a])
    assert not h.update([a, b])                      # a is due, b on its way: wait
    assert h.update([a, b]) and h.held == {a, b}     # both in one update
    # bins that keep coming and going delay a due change by at most `hold` interpretations
    d = Bin(-3, 3, 0, "y")
    h = BinHold(hold=2)
    got = [h.update([a, c if i % 2 else d]) for i in range(6)]
    assert got.index(True) == 1 + 2 and h.held == {a}


def test_next_view_goes_round():
    assert [next_view(v) for v in "flbr"] == ["l", "b", "r", "f"]


def test_sim_source_follows_its_file(tmp_path):
    f = tmp_path / "asm.pl"
    f.write_text(BASE)
    src = SimSource.from_spec(f"sim:{f}", fps=1000)
    first = src.frame()
    assert [b.fact() for b in src.simulator.blocks] == ["d22(-1,-1,0,b)."]
    f.write_text(BASE + TOP)
    second = src.frame()
    assert sorted(b.fact() for b in src.simulator.blocks) == ["d22(-1,-1,0,b).", "d22(-1,-1,1,y)."]
    assert src.reloads == 1 and src.problem is None
    # the block on top is nearer to the camera: depth differs where it stands
    assert (first.depth != second.depth).sum() > 1000
    f.write_text("d22(-1,-1,0,b). garbage")
    src.frame()
    assert "asm.pl" in src.problem and len(src.simulator.blocks) == 2      # the last assembly stays
    f.write_text(BASE)
    src.frame()
    assert src.problem is None and len(src.simulator.blocks) == 1
    # the file replaced by a FIFO: refused unread (no hang), the last assembly stays
    os.unlink(f)
    os.mkfifo(f)
    src.frame()
    assert "is a FIFO, not a file" in src.problem and len(src.simulator.blocks) == 1
    src.close()


def test_simulator_worker_source(tmp_path):
    from duplog.capture.sources import open_source
    from duplog.errors import DeviceError, FileFormatError
    f = tmp_path / "asm.pl"
    f.write_text(BASE)
    src = open_source(f"sim:{f}", view="f", worker=True)
    try:
        a, b = src.frame(), src.frame()
        assert a.depth.shape == (480, 640) and a.rgb.shape == (480, 640, 3)
        assert (a.depth != b.depth).any() and a.tilt == -22.0 and len(a.accel) == 3   # noise re-drawn
        src.set_view("l")
        c = src.frame()
        assert (c.depth != b.depth).sum() > 1000           # the left side, not the front
        f.write_text("d22(-1,-1,0,b). garbage")             # the worker watches the file too
        wait_for(lambda: src.frame() is not None and src.problem, what="the worker's problem")
        assert "asm.pl" in src.problem
        os.kill(src.proc.pid, signal.SIGKILL)
        with pytest.raises(DeviceError, match="the simulator worker of sim:.* stopped"):
            for _ in range(10):
                src.frame()
    finally:
        src.close()
    with pytest.raises(FileFormatError, match="cannot read .*none.pl: No such file"):
        open_source(f"sim:{tmp_path / 'none.pl'}", worker=True)


def test_live_scan_options_are_checked(register):
    with pytest.raises(UsageError, match="--frames"):
        LiveScan(register, window=0)
    with pytest.raises(UsageError, match="--hold"):
        LiveScan(register, hold=0)
    with pytest.raises(UsageError, match="--count"):
        LiveScan(register, count=0)


def test_live_options_out_of_range_are_refused_by_the_tool(register, run_tool):
    """--hold 0 and --rate 0 were taken as the defaults; now every one is one line, exit 2."""
    from duplog.register.defaults import ensure_defaults
    ensure_defaults(register)
    before = {i.name: i.version for i in register.list()}
    for args, what in ((("--hold", "0"), "--hold 0:"), (("--hold", "-1"), "--hold -1:"),
                       (("--rate", "0"), "--rate 0:"), (("--rate", "5000"), "--rate 5000:"),
                       (("--count", "0"), "--count 0:"), (("--frames", "0"), "--frames 0:")):
        out = run_tool("scan", "--live", *args, timeout=60)
        assert out.returncode == 2 and out.stderr.count("\n") == 1, (args, out.stderr)
        assert out.stderr.startswith("scan: error: ") and what in out.stderr, (args, out.stderr)
    assert {i.name: i.version for i in register.list()} == before


# --- through the register, in processes ------------------------------------------------

def setup(register, run_tool, tmp_path, text=BASE):
    out = run_tool("datalab", "-c", os.path.join(os.path.dirname(__file__), "..", "setup.sh"))
    assert out.returncode == 0, out.stderr
    asm = tmp_path / "asm.pl"
    write_atomically(asm, text)
    cap = SimOptions().true_capture_settings().with_changes(source=f"sim:{asm}")
    with register.settings("f1") as h:
        h.write(cap)
    return asm


def write_atomically(path, text):
    tmp = f"{path}.new"
    with open(tmp, "w") as fh:
        fh.write(text)
    os.replace(tmp, path)


@contextlib.contextmanager
def live_process(*args, stdin=subprocess.DEVNULL):
    """tools/scan --live ARGS as a process; killed at the end if a test left it running."""
    proc = subprocess.Popen([tool_path("scan"), "--live", *map(str, args)], stdin=stdin,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        yield proc
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()


def s2_of(register):
    return sorted(b.fact() for b in parse_blocks(register.string("s2").read()))


def status(register):
    with register.settings("f1") as h:
        return parse_status(h.read_annex())


def assert_consistent(register):
    """s1 and s2 are steps III and IV of the bins in o1's annex: one whole interpretation."""
    from duplog.logic import group_jointly
    from duplog.representation import format_facts
    bins = parse_bins(register.settings("o1").read_annex())
    blocks, assembly = group_jointly(bins)
    assert register.string("s1").read() == format_facts(blocks)
    assert register.string("s2").read() == format_facts(assembly)
    assert len(register.cloud("p1")) > 100


def finish(proc, timeout=WAIT):
    out, err = proc.communicate(timeout=timeout)
    return proc.returncode, out, err


def test_live_follows_the_file_and_takes_views_and_stops(register, run_tool, tmp_path):
    asm = setup(register, run_tool, tmp_path)
    with live_process() as proc:
        wait_for(lambda: s2_of(register) == ["d22(-1,-1,0,b)."], what="s2 with the blue block",
                 proc=proc)
        st = status(register)
        assert st["view"] == "f" and st["taken"] == "-" and st["pid"] == proc.pid
        assert register.settings("f1").read().running
        # a block put on: s2 gains it
        write_atomically(asm, BASE + TOP)
        wait_for(lambda: s2_of(register) == ["d22(-1,-1,0,b).", "d22(-1,-1,1,y)."],
                 what="s2 with the yellow block on top", proc=proc)
        assert_consistent(register)
        # and taken off: s2 loses it
        write_atomically(asm, BASE)
        wait_for(lambda: s2_of(register) == ["d22(-1,-1,0,b)."], what="s2 without the yellow block",
                 proc=proc)
        # fnect -r on the same capture settings is refused while the live scan holds them
        out = run_tool("fnect", "-r", "f1", "--count", "1")
        assert out.returncode == 2 and "runs already" in out.stderr and str(proc.pid) in out.stderr
        # a second live scan on the register is refused, with f1 or with other capture settings
        out = run_tool("scan", "--live", timeout=60)
        assert out.returncode == 2
        assert f"a live scan with f1 runs already (pid {proc.pid})" in out.stderr
        register.create("f2", "capture")
        out = run_tool("scan", "--live", "--capture", "f2", timeout=60)
        assert out.returncode == 2 and "a live scan with f1 runs on register" in out.stderr
        assert live_scans(register) == [("f1", proc.pid)]
        # take the front from another console: the turn instruction, then the left is in front
        out = run_tool("scan", "--take", timeout=60)
        assert out.returncode == 0, out.stderr
        assert "took f" in out.stderr and "left side faces the Kinect" in out.stderr
        assert status(register)["view"] == "l" and status(register)["taken"] == "f"
        assert len(register.cloud("f")) > 10000
        out = run_tool("scan", "--take", "x", timeout=60)
        assert out.returncode == 2 and "unknown view 'x'" in out.stderr
        # stop from another console
        out = run_tool("scan", "--stop", timeout=60)
        assert out.returncode == 0, out.stderr
        code, stdout, stderr = finish(proc)
    assert code == 0, stderr
    assert "+ d22(-1,-1,1,y)" in stdout and "- d22(-1,-1,1,y)" in stdout
    assert "now: d22(-1,-1,0,b)." in stdout
    assert "took f" in stderr and "running was cleared" in stderr and "Traceback" not in stderr
    assert not register.settings("f1").read().running
    assert register.settings("f1").read_annex() == ""
    assert_consistent(register)
    # with no live scan: --take says so, --stop says nothing ran
    out = run_tool("scan", "--take")
    assert out.returncode == 2 and "no live scan runs with f1" in out.stderr
    out = run_tool("scan", "--stop")
    assert out.returncode == 0 and "no live scan was running" in out.stderr


def test_live_at_a_terminal_takes_on_enter_and_stops_on_ctrl_c(register, run_tool, tmp_path):
    import pty
    setup(register, run_tool, tmp_path)
    master, slave = pty.openpty()           # standard input a terminal: Enter takes the view in front
    try:
        with live_process(stdin=slave) as proc:
            os.close(slave)
            wait_for(lambda: s2_of(register) == ["d22(-1,-1,0,b)."], what="s2", proc=proc)
            os.write(master, b"\n")
            wait_for(lambda: status(register)["taken"] == "f", what="the front taken", proc=proc)
            assert status(register)["view"] == "l"
            proc.send_signal(signal.SIGINT)
            code, _, stderr = finish(proc)
    finally:
        os.close(master)
    assert code == 0, stderr
    assert "press Enter" in stderr and "took f" in stderr and "left side faces the Kinect" in stderr
    assert "signal SIGINT" in stderr and "Traceback" not in stderr
    assert not register.settings("f1").read().running
    assert_consistent(register)


def test_live_goes_on_past_a_scene_set_d_cannot_make(register, run_tool, tmp_path):
    """A wall of fifteen red 2x2 blocks (set D makes five, step IV leaves four out): said, without
    probfilter's flag; s1 and s2 keep the last update; the loop goes on and follows the file."""
    import threading
    asm = setup(register, run_tool, tmp_path)
    lines = []
    with live_process() as proc:
        reader = threading.Thread(target=lambda: lines.extend(proc.stderr), daemon=True)
        reader.start()
        wait_for(lambda: s2_of(register) == ["d22(-1,-1,0,b)."], what="s2 with the blue block",
                 proc=proc)
        red = "".join(f"d22({x},-5,{y},r).\n" for x in range(-5, 5, 2) for y in range(3))   # a wall
        write_atomically(asm, red)
        refusal = wait_for(lambda: [x for x in lines if "set D" in x], what="the refusal")
        assert refusal[0].startswith("scan: live: no assembly of set D explains these blocks: 15 red")
        assert "s1 and s2 keep the last update" in refusal[0] and "probfilter" not in refusal[0]
        assert s2_of(register) == ["d22(-1,-1,0,b)."]
        assert proc.poll() is None and status(register)["pid"] == proc.pid
        write_atomically(asm, BASE + TOP)
        wait_for(lambda: s2_of(register) == ["d22(-1,-1,0,b).", "d22(-1,-1,1,y)."],
                 what="s2 with the yellow block on top", proc=proc)
        assert run_tool("scan", "--stop", timeout=60).returncode == 0
        assert proc.wait(timeout=WAIT) == 0
        reader.join(timeout=WAIT)
    assert "Traceback" not in "".join(lines) and not any("error" in x for x in lines), lines
    assert_consistent(register)


def test_live_ends_with_its_source(register, run_tool, tmp_path):
    """A source that ends ends the live scan, exit 0, with an update however few frames it
    gave (fewer than the window and the hold: its latest interpretation is grouped)."""
    asm = setup(register, run_tool, tmp_path)
    for count in (1, 2, 12):
        run_tool("str", "--clear", "s2", check=True)
        out = run_tool("scan", "--live", "--count", count, timeout=WAIT)
        assert out.returncode == 0, out.stderr
        assert "the source ended after" in out.stderr and "s1 and s2 hold the last" in out.stderr
        assert "now: d22(-1,-1,0,b)." in out.stdout
        assert s2_of(register) == ["d22(-1,-1,0,b)."], count
        assert_consistent(register)
    # a run whose only grouping is refused says that nothing was written
    write_atomically(asm, "".join(f"d22({x},-5,{y},r).\n" for x in range(-5, 5, 2) for y in range(3)))
    out = run_tool("scan", "--live", "--count", 1, timeout=WAIT)
    assert out.returncode == 0, out.stderr
    assert "0 updates; no update: p1, s1 and s2 are as they were" in out.stderr
    assert s2_of(register) == ["d22(-1,-1,0,b)."]
    assert_consistent(register)


def children(pid, marker):
    """The child processes of ``pid`` whose command line holds ``marker`` (bytes)."""
    out = []
    try:
        with open(f"/proc/{pid}/task/{pid}/children") as fh:
            kids = [int(c) for c in fh.read().split()]
    except OSError:
        return out
    for c in kids:
        try:
            with open(f"/proc/{c}/cmdline", "rb") as fh:
                if marker in fh.read():
                    out.append(c)
        except OSError:
            pass
    return out


def test_live_source_dying_mid_stream(register, run_tool, tmp_path):
    from duplog.kinect.recording import write_recording
    from duplog.sim import Simulator
    setup(register, run_tool, tmp_path)
    rec = tmp_path / "rec"
    sim = Simulator(parse_blocks(BASE))
    write_recording(str(rec), [sim.render("f", i) for i in range(30)])
    with live_process("--source", f"replay:{rec}") as proc:
        wait_for(lambda: s2_of(register) == ["d22(-1,-1,0,b)."], what="s2 from the replay", proc=proc)
        # the libfreenect worker dies, as when a Kinect is pulled out
        deadline = time.monotonic() + WAIT
        while proc.poll() is None and time.monotonic() < deadline:
            for c in children(proc.pid, b"from duplog.kinect.freenect import"):
                try:
                    os.kill(c, signal.SIGKILL)
                except ProcessLookupError:
                    pass
            time.sleep(0.2)
        code, _, stderr = finish(proc)
    assert code == 2
    lines = [x for x in stderr.splitlines() if x.startswith("scan: error:")]
    assert len(lines) == 1 and "libfreenect worker" in lines[0] and "Traceback" not in stderr
    assert "(killed by SIGKILL); start again" in lines[0], lines[0]
    assert stderr.rstrip("\n").splitlines()[-1] == lines[0]
    assert not register.settings("f1").read().running
    assert not register.string("s2").is_torn() and s2_of(register) == ["d22(-1,-1,0,b)."]
    assert_consistent(register)


def test_live_grouping_worker_dying(register, run_tool, tmp_path):
    setup(register, run_tool, tmp_path)
    with live_process() as proc:
        wait_for(lambda: s2_of(register) == ["d22(-1,-1,0,b)."], what="s2", proc=proc)
        [worker] = children(proc.pid, b"import _grouping_worker")
        os.kill(worker, signal.SIGKILL)
        # the worker's death shows at the next grouping: put a block on
        write_atomically(tmp_path / "asm.pl", BASE + TOP)
        code, _, stderr = finish(proc)
    assert code == 2
    last = stderr.splitlines()[-1]
    assert last.startswith("scan: error: the grouping worker of the live scan stopped")
    assert "killed by SIGKILL" in last and last.endswith("start the live scan again"), last
    assert "Traceback" not in stderr
    assert not register.settings("f1").read().running
    assert s2_of(register) == ["d22(-1,-1,0,b)."]
    assert_consistent(register)


# A scene of bench/accuracy.py (default preset, seed 67, 7 blocks) that step III reads right only
# with the evidence from free space (as tools/scan captures it from sim:FILE with that seed):
# without it the red 2x4 on the yellow one, half hidden under the green 2x4, is read as a 2x2.
EVIDENCE_SCENE = ("d22(1,3,0,g).\nd24(1,-4,0,y).\nd24(1,-3,1,r).\nd22(1,3,1,y).\nd24(2,-4,2,g).\n"
                  "d42(-2,-5,1,b).\nd24(-1,-5,2,r).\n")
EVIDENCE_SEED = 67


def test_live_and_batch_scans_weigh_the_same_evidence(register, run_tool, tmp_path):
    from duplog import logic
    asm = setup(register, run_tool, tmp_path, EVIDENCE_SCENE)
    cap = SimOptions.preset("default", seed=EVIDENCE_SEED).true_capture_settings().with_changes(
        source=f"sim:{asm};preset=default;seed={EVIDENCE_SEED}")
    with register.settings("f1") as h:
        h.write(cap)
    truth = sorted(EVIDENCE_SCENE.split())
    # the batch scan of the four views
    out = run_tool("scan", timeout=WAIT)
    assert out.returncode == 0, out.stderr
    batch = s2_of(register)
    bins = parse_bins(register.settings("o1").read_annex())
    assert batch == truth
    assert sorted(b.fact() for b in logic.group_jointly(bins)[1]) != truth     # the evidence matters
    register.string("s2").write("")
    # the live scan with the four views taken and the front live again
    with live_process() as proc:
        for n, view in enumerate("flbr", 1):
            wait_for(lambda: status(register) is not None and status(register)["view"] == view,
                     what=f"view {view} in front", proc=proc)
            out = run_tool("scan", "--take", timeout=60)
            assert out.returncode == 0, out.stderr
        assert status(register)["taken"] == "f,l,b,r" and status(register)["view"] == "f"
        wait_for(lambda: s2_of(register) == batch, what="s2 as the batch scan's", proc=proc)
        live_bins = parse_bins(register.settings("o1").read_annex())
        assert sorted(b.fact() for b in logic.group_jointly(live_bins)[1]) != truth
        assert run_tool("scan", "--stop", timeout=60).returncode == 0
        code, stdout, stderr = finish(proc)
    assert code == 0, stderr
    assert s2_of(register) == batch


def test_live_without_free_space_groups_the_bins_alone(register, run_tool, tmp_path):
    """--no-free-space: step III weighs the bins alone, s1 and s2 are what the thesis's grouping of
    the held bins gives.  The scene's front is one whose grouping the evidence changes: the
    same run with free space writes another s2 than the bins alone give."""
    from duplog import logic
    from duplog.representation import format_facts
    asm = setup(register, run_tool, tmp_path, EVIDENCE_SCENE)
    cap = SimOptions.preset("default", seed=EVIDENCE_SEED).true_capture_settings().with_changes(
        source=f"sim:{asm};preset=default;seed={EVIDENCE_SEED}")
    with register.settings("f1") as h:
        h.write(cap)
    alone = {}
    for free_space in (True, False):
        run_tool("str", "--clear", "s2", check=True)
        args = () if free_space else ("--no-free-space",)
        out = run_tool("scan", "--live", "--count", 6, *args, timeout=WAIT)
        assert out.returncode == 0, out.stderr
        assert "1 updates" in out.stderr and "Traceback" not in out.stderr, out.stderr
        bins = parse_bins(register.settings("o1").read_annex())
        assert bins and s2_of(register), out.stderr                   # an assembly all the same
        alone[free_space] = register.string("s2").read() == format_facts(logic.group_jointly(bins)[1])
    assert alone == {True: False, False: True}
    assert_consistent(register)
