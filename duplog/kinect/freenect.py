"""libfreenect through ctypes: a live Kinect v1, or a fakenect recording replayed.

Why ctypes on ``libfreenect_sync`` and not the PyPI ``freenect`` wrapper: the
wrapper is Cython that must be compiled against libfreenect-dev (a compiler
and headers at install time) and links libfreenect by name, so it cannot be
pointed at Debian's fakenect library without LD_PRELOAD tricks.  ctypes needs
no build, and lets one code path load either library:

- live: ``libfreenect.so.0.5``, then ``libfreenect_sync.so.0.5``;
- replay: Debian's fakenect ``.../fakenect/libfreenect.so`` with RTLD_GLOBAL,
  then the real ``libfreenect.so.0.5`` by its full path with RTLD_GLOBAL (it
  has the same soname; loaded second it only supplies the one symbol fakenect
  lacks, ``freenect_camera_to_world``), then ``libfreenect_sync.so.0.5``.
  ``freenect_sync_get_depth`` / ``_get_video`` then replay ``$FAKENECT_PATH``.

What the libraries impose (libfreenect 0.5.3, fakenect.c and
libfreenect_sync.c), and how this module designs around it:

- fakenect reads FAKENECT_PATH once and walks INDEX.txt once: a process can
  replay one recording, one time.  A missing file makes it ``exit(1)``; the
  last line ends its thread, after which ``sync_get`` blocks for ever.
- libfreenect_sync keeps a background thread and hands out only the latest
  frame of each stream; a stream not yet started loses its frames.

A live Kinect's own factory registration (its zero-plane and registration
data, which libfreenect reads from the device when it opens it) is only
reachable through the full API: ``freenect_copy_registration``
(libfreenect_registration.h; libfreenect_sync keeps its device handle
private).  So before a live stream starts, the worker opens the camera with
``freenect_init`` / ``freenect_open_device``, copies the registration's
tables (raw -> mm, the depth -> RGB shift, the per-pixel table), closes it,
and sends them ahead of the frames; camera.FactoryRegistration applies them.
FREENECT_DEPTH_REGISTERED (mm depth aligned to RGB) is not used: it gives no
11-bit depth to record, and Debian 12's 0.5.3 fakenect aborts on any format
but FREENECT_DEPTH_11BIT (its freenect_find_depth_mode asserts it) and lacks
the registration functions, so recordings and replays keep a model.

So every stream (live or replay) runs in a worker process (``python -m
duplog.kinect.freenect``, started by :class:`FreenectStream`), with one reader
thread per stream (ctypes releases the GIL while ``sync_get`` waits).  The
parent validates a recording first (recording.check_recording) and sends the
worker the frame plan: which depth and video lines make each frame.  The
worker maps what it receives back onto INDEX lines by their timestamps,
pairs depth with video, and writes whole frames down a pipe; it reports
frames the library dropped instead of hanging.  The C libraries' printf's go
to a log file, never into the data pipe.

The worker imports no numpy; the parent builds arrays straight from the pipe.
"""

import ctypes
import json
import os
import queue
import struct
import subprocess
import sys
import tempfile
import threading
import time

from duplog import workers
from duplog.errors import DeviceError, NoKinectError, RecordingError, UsageError
from duplog.files import sweep_stale_dirs

WIDTH, HEIGHT = 640, 480
DEPTH_BYTES = WIDTH * HEIGHT * 2
VIDEO_BYTES = WIDTH * HEIGHT * 3
FREENECT_DEPTH_11BIT = 0
FREENECT_VIDEO_RGB = 0
BACKLOG = 32               # frames a stream may queue in the worker (about 1 s at 30 fps)

_LIB_DIRS = ("/usr/lib/x86_64-linux-gnu", "/usr/lib/aarch64-linux-gnu", "/usr/lib64",
             "/usr/lib", "/usr/local/lib")

# Pipe messages: a header, then for a frame the depth and video bytes.
HEAD = struct.Struct("<4sIIdhhhBxfI")     # magic, depth ts, video ts, time, accel, has, tilt, n
MAGIC_FRAME, MAGIC_END, MAGIC_ERROR, MAGIC_REG = b"FRM1", b"END1", b"ERR1", b"REG1"
FREENECT_DEVICE_CAMERA = 0x02      # freenect_device_flags (libfreenect.h)
_ERRORS = {0: DeviceError, 1: NoKinectError, 2: RecordingError}


def _find(name, sub=""):
    for d in _LIB_DIRS:
        p = os.path.join(d, sub, name)
        if os.path.exists(p):
            return p
    return None


def library_paths():
    """{'real', 'sync', 'fakenect'}: full paths of the libraries (None if absent).

    $DUPLOG_LIBFREENECT, $DUPLOG_LIBFREENECT_SYNC and $DUPLOG_FAKENECT_LIB
    override the search of the usual library directories.
    """
    env = os.environ.get
    return {
        "real": env("DUPLOG_LIBFREENECT") or _find("libfreenect.so.0.5"),
        "sync": env("DUPLOG_LIBFREENECT_SYNC") or _find("libfreenect_sync.so.0.5"),
        "fakenect": env("DUPLOG_FAKENECT_LIB") or _find("libfreenect.so", "fakenect"),
    }


_LOADED = None


def load_sync(replay_dir=None):
    """Load libfreenect_sync for this process: live, or replaying ``replay_dir``.

    Once per process (the libraries cannot be unloaded); a second call with
    another mode or recording is an error.  Returns the ctypes library.
    """
    global _LOADED
    key = ("replay", os.path.abspath(replay_dir)) if replay_dir else ("live",)
    if _LOADED is not None:
        if _LOADED[0] != key:
            raise DeviceError(
                "this process has libfreenect loaded for another stream already: "
                "replay each recording in its own process (FreenectStream does)")
        return _LOADED[1]
    paths = library_paths()
    missing = [k for k in ("real", "sync") + (("fakenect",) if replay_dir else ()) if not paths[k]]
    if missing:
        pkg = "libfreenect-bin" if missing == ["fakenect"] else "libfreenect0.5"
        raise DeviceError(
            f"libfreenect not found ({', '.join(missing)}): install it with "
            f"sudo apt-get install {pkg} (or run ./setup.sh install)")
    g = os.RTLD_GLOBAL
    try:
        if replay_dir:
            os.environ["FAKENECT_PATH"] = os.path.abspath(replay_dir)
            ctypes.CDLL(paths["fakenect"], mode=g)
        real = ctypes.CDLL(os.path.realpath(paths["real"]), mode=g)
        lib = ctypes.CDLL(paths["sync"], mode=g)
    except OSError as exc:
        raise DeviceError(f"cannot load libfreenect: {exc}") from None
    vp, u32p = ctypes.POINTER(ctypes.c_void_p), ctypes.POINTER(ctypes.c_uint32)
    for fn in (lib.freenect_sync_get_depth, lib.freenect_sync_get_video):
        fn.argtypes = [vp, u32p, ctypes.c_int, ctypes.c_int]
        fn.restype = ctypes.c_int
    lib.freenect_sync_get_tilt_state.argtypes = [vp, ctypes.c_int]
    lib.freenect_sync_set_tilt_degs.argtypes = [ctypes.c_int, ctypes.c_int]
    lib.freenect_sync_set_led.argtypes = [ctypes.c_int, ctypes.c_int]
    lib.freenect_sync_stop.argtypes = []
    lib.freenect_sync_stop.restype = None
    lib.real = real
    _LOADED = (key, lib)
    return lib


# --- a live Kinect's factory registration (libfreenect_registration.h) ---------

class _RegInfo(ctypes.Structure):
    """freenect_reg_info: 29 int32 of the device's registration polynomial."""
    _fields_ = [(n, ctypes.c_int32) for n in (
        "dx_center", "ax", "bx", "cx", "dx", "dx_start", "ay", "by", "cy", "dy", "dy_start",
        "dx_beta_start", "dy_beta_start", "rollout_blank", "rollout_size", "dx_beta_inc",
        "dy_beta_inc", "dxdx_start", "dxdy_start", "dydx_start", "dydy_start", "dxdxdx_start",
        "dydxdx_start", "dxdxdy_start", "dydxdy_start", "back_comp1", "dydydx_start",
        "back_comp2", "dydydy_start")]


class _RegPadInfo(ctypes.Structure):
    _fields_ = [("start_lines", ctypes.c_uint16), ("end_lines", ctypes.c_uint16),
                ("cropping_lines", ctypes.c_uint16)]


class _ZeroPlaneInfo(ctypes.Structure):
    _fields_ = [("dcmos_emitter_dist", ctypes.c_float), ("dcmos_rcmos_dist", ctypes.c_float),
                ("reference_distance", ctypes.c_float), ("reference_pixel_size", ctypes.c_float)]


class Registration(ctypes.Structure):
    """freenect_registration, returned by value by freenect_copy_registration."""
    _fields_ = [("reg_info", _RegInfo), ("reg_pad_info", _RegPadInfo),
                ("zero_plane_info", _ZeroPlaneInfo), ("const_shift", ctypes.c_double),
                ("raw_to_mm_shift", ctypes.POINTER(ctypes.c_uint16)),
                ("depth_to_rgb_shift", ctypes.POINTER(ctypes.c_int32)),
                ("registration_table", ctypes.POINTER(ctypes.c_int32))]


RAW_ENTRIES, MM_ENTRIES = 2048, 10000      # FREENECT_DEPTH_RAW_MAX_VALUE, FREENECT_DEPTH_MM_MAX_VALUE
REG_HEAD = struct.Struct("<H4f")            # start_lines, zero plane (4 floats)
REG_BYTES = REG_HEAD.size + RAW_ENTRIES * 2 + MM_ENTRIES * 4 + WIDTH * HEIGHT * 8


def copy_registration(lib, index):
    """The factory registration of Kinect ``index`` as bytes (REG_HEAD + tables), or (None, why).

    ``lib``: what load_sync returned (live).  Opens the camera with the full
    API, copies freenect_copy_registration's tables, closes it again.
    """
    real = lib.real
    vp = ctypes.c_void_p
    real.freenect_init.argtypes = [ctypes.POINTER(vp), vp]
    real.freenect_select_subdevices.argtypes = [vp, ctypes.c_int]
    real.freenect_select_subdevices.restype = None
    real.freenect_open_device.argtypes = [vp, ctypes.POINTER(vp), ctypes.c_int]
    real.freenect_copy_registration.argtypes = [vp]
    real.freenect_copy_registration.restype = Registration
    real.freenect_destroy_registration.argtypes = [ctypes.POINTER(Registration)]
    real.freenect_close_device.argtypes = [vp]
    real.freenect_shutdown.argtypes = [vp]
    ctx, dev = vp(), vp()
    if real.freenect_init(ctypes.byref(ctx), None) < 0:
        return None, "freenect_init failed"
    try:
        real.freenect_select_subdevices(ctx, FREENECT_DEVICE_CAMERA)
        if real.freenect_open_device(ctx, ctypes.byref(dev), index) < 0:
            return None, f"libfreenect could not open Kinect {index}'s camera"
        try:
            reg = real.freenect_copy_registration(dev)
            try:
                if not (reg.raw_to_mm_shift and reg.depth_to_rgb_shift and reg.registration_table):
                    return None, "libfreenect gave no registration tables"
                z = reg.zero_plane_info
                data = REG_HEAD.pack(reg.reg_pad_info.start_lines, z.dcmos_emitter_dist,
                                     z.dcmos_rcmos_dist, z.reference_distance, z.reference_pixel_size)
                data += ctypes.string_at(reg.raw_to_mm_shift, RAW_ENTRIES * 2)
                data += ctypes.string_at(reg.depth_to_rgb_shift, MM_ENTRIES * 4)
                data += ctypes.string_at(reg.registration_table, WIDTH * HEIGHT * 8)
            finally:
                real.freenect_destroy_registration(ctypes.byref(reg))
        finally:
            real.freenect_close_device(dev)
    finally:
        real.freenect_shutdown(ctx)
    if z.reference_pixel_size <= 0 or z.reference_distance <= 0:
        return None, "the Kinect reported no zero plane"
    return data, ""


def factory_registration(data):
    """REG_HEAD + tables (bytes) -> camera.FactoryRegistration."""
    import numpy as np

    from duplog.kinect.camera import FactoryRegistration
    start, *zero = REG_HEAD.unpack_from(data)
    o = REG_HEAD.size
    raw = np.frombuffer(data, "<u2", RAW_ENTRIES, o).astype(np.uint16)
    o += RAW_ENTRIES * 2
    shift = np.frombuffer(data, "<i4", MM_ENTRIES, o).astype(np.int32)
    o += MM_ENTRIES * 4
    table = np.frombuffer(data, "<i4", WIDTH * HEIGHT * 2, o).astype(np.int32).reshape(HEIGHT, WIDTH, 2)
    return FactoryRegistration(raw, shift, table, int(start), tuple(round(v, 6) for v in zero))


# --- the worker process -------------------------------------------------------

def _reader(lib, kind, index, out, stop):
    """Reader thread: sync_get one stream, put (timestamp, bytes, tilt state) in ``out``."""
    get = lib.freenect_sync_get_depth if kind == "d" else lib.freenect_sync_get_video
    fmt = FREENECT_DEPTH_11BIT if kind == "d" else FREENECT_VIDEO_RGB
    size = DEPTH_BYTES if kind == "d" else VIDEO_BYTES
    ptr, ts = ctypes.c_void_p(), ctypes.c_uint32()
    state = ctypes.c_void_p()
    while not stop.is_set():
        if get(ctypes.byref(ptr), ctypes.byref(ts), index, fmt) != 0:
            out.put_latest(("error", kind))
            return
        data = ctypes.string_at(ptr, size)
        tilt = None
        if kind == "d" and out.live and lib.freenect_sync_get_tilt_state(ctypes.byref(state), index) == 0:
            tilt = ctypes.string_at(state, 12)
        out.put_latest((ts.value, data, tilt))


class _Stream(queue.Queue):
    """The frames of one stream between its reader thread and the worker's main thread.

    Bounded (BACKLOG frames, about a second): when the consumer falls behind,
    the oldest frame goes, as a live Kinect drops frames nobody takes.
    """

    live = False

    def __init__(self, backlog=BACKLOG):
        super().__init__(maxsize=backlog)

    def put_latest(self, item):
        while True:
            try:
                self.put_nowait(item)
                return
            except queue.Full:
                try:
                    self.get_nowait()
                except queue.Empty:
                    pass


class _Writer:
    def __init__(self, fd):
        self.fd = fd

    def write(self, *parts):
        for part in parts:
            view = memoryview(part)
            while view:
                n = os.write(self.fd, view)
                view = view[n:]

    def frame(self, dts, vts, t, accel, tilt, depth, video):
        has = accel is not None
        ax, ay, az = accel if has else (0, 0, 0)
        tl = float("nan") if tilt is None else float(tilt)
        self.write(HEAD.pack(MAGIC_FRAME, dts, vts, t, ax, ay, az, has, tl, 0), depth, video)

    def registration(self, data, why=""):
        """The factory registration ahead of the frames: its bytes, or none and why."""
        if data is None:
            text = why.encode()
            self.write(HEAD.pack(MAGIC_REG, 0, 0, 0.0, 0, 0, 0, 0, 0.0, len(text)), text)
        else:
            self.write(HEAD.pack(MAGIC_REG, 1, 0, 0.0, 0, 0, 0, 0, 0.0, len(data)), data)

    def end(self, dropped):
        """The last message: frames dropped, and the worker's CPU seconds (all threads)."""
        t = os.times()
        self.write(HEAD.pack(MAGIC_END, 0, 0, t.user + t.system, 0, 0, 0, 0, 0.0, dropped))

    def error(self, code, message):
        text = message.encode()
        self.write(HEAD.pack(MAGIC_ERROR, code, 0, 0.0, 0, 0, 0, 0, 0.0, len(text)), text)


def _tilt_state(raw):
    ax, ay, az, half, _ = struct.unpack("<hhhbxi", raw)
    return (ax, ay, az), half / 2.0


# How long a stream waits for a frame: the first comes after the
# device (or the library standing in for it) has started its streams, which
# takes seconds on a loaded machine; later ones come at 30 fps.
FIRST_FRAME_TIMEOUT = 20.0
FRAME_TIMEOUT = 5.0


def _take(q, positions, cursor, timeout):
    """Next item of stream queue ``q`` mapped to its INDEX position, or None on timeout."""
    try:
        item = q.get(timeout=timeout)
    except queue.Empty:
        return None, cursor
    if item[0] == "error":
        return item, cursor
    ts = item[0]
    j = cursor
    while j < len(positions) and positions[j][1] != ts:
        j += 1
    if j == len(positions):      # unknown timestamp: take it as the next line
        j = min(cursor, len(positions) - 1)
    return (positions[j][0], item), j + 1


def _serve_replay(lib, plan, w):
    """Replay: emit the planned frames in order; skip those whose depth was dropped."""
    dq, vq = _Stream(plan.get("backlog", BACKLOG)), _Stream(plan.get("backlog", BACKLOG))
    stop = threading.Event()
    for kind, q in (("d", dq), ("r", vq)):
        threading.Thread(target=_reader, args=(lib, kind, 0, q, stop), daemon=True).start()
    dpos, vpos = plan["depth"], plan["video"]          # [[position, timestamp]]
    timeout = plan["timeout"]
    dcur = vcur = 0
    video = None                                        # (position, bytes, ts)
    dropped = 0
    pending_depth = None
    for f in plan["frames"]:
        want_d, want_v = f["d"], f["r"]
        # depth: pull until we reach the wanted line
        while pending_depth is None or pending_depth[0] < want_d:
            got, dcur = _take(dq, dpos, dcur, timeout if dcur else max(timeout, FIRST_FRAME_TIMEOUT))
            if got is None or got[0] == "error":
                w.end(dropped + sum(1 for g in plan["frames"] if g["d"] >= want_d))
                return
            pending_depth = (got[0], got[1])
        if pending_depth[0] > want_d:
            dropped += 1
            continue
        _, (dts, dbytes, _) = pending_depth
        pending_depth = None
        while video is None or video[0] < want_v:
            got, vcur = _take(vq, vpos, vcur, max(timeout, FIRST_FRAME_TIMEOUT) if video is None
                              else min(timeout, 1.0))
            if got is None or got[0] == "error":
                break
            video = (got[0], got[1][1], got[1][0])
        if video is None:
            w.end(dropped + 1)
            return
        w.frame(dts, video[2], f["time"], f.get("accel"), f.get("tilt"), dbytes, video[1])
    w.end(dropped)


def _serve_live(lib, index, count, w, stop_library=True):
    """Live: each depth frame with the latest video frame, until ``count`` or the pipe closes.

    ``stop_library``: end with freenect_sync_stop (stops the Kinect's streams;
    with fakenect it would wait out the staged tail line).
    """
    dq, vq = _Stream(), _Stream()
    dq.live = True
    stop = threading.Event()
    for kind, q in (("d", dq), ("r", vq)):
        threading.Thread(target=_reader, args=(lib, kind, index, q, stop), daemon=True).start()
    video = None
    n = 0
    try:
        while count is None or n < count:
            wait = FRAME_TIMEOUT if n else FIRST_FRAME_TIMEOUT
            try:
                item = dq.get(timeout=wait)
            except queue.Empty:
                w.error(0, f"the Kinect (index {index}) sent no depth frame for {wait:.0f} s: "
                           f"unplug it and plug it in again")
                return
            if item[0] == "error":
                w.error(1, f"libfreenect found no Kinect at index {index}: connect one "
                           f"(fnect --list shows what is on USB)")
                return
            while True:
                try:
                    v = vq.get(timeout=FIRST_FRAME_TIMEOUT if video is None else 0.0)
                except queue.Empty:
                    break
                if v[0] == "error":
                    break
                video = v
            if video is None:
                w.error(0, f"the Kinect (index {index}) sends depth but no video")
                return
            accel, tilt = _tilt_state(item[2]) if item[2] else (None, None)
            w.frame(item[0], video[0], time.time(), accel, tilt, item[1], video[1])
            n += 1
        w.end(0)
    finally:
        stop.set()
        if stop_library:
            lib.freenect_sync_stop()


def _worker_main(argv):
    """Entry of the worker: ``--fd N (--replay DIR | --live INDEX [--fakenect DIR]) [--count N]``.

    The replay plan comes on stdin.  ``--live`` with ``--fakenect`` serves a
    recording the way a live Kinect is served (tests of the live path).
    """
    args = dict(zip(argv[0::2], argv[1::2]))
    w = _Writer(int(args["--fd"]))
    try:
        replay = args.get("--replay")
        plan = json.loads(sys.stdin.read() or "{}")
        lib = load_sync(replay or args.get("--fakenect"))
        if replay:
            _serve_replay(lib, plan, w)
        else:
            index = int(args.get("--live", 0))
            if "--fakenect" in args:
                w.registration(None, "a fakenect replay carries no factory registration "
                                     "(Debian's 0.5.3 fakenect has no registration functions)")
            else:
                w.registration(*copy_registration(lib, index))
            count = int(args["--count"]) if "--count" in args else None
            if count == 0:
                w.end(0)
            else:
                _serve_live(lib, index, count, w, "--fakenect" not in args)
    except BrokenPipeError:
        pass
    except Exception as exc:      # reported to the parent as one line
        try:
            code = 2 if isinstance(exc, RecordingError) else 1 if isinstance(exc, NoKinectError) else 0
            w.error(code, str(exc))
        except OSError:
            pass
    sys.stdout.flush()
    os._exit(0)     # reader threads may sit in sync_get for ever


# --- the parent side ----------------------------------------------------------

PAD = 1            # staged lines before the recording's own (the lead-in)
LEAD_IN = 0.25     # s of silence before the first frame: both streams start meanwhile
TAIL = 5.0         # s the staged last line waits: the worker is gone before it ends


def replay_plan(directory, count=None):
    """The frame plan the worker needs, from a validated recording.

    Positions are those of the staged INDEX (see :func:`stage_recording`).
    """
    from duplog.kinect import recording
    entries = recording.check_recording(directory)
    pairing = recording.pair_entries(entries)
    info = recording.frame_info(os.fspath(directory), entries, pairing)
    frames = []
    for (i, j, _), (accel, tilt) in zip(pairing, info):
        frames.append({"d": i + PAD, "r": j + PAD, "time": entries[i].time, "accel": accel, "tilt": tilt})
    if count is not None:
        frames = frames[:count]
    gaps = [b.time - a.time for a, b in zip(entries, entries[1:])]
    return {
        "frames": frames,
        "depth": [[i + PAD, e.timestamp] for i, e in enumerate(entries) if e.kind == "d"],
        "video": [[i + PAD, e.timestamp] for i, e in enumerate(entries) if e.kind == "r"],
        "timeout": max([LEAD_IN] + gaps) + 3.0,
    }, entries


def stage_recording(directory, entries, stage):
    """Make ``stage`` a replayable view of recording ``directory`` for the worker.

    Symbolic links to the recording's files, and an INDEX.txt that adds one
    accelerometer line LEAD_IN s before the first line (so that fakenect drops
    no frame while the second stream starts) and one TAIL s after the last:
    fakenect frees its frame buffers when its index ends, under the feet of a
    reader still copying the last frame (a segfault, seen here), and its
    thread then leaves ``sync_get`` waiting for ever.
    """
    from duplog.kinect.recording import TILT_STATE
    directory = os.path.abspath(directory)
    for e in entries:
        link = os.path.join(stage, e.name)
        if not os.path.lexists(link):
            os.symlink(os.path.join(directory, e.name), link)
    first = entries[0].time - LEAD_IN
    first = first if first != 0 else -1e-6          # fakenect does not pace after time 0
    lead = f"a-{first:f}-0.dump"
    tail = f"a-{entries[-1].time + TAIL:f}-0.dump"
    for name in {lead, tail}:
        with open(os.path.join(stage, name), "wb") as fh:
            fh.write(TILT_STATE.pack(0, 0, 0, 0, 0))
    with open(os.path.join(stage, "INDEX.txt"), "w") as fh:
        fh.write("\n".join([lead] + [e.name for e in entries] + [tail]) + "\n")


_BOOT = "import sys; from duplog.kinect.freenect import _worker_main; _worker_main(sys.argv[1:])"
# Replay stages are $TMPDIR/duplog-replay-<pid>-<random>.
STAGE_PREFIX = "duplog-replay-"


class FreenectStream:
    """Frames from libfreenect in a worker process: a recording replayed, or a live Kinect.

    ``FreenectStream(replay=DIR)`` validates the recording and replays it
    through Debian's fakenect library at its recorded pace;
    ``FreenectStream(live=INDEX)`` streams Kinect number INDEX
    (``fakenect=DIR`` serves a recording that way instead: the live path's test).
    :meth:`read` returns the next camera.Frame, or None at the end (then
    :attr:`dropped` says how many recorded frames libfreenect did not deliver).
    """

    def __init__(self, replay=None, live=None, count=None, fakenect=None, backlog=BACKLOG):
        if (replay is None) == (live is None):
            raise UsageError("a FreenectStream takes exactly one of replay=DIR and live=INDEX")
        plan = None
        self._stage = None
        if replay is not None or fakenect is not None:
            plan, entries = replay_plan(replay if replay is not None else fakenect, count)
            # The stage names its maker's pid: a stage of a process that was
            # killed (and could not remove it) is removed here.
            sweep_stale_dirs(tempfile.gettempdir(), STAGE_PREFIX)
            self._stage = tempfile.mkdtemp(prefix=f"{STAGE_PREFIX}{os.getpid()}-")
            stage_recording(replay if replay is not None else fakenect, entries, self._stage)
            plan["backlog"] = int(backlog)
        self.source = f"replay:{replay}" if replay is not None else f"kinect:{live}"
        self.registration = None    # a live Kinect's camera.FactoryRegistration, once read
        self.registration_note = "" if live is not None else "a recording carries no factory registration"
        self.dropped = 0
        self.frames_read = 0
        self.ended = False
        self.worker_cpu = None      # CPU seconds the worker used, known at the end
        rfd, wfd = os.pipe()
        try:
            import fcntl
            fcntl.fcntl(wfd, 1031, 1 << 20)    # F_SETPIPE_SZ: room for most of a frame
        except OSError:
            pass
        args = ["--fd", str(wfd)]
        args += ["--replay", self._stage] if replay is not None else ["--live", str(int(live))]
        if fakenect is not None:
            args += ["--fakenect", self._stage]
        if count is not None:
            args += ["--count", str(int(count))]
        self._proc, self._log = workers.start(_BOOT, args, stdin=subprocess.PIPE, pass_fds=(wfd,))
        os.close(wfd)
        self._pipe = os.fdopen(rfd, "rb", buffering=0)
        self._proc.stdin.write(json.dumps(plan or {}).encode())
        self._proc.stdin.close()

    def _read_into(self, buf):
        return workers.read_into(self._pipe, buf)

    def _died(self):
        return DeviceError(f"the libfreenect worker of {self.source} stopped: "
                           f"{workers.last_words(self._proc, self._log)}; " + (
                               "check the Kinect's USB cable and power (tools/fnect --list), then "
                               "start again" if self.source.startswith("kinect") else "start again"))

    def read(self):
        """The next frame (camera.Frame), or None at the end of the stream."""
        import numpy as np

        from duplog.kinect.camera import Frame
        if self.ended:
            return None
        head = bytearray(HEAD.size)
        if not self._read_into(head):
            self.ended = True
            raise self._died()
        magic, dts, vts, t, ax, ay, az, has, tilt, n = HEAD.unpack(head)
        if magic == MAGIC_REG:
            data = bytearray(n)
            if not self._read_into(data):
                self.ended = True
                raise self._died()
            if dts == 1 and n == REG_BYTES:
                self.registration = factory_registration(bytes(data))
                self.registration_note = ""
            else:
                self.registration_note = data.decode(errors="replace") or "a malformed registration"
            return self.read()
        if magic == MAGIC_END:
            self.ended = True
            self.dropped = n
            self.worker_cpu = t
            return None
        if magic == MAGIC_ERROR:
            self.ended = True
            text = bytearray(n)
            self._read_into(text)
            raise _ERRORS.get(dts, DeviceError)(text.decode(errors="replace"))
        if magic != MAGIC_FRAME:
            self.ended = True
            raise DeviceError(f"the libfreenect worker of {self.source} sent garbage")
        depth = np.empty((HEIGHT, WIDTH), "<u2")
        rgb = np.empty((HEIGHT, WIDTH, 3), np.uint8)
        if not (self._read_into(depth) and self._read_into(rgb)):
            self.ended = True
            raise self._died()
        self.frames_read += 1
        return Frame(depth=depth.view(np.uint16), rgb=rgb,
                     accel=(ax, ay, az) if has else None,
                     tilt=None if tilt != tilt else float(tilt), timestamp=t,
                     registration=self.registration)

    def __iter__(self):
        while True:
            f = self.read()
            if f is None:
                return
            yield f

    def close(self):
        """Stop the worker (closing the pipe stops it; a stuck one is killed)."""
        if self._proc is None:
            return
        workers.stop(self._proc, self._log, (self._pipe,))
        if self._stage is not None:
            import shutil
            shutil.rmtree(self._stage, ignore_errors=True)
            self._stage = None
        self._proc = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def __del__(self):
        try:
            self.close()
        except Exception:
            pass


def read_factory_registration(index=0, fakenect=None):
    """A live Kinect's factory registration: (camera.FactoryRegistration or None, why not).

    Runs the worker without streaming (``fakenect=DIR``: Debian's fakenect
    standing in for the Kinect, which has none).
    """
    with FreenectStream(live=index, count=0, fakenect=fakenect) as s:
        s.read()
        return s.registration, s.registration_note


if __name__ == "__main__":
    _worker_main(sys.argv[1:])
