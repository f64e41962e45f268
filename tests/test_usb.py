"""The Kinect's motor, LED and accelerometer over pyusb, byte for byte.

No Kinect here: a stand-in for the pyusb device object, at the lowest layer
(ctrl_transfer / write / read), records what would go over the wire.
"""

import struct
from array import array

import pytest
import usb.core

from duplog.errors import DevicePermissionError, NoKinectError, ValidationError
from duplog.kinect import usb as kusb


class FakeDevice:
    """What pyusb's usb.core.Device offers, with a log of the transfers."""

    def __init__(self, pid, bcd=0x010B, bus=1, address=5, state=bytes(10), replies=(), fail=None):
        self.idVendor, self.idProduct, self.bcdDevice = 0x045E, pid, bcd
        self.bus, self.address = bus, address
        self.state = state
        self.replies = list(replies)
        self.fail = fail
        self.log = []

    def ctrl_transfer(self, bmRequestType, bRequest, wValue=0, wIndex=0, data_or_wLength=None, timeout=None):
        if self.fail:
            raise self.fail
        self.log.append((bmRequestType, bRequest, wValue, wIndex, data_or_wLength))
        if bmRequestType & 0x80:
            return array("B", self.state[:data_or_wLength])
        return len(data_or_wLength or b"")

    def write(self, endpoint, data, timeout=None):
        self.log.append(("write", endpoint, bytes(data)))
        return len(data)

    def read(self, endpoint, size, timeout=None):
        self.log.append(("read", endpoint, size))
        return array("B", self.replies.pop(0))


def finder(*devices):
    def find(find_all=False, idVendor=None, **kw):
        return iter([d for d in devices if d.idVendor == idVendor])
    return find


def test_tilt_transfers_are_libfreenects():
    motor = FakeDevice(kusb.MOTOR)
    m = kusb.Motor(motor)
    m.set_tilt(-15)
    m.set_tilt(31)
    m.set_tilt(10.5)
    # (0x40, 0x31, wValue = int16 half degrees, wIndex 0, no data)
    assert motor.log == [(0x40, 0x31, 0xFFE2, 0, b""), (0x40, 0x31, 62, 0, b""), (0x40, 0x31, 21, 0, b"")]


def test_tilt_out_of_range_sends_nothing():
    motor = FakeDevice(kusb.MOTOR)
    for bad in (31.5, -40, "steep"):
        with pytest.raises(ValidationError):
            kusb.Motor(motor).set_tilt(bad)
    assert motor.log == []


def test_led_transfers():
    motor = FakeDevice(kusb.MOTOR)
    for colour in ("off", "green", "red", "yellow", "blink-green", "blink-red-yellow"):
        kusb.Motor(motor).set_led(colour)
    assert [c[:2] for c in motor.log] == [(0x40, 0x06)] * 6
    assert [c[2] for c in motor.log] == [0, 1, 2, 3, 4, 6]
    with pytest.raises(ValidationError, match="unknown LED colour"):
        kusb.Motor(motor).set_led("purple")


def test_state_parsing():
    # x = -12, y = -819 (1 g), z = 40, big-endian at bytes 2..7; tilt -44 half degrees; status 4
    raw = bytes([0x00, 0x00, 0xFF, 0xF4, 0xFC, 0xCD, 0x00, 0x28, 0xD4, 0x04])
    motor = FakeDevice(kusb.MOTOR, state=raw)
    st = kusb.Motor(motor).state()
    assert motor.log == [(0xC0, 0x32, 0, 0, 10)]
    assert st.accel == (-12, -819, 40)
    assert st.tilt == -22.0 and st.status == 4
    assert st.accel_mks()[1] == pytest.approx(-9.80665)
    with pytest.raises(Exception, match="not 10"):
        kusb.parse_state(raw[:8])


def test_listing_groups_devices_by_index():
    devs = [FakeDevice(kusb.CAMERA, bus=1, address=4), FakeDevice(kusb.MOTOR, bus=1, address=3),
            FakeDevice(kusb.AUDIO, bus=1, address=5), FakeDevice(kusb.CAMERA, bcd=0x010C, bus=2, address=9),
            FakeDevice(kusb.AUDIO, bus=2, address=8)]
    other = FakeDevice(kusb.MOTOR)
    other.idVendor = 0x1234
    ks = kusb.find_kinects(finder(*devs, other))
    assert len(ks) == 2
    assert (ks[0].camera, ks[0].motor, ks[0].audio) == (devs[0], devs[1], devs[2])
    assert ks[0].model == "1414" and ks[1].model == "1473" and ks[1].motor is None
    assert "kinect:1" in ks[1].describe() and "2:9" in ks[1].describe()
    assert kusb.find_kinects(finder()) == []


def test_model_1473_goes_through_the_audio_device():
    ok = struct.pack("<3I", kusb.ALT_REPLY_MAGIC, 0, 0)
    state = bytes(16) + struct.pack("<4i", 3, -820, 11, -22) + bytes(104 - 32)
    audio = FakeDevice(kusb.AUDIO, replies=[ok, ok, state, ok])
    find = finder(FakeDevice(kusb.CAMERA, bcd=0x010C), audio)
    m = kusb.open_motor(0, find)
    assert isinstance(m, kusb.AltMotor)
    m.set_tilt(-20)
    m.set_led("red")
    st = m.state()
    writes = [e for e in audio.log if e[0] == "write"]
    assert all(w[1] == 0x01 for w in writes)
    assert writes[0][2] == struct.pack("<5I", 0x06022009, 0, 0, 0x803B, (-20) & 0xFFFFFFFF)
    assert writes[1][2] == struct.pack("<5I", 0x06022009, 1, 0, 0x10, 4)      # red is 4 on a 1473
    assert writes[2][2] == struct.pack("<4I", 0x06022009, 2, 0x68, 0x8032)
    assert all(e[1] == 0x81 for e in audio.log if e[0] == "read")
    assert st.accel == (3, -820, 11) and st.tilt == -22.0
    bad = FakeDevice(kusb.AUDIO, replies=[struct.pack("<3I", 0xDEADBEEF, 0, 0)])
    with pytest.raises(Exception, match="refused"):
        kusb.AltMotor(bad).set_led("green")


def test_no_kinect_and_no_permission_name_the_fix(tmp_path):
    with pytest.raises(NoKinectError, match="no Kinect v1"):
        kusb.open_motor(0, finder())
    with pytest.raises(NoKinectError, match="there is no kinect:1"):
        kusb.open_motor(1, finder(FakeDevice(kusb.MOTOR), FakeDevice(kusb.CAMERA)))
    denied = FakeDevice(kusb.MOTOR, fail=usb.core.USBError("Access denied (insufficient permissions)", errno=13))
    with pytest.raises(DevicePermissionError) as exc:
        kusb.Motor(denied).set_tilt(0)
    msg = str(exc.value)
    assert kusb.UDEV_RULES in msg and "udevadm" in msg and "\n" not in msg
    gone = FakeDevice(kusb.MOTOR, fail=usb.core.USBError("No such device", errno=19))
    with pytest.raises(NoKinectError):
        kusb.Motor(gone).state()


def test_udev_rule_named_is_the_one_libfreenect_ships():
    import subprocess
    out = subprocess.run(["dpkg", "-L", "libfreenect0.5"], capture_output=True, text=True).stdout
    assert kusb.UDEV_RULES in out.split()
    text = open(kusb.UDEV_RULES).read()
    for pid in ("02b0", "02ad", "02ae"):
        assert pid in text


def test_check_kinect_for_libfreenect(monkeypatch):
    cam = FakeDevice(kusb.CAMERA, bus=1, address=7)
    import os
    real_exists = os.path.exists
    monkeypatch.setattr(os.path, "exists", lambda p: p.startswith("/dev/bus/usb/") or real_exists(p))
    with pytest.raises(DevicePermissionError, match="camera"):
        kusb.check_kinect(0, finder(cam), access=lambda p, mode: False)
    assert kusb.check_kinect(0, finder(cam), access=lambda p, mode: True).camera is cam
    with pytest.raises(NoKinectError):
        kusb.check_kinect(0, finder(FakeDevice(kusb.MOTOR)))
