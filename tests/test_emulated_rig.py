"""``--rig emulated``: the real Robotiq Modbus and ur_rtde drivers against the protocol
emulators, streamed through the acquisition hub, everything stopped by ``close_all``."""

from __future__ import annotations

import numpy as np
import pytest

from spectrogui.core.acquisition.hub import AcquisitionHub
from spectrogui.devices.emulated_rig import build_emulated_rig
from spectrogui.devices.robotiq.modbus import RobotiqModbusGripper
from spectrogui.devices.ur.rtde_arm import URArm
from tests.waiting import wait_for

pytest.importorskip("rtde_control")


def test_emulated_rig_streams_gripper_and_arm_and_stops_its_emulators():
    rig = build_emulated_rig(seed=1, spectrometer_rate_hz=50.0)
    gripper_emu = rig.extras["gripper emulator"]
    arm_emu = rig.extras["arm emulator"]
    try:
        assert isinstance(rig.gripper, RobotiqModbusGripper)
        assert isinstance(rig.arm, URArm)
        assert rig.name == "emulated rig" and not rig.is_simulated
        hub = AcquisitionHub(rig)
        hub.start()
        try:
            assert wait_for(
                lambda: all(st.count > 3 and st.state == "running" for st in hub.stats().values()),
                timeout=20.0,
            ), hub.stats()
            assert {"gripper", "arm"} <= {st.device for st in hub.stats().values()}
            rig.gripper.activate(timeout_s=10.0)
            assert rig.gripper.status().activated
            rig.gripper.move(70.0, speed=1.0)
            assert wait_for(
                lambda: (
                    abs(rig.gripper.status().position_mm - 70.0) < 2.0
                    and not rig.gripper.status().moving
                ),
                timeout=10.0,
            )
            # The emulator holds a 50 mm object between the fingers: closing stops on it.
            rig.gripper.close_fingers(speed=1.0)
            assert wait_for(lambda: rig.gripper.status().object_held, timeout=10.0)
            assert 45.0 < rig.gripper.status().position_mm < 55.0
            start = rig.arm.state().tcp_pose
            target = np.array(start, dtype=float)
            target[2] += 0.02
            rig.arm.move_linear(target, speed=0.2, acceleration=1.0)
            assert wait_for(
                lambda: (
                    not rig.arm.state().moving
                    and abs(rig.arm.state().tcp_pose[2] - target[2]) < 2e-3
                ),
                timeout=15.0,
            )
        finally:
            hub.stop()  # closes the rig, which stops the emulators
    finally:
        rig.close_all()
    assert rig.closers == []
    assert not any(d.is_open for d in rig.devices)
    assert not arm_emu.running  # the child process was reaped
    assert gripper_emu._thread is None  # its server thread was stopped


def test_the_app_context_on_the_emulated_rig_stops_the_emulators_on_shutdown(tmp_path):
    from spectrogui.app import build_context

    ctx = build_context(rig="emulated", home=tmp_path / "home")
    arm_emu = ctx.rig.extras["arm emulator"]
    assert arm_emu.running
    assert ctx.world is None  # no simulated table to place objects on
    ctx.shutdown()  # never started: the emulators must stop all the same
    assert not arm_emu.running
    assert ctx.rig.extras["gripper emulator"]._thread is None


def test_collect_runs_a_grasp_on_the_emulated_rig(tmp_path):
    import subprocess
    import sys

    from spectrogui.core.session import Session

    plan = tmp_path / "plan.toml"
    plan.write_text(
        'format = "spectrogui-plan"\nrepeats = 1\nrotation_step_deg = 20\nclasses = ["kiwi/real"]\n'
    )
    out = tmp_path / "c.sgsession"
    res = subprocess.run(
        [
            sys.executable,
            "-m",
            "spectrogui",
            "collect",
            "--rig",
            "emulated",
            "--plan",
            str(plan),
            "--out",
            str(out),
            "--speed",
            "0.25",
            "--hold",
            "0.2",
            "--grip-speed",
            "1.0",
            "--rate",
            "100",
        ],
        input="\n",
        capture_output=True,
        text=True,
        timeout=100,
    )
    assert res.returncode == 0, res.stdout + res.stderr
    assert "trial 1/1 kiwi/real rotated 0°: completed" in res.stdout
    with Session.open(out, read_only=True) as s:
        assert s.meta["rig"] == "emulated rig"


def test_waypoints_taught_on_the_emulated_rig_are_checked_against_the_arms_box(tmp_path):
    from spectrogui.app import build_context

    ctx = build_context(rig="emulated", home=tmp_path / "home")
    try:
        with pytest.raises(ValueError, match="x = 0.0000 m is below the workspace limit 0.05"):
            ctx.waypoints.set("HOME", [0.0, 0.0, 0.2, 3.14159, 0.0, 0.0])
    finally:
        ctx.shutdown()
