"""The udev rules of the rig's USB devices, shipped as package data (``spectrogui.udev``).

``spectrogui install-udev`` prints or installs ``99-spectrogui.rules`` from here.
"""
