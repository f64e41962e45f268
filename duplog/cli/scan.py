"""scan: one command from four views to the assembly representation (thesis 7.2.4).

  scan [--capture f1] [--octree o1]        capture front, left, back, right from
                                           the source in f1 (a live Kinect asks you
                                           to turn the assembly before each view),
                                           run steps I to IV into p1, s1 and s2 and
                                           print the assembly representation
  scan --replay DIR                        the same from a recorded scan: DIR holds
                                           front/ left/ back/ right/ fakenect
                                           recordings and capture.toml (optionally
                                           octree.toml and calibration/), scanned with
                                           DIR's own settings: f1 and o1 stay as they are
  scan --demo                              start a register if none runs, create the
                                           default structures, calibrate f1 (unless it is
                                           your own: a Kinect, ...), scan the built-in demo
                                           assembly with the simulated Kinect, print
                                           the result beside the truth (exit 1 if
                                           they differ)
  --ldr FILE --json FILE --ply FILE        also write the assembly as LDraw and JSON
                                           (duplog-assembly, README), and the combined
                                           cloud p1 as PLY in model mm (--octree-coords:
                                           as p1 holds it, y times dx/dy)
  --first-grouping                         take step III's first optimum (the thesis);
                                           by default step IV judges step III's ties
  --no-free-space                          step III on the bins alone (the thesis): no
                                           evidence from the depth rays (faster, less
                                           accurate on partly hidden blocks)

  scan --live [--source SRC]               interpret continuously while the source
                                           streams: the views taken so far and the
                                           newest frames of the view in front; p1, o1's
                                           annex, s1 and s2 rewritten at each change,
                                           the changes printed ("+ d22(3,3,0,g)");
                                           Enter takes the view in front (at a terminal)
  scan --take [VIEW]                       from another console: the live scan takes
                                           the view in front (as VIEW)
  scan --stop                              end the live scan (as fnect -s f1)
  --frames N --hold N --rate R --count N   live: frames averaged, interpretations a
                                           change must hold, interpretations a second
                                           at most, stop after N frames

The register is --register NAME, else $DUPLOG_REGISTER, else "default".
"""

import os
import sys

from duplog.cli import ArgumentParser, add_register_option, check_output, run
from duplog.errors import about, advice


def say(text):
    print(f"scan: {text}", file=sys.stderr, flush=True)


def prompt(view):
    from duplog.scan import TURNS
    say(f"{TURNS[view]}, then press Enter.")
    if sys.stdin.readline() == "":
        from duplog.errors import UsageError
        raise UsageError("standard input closed before all four views were captured: "
                         "run scan at a terminal, or scan a recording with --replay DIR")


def side_by_side(truth, scanned):
    """Lines: the truth's facts beside the scan's, marking the differences."""
    from duplog.representation import in_order
    t = in_order(truth)
    s = set(scanned)
    extra = in_order(b for b in scanned if b not in set(truth))
    lines = [f"{'truth':<22}scanned"]
    for b in t:
        lines.append(f"{b.fact():<22}{b.fact() if b in s else '-- missing'}")
    for b in extra:
        lines.append(f"{'-- not in truth':<22}{b.fact()}")
    return lines


def main(argv):
    p = ArgumentParser(prog="scan", description="One command from four views to the assembly representation.",
                       epilog="See README.md, section Scanning.")
    add_register_option(p)
    g = p.add_mutually_exclusive_group()
    g.add_argument("--replay", metavar="DIR", help="scan a recorded scan directory")
    g.add_argument("--demo", action="store_true", help="scan the built-in demo assembly (simulated)")
    g.add_argument("--live", action="store_true", help="interpret continuously while the source streams")
    g.add_argument("--take", nargs="?", const="", metavar="VIEW",
                   help="the live scan takes the view in front (as VIEW: f, l, b, r)")
    g.add_argument("--stop", action="store_true", help="end the live scan")
    p.add_argument("--capture", default="f1", metavar="NAME", help="capture settings (default f1)")
    p.add_argument("--octree", default="o1", metavar="NAME", help="octree settings (default o1)")
    p.add_argument("--source", metavar="SRC", help="live: this source instead of the capture settings'")
    p.add_argument("--frames", type=int, metavar="N",
                   help="frames averaged per view (live: the window of the view in front, default 3)")
    p.add_argument("--hold", type=int, metavar="N",
                   help="live: interpretations in a row a bin must be seen or missed (default 2)")
    p.add_argument("--rate", type=float, metavar="R", help="live: interpretations a second at most (10)")
    p.add_argument("--count", type=int, metavar="N", help="live: stop after N frames of the source")
    p.add_argument("--no-refine", action="store_true", help="do not refine each view's turn and shift")
    p.add_argument("--first-grouping", action="store_true",
                   help="take step III's first optimum as the thesis did (no joint tie-break)")
    p.add_argument("--no-free-space", action="store_true",
                   help="step III on the bins alone, as the thesis: no evidence from free space")
    p.add_argument("--ldr", metavar="FILE", help="write the assembly as LDraw (.ldr)")
    p.add_argument("--json", metavar="FILE", help="write the assembly as JSON")
    p.add_argument("--ply", metavar="FILE", help="write the combined cloud p1 as PLY (model mm)")
    p.add_argument("--octree-coords", action="store_true",
                   help="with --ply: write octree coordinates (y times dx/dy), as p1 holds them")
    a = p.parse_args(argv)
    if a.frames is not None and not 1 <= a.frames <= 300:
        p.error(f"--frames {a.frames}: average 1 to 300 frames")
    if a.octree_coords and not a.ply:
        p.error("--octree-coords goes with --ply FILE")
    live_only = [f for f, v in (("--source", a.source), ("--hold", a.hold), ("--rate", a.rate),
                                ("--count", a.count)) if v is not None]
    if live_only and not a.live:
        p.error(f"{live_only[0]} goes with --live")
    if a.live or a.take is not None or a.stop:
        outputs = [f for f, v in (("--ldr", a.ldr), ("--json", a.json), ("--ply", a.ply)) if v]
        if outputs:
            p.error(f"{outputs[0]} goes with a scan of four views, not with --live, --take or --stop")
        return live_main(p, a)
    for flag, path, ext in (("--ldr", a.ldr, None), ("--json", a.json, None), ("--ply", a.ply, ".ply")):
        if path is not None:
            check_output(flag, path, ext)
    if a.ldr:
        from duplog.formats.ldraw import check_model_name
        check_model_name(os.path.basename(a.ldr))       # the model's name inside the file

    from duplog import scan
    from duplog.register import Register
    from duplog.register.paths import register_name
    name = register_name(a.register)
    rep = None
    if a.replay:
        with about("--replay"):
            rep = scan.read_replay(a.replay)
    if a.demo:
        reg = demo_register(name)
    else:
        reg = Register.attach(name)
    capture, octree = None, None          # None: the register's (a.capture, a.octree)
    if a.demo:
        capture = demo_capture(reg, a.capture)
    if rep is not None:
        capture = scan.replay_into_register(reg, rep, frames=a.frames or scan.FRAMES_PER_VIEW,
                                            progress=say)
        octree = rep.octree
        say(f"scanning with {a.replay}'s own settings: {replay_settings(rep, capture, a.octree)}; "
            f"{a.capture}{'' if rep.octree is None else ' and ' + a.octree} left as "
            f"{'it was' if rep.octree is None else 'they were'}")
    else:
        from duplog.errors import ReplaySourceError
        with advice("scan a recorded scan with scan --replay DIR", ReplaySourceError):
            scan.capture_views(reg, a.capture, frames=a.frames, prompt=prompt, settings=capture)
    result = scan.steps_through_register(reg, a.capture, a.octree, refine=not a.no_refine,
                                         joint=not a.first_grouping, free_space=not a.no_free_space,
                                         capture_settings=capture,
                                         octree_settings=octree,
                                         progress=say)
    scan.write_outputs(result, ldr=a.ldr, json_path=a.json, ply=a.ply,
                       octree_coords=a.octree_coords)
    from duplog.representation import format_facts
    if not a.demo:
        sys.stdout.write(format_facts(result.assembly))
        return 0
    from duplog.sim.demo import demo_blocks
    from duplog.evaluation.score import score
    truth = demo_blocks()
    s = score(truth, result.assembly)
    print("\n".join(side_by_side(truth, result.assembly)))
    print()
    print("\n".join(s.describe()))
    print(f"(register {reg.name!r}: p1, s1 and s2 hold the scan; stop it with tools/datalab --stop)")
    return 0 if s.exact else 1


def live_main(p, a):
    """scan --live, --take and --stop."""
    from duplog.register import Register
    reg = Register.attach(a.register)
    if a.stop:
        from duplog.capture.acquisition import stop_capture
        if not stop_capture(reg, a.capture, on_finishing=lambda pid: say(
                f"the live scan with {a.capture} (pid {pid}) is finishing the grouping under way: "
                f"waiting for it")):
            say(f"no live scan was running with {a.capture}")
        return 0
    from duplog import live
    if a.take is not None:
        if a.frames is not None or a.first_grouping or a.no_refine or a.no_free_space:
            p.error("--take takes only a view (and --capture): the live scan's options are its own")
        st = live.request_take(reg, a.capture, a.take or None)
        view, _, points = st["took"].partition(":")
        say(f"the live scan took {view} ({points} points). {turn(st['view'], view)}, "
            f"then tools/scan --take")
        return 0
    if a.source is not None:
        from duplog.capture.sources import check_source
        from duplog.errors import NoKinectError
        with about("--source"), advice("fnect --list shows the Kinects on USB", NoKinectError):
            check_source(a.source)
    at_terminal = _is_terminal(sys.stdin)
    enter = "press Enter" if at_terminal else "tools/scan --take"

    def on_take(view, points, front):
        say(f"took {view} ({points} points). {turn(front, view)}, then {enter}.")

    def on_update(u):
        if u.number > 1 and not (u.added or u.removed):
            return
        print(f"update {u.number} at {u.seconds:.1f} s, views {' '.join(u.views) or '-'} "
              f"({u.front} in front): {len(u.assembly)} blocks", flush=True)
        for b in u.added:
            print(f"+ {b.fact()[:-1]}")
        for b in u.removed:
            print(f"- {b.fact()[:-1]}")
        print("now: " + (" ".join(b.fact() for b in u.assembly) or "(no blocks)"), flush=True)

    def on_start(source):               # the source is open and the capture settings are ours
        if at_terminal:
            say(f"live with {source}: the front faces the camera; press Enter to take the view in "
                f"front (or tools/scan --take from another console); Ctrl-C or tools/scan --stop ends")
            import threading
            threading.Thread(target=_read_enters, args=(scan,), daemon=True).start()
        else:
            say(f"live with {source}: interpreting the view in front of the camera (f); "
                f"tools/scan --take takes a view, tools/scan --stop ends")

    scan = live.LiveScan(reg, a.capture, a.octree, source=a.source,
                         window=live.WINDOW if a.frames is None else a.frames,
                         hold=live.HOLD if a.hold is None else a.hold,
                         rate=live.RATE if a.rate is None else a.rate, count=a.count, refine=not a.no_refine,
                         joint=not a.first_grouping, free_space=not a.no_free_space,
                         on_start=on_start, on_update=on_update,
                         on_take=on_take,
                         on_problem=lambda text: say(f"live: {text}"))
    s = scan.run()
    rate = s.interpretations / s.seconds if s.seconds else 0.0
    kept = ("s1 and s2 hold the last" if s.updates else
            "no update: p1, s1 and s2 are as they were")
    say(f"live: {s.reason} after {s.interpretations} interpretations in {s.seconds:.1f} s "
        f"({rate:.1f} a second), {s.updates} updates; {kept}")
    return 0


def turn(front, taken):
    """The instruction that brings view ``front`` before the camera after ``taken`` was taken."""
    from duplog.scan import TURN_BACK, TURNS
    return TURN_BACK if front == "f" and taken == "r" else TURNS[front]


def _is_terminal(stream):
    try:
        return stream is not None and stream.isatty()
    except (ValueError, OSError):
        return False


def _read_enters(scan):
    """Each line on a terminal's standard input takes the view in front."""
    try:
        for _ in sys.stdin:
            scan.take()
    except (ValueError, OSError):
        pass


def calibration_text(cap):
    return f"tilt {cap.tilt:.2f} deg, ox {cap.ox:.1f}, oy {cap.oy:.1f}, oz {cap.oz:.1f} mm"


def replay_settings(rep, capture, octree):
    """What a replay is scanned with, in words (``octree``: the register's, when it has none)."""
    from duplog.scan import CALIBRATION_DIR
    how = (f"calibrated on {CALIBRATION_DIR}/" if rep.calibration else "as recorded")
    return (f"capture settings {calibration_text(capture)} ({how}) and "
            + ("its octree settings" if rep.octree is not None else f"{octree}'s octree settings"))


def demo_capture(reg, capture):
    """The demo's capture settings: sim:demo, calibrated on the simulated reference brick (7.2.1).

    They go into ``capture`` (f1) only when it is the demo's (its source the
    simulated demo, as the defaults make it); a user's own (a Kinect, a
    recording, another assembly) is kept, and the demo scans with its own.
    """
    from duplog.capture.sources import parse_source
    from duplog.sim import kept
    from duplog.scan import calibrate_frame
    from duplog.settings import CaptureSettings
    cap = calibrate_frame(kept.calibration(), CaptureSettings(source="sim:demo"))
    h = reg.settings(capture, "capture")
    try:
        mine = h.read()
        kind, arg = parse_source(mine.source)
        if kind == "sim" and arg.split(";")[0] in ("", "demo"):
            h.write(cap)
            say(f"calibrated {capture} on the simulated reference brick: {calibration_text(cap)}")
        else:
            say(f"kept {capture} as it is (source {mine.source}); the demo scans with its own "
                f"settings, calibrated on the simulated reference brick: {calibration_text(cap)}")
    finally:
        h.close()
    return cap


def demo_register(name):
    """Start the register unless it runs, and create the default structures it lacks."""
    from duplog.register.defaults import start_with_defaults
    reg, started, report = start_with_defaults(name)
    say(f"register {reg.name!r} {'started' if started else 'is running'}: {report.summary()}")
    return reg


if __name__ == "__main__":
    run(main)
