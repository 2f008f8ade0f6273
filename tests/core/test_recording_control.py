"""RecordingControl, as the window and the wizard use it: start with the calibration in
force, trials referring to it, stop in the background."""

from __future__ import annotations

from spectrogui.core.acquisition.hub import AcquisitionHub
from spectrogui.core.session import Session
from spectrogui.core.session.recording import RecordingControl
from spectrogui.devices.sim import build_sim_rig

from ..waiting import wait_for


def test_recording_started_after_a_calibration_stores_it_and_trials_refer_to_it(tmp_path):
    hub = AcquisitionHub(build_sim_rig(seed=3, spectrometer_rate_hz=100.0, camera_fps=5.0))
    control = RecordingControl(hub, frame_rate_hz=1.0)
    path = tmp_path / "cal.sgsession"
    hub.start()
    try:
        control.start(path, calibration={"kind": "test", "dark": [1.0, 2.0]})
        assert control.recording
        control.start_trial("kiwi/real")
        assert wait_for(
            lambda: (
                control.stats() is not None and control.stats().committed.get("spectrometer", 0) > 5
            ),
            timeout=10,
        )
        control.stop_trial()
        control.stop()
        assert wait_for(lambda: not control.stopping, timeout=20)
    finally:
        control.shutdown()
        hub.stop()
    s = Session.open(path, read_only=True)
    try:
        assert s.calibration() == {"kind": "test", "dark": [1.0, 2.0]}
        (cal_id,) = [r[0] for r in s.conn.execute("SELECT calibration_id FROM trials")]
        assert cal_id is not None
    finally:
        s.close()
