"""Rig files: the shipped example loads; every kind of bad value is named; waypoints are
checked against the workspace; saving and loading round-trips."""

from __future__ import annotations

import math

import pytest

from spectrogui.devices.config import RigConfig, RigConfigError
from spectrogui.resources import resource_path

EXAMPLE = resource_path("rig_example.toml")


def write(tmp_path, text: str, name="rig.toml"):
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


def example_text() -> str:
    return EXAMPLE.read_text(encoding="utf-8")


def test_the_example_file_loads_as_the_papers_rig():
    cfg = RigConfig.load(EXAMPLE)
    assert cfg.spectrometer.backend == "stellarnet-usb"
    assert cfg.spectrometer.params["x_timing"] == 3
    assert cfg.scene_camera.backend == "opencv"
    assert cfg.scene_camera.params["source"].startswith("/dev/v4l/by-id/")
    assert cfg.endoscope_camera.params["fourcc"] == "MJPG"
    assert cfg.gripper.backend == "robotiq-modbus"
    assert cfg.gripper.params["port"].startswith("socket://")
    assert cfg.gripper.params["port"].endswith(":54321")
    assert cfg.gripper.params["device_id"] == 9
    assert cfg.arm.backend == "ur-rtde" and cfg.arm.params["host"]
    assert set(cfg.waypoints) == {"HOME", "PRE_GRASP", "GRASP", "RELEASE"}
    # The paper's "2.5 %" of the force register (rFR 6) is about 25 N on the 20-235 N scale.
    assert cfg.force_threshold_n == pytest.approx(25.06, abs=0.01)
    assert (cfg.gripper.params["open_count"], cfg.gripper.params["closed_count"]) == (3, 230)
    assert cfg.workspace is not None and cfg.workspace.contains(cfg.waypoints["GRASP"])
    settings = cfg.sequence_settings()
    assert settings["max_speed_m_s"] == 0.25 and settings["max_acceleration_m_s2"] == 1.2
    assert settings["waypoints"]["GRASP"] == [0.30, 0.0, 0.03, 3.14159265, 0.0, 0.0]


def test_the_example_documents_every_key():
    """Every ``key = value`` line sits in a block of keys right under a comment."""
    lines = [ln.strip() for ln in example_text().splitlines()]
    for i, line in enumerate(lines):
        if "=" in line and not line.startswith(("#", "[")):
            j = i - 1
            while j >= 0 and "=" in lines[j] and not lines[j].startswith(("#", "[")):
                j -= 1
            assert lines[j].startswith("#"), f"undocumented key on line {i + 1}: {line!r}"


@pytest.mark.parametrize(
    "edit, expected",
    [
        (
            ('backend = "robotiq-modbus"', 'backend = "robotik"'),
            'rig.toml: [gripper] backend = "robotik": must be one of "sim", "robotiq-modbus", '
            '"robotiq-socket".',
        ),
        (
            ('backend = "stellarnet-usb"', 'backend = "stellarnet"'),
            '[spectrometer] backend = "stellarnet": must be one of "sim", "stellarnet-usb", '
            '"stellarnet-vendor", "ocean".',
        ),
        (
            ("device_id = 9", "device_id = 300"),
            "[gripper] device_id = 300: must be between 1 and 247.",
        ),
        (
            ("device_id = 9", 'device_id = "9"'),
            '[gripper] device_id = "9": must be a whole number.',
        ),
        (
            ("baudrate = 115200", "baudrate = 115000"),
            "[gripper] baudrate = 115000: must be one of 9600, 19200, 38400, 57600, 115200.",
        ),
        (("x_timing = 3", "x_timing = 4"), "[spectrometer] x_timing = 4: must be one of 1, 2, 3."),
        (
            ("fps = 30.0\n# Pixel", "fps = -1.0\n# Pixel"),
            "[scene_camera] fps = -1.0: must be between",
        ),
        (
            ('api = "auto"', 'api = "gstreamer"'),
            '[scene_camera] api = "gstreamer": must be one of "auto", "v4l2", "any".',
        ),
        (
            ("timeout_s = 0.5", "timout_s = 0.5"),
            '[gripper] unknown key "timout_s" for backend "robotiq-modbus"; allowed: "backend", '
            '"port", "device_id"',
        ),
        (
            ('host = "192.168.1.10"\n', ""),
            '[arm] host is missing (backend "ur-rtde"): it is required.',
        ),
        (
            ("watchdog_hz = 2.0", "watchdog_hz = -1.0"),
            "[arm] watchdog_hz = -1.0: must be between 0 and 125.",
        ),
        (
            ("force_percent = 2.5", "force_percent = 2.5\nforce_n = 5.9"),
            "[gripper] set force_n or force_percent, not both.",
        ),
        (
            ("force_percent = 2.5", "force_percent = 250"),
            "[gripper] force_percent = 250: must be between 0 and 100.",
        ),
        (
            ("force_percent = 2.5", "force_n = 500.0"),
            "[gripper] force_n = 500.0: must be between 20 and 235.",
        ),
        (
            ("force_percent = 2.5", "force_n = 5.9"),
            "[gripper] force_n = 5.9: must be between 20 and 235.",
        ),
        (
            ("closed_count = 230", "closed_count = 300"),
            "[gripper] closed_count = 300: must be between 100 and 255.",
        ),
        (
            ("max_speed_m_s = 0.25", "max_speed_m_s = 3.0"),
            "[limits] max_speed_m_s = 3.0: must be between 0.0001 and 1.5.",
        ),
        (
            ("HOME = [0.12, -0.25, 0.30, 3.14159265, 0.0, 0.0]", "HOME = [0.12, -0.25, 0.30]"),
            "[waypoints] HOME = [0.12, -0.25, 0.3]: must be 6 numbers (x, y, z in metres, rx, ry, "
            "rz axis-angle in radians).",
        ),
        (
            ("RELEASE = ", "LIFT = "),
            '[waypoints] unknown waypoint "LIFT"; allowed: "HOME", "PRE_GRASP", "GRASP", '
            '"RELEASE".',
        ),
        (
            ("min_xyz = [0.05, -0.40, 0.01]", "min_xyz = [0.6, -0.40, 0.01]"),
            "[workspace] min_xyz x (0.6 m) must be below max_xyz x (0.5 m).",
        ),
        (("[limits]", "[limit]"), "unknown table [limit]; allowed: [rig], [waypoints]"),
    ],
)
def test_bad_values_name_the_key_and_what_is_allowed(tmp_path, edit, expected):
    old, new = edit
    text = example_text()
    assert old in text
    path = write(tmp_path, text.replace(old, new, 1))
    with pytest.raises(RigConfigError) as info:
        RigConfig.load(path)
    message = str(info.value)
    assert expected in message
    assert message.startswith(str(path))
    assert "\n" not in message
    assert isinstance(info.value, ValueError)  # the CLI prints ValueErrors as one line


def test_a_waypoint_outside_the_workspace_is_refused(tmp_path):
    text = example_text().replace("GRASP = [0.30, 0.0, 0.03,", "GRASP = [0.30, 0.0, -0.05,")
    with pytest.raises(RigConfigError) as info:
        RigConfig.load(write(tmp_path, text))
    assert "[waypoints] GRASP: z = -0.05 m is outside the [workspace] box (0.01 to 0.45 m)" in str(
        info.value
    )
    cfg = RigConfig.load(EXAMPLE)
    with pytest.raises(RigConfigError, match=r"HOME: y = 0.9 m is outside"):
        cfg.with_waypoints({"HOME": [0.1, 0.9, 0.2, 0, 0, 0]})
    with pytest.raises(RigConfigError, match="unknown waypoint"):
        cfg.with_waypoints({"HOVER": [0.1, 0.1, 0.2, 0, 0, 0]})


def test_missing_file_bad_toml_and_real_arm_without_workspace(tmp_path):
    with pytest.raises(RigConfigError, match="no such rig file"):
        RigConfig.load(tmp_path / "nope.toml")
    with pytest.raises(RigConfigError, match="not valid TOML"):
        RigConfig.load(write(tmp_path, "[gripper\nbackend = 1"))
    with pytest.raises(RigConfigError, match=r"\[workspace\] is missing: a real arm"):
        RigConfig.load(write(tmp_path, '[arm]\nbackend = "ur-rtde"\nhost = "10.0.0.2"\n'))


def test_left_out_devices_are_simulated_and_defaults_apply(tmp_path):
    cfg = RigConfig.load(write(tmp_path, '[rig]\nname = "bench"\nseed = 4\n'))
    assert cfg.all_sim and cfg.name == "bench" and cfg.seed == 4
    assert cfg.force_threshold_n == pytest.approx(25.06, abs=0.01)
    assert cfg.sequence_settings()["waypoints"] is None
    cfg = RigConfig.load(write(tmp_path, "[gripper]\nforce_n = 32.5\n"))
    assert cfg.force_threshold_n == 32.5


def test_relative_paths_are_relative_to_the_rig_file(tmp_path):
    sub = tmp_path / "conf"
    sub.mkdir()
    cfg = RigConfig.load(
        write(
            sub,
            '[spectrometer]\nbackend = "stellarnet-usb"\n'
            'firmware = "fw/stellarnet.hex"\n'
            '[scene_camera]\nbackend = "opencv"\n'
            'source = "clips/scene.avi"\n',
        )
    )
    assert cfg.spectrometer.params["firmware"] == str(sub / "fw/stellarnet.hex")
    assert cfg.scene_camera.params["source"] == str(sub / "clips/scene.avi")


def test_taught_waypoints_survive_save_and_load(tmp_path):
    path = write(tmp_path, example_text())
    cfg = RigConfig.load(path)
    taught = {
        "GRASP": [0.31, 0.02, 0.025, math.pi, 0.01, -0.02],
        "HOME": [0.1, -0.2, 0.3, math.pi, 0.0, 0.0],
    }
    saver = cfg.waypoint_saver()
    saver(taught)
    again = RigConfig.load(path)
    assert again.waypoints["GRASP"] == pytest.approx(tuple(taught["GRASP"]), abs=0)
    assert again.waypoints["HOME"] == pytest.approx(tuple(taught["HOME"]), abs=0)
    assert again.waypoints["PRE_GRASP"] == cfg.waypoints["PRE_GRASP"]  # kept
    # Everything else survives the rewrite too.
    for section in ("spectrometer", "scene_camera", "endoscope_camera", "gripper", "arm"):
        assert getattr(again, section) == getattr(cfg, section)
    assert (again.workspace, again.limits, again.force_threshold_n, again.name) == (
        cfg.workspace,
        cfg.limits,
        cfg.force_threshold_n,
        cfg.name,
    )
    # A second teach step builds on the first.
    saver({"PRE_GRASP": [0.31, 0.02, 0.12, math.pi, 0.0, 0.0]})
    third = RigConfig.load(path)
    assert third.waypoints["PRE_GRASP"][2] == 0.12 and third.waypoints["GRASP"][2] == 0.025
    assert not list(tmp_path.glob(".rig.toml.*"))  # no temporary file left behind


def test_save_elsewhere_and_strings_are_escaped(tmp_path):
    cfg = RigConfig.load(write(tmp_path, '[rig]\nname = "lab \\"A\\" \\\\ 2"\n'))
    assert cfg.name == 'lab "A" \\ 2'
    out = cfg.save(tmp_path / "copy" / "rig.toml")
    assert RigConfig.load(out).name == cfg.name
    with pytest.raises(RigConfigError, match="no file to save to"):
        RigConfig.from_dict({}).save()
