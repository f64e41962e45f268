"""The scan (thesis 7.2.4): four percepts -> the assembly representation, in-process.

The steps, each the library function of the tool that the thesis's batch file
pipes through:

* step I a, percepts: camera.Frame -> (xyz, rgb) in camera mm (duplog.capture.acquisition.percept; fnect);
* step I b, integration: f, l, b, r -> p1 (duplog.vision.integration.combine; pc);
* step II, segmentation: p1 -> bin facts (duplog.vision.segmentation.segment; filter);
* step III, block grouping: bins -> 2x2 blocks, s1 (duplog.logic; form | probfilter);
* step IV, assembly grouping: blocks -> d22/d24/d42, s2 (duplog.logic; form | probfilter);
  by default step III's equally probable groupings are judged by step IV
  (:func:`duplog.logic.joint.group_jointly`), where the thesis took the first.

:func:`run_steps` runs I b to IV on percepts; :func:`simulate_and_scan` renders
an assembly with the simulator first (the benchmark's and the demo's path);
:func:`read_replay` reads a ``--replay`` directory (layout in the README:
``front/ left/ back/ right/`` fakenect recordings, a capture-settings file,
optionally octree settings and a ``calibration/`` recording);
:func:`write_outputs` writes .ldr, .json and .ply on request.
"""

import functools
import os
import time
from dataclasses import dataclass, field

from duplog import steps
from duplog.errors import DuplogError, RecordingError, ReplaySourceError, UsageError
from duplog.grid import VIEW_NAMES, VIEWS

# Directory names of a --replay directory, by view.
VIEW_DIRS = {v: VIEW_NAMES[v] for v in VIEWS}     # f -> front, l -> left, b -> back, r -> right
CAPTURE_FILES = ("capture.toml", "capture.json")
OCTREE_FILES = ("octree.toml", "octree.json")
CALIBRATION_DIR = "calibration"
FRAMES_PER_VIEW = 1

# What the user does before each view of a live scan (the capture orientations, front first).
TURNS = {"f": "Put the assembly on the grid, its front towards the Kinect",
         "l": "Turn the assembly a quarter turn so that its left side faces the Kinect",
         "b": "Turn it another quarter so that its back faces the Kinect",
         "r": "Turn it another quarter so that its right side faces the Kinect"}
# Live: after the right side, the front comes round again.
TURN_BACK = "Turn it another quarter so that its front faces the Kinect again"


@dataclass
class ScanResult:
    """What a scan produced, step by step.

    percepts: view -> (xyz (n, 3) float32 camera mm, rgb (n, 3) uint8);
    cloud: (xyz (N, 3) float32 octree coordinates, rgb (N, 3) uint8), p1;
    bins: list of Bin (step II); blocks: list of d22 Block (step III, s1);
    assembly: list of Block (step IV, s2); capture: the CaptureSettings used;
    corrections: view -> integration.Correction; times: step -> seconds;
    evidence: the representation.Evidence from free space step III weighed,
    space: the vision.freespace.FreeSpace it came from (both None when not used).
    """

    percepts: dict
    cloud: tuple
    bins: list
    blocks: list
    assembly: list
    capture: object = None
    corrections: dict = field(default_factory=dict)
    times: dict = field(default_factory=dict)
    evidence: object = None
    space: object = None


# --- the steps ----------------------------------------------------------------

def frames_to_percepts(frames, threshold, registration="auto"):
    """view -> Frame (or list of Frames, averaged) -> view -> (xyz, rgb) in camera mm.

    registration: the capture settings' registration field.
    """
    from duplog.capture.acquisition import percept
    out = {}
    for v, f in frames.items():
        out[v] = percept(f if isinstance(f, (list, tuple)) else [f], threshold, registration=registration)
    return out


def run_steps(percepts, capture=None, octree=None, refine=True, joint=True, progress=None,
              free_space=True):
    """Steps I b to IV on percepts (view -> (xyz, rgb) camera mm); returns a ScanResult.

    duplog.steps.interpret, then duplog.steps.group.  ``joint``: break step
    III's ties by step IV (duplog.logic.group_jointly); without it, steps
    III and IV run one after the other as in the thesis.  ``free_space``:
    step III weighs the bins by what the depth rays saw of them
    (duplog.steps.free_space); without it every missing bin is a false
    negative, as in the thesis.  ``progress(text)``, if given, is told
    before each step.
    """
    from duplog.settings import CaptureSettings, OctreeSettings
    say = progress or (lambda text: None)
    capture = capture or CaptureSettings()
    octree = octree or OctreeSettings()
    times = {}
    it = steps.interpret(percepts, capture, octree, refine=refine, times=times, progress=say)
    space = evidence = None
    if free_space:
        space, evidence = steps.free_space(percepts, capture, octree, it, times=times, progress=say)
    say(f"steps III and IV: grouping {len(it.bins)} bins into blocks and the assembly (ProbLog)")
    blocks, assembly = steps.group(it.bins, joint, times, evidence)
    return ScanResult(percepts, it.cloud, it.bins, blocks, assembly, capture, it.corrections, times,
                      evidence, space)


# --- the simulated Kinect -----------------------------------------------------

def sim_options(level="default", seed=0, **changes):
    """Simulator options of a difficulty level: a preset name or a number.

    A preset ("clean", "default", "hard") is taken as it is.  A number scales
    the default preset's noise, light change and misplacement: 0 is an ideal
    sensor on a perfectly placed assembly, 1 the default (a real Kinect v1 in
    a lit room, turned by hand), 2 twice as noisy and twice as misplaced.
    """
    from duplog.sim import SimOptions
    if isinstance(level, str):
        return SimOptions.preset(level, seed=seed, **changes)
    base = SimOptions()
    scaled = {}
    for name in ("noise", "edge_jitter", "dropout", "light_jitter", "colour_variation",
                 "rgb_noise", "tilt_jitter", "position_jitter", "misplacement", "rotation"):
        scaled[name] = getattr(base, name) * float(level)
    return SimOptions(seed=seed, **{**scaled, **changes})


def simulated_capture(options, calibrate=True, frame=0):
    """The capture settings a user would have: calibrated on the simulator's calibration percept.

    With ``calibrate`` the automatic calibration (duplog.vision.calibration)
    estimates tilt and offsets from a percept of the grid with the reference
    brick, starting from the default settings; otherwise the simulator's true
    settings are used.
    """
    truth = options.true_capture_settings()
    if not calibrate:
        return truth
    from duplog.sim import simulate_calibration
    from duplog.settings import CaptureSettings
    return calibrate_frame(simulate_calibration(options, frame=frame), CaptureSettings())


def colour_pick_blocks(code):
    """The blocks a user puts on the grid to pick colour ``code``: a 2x2 and a 4x2 of it."""
    from duplog.representation import Block
    return [Block("d22", -3, -1, 0, code), Block("d42", 0, -2, 0, code)]


def simulated_colours(options, octree=None, force=False):
    """o1 after a user's colour calibration under ``options``' light (colorpick, thesis 7.2.3).

    For each qualitative colour, its colour_pick_blocks on the grid, one front
    percept, duplog.vision.colorpick: returns (OctreeSettings with the picked
    colours and spreads, {code: why it was refused}).  A refused pick is
    taken with ``force``, else the colour stays as it was.
    """
    from duplog.capture.acquisition import percept
    from duplog.grid import COLOURS
    from duplog.settings import OctreeSettings
    from duplog.sim import Simulator
    from duplog.vision.colorpick import ColourPickError, pick_colour, store_colour
    octree = octree or OctreeSettings()
    capture = options.true_capture_settings()
    refused = {}
    for code in COLOURS:
        frame = Simulator(colour_pick_blocks(code), options).render("f", placement=False)
        xyz, rgb = percept([frame], capture.threshold, registration=capture.registration)
        try:
            pick = pick_colour(xyz, rgb, capture, octree, code=code, force=force)
        except ColourPickError as exc:
            refused[code] = str(exc)
            continue
        if pick.forced:
            refused[code] = pick.forced
        octree = store_colour(octree, code, pick.rgb, pick.spread)
    return octree, refused


# Calibrations kept per user (duplog.files.kept_directory), at most this many.
KEPT_CALIBRATIONS = 64
# The modules a calibration is computed with (its key covers their source).
_CALIBRATION_CODE = ("vision/calibration.py", "capture/acquisition.py", "kinect/camera.py", "cloud.py",
                     "grid.py", "settings.py", "errors.py")


@functools.lru_cache(maxsize=1)
def _calibration_code():
    import numpy as np

    from duplog.files import digest_files
    root = os.path.dirname(os.path.abspath(__file__))
    return digest_files([os.path.join(root, p) for p in _CALIBRATION_CODE], "calibration-1", np.__version__)


def calibrate_frame(frame, capture):
    """Capture settings with tilt and offsets calibrated on one Frame of the reference brick.

    The answer is a function of the frame, ``capture`` and the code that
    calibrates, and is kept per user under a digest of all three
    (``calibrations/`` of the cache directory, as duplog.sim.kept keeps
    frames): a recording's calibration/ percept is calibrated once.
    """
    import hashlib
    import json

    from duplog.files import kept_directory, read_kept, write_kept
    from duplog.settings import CaptureSettings
    # A live Kinect's frame carries its factory registration: not in the key, so not kept.
    d = kept_directory("calibrations") if getattr(frame, "registration", None) is None else None
    if d:
        h = hashlib.sha256(_calibration_code().encode())
        h.update(json.dumps(capture.to_dict(), sort_keys=True).encode())
        h.update(frame.depth.tobytes())
        h.update(frame.rgb.tobytes())
        name = h.hexdigest()[:40] + ".json"
        data = read_kept(d, name, 1 << 16)
        if data is not None:
            try:
                return CaptureSettings.from_dict(json.loads(data))
            except (ValueError, TypeError, DuplogError):
                pass                            # not a whole record: calibrate again
    from duplog.vision.calibration import calibrate
    from duplog.capture.acquisition import percept
    xyz, rgb = percept([frame], capture.threshold, registration=capture.registration)
    cap = calibrate(xyz, rgb, capture)
    if d:
        write_kept(d, name, [json.dumps(cap.to_dict()).encode()], KEPT_CALIBRATIONS)
    return cap


def simulate_and_scan(blocks, seed=0, level="default", calibrate=True, refine=True,
                      octree=None, options=None):
    """Render an assembly from four sides with the simulator, then run the steps.

    Returns the ScanResult; its ``times`` include the simulation.
    """
    from duplog.sim import Simulator
    options = options or sim_options(level, seed=seed)
    t = time.perf_counter()
    capture = simulated_capture(options, calibrate)
    frames = Simulator(blocks, options).scan()
    percepts = frames_to_percepts(frames, capture.threshold, capture.registration)
    sim_time = steps.lap(t)
    result = run_steps(percepts, capture, octree, refine=refine)
    result.times = {"I a simulation": sim_time, **result.times}
    return result


# --- replay directories ---------------------------------------------------------

@dataclass
class Replay:
    """A --replay directory: recordings by view, settings, optional calibration."""

    directory: str
    views: dict                 # view -> recording directory
    capture: object             # CaptureSettings
    octree: object = None       # OctreeSettings or None
    calibration: str = None     # recording directory of the calibration percept, or None


def _first(directory, names):
    for n in names:
        p = os.path.join(directory, n)
        if os.path.exists(p):
            return p
    return None


def read_replay(directory):
    """Check a recorded scan's directory and read its settings; returns a Replay.

    RecordingError when the directory, a view's recording or the capture
    settings are missing, or a recording is incomplete.
    """
    from duplog.kinect.recording import check_recording
    from duplog.settings import CaptureSettings, OctreeSettings, load_settings
    if not os.path.isdir(directory):
        raise RecordingError(f"no such directory {directory}: a recorded scan is a directory "
                             f"holding front/ left/ back/ right/ recordings and capture.toml")
    views = {}
    missing = []
    for v, name in VIEW_DIRS.items():
        d = os.path.join(directory, name)
        if os.path.isdir(d):
            views[v] = d
        else:
            missing.append(name + "/")
    if missing:
        raise RecordingError(
            f"{directory} lacks {', '.join(missing)}: a recorded scan holds the fakenect "
            f"recordings front/ left/ back/ right/, one per view")
    for d in views.values():
        check_recording(d)
    cap = _first(directory, CAPTURE_FILES)
    if cap is None:
        raise RecordingError(
            f"{directory} has no capture settings: save f1 there as capture.toml "
            f"(the tilt and offsets the recordings were made with)")
    capture = load_settings(cap, CaptureSettings)
    if capture.registration == "factory":
        raise RecordingError(
            f"{cap} asks for registration = factory, which a recording cannot give (it holds no "
            f"Kinect's factory tables): set registration = kinect (or auto) there")
    octp = _first(directory, OCTREE_FILES)
    octree = load_settings(octp, OctreeSettings) if octp else None
    cal = os.path.join(directory, CALIBRATION_DIR)
    calibration = cal if os.path.isdir(cal) else None
    if calibration:
        check_recording(calibration)
    return Replay(directory, views, capture, octree, calibration)


def replay_frames(recording, count=FRAMES_PER_VIEW):
    """The first ``count`` frames of a fakenect recording, read directly (the frames fakenect gives first)."""
    from duplog.kinect.recording import read_recording
    got = read_recording(recording, count)
    if not got:
        raise RecordingError(f"recording {recording} holds no frames: record it again")
    if len(got) < count:
        raise UsageError(f"recording {recording} holds {len(got)} frames, not {count}: "
                         f"average fewer (--frames {len(got)})")
    return got


def replay_percepts(rep, frames=FRAMES_PER_VIEW, calibrate=True, progress=None):
    """A Replay's percepts and capture settings: (CaptureSettings, view -> (xyz, rgb)).

    With a calibration/ recording (and ``calibrate``) tilt and offsets are
    estimated from its first frame (duplog.vision.calibration) before the views are read.
    ``progress(text)``, if given, is told before each recording is read.
    """
    say = progress or (lambda text: None)
    capture = rep.capture
    reads = ([CALIBRATION_DIR] if calibrate and rep.calibration else []) + [VIEW_DIRS[v] for v in rep.views]
    if calibrate and rep.calibration:
        say(f"reading {CALIBRATION_DIR}/ (1 of {len(reads)}) and calibrating on it")
        [f] = replay_frames(rep.calibration, 1)
        capture = calibrate_frame(f, capture)
    frames_by_view = {}
    for v, d in rep.views.items():
        say(f"reading {VIEW_DIRS[v]}/ ({reads.index(VIEW_DIRS[v]) + 1} of {len(reads)})")
        frames_by_view[v] = replay_frames(d, frames)
    return capture, frames_to_percepts(frames_by_view, capture.threshold, capture.registration)


def write_replay(directory, blocks, options, frames=1, calibration=True):
    """Write a --replay directory of a simulated scan (recordings, capture.toml, calibration/)."""
    from duplog.kinect.recording import write_recording
    from duplog.sim import Simulator, simulate_calibration
    from duplog.settings import CaptureSettings, save_settings
    os.makedirs(directory, exist_ok=True)
    sim = Simulator(blocks, options)
    for v, name in VIEW_DIRS.items():
        write_recording(os.path.join(directory, name), [sim.render(v, i) for i in range(frames)])
    if calibration:
        write_recording(os.path.join(directory, CALIBRATION_DIR), [simulate_calibration(options)])
        capture = CaptureSettings()          # as shipped: calibration/ corrects it
    else:
        capture = options.true_capture_settings()
    save_settings(capture, os.path.join(directory, "capture.toml"))
    return directory


# --- through the register -------------------------------------------------------

def capture_views(reg, capture="f1", frames=None, prompt=None, views=VIEWS, settings=None):
    """Step I a through the register: one percept per view into clouds f, l, b, r.

    The source is the one in capture settings ``capture`` (or in the
    CaptureSettings record ``settings``, which is then used instead of
    ``capture``'s).  For a live Kinect, ``prompt(view)`` is called before
    each view (to tell the user to turn the assembly and wait for Enter); the
    simulator renders each view itself.  A ``replay:DIR`` source, one
    recording, is refused (ReplaySourceError): a recorded scan is a directory
    of four (:func:`read_replay`).  Returns view -> number of points.
    """
    from duplog.capture.acquisition import capture_percept
    from duplog.capture.sources import parse_source
    if settings is None:
        with reg.settings(capture, "capture") as h:
            settings = h.read()
    s = settings
    kind, arg = parse_source(s.source)
    if kind == "replay":
        raise ReplaySourceError(
            f"capture settings {capture} replay one recording ({s.source}): a scan takes four "
            f"views, a recorded scan is a directory holding front/ left/ back/ right/")
    if kind == "kinect":
        from duplog.kinect import usb
        usb.check_kinect(arg)        # before the user is asked to turn anything
    counts = {}
    for v in views:
        if kind == "kinect" and prompt is not None:
            prompt(v)
        counts[v] = capture_percept(reg, capture, into=v, frames=frames, settings=s)
    return counts


def write_percepts(reg, percepts):
    """Write percepts (view -> (xyz, rgb)) into the register's clouds f, l, b, r."""
    for v, (xyz, rgb) in percepts.items():
        h = reg.cloud(v)
        try:
            h.write(xyz, rgb)
        finally:
            h.close()


def steps_through_register(reg, capture="f1", octree="o1", cloud="p1", blocks="s1",
                           assembly="s2", refine=True, views=VIEWS, joint=True, free_space=True,
                           capture_settings=None, octree_settings=None, progress=None):
    """Steps I b to IV on the register's percepts, writing p1, o1's annex, s1 and s2.

    The settings are those of ``capture`` and ``octree`` in the register, or
    the records ``capture_settings`` / ``octree_settings`` when given (a
    replay's own: the register's settings are never written).  Returns the
    ScanResult (``joint``, ``free_space``: as run_steps).  Everything is
    computed before anything is written, so a step that fails leaves the
    register as it was.
    """
    cap = capture_settings
    if cap is None:
        with reg.settings(capture, "capture") as hc:
            cap = hc.read()
    with reg.settings(octree, "octree") as ho:
        octs = octree_settings or ho.read()
        # Open every target first: a missing structure fails before any work.
        with reg.cloud(cloud) as p, reg.string(blocks) as s1, reg.string(assembly) as s2:
            result = run_steps(steps.read_views(reg, views), cap, octs, refine=refine, joint=joint,
                               free_space=free_space, progress=progress)
            steps.write_interpretation([p, s1, s2], ho, result.cloud, result.bins, result.blocks,
                                       result.assembly)
    return result


def replay_into_register(reg, replay, frames=FRAMES_PER_VIEW, calibrate=True, progress=None):
    """A recorded scan's percepts into the register's clouds f, l, b, r.

    ``replay``: a Replay (:func:`read_replay`) or its directory.  The
    register's settings are left as they are: returns the CaptureSettings to
    scan the percepts with (the directory's own, calibrated on its
    calibration/ recording when it has one); its octree settings, if any,
    are ``Replay.octree``.
    """
    rep = replay if isinstance(replay, Replay) else read_replay(replay)
    cap, percepts = replay_percepts(rep, frames, calibrate, progress)
    write_percepts(reg, percepts)
    return cap


# --- outputs ------------------------------------------------------------------

def write_outputs(result, ldr=None, json_path=None, ply=None, octree_coords=False):
    """Write the assembly as LDraw and JSON (form's formats), and the combined cloud p1 as PLY.

    The PLY holds model mm, or with ``octree_coords`` octree coordinates as p1
    does; its header says which (duplog.formats.pointcloud).
    """
    written = []
    if ldr:
        from duplog.formats.ldraw import to_ldr
        _write_text(ldr, to_ldr(result.assembly, name=os.path.basename(ldr)))
        written.append(ldr)
    if json_path:
        from duplog.formats.facts_json import to_json
        _write_text(json_path, to_json(result.assembly))
        written.append(json_path)
    if ply:
        from duplog.formats.pointcloud import export_cloud
        export_cloud(ply, *result.cloud, "octree", octree_coords=octree_coords)
        written.append(ply)
    return written


def _write_text(path, text):
    from duplog.files import write_atomic
    write_atomic(path, text)
