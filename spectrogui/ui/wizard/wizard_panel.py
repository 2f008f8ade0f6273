"""The grasp wizard: plan, session, then one labelled grasp after another.

Shows the plan with per-class progress and an ETA; for the current trial the class to place,
the prompt (place / rotate / swap), what the robot does next and the live phase; asks once
before the plan's first motion; a big Stop (also Esc and Space) aborts at once; a stopped or
failed trial shows why and offers retry or skip (with a reason). Everything runs through a
:class:`~spectrogui.core.grasp.collection_control.CollectionControl`. The plan run advances by
itself (core settles each trial as its grasp ends); the panel's :meth:`refresh`, called by the
window's display timer, only reads the run's snapshot and redraws when its version moved.
"""

from __future__ import annotations

from pathlib import Path

from PySide6 import QtCore, QtGui, QtWidgets

from spectrogui.core.acquisition.hub import GRIPPER
from spectrogui.core.grasp.collection_control import (
    PLAN_ROLL_S,
    CollectionControl,
    find_unfinished,
)
from spectrogui.core.grasp.plan import PlanError
from spectrogui.core.grasp.plan_run import PlanRun, PlanRunError
from spectrogui.core.grasp.sequence import PHASES, SequenceState, phase_name
from spectrogui.core.session import SESSION_SUFFIX, SessionError
from spectrogui.core.session.recording import default_session_path
from spectrogui.core.settings import Setting
from spectrogui.ui.bindings import bind
from spectrogui.ui.path_edit import PathEdit
from spectrogui.ui.wizard.confirm_box import BOX_STYLE, ConfirmBox
from spectrogui.ui.wizard.dry_run import DryRun
from spectrogui.ui.wizard.phase_strip import PhaseStrip
from spectrogui.ui.wizard.plan_editor import PlanEditor
from spectrogui.ui.wizard.plan_table import PlanTable

__all__ = ["WizardPanel"]

_STOP_STYLE = (
    "QPushButton { background: #c62828; color: white; font-size: 22pt; "
    "font-weight: bold; border-radius: 8px; padding: 14px; }"
    "QPushButton:pressed { background: #8e0000; }"
)


class WizardPanel(QtWidgets.QWidget):
    """The technician's main workflow over ``control``.

    ``settings`` (a SettingsStore) keeps the session path for the resume offer
    (``wizard.session_path``); ``taxonomy()`` returns the taxonomy in use. ``manual`` (a
    :class:`~spectrogui.core.grasp.manual_control.ManualControl`, optional) carries the
    moves offered after a stop with an object held: open the gripper, or place the object
    back (the arm to the trial's grasp pose, then open), each confirmed first.
    Signals: :attr:`trialShown` ``(label, object_id, rotation_deg)`` whenever the current
    trial changes (the labelling panel shows it); :attr:`trialEnded` ``(status)`` once per
    trial that ended, :attr:`planFinished` when the last one did (both emitted by the next
    :meth:`refresh` after it). ``redraws`` counts redraws (a tick where nothing shown
    changed is not one).
    """

    trialShown = QtCore.Signal(object, object, object)
    trialEnded = QtCore.Signal(str)
    planFinished = QtCore.Signal()

    def __init__(
        self,
        control: CollectionControl,
        settings,
        taxonomy,
        parent: QtWidgets.QWidget | None = None,
        *,
        manual=None,
    ) -> None:
        super().__init__(parent)
        self.control = control
        self.manual = manual
        self._ticket = None  # the MoveTicket of an open / place-back in progress
        self._confirm_action = None  # what the confirmation box's Yes does
        self.settings = settings
        self.taxonomy = taxonomy
        self._shown_entry = None
        self._last_phase = None
        self._shown: tuple | None = None  # (run, snapshot version, taxonomy) on screen
        self._ended_seen = 0  # trials of the run on screen announced by trialEnded
        #: Redraws so far.
        self.redraws = 0

        self.editor = PlanEditor(taxonomy())
        self.speed = bind(settings["sequence.speed_m_s"], QtWidgets.QDoubleSpinBox())
        self.speed.setObjectName("armSpeed")
        self.speed.setDecimals(3)
        self.speed.setSingleStep(0.01)
        self.hold = bind(settings["sequence.hold_s"], QtWidgets.QDoubleSpinBox())
        self.hold.setObjectName("holdTime")
        self.hold.setSingleStep(0.1)
        self.grip_speed = bind(settings["sequence.grip_speed"], QtWidgets.QDoubleSpinBox())
        self.grip_speed.setObjectName("gripSpeed")
        self.grip_speed.setSingleStep(0.05)
        self.check_held = bind(
            settings["sequence.check_held"],
            QtWidgets.QCheckBox("Fail the trial if the object slips"),
        )
        self.check_held.setObjectName("checkHeld")
        self.check_held.setToolTip(settings["sequence.check_held"].description)
        self.adaptive = bind(
            settings["sequence.adaptive"],
            QtWidgets.QCheckBox("Adaptive grasp: decide before squeezing"),
        )
        self.adaptive.setObjectName("adaptiveGrasp")
        self.adaptive.setToolTip(settings["sequence.adaptive"].description)
        self.force_cap = bind(settings["sequence.force_cap_n"], QtWidgets.QDoubleSpinBox())
        self.force_cap.setObjectName("forceCap")
        self.force_cap.setToolTip(settings["sequence.force_cap_n"].description)
        if "recording.trial_roll_s" not in settings:
            settings.add(
                Setting(
                    "recording.trial_roll_s",
                    PLAN_ROLL_S,
                    minimum=0.0,
                    maximum=30.0,
                    unit="s",
                    label="Pre/post roll",
                    description="Seconds of every stream kept before each trial starts and "
                    "after it ends; nothing is recorded between a plan's trials.",
                )
            )
        self.trial_roll = bind(settings["recording.trial_roll_s"], QtWidgets.QDoubleSpinBox())
        self.trial_roll.setObjectName("trialRoll")
        self.trial_roll.setSingleStep(0.1)
        self.trial_roll.setToolTip(settings["recording.trial_roll_s"].description)
        self.session_path = PathEdit()  # a long path elided in the middle, not cut
        self.session_path.setObjectName("wizardSessionPath")
        self.session_path.setPlaceholderText("Session file for this plan")
        self.browse_button = QtWidgets.QPushButton("…")
        self.browse_button.setToolTip("Choose the session file")
        self.begin_button = QtWidgets.QPushButton("Begin plan")
        self.begin_button.setObjectName("beginPlan")
        self.close_button = QtWidgets.QPushButton("Close plan")
        self.close_button.setObjectName("closePlan")
        self.dry_button = QtWidgets.QPushButton("Dry run (simulated)")
        self.dry_button.setObjectName("dryRun")
        self.dry_button.setToolTip(
            "Run this plan on the simulated rig first, in the "
            "background: nothing real moves, nothing is recorded here"
        )
        self.dry_label = QtWidgets.QLabel("")
        self.dry_label.setObjectName("dryRunStatus")
        self.dry_label.setWordWrap(True)
        self.dry_run = DryRun(self)
        self.dry_run.progress.connect(self._dry_progress)
        self.dry_run.finished.connect(self._dry_finished)
        self.message = QtWidgets.QLabel("")
        self.message.setObjectName("wizardMessage")
        self.message.setWordWrap(True)
        self.resume_box = QtWidgets.QFrame()
        self.resume_box.setObjectName("resumeBox")
        self.resume_box.setStyleSheet(BOX_STYLE % ("resumeBox", "#1565c0", "#e3f2fd"))
        self.resume_text = QtWidgets.QLabel("")
        self.resume_text.setObjectName("resumeText")
        self.resume_text.setWordWrap(True)
        self.resume_button = QtWidgets.QPushButton("Resume")
        self.resume_button.setObjectName("resumePlan")
        rl = QtWidgets.QHBoxLayout(self.resume_box)
        rl.addWidget(self.resume_text, 1)
        rl.addWidget(self.resume_button)
        self.resume_box.hide()

        self.stale_box = QtWidgets.QFrame()
        self.stale_box.setObjectName("staleBox")
        self.stale_box.setStyleSheet(BOX_STYLE % ("staleBox", "#d97a00", "#fff8e1"))
        self.stale_text = QtWidgets.QLabel("")
        self.stale_text.setObjectName("staleText")
        self.stale_text.setWordWrap(True)
        self.begin_anyway = QtWidgets.QPushButton("Begin anyway")
        self.begin_anyway.setObjectName("beginAnyway")
        self.begin_anyway.setToolTip("Record this plan on the references as they are")
        self.stale_cancel = QtWidgets.QPushButton("Calibrate first")
        sl = QtWidgets.QVBoxLayout(self.stale_box)
        sl.addWidget(self.stale_text)
        row = QtWidgets.QHBoxLayout()
        row.addWidget(self.stale_cancel)
        row.addWidget(self.begin_anyway)
        sl.addLayout(row)
        self.stale_box.hide()

        self.plan_table = PlanTable()
        self.place_label = QtWidgets.QLabel("No plan open")
        self.place_label.setObjectName("placeLabel")
        font = self.place_label.font()
        font.setPointSizeF(font.pointSizeF() * 1.8)
        font.setBold(True)
        self.place_label.setFont(font)
        self.place_label.setWordWrap(True)
        self.detail_label = QtWidgets.QLabel("")
        self.detail_label.setObjectName("trialDetail")
        self.prompt_label = QtWidgets.QLabel("")
        self.prompt_label.setObjectName("promptLabel")
        self.prompt_label.setWordWrap(True)
        self.next_label = QtWidgets.QLabel("")
        self.next_label.setObjectName("nextAction")
        self.next_label.setWordWrap(True)
        self.phases = PhaseStrip()

        self.confirm_box = ConfirmBox(
            "confirmBox", "Yes, the workspace is clear: move", "confirmMotion"
        )
        self.confirm_text = self.confirm_box.text
        self.confirm_yes = self.confirm_box.yes
        self.confirm_no = self.confirm_box.no

        self.attention_box = QtWidgets.QFrame()
        self.attention_box.setObjectName("attentionBox")
        self.attention_box.setStyleSheet(BOX_STYLE % ("attentionBox", "#c62828", "#ffebee"))
        self.attention_text = QtWidgets.QLabel("")
        self.attention_text.setObjectName("attentionText")
        self.attention_text.setWordWrap(True)
        self.safe_button = QtWidgets.QPushButton("Confirm: safe to move again")
        self.safe_button.setObjectName("confirmSafe")
        self.retry_button = QtWidgets.QPushButton("Retry trial")
        self.retry_button.setObjectName("retryTrial")
        self.skip_reason = QtWidgets.QLineEdit()
        self.skip_reason.setObjectName("skipReason")
        self.skip_reason.setPlaceholderText("Why skip? (required)")
        self.skip_button = QtWidgets.QPushButton("Skip trial")
        self.skip_button.setObjectName("skipTrial")
        al = QtWidgets.QVBoxLayout(self.attention_box)
        al.addWidget(self.attention_text)
        row = QtWidgets.QHBoxLayout()
        row.addWidget(self.safe_button)
        row.addWidget(self.retry_button)
        al.addLayout(row)
        row = QtWidgets.QHBoxLayout()
        row.addWidget(self.skip_reason, 1)
        row.addWidget(self.skip_button)
        al.addLayout(row)
        self.attention_box.hide()

        self.held_box = QtWidgets.QFrame()
        self.held_box.setObjectName("heldBox")
        self.held_box.setStyleSheet(BOX_STYLE % ("heldBox", "#ef6c00", "#fff3e0"))
        self.held_text = QtWidgets.QLabel("")
        self.held_text.setObjectName("heldText")
        self.held_text.setWordWrap(True)
        self.open_button = QtWidgets.QPushButton("Open gripper")
        self.open_button.setObjectName("openGripper")
        self.open_button.setToolTip("Open the fingers where the arm stands")
        self.place_back_button = QtWidgets.QPushButton("Place back")
        self.place_back_button.setObjectName("placeBack")
        self.place_back_button.setToolTip(
            "Move the arm down to the trial's grasp pose, then open the fingers"
        )
        hl = QtWidgets.QVBoxLayout(self.held_box)
        hl.addWidget(self.held_text)
        row = QtWidgets.QHBoxLayout()
        row.addWidget(self.open_button)
        row.addWidget(self.place_back_button)
        hl.addLayout(row)
        self.held_box.hide()

        self.start_button = QtWidgets.QPushButton("Start trial ▶")
        self.start_button.setObjectName("startTrial")
        self.start_button.setToolTip("Run the grasp of the current trial (Ctrl+Return)")
        self.start_button.setMinimumHeight(48)
        self.stop_button = QtWidgets.QPushButton("STOP")
        self.stop_button.setObjectName("stopButton")
        self.stop_button.setToolTip("Stop the arm now (Esc or Space)")
        self.stop_button.setStyleSheet(_STOP_STYLE)
        self.stop_button.setMinimumHeight(72)

        # -- layout ------------------------------------------------------------------------
        tabs = QtWidgets.QTabWidget()
        tabs.setObjectName("wizardTabs")
        plan_page = QtWidgets.QWidget()
        pl = QtWidgets.QVBoxLayout(plan_page)
        pl.addWidget(self.editor, 1)
        motion = QtWidgets.QFormLayout()
        motion.addRow("Arm speed", self.speed)
        motion.addRow("Hold lifted", self.hold)
        motion.addRow("Finger speed", self.grip_speed)
        motion.addRow("", self.check_held)
        motion.addRow("", self.adaptive)
        motion.addRow("Grip force cap", self.force_cap)
        motion.addRow("Pre/post roll", self.trial_roll)
        pl.addLayout(motion)
        drow = QtWidgets.QHBoxLayout()
        drow.addWidget(self.dry_button)
        drow.addWidget(self.dry_label, 1)
        pl.addLayout(drow)
        tabs.addTab(plan_page, "Plan")
        progress_page = QtWidgets.QWidget()
        QtWidgets.QVBoxLayout(progress_page).addWidget(self.plan_table)
        tabs.addTab(progress_page, "Progress")
        self.tabs = tabs

        layout = QtWidgets.QVBoxLayout(self)
        layout.addWidget(self.resume_box)
        layout.addWidget(tabs, 1)
        srow = QtWidgets.QHBoxLayout()
        srow.addWidget(QtWidgets.QLabel("Session"))
        srow.addWidget(self.session_path, 1)
        srow.addWidget(self.browse_button)
        srow.addWidget(self.begin_button)
        srow.addWidget(self.close_button)
        layout.addLayout(srow)
        layout.addWidget(self.stale_box)
        layout.addWidget(self.message)
        layout.addWidget(self.place_label)
        layout.addWidget(self.detail_label)
        layout.addWidget(self.prompt_label)
        layout.addWidget(self.phases)
        layout.addWidget(self.next_label)
        layout.addWidget(self.confirm_box)
        layout.addWidget(self.attention_box)
        layout.addWidget(self.held_box)
        layout.addWidget(self.start_button)
        layout.addWidget(self.stop_button)

        # -- behaviour -----------------------------------------------------------------------
        self.browse_button.clicked.connect(self.choose_session)
        self.begin_button.clicked.connect(lambda: self.begin())
        self.begin_anyway.clicked.connect(lambda: self.begin(anyway=True))
        self.stale_cancel.clicked.connect(self._calibrate_first)
        self.dry_button.clicked.connect(self.start_dry_run)
        self.close_button.clicked.connect(self.close_plan)
        self.resume_button.clicked.connect(self.resume)
        self.start_button.clicked.connect(self.start_trial)
        self.stop_button.pressed.connect(self.stop)  # on press, not release: no delay
        self.confirm_yes.clicked.connect(self._confirmed)
        self.confirm_no.clicked.connect(self.confirm_box.hide)
        self.open_button.clicked.connect(self.offer_open_gripper)
        self.place_back_button.clicked.connect(self.offer_place_back)
        self.safe_button.clicked.connect(self.confirm_safe)
        self.retry_button.clicked.connect(self.retry)
        self.skip_button.clicked.connect(self.skip)
        self.skip_reason.returnPressed.connect(self.skip)
        start_key = QtGui.QShortcut(QtGui.QKeySequence("Ctrl+Return"), self)
        start_key.activated.connect(self.start_trial)
        last = settings["wizard.session_path"].value
        self.session_path.setText(
            last or str(default_session_path(Path(settings["recording.folder"].value)))
        )
        self._keep_plan_on_screen()
        self.offer_resume()
        self.refresh()

    def _keep_plan_on_screen(self) -> None:
        """The plan being edited survives a restart: kept in the settings
        (``wizard.plan``, JSON) whenever it changes and is valid, shown again here."""
        import json

        from spectrogui.core.grasp.plan import Plan

        if "wizard.plan" not in self.settings:
            self.settings.add(Setting("wizard.plan", "", label="Plan being edited"))
        kept = self.settings["wizard.plan"]
        if kept.value:
            try:
                self.editor.set_plan(
                    Plan.from_dict(json.loads(kept.value), "the last run", self.taxonomy())
                )
            except (PlanError, ValueError, TypeError) as err:
                self._say(f"The plan of the last run could not be shown again: {err}")

        def save() -> None:
            try:
                plan = self.editor.plan()
            except PlanError:
                if not self.editor.checked_classes():
                    kept.set("")  # emptied on purpose: nothing to bring back
                return  # half edited: the last good plan stays kept
            kept.set(json.dumps(plan.to_dict(), sort_keys=True))

        self.editor.planChanged.connect(save)

    # -- state ----------------------------------------------------------------------------------
    @property
    def run(self) -> PlanRun | None:
        """The open plan run, or None."""
        return self.control.run

    def _say(self, text: str, *, error: bool = False) -> None:
        self.message.setStyleSheet("color: #c62828;" if error else "")
        self.message.setText(text)

    def offer_resume(self) -> None:
        """If the remembered session holds an unfinished plan, offer to resume it."""
        if self.run is not None:
            self.resume_box.hide()
            return
        found = find_unfinished(self.settings["wizard.session_path"].value, self.taxonomy())
        if found is None:
            self.resume_box.hide()
            return
        self._unfinished = found
        name = f" “{found.plan.name}”" if found.plan.name else ""
        last = "" if found.last_status == "pending" else f" (its last attempt: {found.last_status})"
        self.resume_text.setText(
            f"The plan{name} in {found.path.name} is unfinished: {found.done} of "
            f"{found.total} trials done. Resume at trial {found.next_index + 1}{last}?"
        )
        self.resume_button.setText(f"Resume at trial {found.next_index + 1}")
        self.resume_box.show()

    # -- plan and session ---------------------------------------------------------------------
    def choose_session(self) -> None:
        """Ask for the session file."""
        path, _ = QtWidgets.QFileDialog.getSaveFileName(
            self,
            "Session for this plan",
            self.session_path.text(),
            f"SpectroGUI sessions (*{SESSION_SUFFIX})",
            options=QtWidgets.QFileDialog.Option.DontConfirmOverwrite,
        )
        if path:
            self.session_path.setText(path)

    def stale_references(self) -> list[str]:
        """Why the references in force should be retaken before a plan records on them
        (older than the configured age, other integration time...); [] when fresh or
        when there are none (the recording then stores raw counts only)."""
        flow = self.control.calibration
        staleness = getattr(flow, "staleness", None)
        if staleness is None or getattr(flow, "calibration", None) is None:
            return []
        max_age_min = self.settings["calibration.max_age_min"].value
        return list(staleness(max_age_s=float(max_age_min) * 60.0))

    def begin(self, *, anyway: bool = False) -> bool:
        """Open the session with the plan on screen (resuming it if the file holds it).
        On stale references it warns and waits for *Begin anyway* (``anyway``)."""
        try:
            plan = self.editor.plan()
        except PlanError as err:
            self._say(err.problem, error=True)
            return False
        stale = [] if anyway else self.stale_references()
        if stale:
            self.stale_text.setText(
                "<b>The references are stale</b>: "
                + "; ".join(stale)
                + ". Reflectance recorded on them may be wrong: calibrate first (Ctrl+K), "
                "or begin anyway."
            )
            self.stale_box.show()
            self.begin_anyway.setFocus()
            return False
        self.stale_box.hide()
        return self._begin(plan, self.session_path.text().strip())

    def _calibrate_first(self) -> None:
        self.stale_box.hide()
        self._say("Calibrate (Calibration > Start calibration, Ctrl+K), then Begin plan.")

    def resume(self) -> bool:
        """Resume the unfinished plan offered."""
        found = getattr(self, "_unfinished", None)
        if found is None:
            return False
        self.editor.set_plan(found.plan)
        self.session_path.setText(str(found.path))
        return self._begin(found.plan, str(found.path))

    def _begin(self, plan, path: str) -> bool:
        if not path:
            self._say("Choose a session file for the plan.", error=True)
            return False
        if hasattr(self.control, "trial_roll_s"):
            self.control.trial_roll_s = float(self.settings["recording.trial_roll_s"].value)
        try:
            run = self.control.begin(plan, path)
        except (SessionError, PlanError, PlanRunError) as err:
            self._say(str(err), error=True)
            return False
        self.settings["wizard.session_path"].set(str(self.control.recording.path))
        self.resume_box.hide()
        self.tabs.setCurrentIndex(1)
        if run.resumed_at is not None:
            r = run.resumed_at
            self._say(
                f"Resumed: {r.done} of {r.total} trials already done; continuing at "
                f"trial {r.entry.index + 1}."
            )
        else:
            self._say(
                f"Plan open: {run.total} trial{'s' if run.total != 1 else ''} into "
                f"{self.control.recording.path.name}"
                + (" (on the simulated rig)." if self.control.simulated else ".")
            )
        self._shown_entry = None
        self.refresh()
        return True

    def close_plan(self) -> None:
        """Close the open plan (a grasp in progress is stopped) and stop recording."""
        if self.run is None:
            return
        self.control.end()
        self._say("Plan closed.")
        self.tabs.setCurrentIndex(0)
        self.offer_resume()
        self.refresh()

    # -- dry run ---------------------------------------------------------------------------------
    def start_dry_run(self) -> None:
        """Run the plan on screen on the simulated rig in a child process."""
        if self.dry_run.running:
            self.dry_run.stop()
            return
        try:
            plan = self.editor.plan()
        except PlanError as err:
            self._say(err.problem, error=True)
            return
        s = self.settings
        self.dry_run.start(
            plan,
            speed_m_s=s["sequence.speed_m_s"].value,
            hold_s=s["sequence.hold_s"].value,
            grip_speed=s["sequence.grip_speed"].value,
        )
        self.dry_button.setText("Stop dry run")
        self.dry_label.setText("Dry run starting…")

    def _dry_progress(self, line: str) -> None:
        self.dry_label.setText(
            f"Dry run ({len(self.dry_run.completed)} of {self.dry_run.total}): {line}"
        )

    def _dry_finished(self, ok: bool, summary: str) -> None:
        self.dry_button.setText("Dry run (simulated)")
        self.dry_label.setStyleSheet("" if ok else "color: #c62828;")
        self.dry_label.setText(summary)

    def quit_question(self) -> str | None:
        """What to ask before the app quits with a plan open (None: nothing to ask)."""
        run = self.run
        if run is None:
            return None
        snap = run.snapshot()
        if snap.running:
            return (
                f"A grasp is running (trial {snap.current.index + 1} of {snap.total}): "
                "quitting stops the arm where it is and ends the trial aborted."
            )
        if snap.finished:
            return None
        return (
            f"A plan is open: {snap.done} of {snap.total} trials done. Its session keeps "
            "them; Resume continues it when SpectroGUI starts again."
        )

    def shutdown(self) -> None:
        """Stop what the panel owns (a dry run)."""
        self.dry_run.stop()

    # -- trials ----------------------------------------------------------------------------------
    def start_trial(self) -> None:
        """Start the current trial; the first motion of a plan asks for confirmation."""
        run = self.run
        if run is None:
            self._say("Begin a plan first.", error=True)
            return
        if run.running:
            return
        if not run.confirmed:
            sim = " (simulated rig: a dry run)" if self.control.simulated else ""
            self._ask(
                "Before the first motion of this plan" + sim + ": the arm will move to HOME, "
                "above the object, lower the fingers around it, close, lift, hold, lower, "
                "open and return HOME. Is the workspace clear of people and obstacles?",
                "Yes, the workspace is clear: move",
                self._first_motion_confirmed,
            )
            return
        try:
            run.start_current()
        except PlanRunError as err:
            self._say(str(err), error=True)
            return
        self._say("")
        self.stop_button.setFocus()
        self.refresh()

    def _ask(self, text: str, yes: str, action) -> None:
        """Show the confirmation box: ``text``, a ``yes`` button that calls ``action``."""
        self.confirm_text.setText(text)
        self.confirm_yes.setText(yes)
        self._confirm_action = action
        self.confirm_box.show()
        self.confirm_yes.setFocus()

    def _confirmed(self) -> None:
        self.confirm_box.hide()
        action, self._confirm_action = self._confirm_action, None
        if action is not None:
            action()

    def _first_motion_confirmed(self) -> None:
        if self.run is not None:
            self.run.confirm_first_motion()
            self.start_trial()

    # -- after a stop with the object in the fingers ------------------------------------------
    def object_held(self) -> bool:
        """True when the gripper's newest reported state (from the hub) holds an object."""
        sample = self.control.hub.latest(GRIPPER) if self.control.hub is not None else None
        return bool(sample is not None and getattr(sample.data, "object_held", False))

    def _grasp_pose(self):
        """(name, pose) the trial put the object down at: its LOWER target (GRASP)."""
        config = self.run.sequence.config
        return config.lower_to, config.poses()[config.lower_to]

    def offer_open_gripper(self) -> None:
        """Ask before opening the fingers where the arm stands."""
        if self.manual is None or self.run is None:
            return
        self._ask(
            "Open the fingers where the arm stands now? If the object is lifted it will "
            "drop: hold it with your hand first.",
            "Yes, open the gripper",
            self._open_gripper,
        )

    def offer_place_back(self) -> None:
        """Ask before moving the arm to the grasp pose and opening there."""
        if self.manual is None or self.run is None:
            return
        name, _pose = self._grasp_pose()
        self._ask(
            f"Place the object back: the arm moves slowly down to {phase_name(name)} (the "
            "trial's grasp pose), then the fingers open. Is the workspace clear of people "
            "and obstacles?",
            f"Yes, move to {phase_name(name)} and open",
            self._place_back,
        )

    def _open_gripper(self) -> None:
        self._ticket = self.manual.open_fingers()
        self._shown = None
        self.refresh()

    def _place_back(self) -> None:
        if self.run is None:
            return
        name, pose = self._grasp_pose()
        speed = min(float(self.settings["sequence.speed_m_s"].value), 0.05)
        self._ticket = self.manual.go_to(pose, name=phase_name(name), speed=speed, open_after=True)
        self.stop_button.setFocus()
        self._shown = None
        self.refresh()

    def stop(self) -> None:
        """Stop the arm now (the grasp in progress ends "aborted", its data kept)."""
        run = self.run
        if run is not None:
            run.abort("stopped by the operator")
        else:
            self.control.stop_arm()  # a jog or go-to may be moving it
        self.refresh()

    def confirm_safe(self) -> None:
        """After a stop or failure: the operator allows motion again."""
        if self.run is not None:
            self.run.confirm_safe()
            self.refresh()

    def retry(self) -> None:
        """Run the stopped or failed trial again."""
        if self.run is None:
            return
        try:
            self.run.retry()
        except PlanRunError as err:
            self._say(str(err), error=True)
            return
        self.skip_reason.clear()
        self.stop_button.setFocus()
        self.refresh()

    def skip(self) -> None:
        """Skip the stopped or failed trial, with the reason typed."""
        if self.run is None:
            return
        try:
            self.run.skip(self.skip_reason.text())
        except PlanRunError as err:
            self._say(str(err), error=True)
            return
        self._say(f"Skipped: {self.skip_reason.text().strip()}")
        self.skip_reason.clear()
        self.refresh()

    def apply_label_change(self, field: str, value) -> None:
        """The labelling panel changed ``field``: relabel the trial in progress (a label
        event) or the next trial started."""
        run = self.run
        if run is None:
            return
        try:
            run.override(field, value)
        except Exception as err:  # SequenceError / RecorderError: one line
            self._say(f"Could not change the {field}: {err}", error=True)
            return
        what = self.taxonomy().display_name(value) if field == "label" else value
        self._say(
            f"{field.replace('_', ' ')} of the {'trial in progress' if run.running else 'next trial'}"
            f" set to {what}."
        )

    # -- display (the window's timer) ----------------------------------------------------------
    def _show_stopped_after_trial(self, next_trial: int | None) -> None:
        """STOP came after the trial was stored (on the way back to HOME): nothing to retry
        or skip, only motion to allow again."""
        self.attention_text.setText(
            "The last trial is stored completed; the arm stopped before HOME. "
            "Nothing moves until you confirm it is safe"
            + (f" (trial {next_trial} is next)." if next_trial else ".")
        )
        self.safe_button.setEnabled(True)
        self.retry_button.setEnabled(False)
        self.skip_button.setEnabled(False)
        self.attention_box.show()

    def _show_held(self, held: bool, ticket) -> None:
        """The open / place-back offer while the fingers hold the object after a stop, and
        how the move asked for is going."""
        busy = ticket is not None and not ticket.done
        if ticket is not None:
            self._say(ticket.message, error=ticket.state in ("stopped", "failed"))
            if ticket.done:
                self._ticket = None
        if not held and not busy:
            self.held_box.hide()
            return
        self.held_text.setText(
            "The fingers still hold the object. Open the gripper where it stands, or place "
            "the object back (the arm moves to the grasp pose, then opens)."
            if not busy
            else "Moving… STOP (Esc) halts it."
        )
        self.open_button.setEnabled(not busy)
        self.place_back_button.setEnabled(not busy)
        self.held_box.show()

    def refresh(self) -> None:
        """Show the run's state if it changed; call often (it only reads)."""
        run = self.run
        snap = run.snapshot() if run is not None else None
        taxonomy = self.taxonomy()
        ticket = self._ticket
        moving = (ticket.state, ticket.message) if ticket is not None else None
        held = (
            self.manual is not None
            and snap is not None
            and not snap.running
            and (snap.needs_attention or snap.needs_confirmation)
            and self.object_held()
        )
        shown = self._shown
        if (
            shown is not None
            and shown[0] is run
            and shown[1] == (snap.version if snap is not None else -1)
            and shown[2] is taxonomy
            and shown[3:] == (held, moving)
        ):
            return
        if shown is None or shown[0] is not run:
            self._ended_seen = 0
        self._shown = (run, snap.version if snap is not None else -1, taxonomy, held, moving)
        self._show_held(held, ticket)
        self.redraws += 1
        self.begin_button.setEnabled(run is None)
        self.close_button.setEnabled(run is not None)
        self.session_path.setEnabled(run is None)
        self.browse_button.setEnabled(run is None)
        self.editor.setEnabled(run is None)
        if snap is None:
            self.place_label.setText("No plan open")
            self.detail_label.setText(
                "Make or load a plan, choose the session file, then Begin plan."
            )
            self.prompt_label.setText("")
            self.next_label.setText("")
            self.phases.show_phase(-1)
            self.start_button.setEnabled(False)
            self.attention_box.hide()
            return
        if snap.trials_ended > self._ended_seen:
            self._ended_seen = snap.trials_ended
            result = snap.last_result
            self.trialEnded.emit(result.stored_status)
            if result.stored_status == "completed":
                self._say(
                    f"Trial completed in {result.duration_s:.1f} s."
                    + (" The arm stopped before HOME." if result.status != "completed" else "")
                )
            if snap.finished:
                self.planFinished.emit()
        self.plan_table.show_progress(
            list(snap.progress),
            taxonomy.display_name,
            taxonomy.colour,
            snap.done,
            snap.total,
            snap.eta_s,
            snap.current.label if snap.current else None,
        )
        entry = snap.current
        if entry is None:
            self.place_label.setText("Plan complete")
            self.detail_label.setText(f"All {snap.total} trials are done.")
            self.prompt_label.setText("Close the plan, or begin another.")
            self.next_label.setText("")
            self.start_button.setEnabled(False)
            self.phases.show_phase(len(PHASES))
            if not snap.running and snap.needs_confirmation:
                self._show_stopped_after_trial(None)
            else:
                self.attention_box.hide()
            return
        if entry != self._shown_entry:
            self._shown_entry = entry
            self.trialShown.emit(entry.label, entry.object_id, entry.rotation_deg)
        self.place_label.setText(f"Place: {taxonomy.display_name(entry.label)}")
        self.place_label.setStyleSheet(
            f"color: {QtGui.QColor(taxonomy.colour(entry.label)).darker(130).name()};"
        )
        self.detail_label.setText(
            f"Trial {entry.index + 1} of {snap.total} · rotated {entry.rotation_deg:g}°"
            + (f" · object {entry.object_id}" if entry.object_id else "")
            + f" · {snap.current_status}"
        )
        if snap.running:
            idx = PHASES.index(snap.phase) if snap.phase in PHASES else -1
            if snap.phase == "HOME" and self.phases.current > 0:
                idx = len(PHASES) - 1
            self.phases.show_phase(idx)
            self.prompt_label.setText(f"Running: {phase_name(snap.phase)}")
        elif snap.state in (SequenceState.ABORTED, SequenceState.FAILED) or snap.needs_attention:
            self.phases.show_phase(self.phases.current, stopped=True)
            self.prompt_label.setText("")
        else:
            self.prompt_label.setText(snap.prompt)
        self.next_label.setText("Next: " + phase_name(snap.next_action))
        attention = not snap.running and snap.current_status in ("failed", "aborted")
        if not snap.running and not attention and snap.needs_confirmation:
            self._show_stopped_after_trial(entry.index + 1)
            self.start_button.setEnabled(False)
            return
        self.retry_button.setEnabled(True)
        self.skip_button.setEnabled(True)
        if attention:
            res = snap.last_result
            why = (
                f"{res.status} in {phase_name(res.phase)}: {phase_name(res.reason)}"
                if res
                else f"the last attempt {snap.current_status}"
            )
            locked = snap.needs_confirmation
            kept = (
                "Its data is kept."
                if res is None or res.trial_status is not None
                else "Nothing was recorded for it (it stopped before CLOSE)."
            )
            self.attention_text.setText(
                f"Trial {entry.index + 1} {why}. {kept}"
                + (" Nothing moves until you confirm it is safe." if locked else "")
            )
            self.safe_button.setEnabled(locked)
            self.attention_box.show()
        else:
            self.attention_box.hide()
        self.start_button.setEnabled(not snap.running and not attention)
        self.start_button.setText(
            "Start trial ▶" if snap.done == 0 and not snap.any_completed else "Start next trial ▶"
        )
