"""fnect: acquire Kinect data into point clouds; capture settings (thesis 6.2.1, 7.1.1).

  fnect -r f1 [--count N]            run f1's source, each percept into f1's target cloud
                                     and the frame rate into f1.fps, until ...
  fnect -s f1                        ... this stops it (from any process)
  fnect --capture f1 --into f [--frames 5]
                                     one percept (the average of 5 frames) into cloud f
  fnect f1 --record DIR [--count N]  record f1's source to a fakenect recording
  --source SRC                       with -r, --capture, --record: use SRC instead of
                                     f1's source (kinect[:INDEX], replay:DIR, sim[:ASSEMBLY])
  fnect --list                       Kinects on USB
  fnect --tilt DEG [--kinect I]      tilt the Kinect: DEG down (as f1's tilt), -31 to 31
  fnect --led COLOUR                 off, green, red, yellow, blink-green, blink-red-yellow
  fnect --state [NAME]               accelerometer, motor tilt, and the colour registration
                                     a capture uses (NAME's registration field; default auto)
  fnect f1                           show f1; --set tilt=22 ..., --get F, --save FILE,
                                     --load FILE, --reset (as oct and vis)
"""

import sys

from duplog.cli import run
from duplog.errors import DuplogError, UsageError, ValidationError, about, advice
from duplog.cli.settings_verbs import build_parser, run_common, structure_name


def parser():
    p = build_parser("capture", "fnect", "Acquire Kinect data into point clouds; capture settings.")
    g = p.add_argument_group("capture")
    g.add_argument("-r", "--run", action="store_true", help="run the capture loop of NAME")
    g.add_argument("-s", "--stop", action="store_true", help="stop the capture loop of NAME")
    g.add_argument("--capture", action="store_true", help="one-shot capture with NAME")
    g.add_argument("--into", metavar="CLOUD", help="the point cloud of a one-shot capture (f, l, b, r)")
    g.add_argument("--frames", type=int, metavar="N", help="frames to average (default NAME's frames)")
    g.add_argument("--record", metavar="DIR", help="record NAME's source to a fakenect recording")
    g.add_argument("--count", type=int, metavar="N", help="-r: stop after N percepts; --record: frames (30)")
    g.add_argument("--source", metavar="SRC", help="kinect[:INDEX], replay:DIR or sim[:ASSEMBLY]")
    k = p.add_argument_group("Kinect on USB")
    k.add_argument("--list", action="store_true", help="list Kinects on USB")
    k.add_argument("--tilt", type=float, metavar="DEG", help="tilt DEG degrees down (-31 to 31)")
    k.add_argument("--led", metavar="COLOUR", help="set the LED")
    k.add_argument("--state", action="store_true",
                   help="print accelerometer, tilt and the registration model in use")
    k.add_argument("--kinect", type=int, default=0, metavar="I", help="which Kinect (default 0)")
    return p


def usb_verbs(a):
    from duplog.kinect import usb
    if a.list:
        kinects = usb.find_kinects()
        if not kinects:
            print("no Kinect v1 on USB")
        for kin in kinects:
            print(kin.describe())
        return 0
    if a.tilt is not None:
        try:
            usb.tilt_value(-a.tilt)             # range check before any USB access
        except ValidationError:                 # its words are the motor's (up > 0)
            raise UsageError(f"--tilt {a.tilt:g}: out of range: the Kinect's motor takes "
                             f"-{usb.MAX_TILT} to {usb.MAX_TILT} degrees (down > 0)") from None
        usb.open_motor(a.kinect).set_tilt(-a.tilt)
        return 0
    if a.led is not None:
        usb.led_value(a.led)
        usb.open_motor(a.kinect).set_led(a.led)
        return 0
    setting = "auto"
    if a.name:
        from duplog.register import Register
        h = Register.attach(a.register).settings(a.name, "capture")
        try:
            setting = h.read().registration
        finally:
            h.close()
    # The registration first: it is known without a Kinect (a model), and says so.
    from duplog.kinect.camera import describe_registration
    factory, why = None, ""
    if setting in ("auto", "factory"):
        from duplog.kinect.freenect import read_factory_registration
        try:
            factory, why = read_factory_registration(a.kinect)
        except DuplogError as exc:
            why = str(exc)
    print(describe_registration(setting, factory, why), flush=True)
    st = usb.open_motor(a.kinect).state()
    g = ", ".join(f"{v:.2f}" for v in st.accel_mks())
    print(f"accel {st.accel[0]} {st.accel[1]} {st.accel[2]} counts ({g} m/s^2)  "
          f"tilt {-st.tilt:g} deg down  status {st.status}")
    return 0


def main(argv):
    p = parser()
    a = p.parse_args(argv)
    verbs = [v for v in ("run", "stop", "capture", "record", "list", "tilt", "led", "state")
             if getattr(a, v) not in (None, False)]
    common = [v for v in ("set", "get", "change", "save", "load", "reset", "annex") if getattr(a, v)]
    if len(verbs) + len(common) > 1:
        p.error(f"one of --{' / --'.join(verbs + common)} at a time")
    if a.into and not a.capture:
        p.error("--into goes with --capture")
    if a.frames is not None and not a.capture:
        p.error("--frames goes with --capture (fnect -r writes every frame)")
    if a.count is not None and not (a.run or a.record):
        p.error("--count goes with -r or --record")
    if a.frames is not None and not 1 <= a.frames <= 300:
        p.error(f"--frames {a.frames}: average 1 to 300 frames")
    if a.count is not None and a.count < 1:
        p.error(f"--count {a.count}: {'run for at least one percept' if a.run else 'record at least one frame'}")
    if a.source is not None:
        from duplog.capture.sources import check_source
        from duplog.errors import NoKinectError
        with about("--source"), advice("fnect --list shows the Kinects on USB", NoKinectError):
            check_source(a.source)
    if verbs and verbs[0] in ("list", "tilt", "led", "state"):
        return usb_verbs(a)
    if not verbs:
        return run_common(p, a, "capture")
    name = structure_name(p, a)
    from duplog.register import Register
    reg = Register.attach(a.register)
    if a.stop:
        from duplog.capture.acquisition import stop_capture
        if not stop_capture(reg, name, on_finishing=lambda pid: print(
                f"fnect: the live scan with {name} (pid {pid}) is finishing the grouping under way: "
                f"waiting for it", file=sys.stderr)):
            print(f"{name}: no capture was running", file=sys.stderr)
        return 0
    if a.capture:
        if not a.into:
            p.error("--capture needs --into CLOUD (f, l, b or r)")
        from duplog.capture.acquisition import capture_percept
        n = capture_percept(reg, name, a.into, frames=a.frames, source=a.source)
        print(f"{a.into}: {n} points")
        return 0
    if a.record:
        from duplog.capture.acquisition import record
        s = reg.settings(name, "capture").read()
        if a.source:
            s = s.with_changes(source=a.source)
        n = record(s, a.record, 30 if a.count is None else a.count)
        print(f"{a.record}: {n} frames")
        return 0
    import signal

    def _term(*_):
        raise KeyboardInterrupt
    signal.signal(signal.SIGTERM, _term)
    from duplog.capture.acquisition import run_capture
    n = run_capture(reg, name, count=a.count, source=a.source)
    print(f"{name}: {n} percepts", file=sys.stderr)
    return 0


if __name__ == "__main__":
    run(main, prog="fnect")
