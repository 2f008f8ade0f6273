"""``spectrogui probe [--json]``: what rig hardware this machine can see, for the rig file.

Lists serial ports (RS-485 adapters for the Robotiq gripper), USB spectrometers (StellarNet
0BD7:A012, a StellarNet still without firmware as Cypress 04B4:8613, Ocean Insight 2457:*),
cameras (``/dev/v4l/by-id/*`` and ``/dev/video*``) and which optional device libraries are
importable. USB devices are read from sysfs, as ``lsusb`` does, so they are listed even
without libusb; a device node this user may not open is flagged with the udev rules to
install. Never opens a device. Exit code 0 (also when nothing is found).
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import os
from pathlib import Path

NAME = "probe"
HELP = "list the serial ports, USB spectrometers and cameras this machine sees"

UDEV_HINT = (
    "no permission: install packaging/udev/99-spectrogui.rules "
    "(see README, 'udev rules'), then replug"
)

#: (vendor id, product id or None for any) -> what it is and which backend drives it.
SPECTROMETER_IDS = {
    (0x0BD7, 0xA012): ("StellarNet spectrometer", "stellarnet-usb or stellarnet-vendor"),
    (0x04B4, 0x8613): (
        "StellarNet without firmware (bare Cypress EZ-USB)",
        'stellarnet-usb with firmware = "...hex", or run the vendor software once',
    ),
    (0x2457, None): ("Ocean Insight spectrometer", "ocean"),
}
#: USB-serial chips common in RS-485 adapters.
SERIAL_CHIPS = {
    (0x0403, 0x6001): "FTDI FT232R",
    (0x0403, 0x6015): "FTDI FT-X",
    (0x1A86, 0x7523): "CH340",
    (0x10C4, 0xEA60): "CP210x",
}

LIBRARIES = (
    ("usb", "pyusb", "stellarnet-usb (needs libusb 1.0 too)", "pip install pyusb"),
    (
        "stellarnet_driver3",
        "stellarnet_driver3",
        "stellarnet-vendor",
        "vendor library from StellarNet's SDK (stellarnet-usb needs none)",
    ),
    ("seabreeze", "seabreeze", "ocean", "pip install 'spectrogui[ocean]'"),
    ("pymodbus", "pymodbus", "robotiq-modbus", "pip install pymodbus"),
    ("rtde_control", "ur_rtde", "ur-rtde", "pip install ur-rtde (x86-64, CPython <= 3.12)"),
    ("cv2", "opencv", "opencv cameras", "pip install opencv-python-headless"),
)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Arguments of ``spectrogui probe``."""
    parser.add_argument("--json", action="store_true", help="print one JSON object instead of text")


def _read(path: Path) -> str:
    try:
        return path.read_text(encoding="utf-8", errors="replace").strip()
    except OSError:
        return ""


def serial_ports() -> list[dict]:
    """Serial ports: device, stable by-id path (if any), description, USB ids, chip."""
    try:
        from serial.tools import list_ports
    except ImportError:  # pragma: no cover - pyserial is a dependency
        return []
    by_id: dict[str, str] = {}
    folder = Path("/dev/serial/by-id")
    if folder.is_dir():
        for link in sorted(folder.iterdir()):
            by_id[os.path.realpath(link)] = str(link)
    out = []
    for port in sorted(list_ports.comports(), key=lambda p: p.device):
        vid, pid = port.vid, port.pid
        out.append(
            {
                "device": port.device,
                "by_id": by_id.get(os.path.realpath(port.device)),
                "description": port.description or "",
                "usb_id": f"{vid:04x}:{pid:04x}" if vid is not None else None,
                "chip": SERIAL_CHIPS.get((vid, pid)) if vid is not None else None,
                "access": os.access(port.device, os.R_OK | os.W_OK),
            }
        )
    return out


def usb_spectrometers(root: str | os.PathLike = "/") -> list[dict]:
    """Spectrometers on the USB bus (from ``root``/sys/bus/usb/devices), with whether this
    user may open their device node."""
    root = Path(root)
    out = []
    base = root / "sys/bus/usb/devices"
    if not base.is_dir():
        return out
    for dev in sorted(base.iterdir()):
        try:
            vid = int(_read(dev / "idVendor"), 16)
            pid = int(_read(dev / "idProduct"), 16)
        except ValueError:
            continue  # interfaces and hubs without ids
        match = SPECTROMETER_IDS.get((vid, pid)) or SPECTROMETER_IDS.get((vid, None))
        if match is None:
            continue
        bus, num = _read(dev / "busnum"), _read(dev / "devnum")
        node = root / f"dev/bus/usb/{int(bus or 0):03d}/{int(num or 0):03d}"
        access = node.exists() and os.access(node, os.R_OK | os.W_OK)
        out.append(
            {
                "usb_id": f"{vid:04x}:{pid:04x}",
                "what": match[0],
                "backend": match[1],
                "product": _read(dev / "product"),
                "serial": _read(dev / "serial"),
                "node": str(node),
                "access": access,
                "problem": None if access else UDEV_HINT,
            }
        )
    return out


def cameras(root: str | os.PathLike = "/") -> list[dict]:
    """V4L2 cameras: each /dev/videoN with its name and the stable by-id paths to it."""
    root = Path(root)
    links: dict[str, list[str]] = {}
    by_id = root / "dev/v4l/by-id"
    if by_id.is_dir():
        for link in sorted(by_id.iterdir()):
            target = os.path.realpath(link)
            links.setdefault(os.path.basename(target), []).append(str(link))
    out = []
    dev = root / "dev"
    nodes = sorted(dev.glob("video*"), key=lambda p: (len(p.name), p.name)) if dev.is_dir() else []
    for node in nodes:
        name = _read(root / "sys/class/video4linux" / node.name / "name")
        out.append(
            {
                "device": str(node),
                "name": name,
                "by_id": links.get(node.name, []),
                "access": os.access(node, os.R_OK | os.W_OK),
            }
        )
    return out


def libraries() -> list[dict]:
    """Optional device libraries: importable or not, and what each is for."""
    out = []
    for module, label, backend, install in LIBRARIES:
        try:
            found = importlib.util.find_spec(module) is not None
        except (ImportError, ValueError):
            found = False
        entry = {
            "name": label,
            "module": module,
            "importable": found,
            "backend": backend,
            "install": None if found else install,
        }
        if module == "usb" and found:
            entry["libusb"] = _libusb_available()
        out.append(entry)
    return out


def _libusb_available() -> bool:
    try:
        import usb.backend.libusb1 as libusb1
    except ImportError:
        return False
    try:
        return libusb1.get_backend() is not None
    except Exception:  # a broken libusb install: report it as missing
        return False


#: What probing a bus cannot see but a rig on a UR arm needs (printed after the report).
ROBOT_NOTES = (
    "Gripper on the UR tool port: either robotiq-modbus on socket://<ur-ip>:54321 (needs "
    "UR's Tool Communication Forwarder URCap; Tool I/O 115200 baud, no parity, 1 stop bit, "
    "RX idle 1.5 / TX idle 3.5 chars, 24 V; allow inbound connections on 54321 in "
    "PolyScope's security settings) or robotiq-socket on <ur-ip>:63352 (the Robotiq "
    "Grippers URCap). The two URCaps conflict: install one per robot.",
    "UR arm (ur-rtde): the controller must accept connections on 29999 (dashboard), 30003 "
    "(script upload) and 30004 (RTDE); ur_rtde uses the lower RTDE input/output registers, "
    "so no other RTDE client or fieldbus may use them.",
    "After installing a gripper, measure its stroke: spectrogui calibrate-gripper --rig rig.toml",
)


def probe(root: str | os.PathLike = "/") -> dict:
    """Everything :func:`run` reports, as plain data (the ``--json`` output)."""
    return {
        "serial_ports": serial_ports(),
        "usb_spectrometers": usb_spectrometers(root),
        "cameras": cameras(root),
        "libraries": libraries(),
        "notes": list(ROBOT_NOTES),
    }


def format_text(report: dict) -> str:
    """The human-readable report."""
    lines = ['Serial ports (Robotiq gripper over RS-485; or port = "socket://<ur-ip>:54321"):']
    for p in report["serial_ports"]:
        extra = ", ".join(
            x for x in (p["chip"], p["usb_id"] and f"USB {p['usb_id']}", p["description"]) if x
        )
        lines.append(
            f"  {p['by_id'] or p['device']}"
            + (f"  ({extra})" if extra else "")
            + ("" if p["access"] else f"  [{UDEV_HINT}]")
        )
    if not report["serial_ports"]:
        lines.append("  none found")
    lines.append("USB spectrometers:")
    for s in report["usb_spectrometers"]:
        ident = " ".join(x for x in (s["product"], s["serial"] and f"#{s['serial']}") if x)
        lines.append(
            f"  {s['usb_id']} {s['what']}"
            + (f" ({ident})" if ident else "")
            + f": backend {s['backend']}"
            + (f"  [{s['problem']}]" if s["problem"] else "")
        )
    if not report["usb_spectrometers"]:
        lines.append(
            "  none found (looked for StellarNet 0bd7:a012, unprogrammed Cypress "
            "04b4:8613, Ocean Insight 2457:*)"
        )
    lines.append("Cameras (use the by-id path as source):")
    for c in report["cameras"]:
        where = ", ".join(c["by_id"]) or "no /dev/v4l/by-id link"
        lines.append(
            f"  {c['device']}"
            + (f" {c['name']!r}" if c["name"] else "")
            + f": {where}"
            + ("" if c["access"] else "  [no permission: add yourself to group video]")
        )
    if not report["cameras"]:
        lines.append("  none found")
    lines.append("Libraries:")
    for lib in report["libraries"]:
        state = "importable" if lib["importable"] else f"not installed ({lib['install']})"
        if lib.get("libusb") is False:
            state += "; libusb 1.0 not found (apt install libusb-1.0-0)"
        lines.append(f"  {lib['name']}: {state} - for {lib['backend']}")
    lines.append("Notes:")
    lines.extend(f"  {note}" for note in report.get("notes", ()))
    return "\n".join(lines)


def run(args) -> int:
    """Print the report (text or ``--json``); always exit 0."""
    report = probe()
    if args.json:
        print(json.dumps(report, indent=2))
    else:
        print(format_text(report))
    return 0
