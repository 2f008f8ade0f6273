"""``spectrogui collect --rig replay:SESSION``: a plan fulfilled by a recording's trials.

A replay cannot grasp: its arm, fingers and spectra are what was recorded. So a collect on a
replay does not move anything; it *replays* recorded trials as the plan's trials:

* each plan entry (class, rotation) takes the first recorded trial of SESSION that completed
  with the same class (and the same rotation, when both have one) and is not taken yet;
* the replay plays SESSION once, at ``--time-scale`` times real time, and every matched
  trial is stored in ``--out`` as the plan entry it fulfils, from the moment the replay
  passes the recorded trial's start to its stop, with the recorded phases marked as they
  pass, the replayed references as its calibration, and the attributes
  ``replayed_from_session`` and ``replayed_from_trial`` saying where it came from;
* the streams between trials are left out (``--roll`` seconds kept around each trial) unless
  ``--record-all``;
* an entry SESSION holds no such trial for is named and stays pending (exit 1); recorded
  trials no entry asks for are not stored.

Trial boundaries are applied on the replayed spectrometer's thread just before the first
spectrum at or past them is delivered (``ReplayClock.on_pass``), so each stored trial holds
exactly the recorded trial's spectra at any speed (frames and states to within one sample). Exit codes as ``collect``: 0 every entry done, 1 some
left pending or a write error, 2 bad arguments, 130 interrupted.
"""

from __future__ import annotations

import sys
import threading
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

__all__ = ["Match", "match_trials", "run_replay_collect"]

NAME = "collect"


@dataclass(frozen=True)
class Match:
    """One plan entry and the recorded trial that fulfils it (``phases``: (name, t_ns))."""

    entry: object  # PlanEntry
    trial_id: int
    start_ns: int
    stop_ns: int
    phases: tuple[tuple[str, int], ...]


def _fail(message: str, code: int = 2) -> int:
    print(f"spectrogui {NAME}: {message}", file=sys.stderr, flush=True)
    return code


def match_trials(recorded, phases_of, entries) -> tuple[list[Match], list]:
    """``(matches in recorded order, entries left unmatched)``. ``recorded``: the replayed
    session's :class:`~spectrogui.core.session.models.TrialInfo`; ``phases_of(trial_id)``:
    its phases; ``entries``: the plan entries still to do."""
    free = [t for t in recorded if t.status == "completed" and t.stop_ns is not None]
    matches, missing = [], []
    for entry in entries:
        for t in free:
            same_rotation = (
                t.rotation_deg is None
                or entry.rotation_deg is None
                or abs(float(t.rotation_deg) - float(entry.rotation_deg)) < 1e-6
            )
            if t.label == entry.label and same_rotation:
                free.remove(t)
                phases = tuple((str(n), int(ts)) for n, ts in phases_of(t.id))
                matches.append(Match(entry, t.id, int(t.start_ns), int(t.stop_ns), phases))
                break
        else:
            missing.append(entry)
    matches.sort(key=lambda m: m.start_ns)
    return matches, missing


def run_replay_collect(args, rig_name: str, *, speed: float, roll: float) -> int:
    """Fulfil ``args.plan`` from the replay ``rig_name`` ("replay:SESSION") into
    ``args.out``; see the module docstring."""
    from spectrogui.commands.termination import Terminated, install_sigterm, restore_sigterm
    from spectrogui.composition import build_station, replay_path
    from spectrogui.core.grasp.plan import PlanError, attach_plan, entry_status, load_plan
    from spectrogui.core.session import Session, SessionError
    from spectrogui.core.session.recorder import Recorder

    if getattr(args, "adaptive", False) or getattr(args, "model", None):
        return _fail(
            f"{rig_name}: --adaptive needs a rig that grasps; a replay plays the recorded "
            "grasps (classify a replay live in the app: spectrogui --rig replay:SESSION)."
        )
    try:
        plan = load_plan(args.plan)
    except PlanError as err:
        return _fail(str(err))
    source = replay_path(rig_name)
    try:
        with Session.open(source, read_only=True) as rec:
            recorded = rec.trials()
            phases = {t.id: rec.phases(t.id) for t in recorded}
            rows = rec.conn.execute(
                "SELECT t_ns, device_t_ns FROM spectra WHERE stream = 'spectrometer' "
                "ORDER BY t_ns, id"
            ).fetchall()
    except SessionError as err:
        return _fail(str(err))

    out = Path(args.out)
    existed = out.exists()
    try:
        session = (
            Session.open(out)
            if existed
            else Session.create(
                out,
                metadata={
                    "rig": f"replay of {source.name}",
                    "created_by": "spectrogui collect",
                    "replayed_from": str(source),
                },
            )
        )
    except SessionError as err:
        return _fail(str(err), 1)
    try:
        attach_plan(session, plan)
    except PlanError as err:
        session.close()
        return _fail(str(err), 1)
    status = entry_status(session, plan)
    todo = [e for e in plan.entries if status[e.index] not in ("completed", "skipped")]
    total = len(plan)
    matches, missing = match_trials(recorded, lambda i: phases.get(i, ()), todo)
    print(
        f"plan: {total} trials into {out} from the recorded trials of {source.name} "
        f"({len(matches)} found, {len(missing)} not in the replay), at {speed:g}x",
        flush=True,
    )
    for e in missing:
        print(
            f"trial {e.index + 1}/{total} {e.label} rotated {e.rotation_deg:g}°: not in the "
            f"replay (no unused completed trial of that class in {source.name}); left pending",
            flush=True,
        )
    if not matches:
        session.close()
        return 1 if missing else 0

    station = build_station(rig_name, replay_speed=speed)
    hub, clock = station.hub, station.replay
    recorder = Recorder(
        hub,
        session,
        frame_rate_hz=args.frame_rate or None,
        trial_roll_s=None if getattr(args, "record_all", False) else roll,
    )
    previous = install_sigterm()
    code = 0
    # A recorded trial holds the spectra that *arrived* in it; the replay plays each spectrum
    # at the time it was taken (min of arrival and device time). So each boundary fires as
    # the first spectrum that arrived at or after it is replayed.
    arrival = np.array([r[0] for r in rows], dtype=np.int64)
    taken = np.array([r[0] if r[1] is None else min(r[0], r[1]) for r in rows], dtype=np.int64)

    def at_spectrum(t_ns: int) -> float:
        k = int(np.searchsorted(arrival, t_ns, side="left"))
        return float(taken[k]) if k < arrival.size else float("inf")

    events = []  # (replayed t_ns it fires at, order, what, match)
    for m in matches:
        # at the same spectrum: a trial's stop, then the next one's start, then its phases
        events.append((at_spectrum(m.start_ns), 1, "start", m))
        events.extend(
            (at_spectrum(t), 2, name, m) for name, t in m.phases if m.start_ns <= t < m.stop_ns
        )
        events.append((at_spectrum(m.stop_ns), 0, "stop", m))
    events.sort(key=lambda e: (e[0], e[1]))
    t_start = time.monotonic()
    lock = threading.Lock()
    pos = [0, 0]  # next event, trials replayed

    def play_until(t_ns: float) -> None:
        """Apply the events up to recorded ``t_ns`` (on the spectrometer's thread, before
        the spectrum of ``t_ns`` is delivered: trial boundaries are exact for spectra)."""
        with lock:
            while pos[0] < len(events) and events[pos[0]][0] <= t_ns:
                _, _, what, m = events[pos[0]]
                pos[0] += 1
                e = m.entry
                tag = f"trial {e.index + 1}/{total} {e.label} rotated {e.rotation_deg:g}°"
                if what == "start":
                    recorder.start_trial_nowait(
                        e.label, e.object_id, e.rotation_deg, plan_index=e.index
                    )
                    recorder.set_trial_attributes(
                        {"replayed_from_session": source.name, "replayed_from_trial": m.trial_id}
                    )
                    print(f"{tag}: replaying recorded trial {m.trial_id}", flush=True)
                elif what == "stop":
                    recorder.mark_phase(None)
                    recorder.stop_trial("completed")
                    pos[1] += 1
                    print(
                        f"{tag}: completed in {(m.stop_ns - m.start_ns) / 1e9:.1f} s "
                        f"(recorded trial {m.trial_id})",
                        flush=True,
                    )
                else:
                    recorder.mark_phase(what)
                    print(f"{tag}: {what}", flush=True)

    clock.on_pass(lambda lap, t_ns: play_until(t_ns))
    try:
        recorder.start()
        calibration = station.calibration.calibration
        if calibration is not None:
            recorder.add_calibration(calibration)
        hub.start()
        try:
            while not clock.finished and pos[0] < len(events):
                time.sleep(0.05)
            # what the last spectrum did not pass: the stop after a recording's last spectrum
            play_until(float("inf"))
        except (KeyboardInterrupt, Terminated):
            code = 130
            with lock:
                pos[0] = len(events)
                if recorder.trial_open:
                    recorder.stop_trial("aborted", "interrupted by the operator")
            print(
                f"spectrogui {NAME}: interrupted; the trial in progress is stored as aborted",
                file=sys.stderr,
                flush=True,
            )
        hub.stop()
        if recorder.trial_open:  # the replay ended before the recorded stop
            recorder.stop_trial("failed", "the replay ended before the recorded trial's stop")
        if not recorder.stop(timeout_s=30.0):
            print(f"spectrogui {NAME}: {recorder.last_error}", file=sys.stderr, flush=True)
            code = code or 1
    finally:
        station.close()
        recorder.stop(timeout_s=5.0)
        restore_sigterm(previous)
        session.close()
    left = total - sum(
        1 for s in entry_status_after(out, plan).values() if s in ("completed", "skipped")
    )
    print(
        f"plan: {pos[1]} trials replayed in {time.monotonic() - t_start:.1f} s; "
        f"{total - left} of {total} done in {out}",
        flush=True,
    )
    if code:
        return code
    return 1 if left else 0


def entry_status_after(out: Path, plan) -> dict[int, str]:
    """The plan's entry status as ``out`` holds it now."""
    from spectrogui.core.grasp.plan import entry_status
    from spectrogui.core.session import Session

    with Session.open(out, read_only=True) as s:
        return entry_status(s, plan)
