"""Help menu additions: About SpectroGUI (versions for bug reports) and the log file."""

from spectrogui.ui.help.about_dialog import AboutDialog
from spectrogui.ui.help.install import install_help

__all__ = ["AboutDialog", "install_help"]
