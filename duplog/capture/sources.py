"""One capture-source interface, three sources.

``open_source(capture_settings, view="f") -> Source`` opens what the settings'
``source`` field names:

- ``kinect`` or ``kinect:INDEX``: a live Kinect v1 through libfreenect
  (freenect.FreenectStream in a worker process), after usb.py has checked that
  the Kinect is there and that we may open it;
- ``replay:DIR``: a fakenect recording through Debian's fakenect library, the
  same code path as a live Kinect (validated completely before it starts);
- ``sim`` or ``sim:ASSEMBLY``: the simulator (duplog.sim.source.SimSource), rendering
  view ``view`` (f, l, b or r), in this process or (``worker=True``,
  SimulatorWorkerSource) in a worker process.

A Source gives ``frame() -> camera.Frame`` (EndOfRecordingError after a
recording's last frame), ``frames(count=None)`` (an iterator that ends with
the recording), ``close()``, and is a context manager.  ``loop=True`` makes a
replay start again at its end, as a live camera goes on (fnect -r).
``set_view(view)`` says which side of the assembly faces the camera (the
simulator renders it; a real camera sees what the user turned to it);
``problem`` is None or a sentence about what the source cannot do just now
(a simulator's assembly file that does not parse).
"""

import os

from duplog.errors import EndOfRecordingError, ValidationError

KINDS = ("kinect", "replay", "sim")
# A one-shot capture of this many simulated frames or fewer keeps them (duplog.sim.kept).
KEEP_FRAMES = 4


def parse_source(text):
    """``kinect[:INDEX]``, ``replay:DIR`` or ``sim[:ASSEMBLY]`` -> (kind, argument)."""
    kind, _, arg = str(text).partition(":")
    if kind not in KINDS:
        raise ValidationError(
            f"unknown capture source {text!r}: use kinect[:INDEX], replay:DIR or sim[:ASSEMBLY]")
    if kind == "kinect":
        if arg == "":
            return kind, 0
        if not arg.isdigit() or int(arg) > 63:
            raise ValidationError(f"capture source {text!r}: the Kinect index must be 0 to 63")
        return kind, int(arg)
    if kind == "replay" and not arg:
        raise ValidationError("capture source replay: needs a directory: replay:DIR")
    return kind, arg


def check_source(text, find=None):
    """Check that capture source ``text`` can be used, without opening it; returns (kind, argument).

    ``kinect:INDEX`` (an index given): NoKinectError unless that Kinect is
    on USB, saying how many are (``find``: pyusb's find, for tests); a bare
    ``kinect`` is accepted without one (the first Kinect plugged in; its
    absence is reported when capturing).  ``replay:DIR``: the recording is
    checked completely (RecordingError).  ``sim:FILE``: the assembly file is
    read and its facts and the options after ``;`` checked
    (FileFormatError, RepresentationError, ValidationError).
    """
    kind, _, index = str(text).partition(":")
    if kind == "kinect" and index.isdigit():      # before parse_source's range: say what is there
        from duplog.kinect.usb import camera_kinect
        camera_kinect(int(index), find)
    kind, arg = parse_source(text)
    if kind == "replay":
        from duplog.kinect.recording import check_recording
        check_recording(os.path.expanduser(arg))
    elif kind == "sim":
        from duplog.sim.source import read_spec
        read_spec(text)
    return kind, arg


class Source:
    """Base of the sources: frames, iteration, closing."""

    name = ""
    problem = None

    def frame(self):
        raise NotImplementedError

    def set_view(self, view):
        """The side of the assembly facing the camera from the next frame on (f, l, b, r)."""

    def frames(self, count=None):
        """Up to ``count`` frames (all, or for ever for a live source); stops at a recording's end."""
        n = 0
        while count is None or n < count:
            try:
                f = self.frame()
            except EndOfRecordingError:
                return
            n += 1
            yield f

    def close(self):
        pass

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
        return False

    def __repr__(self):
        return f"<{type(self).__name__} {self.name}>"


class FreenectSource(Source):
    """A live Kinect or a fakenect replay, both through libfreenect_sync."""

    def __init__(self, replay=None, index=None, count=None, loop=False):
        from duplog.kinect.freenect import FreenectStream
        self._make = lambda: (FreenectStream(replay=replay, count=count) if replay is not None
                              else FreenectStream(live=index, count=count))
        self.replay = replay
        self.loop = loop and replay is not None
        self.name = f"replay:{replay}" if replay is not None else f"kinect:{index}"
        self.stream = self._make()
        self.dropped = 0
        self.worker_cpu = 0.0

    def frame(self):
        f = self.stream.read()
        while f is None:
            self._account()
            if not self.loop:
                raise EndOfRecordingError(f"recording {self.replay} has no more frames")
            self.stream.close()
            self.stream = self._make()
            f = self.stream.read()
            if f is None and self.stream.frames_read == 0:
                self._account()
                raise EndOfRecordingError(f"recording {self.replay} replayed no frame")
        return f

    def _account(self):
        if self.stream.worker_cpu is not None:
            self.dropped += self.stream.dropped
            self.worker_cpu += self.stream.worker_cpu
            self.stream.worker_cpu = None

    def close(self):
        if self.stream is not None:
            self.stream.close()
            self._account()


class SimulatorSource(Source):
    """Simulated frames of one view of an assembly (the simulator engineer's SimSource).

    ``keep``: frames are kept between processes (duplog.sim.kept).
    """

    def __init__(self, settings, view="f", fps=30.0, keep=False):
        from duplog.sim import SimSource
        self.sim = SimSource.from_settings(settings, view=view, fps=fps, keep=keep)
        self.name = settings.source

    def frame(self):
        return self.sim.frame()

    def set_view(self, view):
        self.sim.view = view

    @property
    def problem(self):
        return self.sim.problem

    def close(self):
        self.sim.close()


_SIM_WORKER = "import sys; from duplog.capture.sources import _sim_worker; _sim_worker(sys.argv[1:])"


class SimulatorWorkerSource(Source):
    """The simulator in a worker process, as a Kinect's frames come from libfreenect's worker.

    The renderer then does not share a process (and its GIL) with whoever
    consumes the frames (tools/scan --live).  The worker renders the view
    last set, paced at ``fps``; frames of another view still in the pipe
    after :meth:`set_view` are dropped.  Messages: a JSON header line, then
    the frame's depth and RGB bytes.
    """

    def __init__(self, settings, view="f", fps=30.0):
        import subprocess

        from duplog import workers
        self.name = settings.source
        self._view = view
        self.proc, self._log = workers.start(_SIM_WORKER, (settings.source, view, fps), stdin=subprocess.PIPE,
                                             stdout=subprocess.PIPE, start_new_session=True)
        try:
            self._head()                # {"ready": true} once the scene is built, or its error
        except BaseException:
            self.close()
            raise

    def _head(self):
        import json
        line = self.proc.stdout.readline()
        if not line:
            raise self._died()
        head = json.loads(line)
        if "error" in head:
            import duplog.errors as errors
            kind = getattr(errors, head.get("kind", ""), None)
            if not (isinstance(kind, type) and issubclass(kind, errors.DuplogError)):
                kind = errors.DeviceError
            raise kind(head["error"])
        return head

    def _died(self):
        from duplog import workers
        from duplog.errors import DeviceError
        return DeviceError(f"the simulator worker of {self.name} stopped: "
                           f"{workers.last_words(self.proc, self._log)}; start again")

    def frame(self):
        import numpy as np

        from duplog import workers
        from duplog.kinect.camera import HEIGHT, WIDTH, Frame
        while True:
            head = self._head()
            depth = np.empty((HEIGHT, WIDTH), np.uint16)
            rgb = np.empty((HEIGHT, WIDTH, 3), np.uint8)
            if not (workers.read_into(self.proc.stdout, depth) and workers.read_into(self.proc.stdout, rgb)):
                raise self._died()
            if head["view"] == self._view:
                self.problem = head["problem"]
                accel = head["accel"]
                return Frame(depth=depth, rgb=rgb, accel=None if accel is None else tuple(accel),
                             tilt=head["tilt"], timestamp=head["t"])

    def set_view(self, view):
        if view != self._view:
            self._view = view
            try:
                self.proc.stdin.write(f"view {view}\n".encode())
                self.proc.stdin.flush()
            except OSError:
                pass                    # a dead worker shows at the next frame

    def close(self):
        from duplog import workers
        if self.proc is not None:
            workers.stop(self.proc, self._log, (self.proc.stdin, self.proc.stdout))
            self.proc = None


def _sim_worker(argv):
    """The simulator worker: frames of the view last asked for, on standard output, until it closes."""
    import json
    import select
    import sys

    from duplog.errors import DuplogError
    from duplog.sim import SimSource
    spec, view, fps = argv
    out = sys.stdout.buffer

    def send(head, *parts):
        out.write(json.dumps(head).encode() + b"\n")
        for p in parts:
            out.write(p)
        out.flush()

    fd = sys.stdin.fileno()
    try:
        try:
            src = SimSource.from_spec(spec, view=view, fps=float(fps))
        except DuplogError as exc:
            send({"error": str(exc), "kind": type(exc).__name__})
            return
        send({"ready": True})
        pending = b""
        while True:
            while select.select([fd], [], [], 0)[0]:
                data = os.read(fd, 4096)
                if not data:
                    return                      # the consumer closed: done
                pending += data
                *lines, pending = pending.split(b"\n")
                for line in lines:
                    word, _, arg = line.decode().partition(" ")
                    if word == "view":
                        src.view = arg
            try:
                f = src.frame()
            except DuplogError as exc:
                send({"error": str(exc), "kind": type(exc).__name__})
                return
            send({"view": src.view, "problem": src.problem, "t": f.timestamp,
                  "accel": None if f.accel is None else [int(a) for a in f.accel], "tilt": f.tilt},
                 f.depth.tobytes(), f.rgb.tobytes())
    except (BrokenPipeError, KeyboardInterrupt):
        return


def view_of(target):
    """The capture orientation a target cloud stands for: f, l, b or r (else f)."""
    return target if target in ("f", "l", "b", "r") else "f"


def open_source(settings, view=None, count=None, loop=False, fps=30.0, worker=False):
    """Open the source of ``settings`` (a CaptureSettings record, or a source string).

    ``view``: the orientation a simulator renders (default: from the
    settings' target); ``count``: a replay stops after that many frames, and
    a simulator in this process keeps up to KEEP_FRAMES of them between
    processes (a one-shot capture: the same frames again are read, not
    rendered; duplog.sim.kept); ``loop``: a replay starts again at its end;
    ``worker``: a simulator renders in a worker process (a Kinect and a
    replay always stream from one).
    """
    from duplog.settings import CaptureSettings
    if isinstance(settings, str):
        parse_source(settings)
        settings = CaptureSettings(source=settings)
    kind, arg = parse_source(settings.source)
    if kind == "sim":
        if worker:
            return SimulatorWorkerSource(settings, view or view_of(settings.target), fps)
        return SimulatorSource(settings, view or view_of(settings.target), fps,
                               keep=count is not None and count <= KEEP_FRAMES)
    if kind == "replay":
        return FreenectSource(replay=os.path.expanduser(arg), count=count, loop=loop)
    from duplog.kinect import usb
    usb.check_kinect(arg)
    return FreenectSource(index=arg, count=count)
