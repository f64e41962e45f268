"""The thesis's panels: the main panel, the capture settings panel, the octree settings panel.

Every action calls the library function the console tool calls (duplog.scan,
duplog.steps, duplog.capture, duplog.vision through steps, duplog.register),
long ones as a job off the Qt thread (``studio.run``); what they print, the
status line shows.  ``studio`` is the window: ``reg``, ``names``,
``handle(name, type)``, ``run(prog, what, fn(reg), done)``, ``say(line)``.
"""

import os
import tempfile

from PySide6.QtCore import Qt
from PySide6.QtWidgets import (QComboBox, QDoubleSpinBox, QFrame, QGridLayout, QGroupBox, QHBoxLayout,
                               QHeaderView, QLabel, QLineEdit, QPlainTextEdit, QPushButton,
                               QTableWidget, QTableWidgetItem, QVBoxLayout, QWidget)

from duplog.errors import DuplogError
from duplog.grid import COLOUR_NAMES, COLOURS, VIEW_NAMES, VIEWS
from duplog.studio.forms import SettingsForm
from duplog.studio.jobs import error_line


# The folder of the simulated reference brick's file: <tmp>/duplog-studio-<pid>-XXXX.
REFERENCE_PREFIX = "duplog-studio-"


def _button(text, slot, tip=None):
    b = QPushButton(text)
    b.clicked.connect(lambda _c=False: slot())
    if tip:
        b.setToolTip(tip)
    return b


def _mono(widget):
    f = widget.font()
    f.setFamily("monospace")
    f.setStyleHint(f.StyleHint.Monospace)
    widget.setFont(f)
    return widget


def _last(outcome, prog):
    """The status line of an Outcome: its first warning, else its last line."""
    if outcome.warnings:
        return f"{prog}: warning: {outcome.warnings[0]}"
    return f"{prog}: {outcome.lines[-1]}" if outcome.lines else f"{prog}: done"


# --- the main panel -------------------------------------------------------------------

class MainPanel(QWidget):
    """The register, the camera, the captures, the steps, settings files and s2."""

    def __init__(self, studio, parent=None):
        super().__init__(parent)
        self.studio = studio
        n = studio.names
        lay = QVBoxLayout(self)

        reg = QGroupBox("Register")
        rl = QVBoxLayout(reg)
        self.register_label = QLabel("")
        rl.addWidget(self.register_label)
        self.table = QTableWidget(0, 4)
        self.table.setHorizontalHeaderLabels(["name", "type", "size", "version"])
        self.table.verticalHeader().setVisible(False)
        self.table.horizontalHeader().setSectionResizeMode(QHeaderView.ResizeMode.Stretch)
        self.table.setEditTriggers(QTableWidget.EditTrigger.NoEditTriggers)
        self.table.setMinimumHeight(150)
        rl.addWidget(self.table)
        lay.addWidget(reg, 2)

        cam = QGroupBox("Camera")
        cl = QHBoxLayout(cam)
        self.camera_label = QLabel("")
        cl.addWidget(self.camera_label, 1)
        self.start_camera = _button("Start camera", studio.start_camera, f"fnect -r {n['capture']}")
        self.stop_camera = _button("Stop camera", studio.stop_camera, f"fnect -s {n['capture']}")
        cl.addWidget(self.start_camera)
        cl.addWidget(self.stop_camera)
        lay.addWidget(cam)

        cap = QGroupBox("Capture (step I a)")
        gl = QGridLayout(cap)
        self.capture_buttons = {}
        from duplog.scan import TURNS
        for row, v in enumerate(VIEWS):
            b = _button(f"Capture {VIEW_NAMES[v]}", lambda v=v: studio.capture_view(v),
                        f"fnect --capture {n['capture']} --into {v}")
            self.capture_buttons[v] = b
            gl.addWidget(b, row, 0)
            turn = QLabel(f"{TURNS[v]}.")
            turn.setWordWrap(True)
            gl.addWidget(turn, row, 1)
        gl.setColumnStretch(1, 1)
        lay.addWidget(cap)

        steps = QGroupBox("Steps")
        sl = QHBoxLayout(steps)
        self.step_buttons = {
            "combine": _button("Combine", studio.combine, "pc combine: f, l, b, r -> p1 (step I b)"),
            "filter": _button("Filter", studio.filter, "filter p1 o1: p1 -> bins (step II)"),
            "III": _button("Step III", studio.step_three, "bins -> 2x2 blocks, s1"),
            "IV": _button("Step IV", studio.step_four, "s1 -> the assembly, s2"),
            "scan": _button("Scan", studio.scan, "scan: capture f, l, b, r, then steps I to IV"),
        }
        for b in self.step_buttons.values():
            sl.addWidget(b)
        self.live_button = _button("Live: off", studio.toggle_live, "scan --live: interpret continuously")
        sl.addWidget(self.live_button)
        lay.addWidget(steps)

        self.prompt = QFrame()
        self.prompt.setFrameShape(QFrame.Shape.StyledPanel)
        pl = QHBoxLayout(self.prompt)
        self.prompt_label = QLabel("")
        self.prompt_label.setWordWrap(True)
        pl.addWidget(self.prompt_label, 1)
        self.prompt_go = _button("Continue", lambda: studio.answer_prompt(True))
        self.prompt_cancel = _button("Cancel", lambda: studio.answer_prompt(False))
        pl.addWidget(self.prompt_go)
        pl.addWidget(self.prompt_cancel)
        self.prompt.hide()
        lay.addWidget(self.prompt)

        files = QGroupBox("Settings files")
        fl = QHBoxLayout(files)
        self.file_structure = QComboBox()
        self.file_structure.setMinimumContentsLength(4)
        fl.addWidget(self.file_structure)
        self.file_path = QLineEdit()
        self.file_path.setPlaceholderText("FILE.toml or FILE.json")
        fl.addWidget(self.file_path, 1)
        self.save_button = _button("Save", studio.save_settings, "datalab --save NAME FILE")
        self.load_button = _button("Load", studio.load_settings, "datalab --load NAME FILE")
        fl.addWidget(self.save_button)
        fl.addWidget(self.load_button)
        lay.addWidget(files)

        rep = QGroupBox(f"Assembly representation ({n['assembly']})")
        al = QVBoxLayout(rep)
        self.s2_text = _mono(QPlainTextEdit())
        self.s2_text.setReadOnly(True)
        al.addWidget(self.s2_text, 1)
        xl = QHBoxLayout()
        self.explain_buttons = {
            "IV": _button("Explain", lambda: studio.explain("IV"),
                          f"probfilter kb/assembly_grouping.pl --explain: {n['assembly']}'s "
                          f"alternatives and their probabilities"),
            "III": _button("Explain step III", lambda: studio.explain("III"),
                           "probfilter kb/block_grouping.pl --explain on the latest bins"),
        }
        for b in self.explain_buttons.values():
            xl.addWidget(b)
        xl.addStretch(1)
        al.addLayout(xl)
        self.explanation = _mono(QPlainTextEdit())
        self.explanation.setReadOnly(True)
        self.explanation.hide()
        al.addWidget(self.explanation, 1)
        lay.addWidget(rep, 2)

    def action_buttons(self):
        return (list(self.capture_buttons.values()) + list(self.step_buttons.values())
                + list(self.explain_buttons.values()) + [self.start_camera, self.stop_camera])

    def show_listing(self, infos):
        self.table.setRowCount(len(infos))
        for r, i in enumerate(infos):
            for c, v in enumerate((i.name, i.type, str(i.size), str(i.version))):
                item = self.table.item(r, c)
                if item is None:
                    item = QTableWidgetItem(v)
                    self.table.setItem(r, c, item)
                elif item.text() != v:
                    item.setText(v)
        names = [i.name for i in infos if i.type in ("capture", "octree", "visualization")]
        current = [self.file_structure.itemText(k) for k in range(self.file_structure.count())]
        if names != current:
            keep = self.file_structure.currentText() or self.studio.names["octree"]
            self.file_structure.clear()
            self.file_structure.addItems(names)
            if keep in names:
                self.file_structure.setCurrentIndex(names.index(keep))

    def show_camera(self, record):
        if record is None:
            self.camera_label.setText(f"no capture settings {self.studio.names['capture']}")
            return
        state = f"running, {record.fps:g} fps" if record.running else "stopped"
        self.camera_label.setText(f"source {record.source}: {state}")

    def show_assembly(self, text):
        self.s2_text.setPlainText(text)
        if self.explanation.isVisible() and not self.explanation.toPlainText().startswith("("):
            self.explanation.setPlainText(f"({self.studio.names['assembly']} changed since: "
                                          f"explain again)\n" + self.explanation.toPlainText())

    def show_explanation(self, text):
        self.explanation.setPlainText(text)
        self.explanation.show()


def _settings_box(panel, title, name, type_, prog):
    """The panel's layout with a box holding the form of settings ``name``; returns the layout."""
    lay = QVBoxLayout(panel)
    box = QGroupBox(f"{title} ({name})")
    panel.box = QVBoxLayout(box)
    panel.form = SettingsForm(panel.studio, name, type_, prog)
    panel.box.addWidget(panel.form)
    lay.addWidget(box)
    return lay


# --- the capture settings panel ------------------------------------------------------

class CapturePanel(QWidget):
    """f1's fields, the calibration with its result, and the Kinect's state."""

    def __init__(self, studio, parent=None):
        super().__init__(parent)
        self.studio = studio
        lay = _settings_box(self, "Capture settings", studio.names["capture"], "capture", "fnect")

        cal = QGroupBox("Calibration")
        gl = QGridLayout(cal)
        gl.addWidget(QLabel("percept"), 0, 0)
        self.cal_cloud = QLineEdit("f")
        gl.addWidget(self.cal_cloud, 0, 1)
        gl.addWidget(QLabel("reference brick X,Z"), 0, 2)
        self.cal_brick = QLineEdit("-1,-1")
        gl.addWidget(self.cal_brick, 0, 3)
        gl.addWidget(QLabel("reference source"), 1, 0)
        self.cal_source = QLineEdit("")
        self.cal_source.setPlaceholderText("the capture settings' source")
        self.cal_source.setToolTip("the source of the reference percept; with the simulator, "
                                   "a file holding the reference brick alone")
        gl.addWidget(self.cal_source, 1, 1, 1, 3)
        row = QHBoxLayout()
        self.capture_reference = _button("Capture reference", self._capture_reference,
                                         "fnect --capture f1 --into f --source SRC")
        self.calibrate_button = _button("Calibrate", lambda: self._calibrate(False), "calibrate f f1")
        self.dry_run = _button("Dry run", lambda: self._calibrate(True), "calibrate f f1 --dry-run")
        for b in (self.capture_reference, self.calibrate_button, self.dry_run):
            row.addWidget(b)
        row.addStretch(1)
        gl.addLayout(row, 2, 0, 1, 4)
        self.cal_result = _mono(QLabel(""))
        self.cal_result.setTextInteractionFlags(Qt.TextInteractionFlag.TextSelectableByMouse)
        gl.addWidget(self.cal_result, 3, 0, 1, 4)
        lay.addWidget(cal)

        kin = QGroupBox("Kinect")
        kl = QGridLayout(kin)
        self.kinect_label = QLabel("")
        self.kinect_label.setWordWrap(True)
        kl.addWidget(self.kinect_label, 0, 0, 1, 5)
        kl.addWidget(_button("Refresh", self.refresh_kinect, "fnect --list; fnect --state"), 1, 0)
        self.tilt = QDoubleSpinBox()
        from duplog.kinect.usb import LED, MAX_TILT
        self.tilt.setRange(-MAX_TILT, MAX_TILT)
        self.tilt.setSuffix(" deg down")
        kl.addWidget(self.tilt, 1, 1)
        kl.addWidget(_button("Tilt", self._tilt, "fnect --tilt DEG"), 1, 2)
        self.led = QComboBox()
        self.led.addItems(list(LED))
        kl.addWidget(self.led, 1, 3)
        kl.addWidget(_button("Set LED", self._led, "fnect --led COLOUR"), 1, 4)
        lay.addWidget(kin)
        lay.addStretch(1)
        self.kinect_find = None             # pyusb's usb.core.find (a stand-in in tests)
        self.led_set = None
        self._reference = None

    def action_buttons(self):
        return [self.capture_reference, self.calibrate_button, self.dry_run]

    def show_record(self, record):
        self.form.load(record)
        if record is not None and not self.cal_source.isModified():
            self.cal_source.setText(self.reference_source(record.source))

    def reference_source(self, source):
        """Where the reference percept comes from: the settings' source, or for the simulator
        the reference brick alone (a file of one fact, as the README's calibration does)."""
        if not source.startswith("sim"):
            return source
        if self._reference is None:
            # Named by this pid: a studio that was killed left its folder, the next one sweeps it.
            from duplog.files import sweep_stale_dirs
            sweep_stale_dirs(tempfile.gettempdir(), REFERENCE_PREFIX)
            self._reference = tempfile.mkdtemp(prefix=f"{REFERENCE_PREFIX}{os.getpid()}-")
        return f"sim:{os.path.join(self._reference, 'reference.pl')}"

    def _write_reference(self, brick):
        if self._reference is not None:
            from duplog.files import write_atomic
            write_atomic(os.path.join(self._reference, "reference.pl"),
                         f"d22({brick[0]},{brick[1]},0,r).\n")

    def _brick(self):
        from duplog.vision.calibration import parse_brick
        return parse_brick(self.cal_brick.text().strip())

    def _capture_reference(self):
        from duplog.capture.acquisition import capture_percept
        studio, cloud = self.studio, self.cal_cloud.text().strip()
        source = self.cal_source.text().strip() or None
        capture = studio.names["capture"]
        try:
            self._write_reference(self._brick())
        except DuplogError as exc:
            studio.say(error_line("calibrate", exc))
            return

        def job(reg):
            return capture_percept(reg, capture, cloud, source=source)
        studio.run("fnect", f"capturing the reference into {cloud}", job,
                   lambda n: studio.say(f"fnect: {cloud}: {n} points (the reference percept)"))

    def _calibrate(self, dry_run):
        from duplog.steps import calibrate_capture
        studio, cloud = self.studio, self.cal_cloud.text().strip()
        try:
            brick = self._brick()
        except DuplogError as exc:
            studio.say(error_line("calibrate", exc))
            return

        def done(out):
            self.cal_result.setText("\n".join(out.lines + [f"warning: {w}" for w in out.warnings]))
            studio.say(_last(out, "calibrate") if out.warnings else
                       f"calibrate: {' '.join(out.lines[:1])}; {out.lines[-1]}")
        studio.run("calibrate", "calibrating", lambda reg: calibrate_capture(
            reg, cloud, studio.names["capture"], brick, dry_run), done)

    # -- the Kinect ------------------------------------------------------------------
    def refresh_kinect(self):
        """The Kinects on USB and the first one's motor state (tilt, accelerometer), or why not."""
        from duplog.kinect import usb
        try:
            kinects = usb.find_kinects(self.kinect_find)
            if not kinects:
                self.kinect_label.setText("no Kinect v1 on USB")
                return
            lines = [k.describe() for k in kinects]
            st = usb.open_motor(0, self.kinect_find).state()
            g = ", ".join(f"{v:.2f}" for v in st.accel_mks())
            lines.append(f"tilt {-st.tilt:g} deg down  accel {st.accel[0]} {st.accel[1]} "
                         f"{st.accel[2]} counts ({g} m/s^2)  status {st.status}  "
                         f"LED {self.led_set or 'as it was'}")
            self.kinect_label.setText("\n".join(lines))
        except DuplogError as exc:
            self.kinect_label.setText(str(exc))

    def _tilt(self):
        from duplog.kinect import usb
        try:
            usb.open_motor(0, self.kinect_find).set_tilt(-self.tilt.value())
        except DuplogError as exc:
            self.studio.say(error_line("fnect", exc))
            return
        self.studio.say(f"fnect: tilted {self.tilt.value():g} deg down")
        self.refresh_kinect()

    def _led(self):
        from duplog.kinect import usb
        colour = self.led.currentText()
        try:
            usb.open_motor(0, self.kinect_find).set_led(colour)
        except DuplogError as exc:
            self.studio.say(error_line("fnect", exc))
            return
        self.led_set = colour
        self.studio.say(f"fnect: LED {colour}")
        self.refresh_kinect()

    def cleanup(self):
        if self._reference is not None:
            import shutil
            shutil.rmtree(self._reference, ignore_errors=True)
            self._reference = None


# --- the octree settings panel ----------------------------------------------------------

class OctreePanel(QWidget):
    """o1's fields, a swatch and colorpick per qualitative colour, the latest filter's bins."""

    def __init__(self, studio, parent=None):
        super().__init__(parent)
        self.studio = studio
        n = studio.names
        lay = _settings_box(self, "Octree settings", n["octree"], "octree", "oct")
        self.swatches, self.pick_buttons, self.pick_results = {}, {}, {}
        from duplog.settings import COLOUR_FIELDS
        for c in COLOURS:
            field = COLOUR_FIELDS[c]
            sw = QLabel()
            sw.setFixedSize(36, 18)
            sw.setFrameShape(QFrame.Shape.Box)
            self.form.add_extra(field, sw)
            b = _button("Pick", lambda c=c: self.pick(c),
                        f"colorpick CLOUD {n['octree']} {c}: the colour of the {COLOUR_NAMES[c]} "
                        f"blocks in view")
            self.form.add_extra(field, b)
            res = QLabel("")
            res.setWordWrap(True)
            self.form.add_extra(field, res)
            self.swatches[c], self.pick_buttons[c], self.pick_results[c] = sw, b, res
        self.bins_labels = []
        for field in ("t_minpoints", "t_color"):
            lab = QLabel("")
            self.form.add_extra(field, lab)
            self.bins_labels.append(lab)
        row = QHBoxLayout()
        row.addWidget(QLabel("colorpick percept"))
        self.pick_cloud = QLineEdit("f")
        self.pick_cloud.setMaximumWidth(80)
        row.addWidget(self.pick_cloud)
        row.addStretch(1)
        self.box.addLayout(row)
        lay.addStretch(1)

    def action_buttons(self):
        return list(self.pick_buttons.values())

    def show_record(self, record, annex=None):
        self.form.load(record)
        if record is None:
            return
        for c, (r, g, b) in record.colours().items():
            self.swatches[c].setStyleSheet(f"background-color: rgb({r},{g},{b});")
            self.swatches[c].setToolTip(f"{COLOUR_NAMES[c]} = {r},{g},{b}")
        if annex is not None:
            self.show_bins(annex)

    def show_bins(self, annex):
        """The number of bins the latest filter gave (the bin facts in the annex)."""
        from duplog.representation import parse_bins
        try:
            n = len(parse_bins(annex))
            text = f"the latest filter: {n} bins" if annex.strip() else "no filter run yet"
        except DuplogError:
            text = "the annex holds no bin facts"
        for lab in self.bins_labels:
            lab.setText(text)

    def pick(self, code):
        from duplog.steps import pick_colour_into
        studio = self.studio
        cloud = self.pick_cloud.text().strip()

        def done(out):
            self.pick_results[code].setText("; ".join(out.lines[:1] + [f"warning: {w}" for w in out.warnings]))
            studio.say(_last(out, "colorpick"))
        studio.run("colorpick", f"picking {COLOUR_NAMES[code]}", lambda reg: pick_colour_into(
            reg, cloud, studio.names["octree"], code, studio.names["capture"]), done)

