"""Universal Robots arms through ur_rtde: :class:`URArm`.

ur_rtde itself is imported only by the worker process an open arm starts, so this package
imports without it. ``URArm`` is loaded on first use, so that worker (started as
``python -m spectrogui.devices.ur.rtde_worker``) does not import numpy for nothing.
"""

__all__ = ["URArm"]


def __getattr__(name: str):
    if name == "URArm":
        from spectrogui.devices.ur.rtde_arm import URArm

        return URArm
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
