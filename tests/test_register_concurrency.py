"""Concurrency and crashes, with real processes on real shared memory.

- readers never see a mix of two writes over thousands of rewrites (clouds
  that grow and shrink, strings);
- a writer SIGKILLed mid-write: the next writer gets the lock within a second
  and the half-written structure reads as torn until then;
- a reader SIGKILLed holding the shared lock blocks nobody;
- wait() wakes on a write in another process; concurrent appends all land.
"""

import json
import os
import signal
import subprocess
import sys

import pytest

from duplog.errors import TornWriteError

HERE = os.path.dirname(os.path.abspath(__file__))
WORKERS = os.path.join(HERE, "register_workers.py")


_spawned = []


def spawn(*args):
    p = subprocess.Popen([sys.executable, WORKERS, *map(str, args)], stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE, text=True)
    _spawned.append(p)
    return p


@pytest.fixture(autouse=True)
def _no_leftover_workers():
    """A failed test must not leave its (hanging) workers behind."""
    yield
    while _spawned:
        p = _spawned.pop()
        if p.poll() is None:
            p.kill()
            p.wait()


def result(proc, timeout=120):
    out, err = proc.communicate(timeout=timeout)
    assert proc.returncode == 0, err
    return json.loads(out.strip().splitlines()[-1])


def ready(proc):
    line = proc.stdout.readline()
    assert json.loads(line) == {"ready": True}, proc.stderr.read() if not line else line


@pytest.mark.parametrize("kind,type_,writes", [("cloud", "pointcloud", 3000), ("string", "string", 4000)])
def test_readers_never_see_a_mix_of_two_writes(register, tmp_path, kind, type_, writes):
    register.create("x", type_)
    stop = tmp_path / "stop"
    readers = [spawn("reader", register.name, "x", kind, stop) for _ in range(3)]
    w = spawn("writer", register.name, "x", kind, writes)
    wres = result(w)
    stop.touch()
    rres = [result(r) for r in readers]
    assert wres["writes"] == writes
    assert register.open("x").version == 2 * writes
    for r in rres:
        assert r["reads"] >= 10
    # The readers saw the writes go by (not one frozen state).
    assert max(r["distinct"] for r in rres) > 1


def test_writer_killed_mid_write(register, run_tool):
    register.create("s1", "string")
    h = register.string("s1")
    h.write("whole")
    w = spawn("die_mid_write", register.name, "s1")
    ready(w)
    assert h.version % 2 == 1  # the write is in progress ...
    os.kill(w.pid, signal.SIGKILL)
    w.wait()
    # ... and stays torn: reported as such, never served as whole data.
    with pytest.raises(TornWriteError, match="died mid-write"):
        h.read()
    assert h.is_torn()
    out = run_tool("str", "--get", "s1")
    assert out.returncode == 2 and "died mid-write" in out.stderr and out.stdout == ""
    assert "torn" in run_tool("datalab", "--list").stdout
    # The next writer has the lock (a dead holder does not block it), and the structure is whole again.
    assert result(spawn("write_within", register.name, "s1", "again", 30.0)) == {"written": True}
    assert h.read() == "again" and h.version % 2 == 0 and not h.is_torn()
    assert run_tool("str", "--get", "s1").stdout == "again"


def test_writer_killed_while_growing_a_cloud(register):
    import numpy as np
    register.create("p1", "pointcloud")
    c = register.cloud("p1")
    c.write(np.zeros((10, 3)), np.zeros((10, 3)))
    w = spawn("die_mid_write", register.name, "p1")
    ready(w)
    os.kill(w.pid, signal.SIGKILL)
    w.wait()
    with pytest.raises(TornWriteError):
        c.read()
    xyz = np.arange(3 * 300000, dtype=np.float32).reshape(-1, 3)
    c.write(xyz, np.ones_like(xyz, dtype=np.uint8))
    np.testing.assert_array_equal(register.cloud("p1").read()[0], xyz)


def test_reader_killed_holding_the_shared_lock_blocks_nobody(register):
    register.create("s1", "string")
    r = spawn("hold_shared", register.name, "s1")
    ready(r)
    os.kill(r.pid, signal.SIGKILL)
    r.wait()
    assert result(spawn("write_within", register.name, "s1", "free", 30.0)) == {"written": True}
    assert register.string("s1").read() == "free"


def test_wait_wakes_on_a_write_in_another_process(register):
    register.create("o1", "octree")
    h = register.settings("o1")
    v0 = h.version
    waiter = spawn("wait_change", register.name, "o1", v0, 30)
    ready(waiter)
    h.update(t_minpoints=33)
    got = result(waiter)
    assert got["version"] == h.version != v0
    # With a timeout and no write, wait returns the unchanged version.
    assert h.wait(h.version, timeout=0.05) == h.version


def test_concurrent_appends_all_land(register):
    register.create("s2", "string")
    procs = [spawn("append_many", register.name, "s2", tag, 200) for tag in "abc"]
    for p in procs:
        assert result(p) == {"appended": 200}
    parts = register.string("s2").read().rstrip(";").split(";")
    assert sorted(parts) == sorted(f"{t}:{i}" for t in "abc" for i in range(200))
    for t in "abc":  # each writer's appends in its own order
        assert [p for p in parts if p.startswith(t)] == [f"{t}:{i}" for i in range(200)]


def test_torn_settings_are_mended_by_a_whole_write(register, run_tool, tmp_path):
    from duplog.settings import OctreeSettings
    register.create("o1", "octree")
    h = register.settings("o1")
    h.update(t_minpoints=33)
    w = spawn("die_mid_write", register.name, "o1")
    ready(w)
    os.kill(w.pid, signal.SIGKILL)
    w.wait()
    assert_torn = lambda out: out.returncode == 2 and "died mid-write" in out.stderr
    assert assert_torn(run_tool("oct", "o1"))
    assert assert_torn(run_tool("oct", "o1", "--set", "t_minpoints=40"))  # needs a whole record
    with pytest.raises(TornWriteError):
        h.update(t_minpoints=41)
    # A failed read-modify-write under the lock leaves the lock free for the next writer.
    assert h.s.lock.try_acquire(True)
    h.s.lock.release()
    assert run_tool("oct", "o1", "--reset").returncode == 0
    assert h.read() == OctreeSettings() and h.read_annex() == ""


def test_wait_returns_complete_writes_only(register):
    register.create("s1", "string")
    h = register.string("s1")
    v0 = h.version
    w = spawn("die_mid_write", register.name, "s1")
    ready(w)
    # The write is in progress: a waiter does not come back with its odd version ...
    assert h.version % 2 == 1 and h.wait(v0, timeout=0.05) == v0
    os.kill(w.pid, signal.SIGKILL)
    w.wait()
    # ... until the writer is known dead: then the torn version, which read() reports.
    v = h.wait(v0, timeout=5)
    assert v % 2 == 1
    with pytest.raises(TornWriteError):
        h.read()


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_a_writer_stopped_by_a_signal_leaves_no_torn_structure(register, sig):
    import time
    register.create("p1", "pointcloud")
    h = register.cloud("p1")
    for _ in range(2):
        w = spawn("write_forever", register.name, "p1")
        ready(w)
        time.sleep(0.2)  # it spends nearly all its time inside writes
        w.send_signal(sig)
        w.wait(timeout=30)
        assert not h.is_torn()
        xyz, rgb = h.read()
        assert len(xyz) == 400000 and (xyz == xyz[0, 0]).all() and (rgb == int(xyz[0, 0]) % 256).all()


@pytest.mark.parametrize("disposition", ["default", "ignored"])
def test_ctrl_c_during_a_write_comes_after_it_as_it_would_have(register, disposition):
    """SIGINT sent in the middle of a write: held back until the write is whole, then what the
    process's disposition says: KeyboardInterrupt, or nothing when SIGINT is ignored (a
    background job's, inherited; what made the test above time out when the suite ran so)."""
    from duplog.register.shm import W_VERSION
    register.create("s1", "string")
    h = register.string("s1")
    mid = []

    def fill(mm, cap):
        mm[:4] = b"HALF"
        os.kill(os.getpid(), signal.SIGINT)
        mid.append(h.s.header[W_VERSION])       # odd: the write is under way
        mm[4:8] = b"DONE"

    before = signal.signal(signal.SIGINT, signal.default_int_handler if disposition == "default"
                           else signal.SIG_IGN)
    try:
        interrupted = False
        try:
            with h.s.locked():
                h.s.write(8, fill, 8)
        except KeyboardInterrupt:
            interrupted = True
        after = signal.getsignal(signal.SIGINT)
    finally:
        signal.signal(signal.SIGINT, before)
    assert interrupted == (disposition == "default") and len(mid) == 1 and mid[0] % 2 == 1
    assert after == (signal.default_int_handler if disposition == "default" else signal.SIG_IGN)
    assert not h.is_torn() and h.read() == "HALFDONE" and h.version % 2 == 0
