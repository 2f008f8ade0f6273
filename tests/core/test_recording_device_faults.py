"""Recording on the emulated rig while devices fail: the hub keeps running and shows the
failing stream, the stream resumes when the device is back, and nothing already recorded
is lost (the real Robotiq and ur_rtde drivers against their protocol emulators)."""

from __future__ import annotations

import time

import numpy as np
import pytest

from spectrogui.core.acquisition.hub import AcquisitionHub
from spectrogui.core.session import Session
from spectrogui.core.session.recorder import Recorder

pytest.importorskip("rtde_control")

from spectrogui.devices.emulated_rig import build_emulated_rig  # noqa: E402

from ..waiting import wait_for  # noqa: E402


def test_gripper_silence_and_arm_link_drop_while_recording_lose_nothing(tmp_path):
    rig = build_emulated_rig(seed=4, spectrometer_rate_hz=100.0, camera_fps=5.0)
    gripper_emu = rig.extras["gripper emulator"]
    arm_emu = rig.extras["arm emulator"]
    hub = AcquisitionHub(rig)
    path = tmp_path / "faults.sgsession"
    session = Session.create(path)
    recorder = Recorder(hub, session, frame_rate_hz=1.0)
    try:
        recorder.start()
        hub.start()
        assert wait_for(
            lambda: all(st.state == "running" and st.count > 3 for st in hub.stats().values()),
            timeout=20.0,
        ), hub.stats()
        recorder.start_trial("kiwi/real")
        time.sleep(0.5)
        t_gripper_off = time.monotonic_ns()
        gripper_emu.set_silent(True)
        assert wait_for(
            lambda: hub.stats()["gripper"].state in ("error", "reconnecting"), timeout=5.0
        ), hub.stats()["gripper"]
        assert hub.stats()["gripper"].error, "the failing stream says why"
        assert hub.stats()["spectrometer"].state == "running", "the other streams go on"
        n_spectra = hub.stats()["spectrometer"].count
        assert wait_for(lambda: hub.stats()["spectrometer"].count > n_spectra + 20, timeout=5.0)
        gripper_emu.set_silent(False)
        assert wait_for(lambda: hub.stats()["gripper"].state == "running", timeout=10.0)
        t_gripper_on = time.monotonic_ns()
        arm_emu.drop_connections(1.0)
        assert wait_for(
            lambda: hub.stats()["arm"].state in ("error", "reconnecting"), timeout=5.0
        ), hub.stats()["arm"]
        assert wait_for(lambda: hub.stats()["arm"].state == "running", timeout=20.0), hub.stats()[
            "arm"
        ]
        t_arm_on = time.monotonic_ns()
        n_arm = hub.stats()["arm"].count
        assert wait_for(lambda: hub.stats()["arm"].count > n_arm + 5, timeout=5.0)
        recorder.stop_trial("completed")
        time.sleep(0.3)
    finally:
        hub.stop()
        recorder.stop(timeout_s=20.0)
        session.close()
        rig.close_all()
    s = Session.open(path, read_only=True)
    try:
        (trial,) = s.trials()
        grip = s.gripper_states(trial.id)
        assert (grip["t_ns"] < t_gripper_off).any() and (grip["t_ns"] > t_gripper_on).any(), (
            "gripper states before the silence and after it are stored"
        )
        arm = s.arm_states(trial.id)
        assert (arm["t_ns"] > t_arm_on).any() and (arm["t_ns"] < t_gripper_off).any()
        sp = s.spectra(trial.id)
        gaps = np.diff(sp.t_ns) / 1e9
        assert len(sp) > 100 and gaps.max() < 0.5, "spectra kept coming through both faults"
        kinds = [(kind, stream) for _t, kind, stream, _m in s.events()]
        assert any(stream == "gripper" and kind in ("error", "warning") for kind, stream in kinds)
        assert any(stream == "arm" and kind in ("error", "warning") for kind, stream in kinds)
        received, committed, skipped = recorder.received, recorder.committed, recorder.decimated
        # every sample the hub delivered is in the file (camera frames: at the stored rate)
        assert all(committed[k] + skipped.get(k, 0) == received[k] for k in received), (
            received,
            committed,
            skipped,
        )
        assert committed["gripper"] > 0 and committed["arm"] > 0
    finally:
        s.close()
