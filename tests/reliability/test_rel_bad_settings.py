"""Issue 12, item 5: settings files and JSON that would end in a traceback.

``datalab --load`` (JSON or TOML) and ``form --from json`` answer one line
and exit 2 for: an integer too big for a float, deep nesting, and a file
that never ends (a symlink to /dev/zero) or never opens (a FIFO); the size
read is capped.  The register stays unchanged.  The /dev/zero case runs
under a 1.5 GB address-space limit, so that an unbounded read would fail in
seconds instead of eating the machine's memory.
"""

import os

import pytest

from .faults import assert_one_line_error

AS_LIMIT = 1_500_000_000


def load_refused(reg, path, name="f1", **kw):
    before = reg.listing()
    r = reg.run("datalab", "--load", name, path, **kw)
    assert_one_line_error(r, rc=2)
    assert reg.listing() == before, f"the register changed: {name} {before.get(name)} -> {reg.listing().get(name)}"
    return r


@pytest.mark.parametrize("ext", ["json", "toml"])
def test_a_400_digit_tilt(mreg, tmp_path, ext):
    path = tmp_path / f"f1.{ext}"
    big = "1" + "0" * 400
    path.write_text('{"type": "capture", "tilt": %s}\n' % big if ext == "json"
                    else f'type = "capture"\ntilt = {big}\n')
    r = load_refused(mreg, path)
    assert "tilt" in r.err and "out of range" in r.err and len(r.err) < 400, r


@pytest.mark.parametrize("ext", ["json", "toml"])
def test_a_5000_digit_tilt(mreg, tmp_path, ext):
    # past Python's limit on converting digits to int: the parser itself refuses it
    path = tmp_path / f"f1.{ext}"
    big = "9" * 5000
    path.write_text('{"type": "capture", "tilt": %s}\n' % big if ext == "json"
                    else f'type = "capture"\ntilt = {big}\n')
    r = load_refused(mreg, path)
    assert "more than 4300 digits" in r.err and "sys." not in r.err, r


def test_form_from_json_with_a_5000_digit_number(mreg):
    r = mreg.run("form", "--from", "json",
                 input='{"blocks": [{"kind": "d22", "x": %s, "z": 0, "y": 0, "c": "r"}]}\n' % ("9" * 5000))
    assert_one_line_error(r, rc=2)
    assert "more than 4300 digits" in r.err and "sys." not in r.err, r


@pytest.mark.parametrize("ext", ["json", "toml"])
def test_deeply_nested_settings(mreg, tmp_path, ext):
    path = tmp_path / f"f1.{ext}"
    deep = "[" * 100000 + "]" * 100000
    path.write_text('{"tilt": ' + deep + "}\n" if ext == "json" else "tilt = " + deep + "\n")
    r = load_refused(mreg, path)
    assert "nested" in r.err, r


def test_form_from_deeply_nested_json(mreg):
    r = mreg.run("form", "--from", "json", input="[" * 100000 + "]" * 100000 + "\n")
    assert_one_line_error(r, rc=2)


@pytest.mark.parametrize("ext", ["json", "toml"])
def test_a_settings_file_linked_to_dev_zero(mreg, tmp_path, ext):
    path = tmp_path / f"zero.{ext}"
    os.symlink("/dev/zero", path)
    r = load_refused(mreg, path, limit_as=AS_LIMIT, timeout=60)
    assert "character device" in r.err, r


def test_a_fifo_as_a_settings_file(mreg, tmp_path):
    path = tmp_path / "fifo.toml"
    os.mkfifo(path)
    r = load_refused(mreg, path, timeout=60)
    assert "FIFO" in r.err, r


def test_a_huge_settings_file(mreg, tmp_path):
    path = tmp_path / "big.json"
    path.write_text('{"tilt": 10, "source": "' + "x" * (2 << 20) + '"}')
    r = load_refused(mreg, path)
    assert "too big" in r.err, r


def test_brackets_inside_strings_are_no_nesting(mreg, tmp_path):
    assembly = tmp_path / ("[" * 40 + ".pl")            # the source must name a readable assembly
    assembly.write_text("d22(0,0,0,r).\n")
    path = tmp_path / "ok.json"
    path.write_text('{"type": "capture", "source": "sim:' + str(assembly) + '", "tilt": 20}')
    assert mreg.run("datalab", "--load", "f1", path).rc == 0
    assert mreg.run("fnect", "f1", "--get", "source").out.strip() == f"sim:{assembly}"
    assert mreg.run("fnect", "f1", "--reset").rc == 0
