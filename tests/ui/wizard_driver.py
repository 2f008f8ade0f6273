"""Run the real main window with the wizard on a plan, clicking Start after every trial.

``python tests/ui/wizard_driver.py HOME SESSION CLASS[,CLASS] REPEATS`` prints ``PHASE n P``
lines (trial n, 1-based, entering phase P; from the grasp sequence's change listener, so no
phase is missed however short) so a test can kill the process mid-trial.
"""

from __future__ import annotations

import sys

from PySide6 import QtCore, QtWidgets


def main(home: str, session: str, classes: str, repeats: str) -> int:
    app = QtWidgets.QApplication([])
    from spectrogui.app import build_context
    from spectrogui.ui.main_window import MainWindow

    ctx = build_context(home=home)
    ctx.settings["sequence.speed_m_s"].set(0.5)
    ctx.settings["sequence.hold_s"].set(1.0)  # long enough to kill the process in HOLD
    ctx.settings["sequence.grip_speed"].set(1.0)
    win = MainWindow(ctx)
    win.show()
    win.start()
    wiz = win.wizard
    for cid in classes.split(","):
        wiz.editor.set_checked(cid)
    wiz.editor.repeats.setValue(int(repeats))
    wiz.session_path.setText(session)
    if not wiz.begin():
        print("BEGIN FAILED", wiz.message.text(), flush=True)
        return 1
    wiz.run.confirm_first_motion()
    run, state = wiz.run, {"last": None}

    def changed(_state, _message) -> None:  # on the sequence's thread, at every phase entry
        current, phase = run.current, run.sequence.phase
        key = (current.index if current is not None else None, phase)
        if run.sequence.running and current is not None and key != state["last"]:
            state["last"] = key
            print(f"PHASE {current.index + 1} {phase}", flush=True)

    run.sequence.add_listener(changed)

    def tick():
        run = wiz.run
        if run is None:
            return
        if not run.running and run.current is not None and wiz.start_button.isEnabled():
            wiz.start_trial()
        elif run.current is None:
            print("DONE", flush=True)
            win.close()
            app.quit()

    timer = QtCore.QTimer()
    timer.timeout.connect(tick)
    timer.start(20)
    return app.exec()


if __name__ == "__main__":
    sys.exit(main(*sys.argv[1:5]))
