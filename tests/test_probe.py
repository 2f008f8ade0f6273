"""``spectrogui probe``: runs on a machine without hardware, and finds hardware in a fake
/sys + /dev tree."""

from __future__ import annotations

import json
import os

from spectrogui import cli
from spectrogui.commands import COMMANDS, probe


def test_probe_runs_here_and_lists_every_section(capsys):
    assert "probe" in COMMANDS
    assert cli.main(["probe"]) == 0
    out = capsys.readouterr().out
    for heading in ("Serial ports", "USB spectrometers:", "Cameras", "Libraries:"):
        assert heading in out
    assert "stellarnet_driver3:" in out and "seabreeze:" in out
    assert cli.main(["probe", "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert set(report) == {"serial_ports", "usb_spectrometers", "cameras", "libraries", "notes"}
    notes = " ".join(report["notes"])
    assert "Tool Communication Forwarder" in notes and "63352" in notes and "30003" in notes
    names = {lib["name"]: lib for lib in report["libraries"]}
    assert names["pyusb"]["importable"] is True
    assert {"stellarnet_driver3", "seabreeze", "ur_rtde", "pymodbus"} <= set(names)


def _usb_device(root, name, vid, pid, bus, dev, product="", serial="", node=True):
    d = root / "sys/bus/usb/devices" / name
    d.mkdir(parents=True)
    for key, value in (
        ("idVendor", f"{vid:04x}"),
        ("idProduct", f"{pid:04x}"),
        ("busnum", str(bus)),
        ("devnum", str(dev)),
        ("product", product),
        ("serial", serial),
    ):
        (d / key).write_text(value + "\n")
    if node:
        n = root / f"dev/bus/usb/{bus:03d}/{dev:03d}"
        n.parent.mkdir(parents=True, exist_ok=True)
        n.write_bytes(b"")
        os.chmod(n, 0o666)


def test_probe_finds_spectrometers_and_cameras_in_a_fake_tree(tmp_path):
    root = tmp_path
    _usb_device(root, "1-1", 0x0BD7, 0xA012, 1, 5, "USB2EPP", "")
    _usb_device(root, "1-2", 0x04B4, 0x8613, 1, 6, node=False)  # node missing: no access
    _usb_device(root, "2-1", 0x2457, 0x1022, 2, 3, "USB4000", "USB4C01234")
    _usb_device(root, "2-2", 0x046D, 0x0825, 2, 4, "Webcam")  # not a spectrometer
    (root / "sys/bus/usb/devices/1-1:1.0").mkdir()  # an interface: no ids
    (root / "dev/v4l/by-id").mkdir(parents=True)
    for n in (0, 1, 10):
        (root / f"dev/video{n}").write_bytes(b"")
    (root / "dev/v4l/by-id/usb-Endo_Cam_01-video-index0").symlink_to("../../video1")
    (root / "sys/class/video4linux/video1").mkdir(parents=True)
    (root / "sys/class/video4linux/video1/name").write_text("HD USB Camera\n")

    spectros = probe.usb_spectrometers(root)
    by_id = {s["usb_id"]: s for s in spectros}
    assert set(by_id) == {"0bd7:a012", "04b4:8613", "2457:1022"}
    assert by_id["0bd7:a012"]["backend"].startswith("stellarnet-usb")
    assert by_id["0bd7:a012"]["problem"] is None
    assert "without firmware" in by_id["04b4:8613"]["what"]
    assert "99-spectrogui.rules" in by_id["04b4:8613"]["problem"]
    assert by_id["2457:1022"]["serial"] == "USB4C01234"

    cams = probe.cameras(root)
    assert [os.path.basename(c["device"]) for c in cams] == ["video0", "video1", "video10"]
    assert cams[1]["name"] == "HD USB Camera"
    assert cams[1]["by_id"] == [str(root / "dev/v4l/by-id/usb-Endo_Cam_01-video-index0")]

    text = probe.format_text(
        {"serial_ports": [], "usb_spectrometers": spectros, "cameras": cams, "libraries": []}
    )
    assert "0bd7:a012 StellarNet spectrometer (USB2EPP): backend stellarnet-usb" in text
    assert "04b4:8613" in text and "no permission" in text
    assert "usb-Endo_Cam_01-video-index0" in text and "'HD USB Camera'" in text
    assert "Serial ports" in text and "none found" in text  # no serial ports given


def test_probe_reports_nothing_found_on_an_empty_tree(tmp_path):
    assert probe.usb_spectrometers(tmp_path) == []
    assert probe.cameras(tmp_path) == []
