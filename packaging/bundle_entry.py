"""Entry point of the bundled app (PyInstaller): ``spectrogui`` or a child ``-m MODULE``.

The app starts children as ``sys.executable [-u] -m MODULE`` (the ur_rtde worker, the
protocol emulators of ``--rig emulated``, the wizard's dry run); in the bundle
``sys.executable`` is this program, so it runs those modules itself.
"""

import sys

from spectrogui.python_child import run_child_from_argv

if __name__ == "__main__":
    if run_child_from_argv(sys.argv):
        sys.exit(0)
    from spectrogui.__main__ import main

    sys.exit(main())
