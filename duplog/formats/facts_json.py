"""form's rewrites: facts <-> JSON, facts -> queries, assembly -> LDraw.

JSON (``form --to json``, ``scan --json``; docs/formats.md), format
``duplog-assembly`` version 1::

    {"format": "duplog-assembly", "version": 1,
     "units": {"x": "bin", "z": "bin", "y": "bin (bins), layer (blocks)",
               "bin_mm": {"dx": 15.85, "dy": 9.6, "dz": 15.85}, "layer_bins": 2},
     "bins": [{"x": 0, "z": 0, "y": 0, "c": "r"}, ...],
     "blocks": [{"kind": "d42", "x": -5, "z": -5, "y": 2, "c": "r"}, ...]}

either list may be missing; x, z in bins of grid G (the lowest corner of a
block's footprint), y the bin row (bins) or block layer (blocks), c a
qualitative colour.  ``from_json`` reads this form and the older one without
format, version and units; it validates as strictly as the fact parser and
refuses other units (another grid) and newer versions.
"""

import json

from duplog.errors import RepresentationError
from duplog.grid import BINS_PER_LAYER, DX, DY, DZ
from duplog.representation import Bin, Block
from duplog.logic.queries import format_queries, step3_queries, step4_queries

FORMAT = "duplog-assembly"
VERSION = 1
UNITS = {"x": "bin", "z": "bin", "y": "bin (bins), layer (blocks)",
         "bin_mm": {"dx": DX, "dy": DY, "dz": DZ}, "layer_bins": BINS_PER_LAYER}
LISTS = ("bins", "blocks")


def to_json(records):
    """Bin and Block records -> JSON text (format duplog-assembly, version 1)."""
    bins = [{"x": r.x, "z": r.z, "y": r.y, "c": r.c} for r in records if isinstance(r, Bin)]
    blocks = [{"kind": r.kind, "x": r.x, "z": r.z, "y": r.y, "c": r.c} for r in records if isinstance(r, Block)]
    doc = {"format": FORMAT, "version": VERSION, "units": UNITS}
    if bins:
        doc["bins"] = bins
    if blocks or not bins:
        doc["blocks"] = blocks
    return json.dumps(doc, indent=1) + "\n"


# to_json nests 3 deep (object, list, entry).
MAX_NESTING = 16


def from_json(text):
    """JSON text (duplog-assembly, or its older unversioned form) -> Bin and Block records."""
    from duplog.files import check_nesting, parse_problem
    check_nesting(text, MAX_NESTING, "the JSON", error=RepresentationError)
    try:
        doc = json.loads(text)
    except (ValueError, RecursionError) as exc:
        raise RepresentationError(f"not JSON: {parse_problem(exc)}: give a {FORMAT} document") from None
    if not isinstance(doc, dict):
        raise RepresentationError(f'JSON must be an object with "bins" and/or "blocks" lists ({FORMAT})')
    if "format" in doc or "version" in doc:
        _check_header(doc)
    elif not set(doc) <= set(LISTS):
        raise RepresentationError(f'JSON must be an object with "bins" and/or "blocks" lists ({FORMAT})')
    out = []
    for key, fields in (("bins", ("x", "z", "y", "c")), ("blocks", ("kind", "x", "z", "y", "c"))):
        items = doc.get(key, [])
        if not isinstance(items, list):
            raise RepresentationError(f'"{key}" must be a list')
        for it in items:
            if not isinstance(it, dict) or set(it) != set(fields):
                raise RepresentationError(f'{key} entry {it!r}: give exactly the fields {", ".join(fields)}')
            for f in ("x", "z", "y"):
                if type(it[f]) is not int:
                    raise RepresentationError(f'{key} entry {it!r}: {f} must be an integer')
            if not isinstance(it["c"], str) or ("kind" in it and not isinstance(it["kind"], str)):
                raise RepresentationError(f'{key} entry {it!r}: c and kind are strings')
            out.append(Bin(it["x"], it["z"], it["y"], it["c"]) if key == "bins"
                       else Block(it["kind"], it["x"], it["z"], it["y"], it["c"]))
    return out


def _check_header(doc):
    """format, version and units of a versioned document; RepresentationError naming what differs."""
    if doc.get("format") != FORMAT:
        raise RepresentationError(f"JSON of format {doc.get('format')!r}: DupLog reads {FORMAT!r}")
    version = doc.get("version")
    if type(version) is not int or version < 1:
        raise RepresentationError(f"{FORMAT} version {version!r}: versions are whole numbers from 1")
    if version > VERSION:
        raise RepresentationError(f"{FORMAT} version {version} is newer than this DupLog reads "
                                  f"({VERSION}): update DupLog")
    if doc.get("units") != UNITS:
        raise RepresentationError(f"{FORMAT} units {doc.get('units')!r} are not grid G's: "
                                  f"DupLog reads {json.dumps(UNITS)}")
    unknown = sorted(set(doc) - {"format", "version", "units", *LISTS})
    if unknown:
        raise RepresentationError(f"{FORMAT} version {VERSION} has no field {unknown[0]!r}")


def to_queries(records):
    """Bins -> step III queries; d22 blocks (a block representation) -> the step IV query."""
    bins = [r for r in records if isinstance(r, Bin)]
    blocks = [r for r in records if isinstance(r, Block)]
    if not records:
        return ""  # an empty scan: no queries, and probfilter prints an empty representation
    if bins and blocks:
        raise RepresentationError("give bins or blocks, not both: queries are for one step")
    if bins:
        return format_queries(step3_queries(bins))
    big = [b for b in blocks if b.kind != "d22"]
    if big:
        raise RepresentationError(
            f"{big[0].fact()}: already an assembly representation; step IV queries are made "
            "from the block representation (d22 facts)")
    return format_queries(step4_queries(blocks))


def to_ldr_checked(records, name="duplog.ldr"):
    """Blocks -> LDraw text; bins are refused."""
    from duplog.formats.ldraw import to_ldr
    if any(isinstance(r, Bin) for r in records):
        raise RepresentationError("LDraw takes blocks: give a block or assembly representation, not bins")
    return to_ldr(records, name=name)
