"""Building rigs from rig files: simulated and file-backed devices, unknown backends, missing
libraries that only take down their own device, and ``--rig FILE`` errors on the command
line."""

from __future__ import annotations

import subprocess
import sys

import cv2
import numpy as np
import pytest

from spectrogui import cli
from spectrogui.core.session import Session
from spectrogui.devices import factory
from spectrogui.devices.base import DeviceNotFound
from spectrogui.devices.config import RigConfig, RigConfigError
from spectrogui.devices.factory import build_rig, rig_from_spec
from spectrogui.devices.opencv_camera import OpenCVCamera
from spectrogui.devices.sim import SimArm, SimSpectrometer


def write(tmp_path, text, name="rig.toml"):
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


def test_a_sim_backed_rig_file_builds_a_working_simulated_rig(tmp_path):
    cfg = RigConfig.load(
        write(
            tmp_path,
            '[rig]\nname = "bench sim"\nseed = 3\n[gripper]\nbackend = "sim"\nforce_n = 27.0\n',
        )
    )
    rig = build_rig(cfg, spectrometer_rate_hz=200.0)
    try:
        assert isinstance(rig.spectrometer, SimSpectrometer) and isinstance(rig.arm, SimArm)
        assert rig.is_simulated and rig.world is not None and rig.name == "bench sim"
        assert rig.config is cfg
        assert rig.open_all() == {}
        reading = rig.spectrometer.read_spectrum(timeout_s=2.0)
        assert reading.counts.shape == rig.spectrometer.wavelengths.shape
    finally:
        rig.close_all()
    assert not any(d.is_open for d in rig.devices)


def test_a_camera_from_a_video_file_next_to_simulated_devices(tmp_path):
    video = tmp_path / "scene.avi"
    writer = cv2.VideoWriter(str(video), cv2.VideoWriter_fourcc(*"MJPG"), 20.0, (96, 64))
    for i in range(10):
        writer.write(np.full((64, 96, 3), 20 * i, np.uint8))
    writer.release()
    cfg = RigConfig.load(
        write(
            tmp_path,
            '[scene_camera]\nbackend = "opencv"\n'
            'source = "scene.avi"\nwidth = 96\nheight = 64\n'
            "fps = 20.0\n",
        )
    )
    rig = build_rig(cfg)
    try:
        assert isinstance(rig.scene_camera, OpenCVCamera)
        assert rig.scene_camera.name == "scene camera"
        assert not rig.is_simulated  # a real device in it: no simulated table
        assert rig.open_all() == {}
        frame = rig.scene_camera.read_frame(timeout_s=2.0)
        assert frame.image.shape == (64, 96, 3)
    finally:
        rig.close_all()


def test_an_unknown_backend_names_the_allowed_ones(tmp_path):
    path = write(tmp_path, '[arm]\nbackend = "kuka"\n')
    with pytest.raises(RigConfigError) as info:
        rig_from_spec(str(path))
    assert f'{path}: [arm] backend = "kuka": must be one of "sim", "ur-rtde".' == str(info.value)
    with pytest.raises(
        RigConfigError, match='unknown rig .simulated.: must be "sim", "emulated" or the path'
    ):
        rig_from_spec("simulated")


def test_a_missing_library_only_takes_down_its_own_device(tmp_path, monkeypatch):
    # A backend module that needs a library this machine lacks.
    (tmp_path / "fake_gripper_backend.py").write_text(
        "import robotiq_library_that_is_not_installed\n"
    )
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.setitem(
        factory.BACKEND_CLASSES,
        ("gripper", "robotiq-socket"),
        ("fake_gripper_backend", "Gripper", "robotiq-lib"),
    )
    # And a backend module missing from the installation itself.
    monkeypatch.setitem(sys.modules, "spectrogui.devices.ur.rtde_arm", None)
    cfg = RigConfig.load(
        write(
            tmp_path,
            '[gripper]\nbackend = "robotiq-socket"\n'
            'host = "10.0.0.2"\n'
            '[arm]\nbackend = "ur-rtde"\nhost = "10.0.0.2"\n'
            "[workspace]\nmin_xyz = [0, -0.4, 0]\n"
            "max_xyz = [0.5, 0.4, 0.5]\n",
        )
    )
    rig = build_rig(cfg)
    try:
        assert rig.gripper.identity.backend == "robotiq-socket"
        failures = rig.open_all()
        assert set(failures) == {"gripper", "arm"}
        assert isinstance(failures["gripper"], DeviceNotFound)
        message = str(failures["gripper"])
        assert message.startswith("gripper:")
        assert "robotiq_library_that_is_not_installed" in message
        assert "pip install robotiq-lib" in message
        assert "not part of this SpectroGUI installation" in str(failures["arm"])
        # The rest of the rig works.
        assert rig.spectrometer.is_open and rig.scene_camera.is_open
        assert rig.spectrometer.read_spectrum(timeout_s=2.0).counts.size == 2048
        with pytest.raises(DeviceNotFound):
            rig.gripper.open()
        assert rig.spectrometer.wavelengths.size == 2048
    finally:
        rig.close_all()


def test_rig_file_errors_on_the_command_line_are_one_line_and_exit_2(tmp_path, app_home, capsys):
    bad = write(tmp_path, '[gripper]\nbackend = "robotik"\n')
    assert cli.main(["--rig", str(bad)]) == 2
    err = capsys.readouterr().err.strip()
    assert err == (
        f'spectrogui: {bad}: [gripper] backend = "robotik": must be one of '
        '"sim", "robotiq-modbus", "robotiq-socket".'
    )
    assert cli.main(["--rig", str(tmp_path / "missing.toml")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.endswith("missing.toml: no such rig file.") and "\n" not in err


def _plan(tmp_path):
    path = tmp_path / "plan.toml"
    path.write_text(
        'format = "spectrogui-plan"\nrepeats = 1\nrotation_step_deg = 20\nclasses = ["kiwi/real"]\n'
    )
    return path


def test_collect_takes_limits_waypoints_and_force_from_the_rig_file(
    tmp_path, app_home, capsys, fast_sim
):
    plan = _plan(tmp_path)
    out = tmp_path / "c.sgsession"
    rig_file = write(
        tmp_path,
        '[rig]\nname = "sim from file"\n[gripper]\nforce_n = 28.0\n'
        "[limits]\nmax_speed_m_s = 0.5\nmax_acceleration_m_s2 = 2.0\n"
        "[waypoints]\n"
        "HOME = [0.12, -0.25, 0.30, 3.14159265, 0.0, 0.0]\n"
        "PRE_GRASP = [0.30, 0.0, 0.13, 3.14159265, 0.0, 0.0]\n"
        "GRASP = [0.30, 0.0, 0.03, 3.14159265, 0.0, 0.0]\n",
    )
    # The file's speed cap applies to --speed.
    assert (
        cli.main(
            [
                "collect",
                "--rig",
                str(rig_file),
                "--plan",
                str(plan),
                "--out",
                str(out),
                "--speed",
                "0.8",
            ]
        )
        == 2
    )
    assert "speed_m_s must be a number in (0, 0.5]" in capsys.readouterr().err
    # --yes stays for the simulated rig only.
    assert (
        cli.main(
            ["collect", "--rig", str(rig_file), "--plan", str(plan), "--out", str(out), "--yes"]
        )
        == 2
    )
    assert "--yes is allowed only on the simulated rig" in capsys.readouterr().err
    # A bad rig file is one line, exit 2.
    bad = write(tmp_path, "[arm]\nbackend = 5\n", "bad.toml")
    assert cli.main(["collect", "--rig", str(bad), "--plan", str(plan), "--out", str(out)]) == 2
    assert "[arm] backend = 5: must be one of" in capsys.readouterr().err
    # A full run on the file's rig, the operator pressing Enter.
    res = subprocess.run(
        [
            sys.executable,
            "-m",
            "spectrogui",
            "collect",
            "--rig",
            str(rig_file),
            "--plan",
            str(plan),
            "--out",
            str(out),
            "--speed",
            "0.5",
            "--hold",
            "0.1",
            "--grip-speed",
            "1.0",
            "--rate",
            "150",
        ],
        input="\n\n\n",
        capture_output=True,
        text=True,
        timeout=90,
    )
    assert res.returncode == 0, res.stderr
    assert "completed" in res.stdout
    with Session.open(out, read_only=True) as s:
        meta = s.meta
    assert meta["rig"] == "sim from file"
    assert meta["rig_config"]["gripper"]["force_n"] == 28.0
    assert meta["rig_config"]["limits"]["max_speed_m_s"] == 0.5


def test_waypoints_taught_in_the_app_are_written_into_the_rig_file(tmp_path):
    from spectrogui.app import build_context

    rig_file = write(
        tmp_path,
        '[rig]\nname = "teach"\n'
        "[waypoints]\n"
        "HOME = [0.12, -0.25, 0.30, 3.14159265, 0.0, 0.0]\n"
        "GRASP = [0.30, 0.0, 0.03, 3.14159265, 0.0, 0.0]\n"
        "[workspace]\nmin_xyz = [0.0, -0.4, 0.01]\n"
        "max_xyz = [0.5, 0.4, 0.45]\n"
        "[limits]\nmax_speed_m_s = 0.3\n",
    )
    ctx = build_context(rig=str(rig_file), home=tmp_path / "home")
    try:
        assert ctx.waypoints.poses()["GRASP"][2] == pytest.approx(0.03)
        ctx.waypoints.set("GRASP", [0.31, 0.01, 0.025, 3.14159265, 0.0, 0.0])
        ctx.waypoints.set("PRE_GRASP", [0.31, 0.01, 0.125, 3.14159265, 0.0, 0.0])
        with pytest.raises(ValueError, match="below the workspace limit 0.01"):
            ctx.waypoints.set("GRASP", [0.31, 0.01, -0.01, 3.14159265, 0.0, 0.0])
    finally:
        ctx.shutdown()
    saved = RigConfig.load(rig_file)
    assert saved.waypoints["GRASP"] == (0.31, 0.01, 0.025, 3.14159265, 0.0, 0.0)
    assert saved.waypoints["PRE_GRASP"][2] == 0.125
    assert saved.limits.max_speed_m_s == 0.3 and saved.name == "teach"


def test_the_arm_section_sets_the_urarm_watchdog(tmp_path):
    from spectrogui.devices.ur import URArm

    base = (
        '[arm]\nbackend = "ur-rtde"\nhost = "10.0.0.2"\n{extra}'
        "[workspace]\nmin_xyz = [0, -0.4, 0]\nmax_xyz = [0.5, 0.4, 0.5]\n"
    )
    for extra, expected in (("", 2.0), ("watchdog_hz = 5.0\n", 5.0), ("watchdog_hz = 0\n", None)):
        rig = build_rig(RigConfig.load(write(tmp_path, base.format(extra=extra))))
        try:
            assert isinstance(rig.arm, URArm) and rig.arm.watchdog_hz == expected
        finally:
            rig.close_all()
