"""SpectroGUI: record, calibrate, label and classify pre-grasp spectra from a robot gripper."""

__version__ = "0.1.0"
