"""The register's client API against a real daemon and real shared memory."""

import numpy as np
import pytest

from duplog.errors import (NoRegisterError, StructureExistsError, UnknownStructureError,
                           ValidationError, WrongTypeError)
from duplog.register import Register
from duplog.settings import OctreeSettings, VisualizationSettings


def test_cloud_round_trip_and_growth(register):
    register.create("p1", "pointcloud")
    h = register.cloud("p1")
    assert len(h) == 0
    xyz, rgb = h.read()
    assert xyz.shape == (0, 3) and xyz.dtype == np.float32 and rgb.dtype == np.uint8
    rng = np.random.default_rng(1)
    for n in (10, 5000, 4 * 640 * 480, 7):
        xyz = rng.normal(size=(n, 3)).astype(np.float32) * 300
        rgb = rng.integers(0, 256, (n, 3), dtype=np.uint8)
        v = h.version
        h.write(xyz, rgb)
        assert h.version != v and h.version % 2 == 0
        a, b = register.cloud("p1").read()
        np.testing.assert_array_equal(a, xyz)
        np.testing.assert_array_equal(b, rgb)
    h.clear()
    assert len(h) == 0


def test_settings_defaults_update_annex(register):
    register.create("o1", "octree")
    h = register.settings("o1")
    assert h.read() == OctreeSettings()
    assert h.update(t_minpoints=40).t_minpoints == 40
    h.write_annex("bin(0,0,0,r).\n")
    assert register.settings("o1").read().t_minpoints == 40
    assert register.settings("o1").read_annex() == "bin(0,0,0,r).\n"
    with pytest.raises(ValidationError):
        h.update(t_minpoints=-1)
    with pytest.raises(WrongTypeError):
        h.write(VisualizationSettings())
    assert h.read().t_minpoints == 40


def test_string_and_touch(register):
    register.create("s1", "string")
    h = register.string("s1")
    h.write("d22(0,0,0,r).\n")
    h.append("d22(2,0,0,g).\n" * 1000)
    assert h.read() == "d22(0,0,0,r).\n" + "d22(2,0,0,g).\n" * 1000
    v = h.version
    h.touch()
    assert h.version > v and h.read().startswith("d22(0,0,0,r)")


def test_list_types_and_errors(register):
    register.create("p1", "pointcloud")
    register.create("v1", "visualization")
    infos = {i.name: i for i in register.list()}
    assert infos["p1"].type == "pointcloud" and infos["v1"].type == "visualization"
    with pytest.raises(StructureExistsError):
        register.create("p1", "string")
    with pytest.raises(WrongTypeError):
        register.string("p1")
    with pytest.raises(UnknownStructureError):
        register.open("nothing")
    with pytest.raises(ValidationError):
        register.create("bad name", "string")
    with pytest.raises(ValidationError):
        register.create("x", "blob")
    register.remove("p1")
    assert "p1" not in register.names()


def test_no_register():
    with pytest.raises(NoRegisterError, match="no register 'nosuch_reg' is running"):
        Register.attach("nosuch_reg")


def test_reads_under_the_shared_lock_fallback(register, monkeypatch):
    """The path a reader takes when writes keep overtaking its copies."""
    from duplog.register import shm
    register.create("p1", "pointcloud")
    xyz = np.arange(30, dtype=np.float32).reshape(10, 3)
    register.cloud("p1").write(xyz, np.full((10, 3), 7))
    monkeypatch.setattr(shm, "_OPTIMISTIC_TRIES", 0)
    h = register.cloud("p1")
    a, b = h.read()
    np.testing.assert_array_equal(a, xyz)
    assert (b == 7).all() and h.s.lock.held is None


def test_bad_cloud_arrays_change_nothing(register):
    register.create("p1", "pointcloud")
    h = register.cloud("p1")
    h.write(np.ones((4, 3)), np.ones((4, 3)))
    v = h.version
    for xyz, rgb in ((np.ones((4, 2)), None), (np.array([[0, 0, np.nan]]), None),
                     (np.ones((4, 3)), np.ones((3, 3))), (np.ones((4, 3)), np.full((4, 3), 256)),
                     ("abc", None)):
        with pytest.raises(ValidationError):
            h.write(xyz, rgb)
    assert h.version == v and len(h) == 4


def test_the_light_name_check_follows_the_settings_rule():
    from duplog.register import paths
    from duplog import settings
    assert paths._NAME_RE.pattern == settings.NAME_RE.pattern
    assert paths.check_name("p1") == "p1"
    with pytest.raises(ValidationError, match="invalid register name"):
        paths.check_name("9x", "register")


def test_the_daemon_answers_garbage_with_errors_and_keeps_serving(register):
    import socket
    for junk in (b"\x80\x04\x95pickle?\n", b"CREATE\n", b"CREATE a b c\n", b"REMOVE nothing\n",
                 b"FROB x\n", b"x" * 70000 + b"\n", b"\n"):
        s = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
        s.connect(register.paths.socket)
        s.sendall(junk)
        s.shutdown(socket.SHUT_WR)
        answer = s.makefile("rb").read()
        s.close()
        assert answer.startswith(b"ERR ") or answer == b"", (junk[:20], answer)
    register.create("s1", "string")
    assert register.names() == ["s1"]
