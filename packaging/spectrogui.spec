# PyInstaller spec of the one-folder app: `make bundle` -> dist/spectrogui/spectrogui.
# SPECTROGUI_SITE is a folder with the wheel installed (--no-deps --target): the bundle
# holds exactly what the wheel ships (spectrogui.resources, spectrogui.udev included).
import os
from pathlib import Path

from PyInstaller.utils.hooks import collect_data_files, collect_submodules, copy_metadata

root = Path(SPECPATH).parent
site = Path(os.environ["SPECTROGUI_SITE"]).resolve()
purelib = Path(__import__("sysconfig").get_path("purelib"))

# Commands and backends are imported by name at run time (commands.load, the rig factory,
# `-m` children): collect every module of the package.
hidden = collect_submodules("spectrogui")
# pyserial opens socket:// and rfc2217:// URLs (the gripper's forwarder) through modules it
# imports by name; pymodbus picks framers and transports the same way.
hidden += collect_submodules("serial.urlhandler") + collect_submodules("pymodbus")
# ur_rtde's extension modules, imported only inside the worker child process.
hidden += ["rtde_control", "rtde_receive", "dashboard_client", "rtde_io"]
datas = collect_data_files("spectrogui", include_py_files=False)
# Help > About reads versions from package metadata.
for dist in ("PySide6-Essentials", "numpy", "scipy", "scikit-learn", "pyqtgraph", "pymodbus",
             "ur_rtde", "spectrogui"):
    try:
        datas += copy_metadata(dist)
    except Exception:  # not installed here (ur_rtde off x86-64): About says so
        pass
binaries = [(str(p), ".") for p in purelib.glob("librtde.so*")]

a = Analysis(
    [str(root / "packaging" / "bundle_entry.py")],
    pathex=[str(site)],
    binaries=binaries,
    datas=datas,
    hiddenimports=hidden,
    # The widgets subset of Qt only (hooks would otherwise pull QML/WebEngine bits in).
    excludes=["tkinter", "PySide6.QtQml", "PySide6.QtQuick", "PySide6.QtWebEngineCore",
              "matplotlib", "IPython", "pytest"],
    noarchive=False,
)
pyz = PYZ(a.pure)
exe = EXE(
    pyz,
    a.scripts,
    [],
    exclude_binaries=True,
    name="spectrogui",
    console=True,
    strip=False,
    upx=False,
)
coll = COLLECT(exe, a.binaries, a.datas, strip=False, upx=False, name="spectrogui")
