"""What every recorded grasp must show, shared by the sequence and wizard tests."""

from __future__ import annotations

import numpy as np

TRIAL_PHASES = ["CLOSE", "LIFT", "HOLD", "LOWER", "RELEASE"]


def check_grasp_trials(s, trials) -> None:
    """Each trial of ``trials`` (in session ``s``): phases CLOSE..RELEASE in order from its
    start, the PRE-GRASP scene and GRASP endoscope snapshots just before it with their frames
    stored, and exactly the spectra between its start and stop, tagged with those phases;
    spectra outside every trial never carry LIFT, HOLD or LOWER."""
    frames = {st: {t for _, t in s.frame_index(None, st)} for st in ("scene", "endoscope")}
    snaps = [(t, stream, msg) for t, kind, stream, msg in s.events() if kind == "snapshot"]
    all_spectra = s.spectra(None)
    prev_stop = 0
    for tr in trials:
        phases = s.phases(tr.id)
        assert [n for n, _ in phases] == TRIAL_PHASES
        times = [t for _, t in phases]
        assert times == sorted(times) and times[0] == tr.start_ns
        mine = [(t, stream, msg) for t, stream, msg in snaps if prev_stop <= t < tr.start_ns]
        assert [(stream, msg.split()[0]) for _, stream, msg in mine] == [
            ("scene", "PRE_GRASP"),
            ("endoscope", "GRASP"),
        ]
        for _t, stream, msg in mine:
            frame_t = int(msg.split("t_ns=")[1].split()[0])
            assert frame_t in frames[stream], "the snapshot frame is stored"
        prev_stop = tr.stop_ns
        sp = s.spectra(tr.id)
        assert len(sp) > 10
        assert set(sp.phase) <= set(TRIAL_PHASES) and "HOLD" in sp.phase
        assert sp.t_ns.min() >= tr.start_ns and sp.t_ns.max() < tr.stop_ns
        inside = (all_spectra.t_ns >= tr.start_ns) & (all_spectra.t_ns < tr.stop_ns)
        assert np.all(all_spectra.trial_id[inside] == tr.id)
    outside = all_spectra.trial_id == -1
    assert outside.any(), "spectra before CLOSE and after RELEASE belong to no trial"
    assert not set(p for p, o in zip(all_spectra.phase, outside) if o) & {"LIFT", "HOLD", "LOWER"}
