"""Steps I b to IV, run one way for the tools, the scan, the live scan and the studio.

The steps themselves, on records and arrays:

* :func:`interpret` - steps I b and II on percepts (integration.combine,
  segmentation.segment): the cloud and its bins; what a scan, a replay and
  every live interpretation run;
* :func:`group` - steps III and IV on bins (logic.group_jointly, or the
  thesis's one after the other); the scan's and the live scan's worker's;
* :func:`write_interpretation` - one interpretation into the register: p1,
  the octree's annex, s1, s2 (s2 last).

The tools' jobs through the register: read the structures, run the step,
write the result.  One function per job, each what a console tool does
between parsing its arguments and printing (the tool prints the outcome;
the studio shows it):

* :func:`combine_views` - ``pc combine``: views f, l, b, r -> p1 (step I b);
* :func:`filter_cloud` - ``filter p1 o1``: p1 -> bin facts, into o1's annex (step II);
* :func:`group_blocks_into` - the pipe ``form | probfilter kb/block_grouping.pl | str
  --set s1 -`` on the latest bins (o1's annex): step III into s1;
* :func:`group_assembly_into` - ``str --get s1 | form | probfilter
  kb/assembly_grouping.pl | str --set s2 -``: step IV into s2;
* :func:`explain` - what ``probfilter --explain K`` adds to either pipe;
* :func:`calibrate_capture` - ``calibrate f f1``; :func:`pick_colour_into` - ``colorpick f o1 r``.

Each returns an :class:`Outcome`: ``lines`` as the tool prints them on
standard output, ``warnings`` as one line each without the tool's name, and
``value``, what was computed.  Nothing is written when a step fails.
"""

import time
from dataclasses import dataclass, field

from duplog.errors import EmptyCloudError, MissingViewError, UsageError, VisionError
from duplog.grid import COLOUR_NAMES, VIEWS, check_view


@dataclass
class Outcome:
    """What a job did: ``lines`` (stdout), ``warnings`` (one line each), ``value`` (the result)."""

    lines: list = field(default_factory=list)
    warnings: list = field(default_factory=list)
    value: object = None


# --- the steps on records and arrays --------------------------------------------

@dataclass
class Interpretation:
    """Steps I b and II of percepts (:func:`interpret`).

    cloud: (xyz (N, 3) float32 octree coordinates, rgb (N, 3) uint8), or
    None when no view was left; bins: list of Bin by step II's thresholds;
    kept: the bins with a share of t_minpoints (``stay``; the live scan's
    BinHold), else ``bins``; views: the views combined, in f, l, b, r order;
    problem: why a view was left out, or None; corrections: view ->
    integration.Correction.
    """

    cloud: tuple
    bins: list
    kept: list
    views: tuple
    problem: str = None
    corrections: dict = field(default_factory=dict)


def interpret(percepts, capture=None, octree=None, refine=True, front=None, stay=None, cache=None,
              times=None, progress=None):
    """Steps I b and II on percepts (view -> (xyz, rgb) camera mm): an Interpretation.

    capture, octree: CaptureSettings, OctreeSettings (defaults when None).
    ``front``: a view that is left out when its points make the steps fail
    (a hand before the camera, an empty desk: the live scan's view in
    front), ``problem`` saying why; the views left are interpreted, and with
    none left ``cloud`` is None and no bins are seen.  Without ``front`` a
    VisionError is raised.  ``stay``: also the bins with that share of
    t_minpoints (``kept``).  ``cache``: a dict kept between calls, for
    what each view gives on its own (integration.combine: the live scan's
    taken views are levelled and refined alone once).  ``times`` (a dict)
    gets each step's seconds;
    ``progress(text)`` is told before each step.
    """
    from duplog.settings import CaptureSettings, OctreeSettings
    from duplog.vision.integration import combine
    from duplog.vision.segmentation import segment
    say = progress or (lambda text: None)
    times = {} if times is None else times
    capture = capture or CaptureSettings()
    octree = octree or OctreeSettings()
    views = dict(percepts)
    problem = None
    while views:
        try:
            t = time.perf_counter()
            corrections = {}
            say(f"step I b: aligning and merging {len(views)} views")
            cloud = combine(views, capture, refine=refine, corrections=corrections, cache=cache)
            times["I b integration"] = lap(t)
            t = time.perf_counter()
            say(f"step II: segmenting {len(cloud[0])} points into bins")
            bins = segment(cloud[0], cloud[1], octree)
            kept = bins
            if stay is not None and stay < 1:
                low = octree.with_changes(t_minpoints=max(1, round(stay * octree.t_minpoints)))
                kept = segment(cloud[0], cloud[1], low)
            times["II segmentation"] = lap(t)
            return Interpretation(cloud, bins, kept, tuple(v for v in VIEWS if v in views), problem,
                                  corrections)
        except VisionError as exc:
            if front is None:
                raise
            problem = str(exc)
            if front not in views:
                break
            del views[front]
    return Interpretation(None, [], [], (), problem)


def free_space(percepts, capture, octree, it, times=None, progress=None, cache=None, bins=None):
    """Evidence from free space for an Interpretation ``it`` of ``percepts``: (FreeSpace, Evidence).

    The bins the depth rays of each view passed through, reached or not
    (duplog.vision.freespace), weighed against its cloud and ``bins`` (the
    bins step III groups; default ``it.bins``; the live scan's held bins);
    step III takes the Evidence.  ``cache``: a dict kept between calls, for
    each view's rays (freespace.free_space: the live scan's taken views are
    traced once).  ``times`` gets its seconds; ``progress`` is told.
    """
    from duplog.vision import freespace
    say = progress or (lambda text: None)
    times = {} if times is None else times
    t = time.perf_counter()
    say("step II: free space, the bins the depth rays passed through")
    space = freespace.free_space(percepts, capture, octree, it.corrections, cache=cache)
    evidence = freespace.evidence(space, it.cloud, it.bins if bins is None else bins, octree)
    times["II free space"] = lap(t)
    return space, evidence


def group(bins, joint=True, times=None, evidence=None):
    """Steps III and IV on bins (list of Bin): (d22 blocks, assembly blocks).

    ``joint``: step III's equally probable groupings judged by step IV
    (duplog.logic.group_jointly); else step III's first optimum, then step
    IV, as the thesis.  ``evidence``: the representation.Evidence from free
    space that step III weighs (None: the thesis's rule).  ``times`` (a
    dict) gets their seconds.
    """
    from duplog import logic
    times = {} if times is None else times
    t = time.perf_counter()
    if joint:
        blocks, assembly = logic.group_jointly(bins, evidence)
        times["III+IV joint"] = lap(t)
    else:
        blocks = logic.group_blocks(bins, evidence=evidence)
        times["III blocks"] = lap(t)
        t = time.perf_counter()
        assembly = logic.group_assembly(blocks)
        times["IV assembly"] = lap(t)
    return blocks, assembly


def lap(t):
    """Seconds since perf_counter() was ``t``, rounded to 0.1 ms."""
    return round(time.perf_counter() - t, 4)


def write_interpretation(targets, octree, cloud, bins, blocks, assembly):
    """One interpretation into the register: p1, the octree's annex, s1, s2, in that order.

    ``targets``: the handles [cloud (p1), blocks string (s1), assembly string
    (s2)]; ``octree``: the octree settings handle (o1).  s2 is written last,
    so a reader that sees s2 change finds the rest of the same interpretation.
    """
    from duplog.representation import format_facts
    targets[0].write(*cloud)
    octree.write_annex(format_facts(bins))
    targets[1].write(format_facts(blocks))
    targets[2].write(format_facts(assembly))


# --- through the register ------------------------------------------------------------

def _read_record(reg, name, type_):
    with reg.settings(name, type_) as h:
        return h.read()


def read_views(reg, views=VIEWS):
    """The register's clouds of ``views`` (f, l, b, r): view -> (xyz, rgb), camera mm."""
    out = {}
    for v in views:
        with reg.cloud(v) as h:
            out[v] = h.read()
    return out


def _cloud_and_settings(reg, cloud, name, type_, empty):
    """The points of ``cloud``, an open handle on settings ``name`` and their record.

    An empty cloud raises EmptyCloudError(``empty``: how to fill it).
    """
    from duplog.settings import check_name
    check_name(cloud)
    check_name(name)
    with reg.cloud(cloud) as c:
        xyz, rgb = c.read()
    h = reg.settings(name, type_)
    try:
        rec = h.read()
        if len(xyz) == 0:
            raise EmptyCloudError(empty)
    except BaseException:
        h.close()
        raise
    return xyz, rgb, h, rec


def existing_or_new_cloud(reg, name):
    """A handle on point cloud ``name``, created when missing (another type: WrongTypeError)."""
    from duplog.settings import check_name
    check_name(name)
    if name not in reg.names():
        reg.create(name, "pointcloud")
    return reg.cloud(name)


# --- step I b -----------------------------------------------------------------

def combine_views(reg, views=(), capture="f1", into="p1", refine=True):
    """pc combine: align views (default: every one of f, l, b, r that holds points) with
    capture settings ``capture`` and merge them into ``into``.

    value: (points written, views used, view -> integration.Correction).
    """
    from duplog.settings import check_name
    from duplog.vision.integration import combine
    for v in views:
        check_view(v)
    check_name(into)
    check_name(capture)
    cap = _read_record(reg, capture, "capture")
    out = Outcome()
    got = {}
    for v, (xyz, rgb) in read_views(reg, list(dict.fromkeys(views)) or VIEWS).items():
        if len(xyz) == 0:
            if views:
                raise MissingViewError(f"view {v} is empty: capture it (fnect --capture "
                                       f"{capture} --into {v}) or leave it out")
            out.warnings.append(f"view {v} is empty: combining without it")
            continue
        got[v] = (xyz, rgb)
    if not got:
        raise MissingViewError("all views are empty: capture f, l, b, r first (fnect --capture)")
    corrections = {}
    xyz, rgb = combine(got, cap, refine=refine, corrections=corrections)
    with existing_or_new_cloud(reg, into) as h:
        h.write(xyz, rgb)
    fixes = "  ".join(f"{v}: {c.turn:+.1f} deg {c.sx:+.1f},{c.sz:+.1f} mm" for v, c in corrections.items())
    out.lines.append(f"{into}: {len(xyz)} points from {', '.join(got)}"
                     + (f" (refined {fixes})" if refine else ""))
    out.value = (len(xyz), list(got), corrections)
    return out


# --- step II ------------------------------------------------------------------

@dataclass
class Filtered:
    """filter's result: bins (list of Bin), their facts (text), the Segmentation, ms taken."""

    bins: list
    text: str
    segmentation: object
    points: int
    ms: float


def filter_cloud(reg, cloud="p1", octree="o1", annex=True):
    """filter: the bins of point cloud ``cloud`` by octree settings ``octree``; value: Filtered.

    With ``annex`` the bin facts go into the settings' annex (for viewers,
    step III and the studio).  ``lines``: the facts, one a line.
    """
    from duplog.representation import format_facts
    from duplog.vision.segmentation import segment_arrays
    xyz, rgb, settings, rec = _cloud_and_settings(
        reg, cloud, octree, "octree",
        f"point cloud {cloud} is empty: capture the views (fnect) and combine them (pc combine)")
    try:
        t0 = time.perf_counter()
        seg = segment_arrays(xyz, rgb, rec)
        ms = (time.perf_counter() - t0) * 1000
        bins = seg.bins()
        text = format_facts(bins)
        out = Outcome(lines=text.splitlines())
        if seg.dropped_nan:
            out.warnings.append(f"dropped {seg.dropped_nan} points with NaN coordinates")
        if not bins:
            out.warnings.append(f"no bin of grid G holds {rec.t_minpoints} points "
                                f"({seg.inside} points inside the grid): lower t_minpoints in {octree}, "
                                f"or capture again")
        uncoloured = int((seg.codes == "").sum())
        if uncoloured:
            why = ("within t_color" if rec.colour_rule == "rgb"
                   else "(grey below t_chroma, darker than t_dark, or beyond t_hue)")
            out.warnings.append(f"{uncoloured} bins matched no qualitative colour {why}: "
                                f"check the light, or calibrate the colours (colorpick)")
        if annex:
            settings.write_annex(text)
    finally:
        settings.close()
    out.value = Filtered(bins, text, seg, len(xyz), ms)
    return out


def latest_bins(reg, octree="o1"):
    """The bins of the latest filter: the bin facts in octree settings ``octree``'s annex."""
    from duplog.representation import parse_bins
    with reg.settings(octree, "octree") as h:
        bins = parse_bins(h.read_annex())
    if not bins:
        raise EmptyCloudError(f"{octree} holds no bins: run step II first (filter p1 {octree})")
    return bins


def read_blocks(reg, name="s1"):
    """The d22 blocks of string ``name`` (the block representation)."""
    from duplog.representation import parse_blocks
    with reg.string(name) as h:
        blocks = parse_blocks(h.read(), kinds=("d22",))
    if not blocks:
        raise EmptyCloudError(f"{name} holds no blocks: run step III first")
    return blocks


def _write_string(reg, name, text):
    with reg.string(name) as h:
        h.write(text)


# --- steps III and IV -----------------------------------------------------------

def group_blocks_into(reg, octree="o1", into="s1"):
    """Step III on the latest bins (``octree``'s annex) into string ``into``; value: the blocks."""
    from duplog import logic
    from duplog.representation import format_facts
    target = reg.string(into)                   # a missing target fails before ProbLog runs
    target.close()
    blocks = logic.group_blocks(latest_bins(reg, octree))
    text = format_facts(blocks)
    _write_string(reg, into, text)
    return Outcome(lines=text.splitlines(), value=blocks)


def group_assembly_into(reg, blocks="s1", into="s2"):
    """Step IV on the block representation in ``blocks`` into string ``into``; value: the assembly."""
    from duplog import logic
    from duplog.representation import format_facts
    target = reg.string(into)
    target.close()
    assembly = logic.group_assembly(read_blocks(reg, blocks))
    text = format_facts(assembly)
    _write_string(reg, into, text)
    return Outcome(lines=text.splitlines(), value=assembly)


def explain(reg, step, k=3, octree="o1", blocks="s1"):
    """``probfilter --explain K``'s text for step "III" (the latest bins) or "IV" (the blocks in
    ``blocks``): the chosen interpretation's probability and the K-1 next best, as % lines."""
    from duplog.logic import assembly_grouping, block_grouping, probfilter
    from duplog.logic.engine import KB_DIR
    from duplog.logic.queries import step3_queries, step4_queries
    import os
    if step == "III":
        kb, queries = block_grouping.KB_NAME, step3_queries(latest_bins(reg, octree))
    elif step == "IV":
        kb, queries = assembly_grouping.KB_NAME, step4_queries(read_blocks(reg, blocks))
    else:
        raise UsageError(f"explain step {step!r}: use III or IV")
    text = probfilter.answer(os.path.join(KB_DIR, kb), queries, explain=k)
    return Outcome(lines=text.splitlines(), value=text)


# --- calibration ------------------------------------------------------------------

def calibrate_capture(reg, cloud="f", capture="f1", brick=(-1, -1), dry_run=False):
    """calibrate: tilt and offsets from the percept in ``cloud`` into capture settings ``capture``.

    value: the vision.calibration.Calibration (its capture the new settings,
    height the camera's above the grid surface, mm).
    """
    from duplog.vision.calibration import calibrate_full
    xyz, rgb, h, old = _cloud_and_settings(
        reg, cloud, capture, "capture",
        f"point cloud {cloud} is empty: capture the grid surface with the reference "
        f"brick first (fnect --capture {capture} --into {cloud})")
    try:
        cal = calibrate_full(xyz, rgb, old, brick)
        c = cal.capture
        out = Outcome(value=cal)
        out.lines.append(f"tilt = {c.tilt:.2f} deg  (was {old.tilt:.2f})")
        for f in ("ox", "oy", "oz"):
            out.lines.append(f"{f} = {getattr(c, f):.2f} mm  (was {getattr(old, f):.2f})")
        out.lines.append(f"camera {cal.height:.1f} mm above the grid surface"
                         + (f", a plate {cal.plate:.1f} mm thick on the table" if cal.plate else ""))
        if abs(cal.roll) > 1.0:
            out.warnings.append(f"the Kinect leans {cal.roll:.1f} deg sideways; step I cannot "
                                f"correct that: level it and calibrate again")
        if not dry_run:
            h.update(tilt=c.tilt, ox=c.ox, oy=c.oy, oz=c.oz)
            out.lines.append(f"{capture}: tilt, ox, oy, oz set")
    finally:
        h.close()
    return out


def pick_colour_into(reg, cloud, octree, code, capture="f1", dry_run=False, force=False):
    """colorpick: the colour of the blocks in ``cloud`` as qualitative colour ``code`` of ``octree``.

    Learns the colour's centre and hue spread (vision.colorpick); a pick that
    would be refused (nothing of that colour, several colours, another
    colour's family, hues spread over MAX_SPREAD) raises VisionError unless ``force``.  value: the Pick.
    """
    from collections import Counter

    from duplog.settings import COLOUR_FIELDS, check_name
    from duplog.vision.colorpick import check_code, describe_families, pick_colour, read_as, store_colour
    check_name(capture)
    check_code(code)
    name = COLOUR_NAMES[code]
    xyz, rgb, h, rec = _cloud_and_settings(
        reg, cloud, octree, "octree",
        f"point cloud {cloud} is empty: put {name} blocks on the grid "
        f"and capture them (fnect --capture {capture} --into {cloud})")
    try:
        cap = _read_record(reg, capture, "capture")
        pick = pick_colour(xyz, rgb, cap, rec, code=code, force=force)
        old = getattr(rec, COLOUR_FIELDS[code])
        r, g, b = pick.rgb
        out = Outcome(value=pick)
        out.lines.append(f"{name} = {r},{g},{b}  (was {','.join(map(str, old))}; hue {pick.hue:.0f} deg, "
                         f"spread {pick.spread} deg; {pick.bins} bins, {pick.points} points; in view: "
                         f"{describe_families(Counter(pick.families))})")
        new = store_colour(rec, code, pick.rgb, pick.spread)
        if pick.forced:
            out.warnings.append(f"taken with --force: {pick.forced}")
        got = read_as(new, code, pick.rgb)
        if got != code:
            out.warnings.append(f"with {octree}'s other colours, step II would read it as "
                                f"{COLOUR_NAMES.get(got, 'no colour')}: pick those again")
        if not dry_run:
            h.update(**{COLOUR_FIELDS[code]: new.colours()[code], "spread": new.spread})
            out.lines.append(f"{octree}: {COLOUR_FIELDS[code]} and its spread set")
    finally:
        h.close()
    return out
