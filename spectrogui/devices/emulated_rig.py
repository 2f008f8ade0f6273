"""The emulated rig: the real gripper and arm drivers talking to protocol emulators.

``spectrogui --rig emulated`` runs the production Robotiq Modbus RTU driver against an
in-process :class:`~spectrogui.devices.emulators.robotiq.RobotiqEmulator` on loopback and
the production ur_rtde arm driver against an RTDE emulator in a child process; the
spectrometer and cameras are simulated (no USB or V4L2 protocol peer exists). The rig owns
the emulators: ``rig.close_all()`` (which the hub's ``stop`` calls) stops them.
"""

from __future__ import annotations

from spectrogui.devices.base import DeviceError, DeviceNotFound
from spectrogui.devices.rig import Rig

__all__ = ["build_emulated_rig", "EMULATED_WORKSPACE"]

#: The box the emulated arm may move in: holds the simulated world's waypoints and the
#: RTDE emulator's start pose (metres, base frame).
EMULATED_WORKSPACE = ((0.05, -0.40, 0.01), (0.50, 0.40, 0.45))


def build_emulated_rig(
    seed: int = 0,
    *,
    spectrometer_rate_hz: float = 100.0,
    camera_fps: float = 30.0,
    arm_host: str | None = None,
    object_width_mm: float | None = 50.0,
    max_speed_m_s: float = 0.25,
    max_acceleration_m_s2: float = 1.2,
) -> Rig:
    """Start the emulators and return a rig whose gripper and arm are real drivers.

    ``arm_host``: loopback address for the RTDE emulator (default: a free 127.0.0.x).
    ``object_width_mm``: the object between the fingers of the gripper emulator (default
    50 mm, so grasps find something; None: nothing, the fingers close fully; change it
    later with ``rig.extras["gripper emulator"].place_object``). ``rig.extras`` holds
    "gripper emulator", "arm emulator", "sim world" and "workspace" (the arm's box).
    Raises :class:`DeviceNotFound` when an emulator or driver module is missing or an
    emulator does not start; anything already started is stopped first.
    """
    from spectrogui.devices.sim import build_sim_rig

    try:
        from spectrogui.devices.emulators.robotiq import RobotiqEmulator
        from spectrogui.devices.emulators.rtde_process import RTDEEmulatorProcess, pick_free_host
        from spectrogui.devices.robotiq.modbus import RobotiqModbusGripper
        from spectrogui.devices.ur.rtde_arm import URArm
        from spectrogui.devices.workspace import WorkspaceBox
    except ImportError as err:
        raise DeviceNotFound(
            f"the emulated rig needs {err.name or err} ({err}).",
            device="emulated rig",
            hint="pip install pymodbus ur-rtde (ur-rtde has wheels "
            "for x86-64 Linux, CPython 3.9-3.12).",
        ) from None

    sim = build_sim_rig(seed=seed, spectrometer_rate_hz=spectrometer_rate_hz, camera_fps=camera_fps)
    closers: list = []

    def stop_all() -> None:
        while closers:
            try:
                closers.pop()()
            except Exception:  # best effort while unwinding a failed start
                pass

    try:
        gripper_emu = RobotiqEmulator(
            host="127.0.0.1", modbus_port=0, object_width_mm=object_width_mm
        )
        gripper_emu.start()
        closers.append(gripper_emu.stop)
        arm_emu = RTDEEmulatorProcess(host=arm_host or pick_free_host())
        arm_emu.start()
        closers.append(arm_emu.stop)
        gripper = RobotiqModbusGripper(
            f"socket://127.0.0.1:{gripper_emu.modbus_port}", name="gripper"
        )
        workspace = WorkspaceBox(*EMULATED_WORKSPACE)
        arm = URArm(
            arm_emu.host,
            workspace=workspace,
            max_speed_m_s=max_speed_m_s,
            max_acceleration_m_s2=max_acceleration_m_s2,
            name="arm",
        )
    except DeviceError:
        stop_all()
        raise
    except Exception as err:  # emulators raise RuntimeError/OSError when they cannot start
        stop_all()
        raise DeviceNotFound(
            f"an emulator did not start ({err}).",
            device="emulated rig",
            hint="Is another emulated rig still running?",
        ) from None
    return Rig(
        spectrometer=sim.spectrometer,
        scene_camera=sim.scene_camera,
        endoscope_camera=sim.endoscope_camera,
        gripper=gripper,
        arm=arm,
        world=None,
        name="emulated rig",
        closers=closers,
        extras={
            "gripper emulator": gripper_emu,
            "arm emulator": arm_emu,
            "sim world": sim.world,
            "workspace": workspace,
        },
    )
