"""The live window's recording onto a network share: recorded in a local folder, moved to
the share once stopped; a share that cannot take it leaves the session local and says where.
The network filesystem is faked through the mount table the check reads."""

from __future__ import annotations

import os

import pytest

from spectrogui.core.acquisition.hub import AcquisitionHub
from spectrogui.core.session import Session
from spectrogui.core.session.recording import RecordingControl
from spectrogui.devices.sim import build_sim_rig

from ..waiting import wait_for


@pytest.fixture
def share(tmp_path, monkeypatch):
    import spectrogui.core.session.file_access as fa

    folder = tmp_path / "nas"
    folder.mkdir()
    mounts = [("/", "ext4"), (os.path.realpath(folder), "cifs")]
    monkeypatch.setattr(fa, "_mounts", lambda: mounts)
    monkeypatch.delenv("SPECTROGUI_ASSUME_NETWORK_FS", raising=False)
    monkeypatch.setenv("SPECTROGUI_STAGING_DIR", str(tmp_path / "local"))
    return folder


def _record_a_trial(control, hub, path):
    control.start(path)
    control.start_trial("kiwi/real")
    assert wait_for(
        lambda: control.stats() is not None and control.stats().committed.get("spectrometer", 0),
        timeout=10,
    )
    control.stop()
    assert wait_for(lambda: not control.stopping, timeout=20)


def test_a_recording_for_a_network_share_is_made_locally_and_moved_there_when_stopped(
    share, tmp_path
):
    hub = AcquisitionHub(build_sim_rig(seed=3, spectrometer_rate_hz=100.0, camera_fps=5.0))
    control = RecordingControl(hub, frame_rate_hz=1.0)
    target = share / "lab.sgsession"
    hub.start()
    try:
        control.start(target)
        assert "is on a network filesystem (cifs)" in control.notice
        assert control.path.parent == tmp_path / "local"  # what the window shows and reviews
        assert not target.exists()
        control.start_trial("kiwi/real")
        assert wait_for(lambda: control.stats().committed.get("spectrometer", 0) > 0, timeout=10)
        control.stop()
        assert wait_for(lambda: not control.stopping, timeout=20)
    finally:
        control.shutdown()
        hub.stop()
    assert control.path == target and control.notice == f"Moved the session to {target}."
    assert sorted(p.name for p in share.iterdir()) == ["lab.sgsession"]
    assert list((tmp_path / "local").iterdir()) == []
    with Session.open(target, read_only=True) as s:
        assert s.counts()["spectrometer"] > 0


def test_a_share_that_refuses_the_file_leaves_the_session_local_and_named(
    share, tmp_path, monkeypatch
):
    import spectrogui.core.session.staging as staging

    def unplugged(*_a, **_k):
        raise OSError(112, "Host is down")

    monkeypatch.setattr(staging.os, "replace", unplugged)
    hub = AcquisitionHub(build_sim_rig(seed=3, spectrometer_rate_hz=100.0, camera_fps=5.0))
    control = RecordingControl(hub, frame_rate_hz=1.0)
    hub.start()
    try:
        _record_a_trial(control, hub, share / "lab.sgsession")
    finally:
        control.shutdown()
        hub.stop()
    (kept,) = (tmp_path / "local").glob("*lab.sgsession")
    assert f"it is kept in {kept}" in control.last_error
    assert list(share.iterdir()) == []
    with Session.open(kept, read_only=True) as s:
        assert s.trials()[0].counts["spectrometer"] > 0
