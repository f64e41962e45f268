"""Settings records: capture, octree and visualization settings (thesis 6.2.1).

Typed records, validated when built or changed, so that nothing out of range
ever reaches the register.  Each field carries its unit and range as
metadata; ``set_text`` parses the textual form the tools take on the command
line (``tilt=22``, ``red=200,30,30``, ``running=yes``).  Records save to and
load from JSON or TOML files, so that re-running set-up need not lose a
calibration.

Kept free of numpy: light tools import this.
"""

import json
import math
import re
from dataclasses import asdict, dataclass, field, fields, replace

from duplog.errors import FileFormatError, ValidationError
from duplog.grid import COLOUR_NAMES, COLOURS

NAME_RE = re.compile(r"^[A-Za-z_][A-Za-z0-9_]{0,30}$")


def check_name(name, what="structure"):
    """Names of structures and registers: letters, digits, underscore, <= 31."""
    if not isinstance(name, str) or not NAME_RE.match(name):
        raise ValidationError(
            f"invalid {what} name {name!r}: use up to 31 letters, digits or "
            f"underscores, not starting with a digit")
    return name


def _f(default, unit="", lo=None, hi=None, doc=""):
    return field(default=default, metadata={"unit": unit, "lo": lo, "hi": hi, "doc": doc})


def _range_f(default, unit, lo, hi, doc=""):
    """A range field: (low, high) whole numbers; one number stands for both."""
    return field(default=default, metadata={"unit": unit, "lo": lo, "hi": hi, "doc": doc, "range": True})


def _rgb(default, doc=""):
    return field(default=default, metadata={"unit": "rgb", "lo": 0, "hi": 255, "doc": doc})


class Record:
    """Mixin of the settings records: validation, text form, files."""

    TYPE = ""

    def __post_init__(self):
        for f in fields(self):
            object.__setattr__(self, f.name, _coerce(self, f, getattr(self, f.name)))
        self.validate()

    def validate(self):
        """Cross-field checks; per-field ranges are checked in __post_init__."""

    # -- text and dict forms --------------------------------------------------
    def to_dict(self):
        d = asdict(self)
        return {k: list(v) if isinstance(v, tuple) else v for k, v in d.items()}

    @classmethod
    def from_dict(cls, d):
        """Build from a dict; unknown fields are an error, missing ones default."""
        if not isinstance(d, dict):
            raise ValidationError(f"{cls.TYPE} settings must be a table of fields")
        names = {f.name for f in fields(cls)}
        unknown = sorted(set(d) - names)
        if unknown:
            raise ValidationError(
                f"unknown {cls.TYPE} settings field {unknown[0]!r}: "
                f"fields are {', '.join(sorted(names))}")
        return cls(**d)

    def with_changes(self, **changes):
        """A validated copy with some fields changed."""
        names = {f.name for f in fields(self)}
        for k in changes:
            if k not in names:
                raise ValidationError(
                    f"unknown {self.TYPE} settings field {k!r}: fields are {', '.join(sorted(names))}")
        return replace(self, **changes)

    def set_text(self, assignment):
        """Apply ``field=value`` as typed on a command line; returns the new record."""
        if "=" not in assignment:
            raise ValidationError(f"expected FIELD=VALUE, got {assignment!r}")
        key, value = assignment.split("=", 1)
        key = key.strip()
        f = {f.name: f for f in fields(self)}.get(key)
        if f is None:
            raise ValidationError(
                f"unknown {self.TYPE} settings field {key!r}: "
                f"fields are {', '.join(sorted(x.name for x in fields(self)))}")
        return self.with_changes(**{key: _parse_text(self, f, value.strip())})

    def text_of(self, name):
        """Field ``name``'s value as ``set_text`` takes it: ``22.0``, ``200,30,30``, ``yes``."""
        v = getattr(self, name)
        if isinstance(v, tuple):
            return ",".join(str(x) for x in v)
        if isinstance(v, bool):
            return "yes" if v else "no"
        return str(v)

    def describe(self):
        """Lines ``field = value  unit`` for display."""
        out = []
        for f in field_infos(type(self)):
            out.append(f"{f.name} = {self.text_of(f.name)}" + (f"  {f.unit}" if f.unit else ""))
        return out

    def to_json(self):
        return json.dumps({"type": self.TYPE, **self.to_dict()}, sort_keys=True)

    @classmethod
    def from_json(cls, text):
        try:
            d = json.loads(text)
        except (ValueError, RecursionError) as exc:
            from duplog.files import parse_problem
            raise FileFormatError(f"not JSON settings: {parse_problem(exc)}") from None
        if not isinstance(d, dict):
            raise FileFormatError("settings JSON must be an object")
        d = dict(d)
        t = d.pop("type", cls.TYPE)
        if t != cls.TYPE:
            raise FileFormatError(f"these are {t} settings, not {cls.TYPE} settings")
        return cls.from_dict(d)


@dataclass(frozen=True)
class FieldInfo:
    """What a settings field is, for forms: name, kind ("bool", "int", "float", "text",
    "rgb" or "name"), unit as shown ("" for none), range lo..hi (None: open), doc."""

    name: str
    kind: str
    unit: str
    lo: object
    hi: object
    doc: str

    def range_text(self):
        """``1 to 1000000 points``, ``0 to 255 each``, or "" for a field without a range."""
        if self.lo is None and self.hi is None:
            return ""
        tail = " each" if self.kind == "rgb" else (f" {self.unit}" if self.unit else "")
        return f"{_number(self.lo)} to {_number(self.hi)}{tail}"


def _number(v):
    """A range bound as the tools take it: 1000000, not 1e+06; 89.0 as 89."""
    return str(v) if isinstance(v, int) else f"{v:g}"


def field_infos(cls):
    """[FieldInfo] of a settings record class, in field order."""
    out = []
    for f in fields(cls):
        meta = f.metadata
        unit = meta.get("unit", "")
        kind = {bool: "bool", int: "int", float: "float", tuple: "rgb"}.get(type(f.default), "text")
        if unit == "name":
            kind = "name"
        out.append(FieldInfo(f.name, kind, "" if unit in ("rgb", "name") else unit,
                             meta.get("lo"), meta.get("hi"), meta.get("doc", "")))
    return out


def _coerce(rec, f, v):
    meta = f.metadata
    name = f"{rec.TYPE} settings field {f.name}"
    kind = type(f.default)
    if kind is bool:
        if not isinstance(v, bool):
            raise ValidationError(f"{name} must be yes or no, not {v!r}")
        return v
    if kind is tuple:
        if meta.get("range") and isinstance(v, (tuple, list)) and len(v) == 1:
            v = (v[0], v[0])                    # a range of one value
        if not isinstance(v, (tuple, list)) or len(v) != len(f.default):
            example = ",".join(str(x) for x in f.default)
            raise ValidationError(f"{name} must be {len(f.default)} numbers like {example}")
        out = []
        for x in v:
            if isinstance(x, bool) or not isinstance(x, int):
                raise ValidationError(f"{name} takes whole numbers, not {x!r}")
            _range(name, x, meta)
            out.append(int(x))
        return tuple(out)
    if kind is str:
        if not isinstance(v, str):
            raise ValidationError(f"{name} must be text, not {v!r}")
        if meta.get("unit") == "name" and v:
            check_name(v)
        return v
    if kind is int:
        if isinstance(v, bool) or not isinstance(v, int):
            if isinstance(v, float) and v.is_integer():
                v = int(v)
            else:
                raise ValidationError(f"{name} takes a whole number, not {v!r}")
        _range(name, v, meta)
        return int(v)
    if kind is float:
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise ValidationError(f"{name} takes a number, not {_shown(v)}")
        try:
            v = float(v)
        except OverflowError:       # an integer of hundreds of digits
            raise ValidationError(f"{name} = {_shown(v)} is out of range: use {meta.get('lo')} to "
                                  f"{meta.get('hi')}") from None
        if not math.isfinite(v):
            raise ValidationError(f"{name} must be finite, not {v}")
        _range(name, v, meta)
        return v
    return v


def _range(name, v, meta):
    lo, hi = meta.get("lo"), meta.get("hi")
    unit = meta.get("unit", "")
    unit = "" if unit == "rgb" else f" {unit}"
    if lo is not None and v < lo or hi is not None and v > hi:
        raise ValidationError(f"{name} = {_shown(v)} is out of range: use {lo} to {hi}{unit}")


def _shown(v):
    """A value for a message: huge integers cut to their first digits."""
    text = repr(v)
    return text if len(text) <= 24 else f"{text[:12]}...({len(text)} characters)"


def _parse_text(rec, f, text):
    kind = type(f.default)
    name = f"{rec.TYPE} settings field {f.name}"
    try:
        if kind is bool:
            t = text.lower()
            if t in ("1", "yes", "true", "on"):
                return True
            if t in ("0", "no", "false", "off"):
                return False
            raise ValueError
        if kind is tuple:
            return tuple(int(x) for x in text.replace(" ", "").split(","))
        if kind is int:
            return int(text)
        if kind is float:
            return float(text)
    except ValueError:
        raise ValidationError(f"{name}: cannot read {text!r}") from None
    return text


# The default set-up (thesis figure 6.1, our measures): the Kinect 600 mm in
# front of the grid centre and 242 mm above the table, tilted 22 degrees down,
# looking at the grid centre 647 mm away.  ox, oy, oz move the grid origin to
# (0, 0, 0); oz adds a push of a quarter bin away from the camera (4.1.2) so
# that the points of a face fall into its block's own bins.
DEFAULT_TILT = 22.0
DEFAULT_CAMERA_DISTANCE = 600.0
DEFAULT_CAMERA_RANGE = DEFAULT_CAMERA_DISTANCE / math.cos(math.radians(DEFAULT_TILT))
DEFAULT_PUSH = 4.0


# How depth points find their RGB pixel (duplog.kinect.camera: choose_registration):
# "auto": a live Kinect's own factory registration where libfreenect gives it,
# else the "kinect" model; "factory": only the factory registration; "kinect"
# and "burrus": the models (camera.REGISTRATIONS).  Recordings and the
# simulator carry no factory tables: they use a model.
REGISTRATION_SETTINGS = ("auto", "kinect", "burrus", "factory")


@dataclass(frozen=True)
class CaptureSettings(Record):
    """Capture settings (f1): where percepts come from and how step I aligns them.

    source: ``kinect`` or ``kinect:INDEX`` (a live Kinect v1), ``replay:DIR``
    (a fakenect recording), ``sim`` or ``sim:ASSEMBLY`` (the simulator; the
    assembly a file of facts or ``demo``).
    """

    TYPE = "capture"

    source: str = _f("sim:demo", doc="kinect[:INDEX], replay:DIR or sim[:ASSEMBLY]")
    tilt: float = _f(DEFAULT_TILT, "deg", -89.0, 89.0, "camera tilt theta, positive looking down")
    ox: float = _f(0.0, "mm", -5000.0, 5000.0, "translation T, x")
    oy: float = _f(0.0, "mm", -5000.0, 5000.0, "translation T, y")
    oz: float = _f(round(-DEFAULT_CAMERA_RANGE + DEFAULT_PUSH, 2), "mm", -5000.0, 5000.0,
                   "translation T, z (includes the push away from the camera)")
    omega: float = _f(0.0, "", -1.0, 1.0, "slope: z pushed back by omega * y (matrix K)")
    threshold: float = _f(1100.0, "mm", 1.0, 10000.0, "threshold t: points farther (camera z) are dropped")
    target: str = _f("f", "name", doc="point cloud that fnect -r writes")
    frames: int = _f(1, "frames", 1, 300, "frames averaged in a one-shot capture")
    running: bool = _f(False, doc="set while fnect -r runs; clear it to stop")
    fps: float = _f(0.0, "fps", 0.0, 1000.0, "measured frame rate of fnect -r")
    registration: str = _f("auto", doc="depth -> RGB registration: " + ", ".join(REGISTRATION_SETTINGS))

    def validate(self):
        kind = self.source.split(":", 1)[0]
        if kind not in ("kinect", "replay", "sim"):
            raise ValidationError(
                f"unknown capture source {self.source!r}: use kinect, replay:DIR or sim:ASSEMBLY")
        if kind == "replay" and not self.source[len("replay:"):]:
            raise ValidationError("capture source replay: needs a directory: replay:DIR")
        if self.registration not in REGISTRATION_SETTINGS:
            raise ValidationError(
                f"unknown registration model {self.registration!r}: use one of "
                f"{', '.join(REGISTRATION_SETTINGS)}")
        if self.registration == "factory" and kind != "kinect":
            raise ValidationError(
                f"registration=factory needs a live Kinect (source kinect), not {self.source}: "
                f"recordings and the simulator use a model (auto, kinect or burrus)")


# Step II's rules for a bin's qualitative colour (duplog.vision.segmentation):
# "chroma" by hue and chroma of its linear colour, brightness apart (ours);
# "rgb" the thesis's nearest colour by squared RGB distance (4.2.1).
COLOUR_RULES = ("chroma", "rgb")


@dataclass(frozen=True)
class OctreeSettings(Record):
    """Octree settings (o1): step II's bin size, bounds, thresholds and colours."""

    TYPE = "octree"

    dx: float = _f(15.85, "mm", 1.0, 200.0, "bin size along x")
    dy: float = _f(9.6, "mm", 1.0, 200.0, "bin size along y")
    dz: float = _f(15.85, "mm", 1.0, 200.0, "bin size along z")
    n: int = _f(5, "bins", 1, 100, "CR1: -n <= x, z < n")
    t_minpoints: int = _f(60, "points", 1, 1000000, "points a bin needs to count")
    colour_rule: str = _f("chroma", doc="how a bin's colour is named: " + ", ".join(COLOUR_RULES))
    t_color: int = _f(50000, "rgb^2", 0, 3 * 255 * 255,
                      "rgb rule: largest squared RGB distance to a colour")
    t_chroma: int = _f(20, "C*ab", 0, 200, "chroma rule: a bin of less chroma is grey (no colour)")
    t_hue: int = _f(35, "deg", 1, 180, "chroma rule: largest hue difference to a colour")
    t_dark: int = _f(10, "L*", 0, 100, "chroma rule: a bin darker than this has no colour")
    red: tuple = _rgb((200, 40, 30), "qualitative colour r")
    green: tuple = _rgb((40, 140, 70), "qualitative colour g")
    blue: tuple = _rgb((20, 80, 180), "qualitative colour b")
    yellow: tuple = _rgb((230, 200, 50), "qualitative colour y")
    spread: tuple = _f((4, 4, 4, 4), "deg", 1, 90,
                       "chroma rule: hue spread of r, g, b, y (colorpick learns it)")

    def validate(self):
        if self.colour_rule not in COLOUR_RULES:
            raise ValidationError(
                f"unknown colour rule {self.colour_rule!r}: use chroma (hue and chroma, "
                f"brightness apart) or rgb (the thesis's nearest colour by squared RGB distance)")

    def colours(self):
        """Qualitative colour code -> (r, g, b), in the thesis's order r, g, b, y."""
        return {c: getattr(self, COLOUR_NAMES[c]) for c in COLOURS}

    def spreads(self):
        """Qualitative colour code -> hue spread (degrees)."""
        return dict(zip(COLOURS, self.spread))


# The octree settings field of each qualitative colour is its name (grid.COLOUR_NAMES).
COLOUR_FIELDS = COLOUR_NAMES


@dataclass(frozen=True)
class VisualizationSettings(Record):
    """Visualization settings (v1 ...): what a dvis viewer shows and how."""

    TYPE = "visualization"

    structure: str = _f("p1", "name", doc="the structure shown")
    width: int = _f(800, "px", 64, 8192, "window width")
    height: int = _f(600, "px", 64, 8192, "window height")
    background: tuple = _rgb((255, 255, 255), "background colour")
    plane: bool = _f(True, doc="draw the grid surface")
    cubes: bool = _f(False, doc="draw the cube grid of bins (calibration aid)")
    axes: bool = _f(True, doc="draw the axes and the origin of grid G")
    legend: bool = _f(True, doc="draw the legend: what is shown, counts and colours")
    point_size: float = _f(2.0, "px", 0.5, 20.0, "size of drawn points")
    running: bool = _f(False, doc="set while a viewer runs; clear it to stop")


SETTINGS_TYPES = {c.TYPE: c for c in (CaptureSettings, OctreeSettings, VisualizationSettings)}


# --- files ------------------------------------------------------------------

def _settings_format(path):
    """"toml" or "json" by the file's suffix; any other suffix is refused."""
    p = str(path).lower()
    for fmt in ("toml", "json"):
        if p.endswith("." + fmt):
            return fmt
    raise FileFormatError(f"{path}: settings files are .json or .toml: name it so")


# What a settings file may be: DupLog writes about 400 bytes, nested 2 deep.
SETTINGS_MAX_BYTES = 1 << 20
SETTINGS_MAX_NESTING = 16


def save_settings(record, path):
    """Write a record to ``path`` (``.json`` or ``.toml``), atomically (duplog.files)."""
    from duplog.files import write_atomic
    if _settings_format(path) == "toml":
        text = _to_toml(record)
    else:
        text = json.dumps({"type": record.TYPE, **record.to_dict()}, indent=2, sort_keys=True) + "\n"
    write_atomic(path, text)


def load_settings(path, expected=None):
    """Read a record from a JSON or TOML file; ``expected`` is a record class.

    A regular file of at most SETTINGS_MAX_BYTES, nested at most
    SETTINGS_MAX_NESTING deep; anything else is a one-line FileFormatError.
    """
    from duplog.files import check_nesting, parse_problem, read_capped
    fmt = _settings_format(path)
    raw = read_capped(path, SETTINGS_MAX_BYTES, "a settings file")
    try:
        text = raw.decode("utf-8")
        check_nesting(text, SETTINGS_MAX_NESTING, f"settings file {path}")
        if fmt == "toml":
            import tomllib
            d = tomllib.loads(text)
        else:
            d = json.loads(text)
    except (ValueError, UnicodeDecodeError, RecursionError) as exc:
        raise FileFormatError(f"{path} is not a settings file: {parse_problem(exc)}") from None
    if not isinstance(d, dict):
        raise FileFormatError(f"{path} is not a settings file: expected a table of fields")
    d = dict(d)
    t = d.pop("type", None)
    if expected is not None:
        if t is not None and t != expected.TYPE:
            raise FileFormatError(f"{path} holds {t} settings, not {expected.TYPE} settings")
        cls = expected
    else:
        cls = SETTINGS_TYPES.get(t)
        if cls is None:
            raise FileFormatError(
                f"{path} does not say which settings it holds: add type = \"capture\", "
                f"\"octree\" or \"visualization\"")
    try:
        return cls.from_dict(d)
    except (ValidationError, TypeError) as exc:
        raise FileFormatError(f"{path}: {exc}") from None


def _to_toml(record):
    import tomli_w
    return tomli_w.dumps({"type": record.TYPE, **record.to_dict()})
