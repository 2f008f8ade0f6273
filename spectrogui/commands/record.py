"""``spectrogui record``: record the simulated rig (or a replayed session) into a session
file, headless. ``spectrogui record --rig replay:SESSION [--speed X] [--loop --seconds S]
--out FILE [--label CLASS]`` records a replay as one trial with the replayed session's
references.

``spectrogui record --sim --seconds S --out FILE [--label CLASS] [--rate HZ]
[--frame-rate HZ] [--seed N] [--time-scale X] [--calibration FILE|home | --no-calibration]
[--integration-time MS] [--scans-to-average N]`` records every stream of the simulated rig
for S seconds as one trial labelled CLASS (default: the object the simulated table holds,
"green apple/real" unless ``--label`` names another simulated object, which is then placed
on the table). An existing FILE is opened and the trial is added to it. Before the trial the session gets
dark/white references as ``collect`` gives them (:mod:`spectrogui.commands.calibration_steps`:
those it holds while valid, ``--calibration``, or new ones the simulated table places the cap
and the tile for; ``--no-calibration`` records raw counts on purpose); their lines go to
stderr.

Output: a progress line per second on stderr (seconds, spectra committed, queue depth); after
every commit one machine-readable line on stdout, flushed::

    committed spectrometer=N scene=N endoscope=N gripper=N arm=N

(samples this run has committed so far), and a summary at the end. Ctrl+C (or SIGTERM) stops
cleanly: the trial is stopped as "aborted" and everything received is written (exit 130).
No Qt is imported.
"""

from __future__ import annotations

import argparse
import sys
import threading
import time
from pathlib import Path

from spectrogui.commands import calibration_steps
from spectrogui.commands.arg_types import (
    MAX_SIM_RATE_HZ,
    add_sim_rig_arguments,
    sim_rig_values,
    time_scale,
)
from spectrogui.commands.termination import Terminated, install_sigterm, restore_sigterm

NAME = "record"
HELP = "record the simulated rig into a session file (headless)"

_STREAM_ORDER = ("spectrometer", "scene", "endoscope", "gripper", "arm")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Arguments of ``spectrogui record``."""
    parser.add_argument(
        "--sim", action="store_true", help="record the simulated rig (the only rig in this version)"
    )
    parser.add_argument(
        "--rig",
        metavar="replay:SESSION",
        default=argparse.SUPPRESS,
        help="record a replayed session instead of the simulated rig: its streams are "
        "played as the devices (with --speed X, --loop) and recorded into --out",
    )
    parser.add_argument(
        "--speed",
        dest="time_scale",
        type=time_scale,
        default=argparse.SUPPRESS,
        metavar="X",
        help="replay speed, times real time (default 1; the same as --time-scale)",
    )
    parser.add_argument(
        "--loop", action="store_true", default=argparse.SUPPRESS, help="replay in a loop"
    )
    parser.add_argument(
        "--seconds",
        type=float,
        default=None,
        metavar="S",
        help="how long to record, in seconds (default 10; a replay: until it ends)",
    )
    parser.add_argument(
        "--out",
        required=True,
        metavar="FILE",
        help="session file to write (.sgsession); an existing one gets a new trial",
    )
    parser.add_argument(
        "--label",
        metavar="CLASS",
        help="class label of the trial (default: the simulated object on "
        "the table); a simulated object id also puts it on the table",
    )
    parser.add_argument(
        "--frame-rate",
        type=float,
        default=10.0,
        metavar="HZ",
        help="camera frames stored per second per camera (default 10; 0 stores every frame)",
    )
    add_sim_rig_arguments(parser)
    calibration_steps.add_arguments(parser)


#: Fastest rate the simulated spectrometer reaches: its shortest integration is 0.1 ms and
#: :func:`integration_for` leaves a fifth of the period free.
MAX_RATE_HZ = MAX_SIM_RATE_HZ


def integration_for(rate_hz: float) -> float:
    """Integration time in ms short enough for the simulated spectrometer to reach
    ``rate_hz`` spectra/s (10 ms, the default, up to 80 spectra/s; at least 0.1 ms)."""
    return max(0.1, round(min(10.0, 0.8 * 1000.0 / rate_hz), 2))


def _fail(message: str, code: int = 2) -> int:
    print(f"spectrogui {NAME}: {message}", file=sys.stderr)
    return code


def _out_problem(out: Path) -> str | None:
    """What makes ``--out`` unusable, checked before anything is started."""
    from spectrogui.core.session.file_access import folder_problem, name_problem, read_only_reason

    problem = name_problem(out)
    if problem:
        return f"--out {out.name[:40]}... cannot be created: {problem}"
    if out.is_dir():
        return f"--out {out} is a folder: name a session file (e.g. {out}/run.sgsession)."
    if out.exists():
        why = read_only_reason(out)
        return f"--out {out} cannot be recorded into: {why}." if why else None
    problem = folder_problem(out)
    return f"--out {out} cannot be created: {problem}" if problem else None


def _counts_line(counts: dict[str, int]) -> str:
    names = list(_STREAM_ORDER) + sorted(set(counts) - set(_STREAM_ORDER))
    return "committed " + " ".join(f"{n}={counts.get(n, 0)}" for n in names)


def run(args) -> int:
    """Record; returns 0 on success, 130 after Ctrl+C, 1 if samples could not be written,
    2 for bad arguments. ``--out`` on a network folder is recorded locally and moved there
    when finished (:mod:`spectrogui.commands.staged_output`)."""
    from spectrogui.commands.staged_output import run_staged

    return run_staged(args, NAME, _run)


def _run(args) -> int:
    from spectrogui.composition import replay_path

    rig_spec = str(getattr(args, "rig", "sim"))
    replay = replay_path(rig_spec)
    if not args.sim and replay is None:
        return _fail(
            "only the simulated rig or a replay is recorded: add --sim or --rig replay:SESSION."
        )
    if replay is None and rig_spec != "sim":
        return _fail(f"record drives the simulated rig or a replay, not --rig {rig_spec}.")
    if replay is not None:
        return _record_replay(args, rig_spec)
    try:
        seed, rate, scale = sim_rig_values(args)
    except ValueError as err:
        return _fail(str(err))
    seconds = float(10.0 if args.seconds is None else args.seconds)
    if not (seconds > 0 and seconds < float("inf")):
        return _fail(f"--seconds must be a positive number, not {args.seconds:g}.")
    if not (args.frame_rate >= 0 and args.frame_rate < float("inf")):
        return _fail(f"--frame-rate must be 0 or more frames/s, not {args.frame_rate:g}.")
    problem = calibration_steps.check_arguments(args)
    if problem:
        return _fail(problem)
    out = Path(args.out)
    problem = _out_problem(out)
    if problem:
        return _fail(problem)
    home = getattr(args, "home", None)

    from spectrogui.composition import build_station
    from spectrogui.core.acquisition.hub import SPECTRUM
    from spectrogui.core.session import Session
    from spectrogui.core.session.recorder import Recorder, RecorderError

    station = build_station(
        "sim",
        seed=seed,
        spectrometer_rate_hz=rate,
        n_scans=calibration_steps.n_scans(home),
        time_scale=scale,
    )
    rig, hub = station.rig, station.hub
    world = rig.world
    label = args.label
    if label is not None:
        if not label.strip():
            return _fail("--label must not be empty.")
        if label in world.target_ids:
            world.place(label)
    else:
        label = world.target
    # Open (or create) only after the arguments and references are known good: a bad call
    # leaves no file.
    existed = out.exists()
    session = Session.open(out) if existed else None
    settings = calibration_steps.spectrometer_settings(args, rate)
    calibration_steps.configure(hub, settings)
    try:
        refs = _references(args, station, session, settings, home)
    except calibration_steps.CalibrationFailed as err:
        if session is not None:
            session.close()
        return _fail(str(err), 1)
    if session is None:
        session = Session.create(
            out, metadata={"rig": rig.name, "seed": seed, "created_by": "spectrogui record"}
        )
    print_lock = threading.Lock()

    def on_commit(committed: dict[str, int]) -> None:
        with print_lock:
            print(_counts_line(committed), flush=True)

    recorder = Recorder(hub, session, frame_rate_hz=args.frame_rate or None, on_commit=on_commit)
    previous = install_sigterm()
    status, reason, code = "completed", "", 0
    trial_id = None
    t_start = time.monotonic()
    try:
        try:
            recorder.start()
            if refs.calibration is not None:  # queued first: the trial refers to it
                recorder.add_calibration(refs.calibration)
            recorder.set_meta(
                calibration_steps.META_CALIBRATION,
                "references" if refs.calibration is not None else calibration_steps.RAW,
            )
            trial_id = recorder.start_trial(label=label)
            print(
                f"recording trial {trial_id} ({label}) into {out}"
                f"{' (appending)' if existed else ''} for {seconds:g} s: spectrometer "
                f"{rate:g}/s at {settings[0]:g} ms, frames "
                f"{args.frame_rate:g}/s per camera",
                file=sys.stderr,
                flush=True,
            )
            hub.start()
            t_start = time.monotonic()
            next_report = 1.0
            warned = ""
            while True:
                elapsed = time.monotonic() - t_start
                if elapsed >= next_report:
                    warned = _progress(recorder, elapsed, SPECTRUM, warned)
                    next_report += 1.0
                if recorder.disk_full:
                    status, reason, code = "failed", recorder.disk_full, 1
                    print(f"spectrogui {NAME}: {recorder.disk_full}", file=sys.stderr, flush=True)
                    break
                if elapsed >= seconds:
                    break
                time.sleep(min(0.1, max(0.0, seconds - elapsed)))
        except (KeyboardInterrupt, Terminated):
            status, reason, code = "aborted", "interrupted by the operator", 130
            print(
                f"spectrogui {NAME}: interrupted; stopping the trial as aborted",
                file=sys.stderr,
                flush=True,
            )
        except RecorderError as err:
            status, reason, code = "failed", str(err), 1
            print(f"spectrogui {NAME}: {err}", file=sys.stderr, flush=True)
        # Stop the devices first, so the trial holds every sample they delivered.
        hub.stop()
        if recorder.trial_open:
            try:
                recorder.stop_trial(status, reason)
            except RecorderError:
                pass
        complete = recorder.stop(timeout_s=30.0)
    finally:
        hub.stop()
        recorder.stop(timeout_s=5.0)
        restore_sigterm(previous)
        session.close()
    elapsed = time.monotonic() - t_start
    committed = recorder.committed
    if not complete and not recorder.disk_full:
        print(
            f"spectrogui {NAME}: {recorder.queue_depth} samples could not be written: "
            f"{recorder.last_error}",
            file=sys.stderr,
        )
        code = 1
    dropped = recorder.stats().dropped or {}
    if dropped:
        lost = ", ".join(f"{n} {k}" for k, n in sorted(dropped.items()))
        print(f"spectrogui {NAME}: not written (disk full): {lost}", file=sys.stderr)
    if trial_id is None:
        return code or 1
    # The last line says what the file says (status and counts as `info` reads them).
    in_file = _trial_in_file(out, trial_id)
    if in_file is not None:
        status, counts = in_file
        if status not in ("completed", "aborted") or (status == "aborted" and code == 0):
            code = code or 1
        committed = counts
    size_mb = sum(p.stat().st_size for p in (out, Path(f"{out}-wal")) if p.exists()) / 1e6
    parts = ", ".join(f"{committed.get(n, 0)} {n}" for n in _STREAM_ORDER)
    print(
        f"trial {trial_id} ({label}) {status}: {parts} in {elapsed:.1f} s "
        f"-> {out} ({size_mb:.1f} MB)",
        flush=True,
    )
    return code


def _record_replay(args, rig_spec: str) -> int:
    """``record --rig replay:SESSION``: the replayed streams into ``--out`` as one trial,
    calibrated with the replayed session's references, until the replay ends (or
    ``--seconds``)."""
    from spectrogui.composition import build_station
    from spectrogui.core.acquisition.hub import SPECTRUM
    from spectrogui.core.session import Session
    from spectrogui.core.session.recorder import Recorder

    # --speed/--time-scale of record, else the top-level --speed
    args.time_scale = getattr(args, "time_scale", getattr(args, "speed", 1.0))
    try:
        _, _, speed = sim_rig_values(args)
    except ValueError as err:
        return _fail(str(err))
    loop = bool(getattr(args, "loop", False))
    if args.seconds is not None and not (0 < args.seconds < float("inf")):
        return _fail(f"--seconds must be a positive number, not {args.seconds:g}.")
    if loop and args.seconds is None:
        return _fail("a looping replay never ends: give --seconds.")
    out = Path(args.out)
    station = build_station(rig_spec, replay_speed=speed, replay_loop=loop)
    hub, clock = station.hub, station.replay
    existed = out.exists()
    try:
        session = (
            Session.open(out)
            if existed
            else Session.create(
                out, metadata={"rig": station.rig.name, "created_by": "spectrogui record"}
            )
        )
    except BaseException:
        station.close()
        raise
    recorder = Recorder(hub, session, frame_rate_hz=args.frame_rate or None)
    previous = install_sigterm()
    status, reason, code = "completed", "", 0
    t_start = time.monotonic()
    try:
        recorder.start()
        calibration = station.calibration.calibration
        if calibration is not None:
            recorder.add_calibration(calibration)
        recorder.set_meta(
            calibration_steps.META_CALIBRATION,
            "references" if calibration is not None else calibration_steps.RAW,
        )
        trial_id = recorder.start_trial(label=args.label)
        print(
            f"recording the replay of {rig_spec[len('replay:') :]} at {speed:g}x into {out}",
            file=sys.stderr,
            flush=True,
        )
        hub.start()
        t_start = time.monotonic()
        next_report = 1.0
        try:
            while True:
                elapsed = time.monotonic() - t_start
                if args.seconds is not None and elapsed >= args.seconds:
                    break
                if clock.finished and "ended" in hub.stats()[SPECTRUM].error:
                    break
                if elapsed >= next_report:
                    _progress(recorder, elapsed, SPECTRUM)
                    next_report += 1.0
                time.sleep(0.05)
        except (KeyboardInterrupt, Terminated):
            status, reason, code = "aborted", "interrupted by the operator", 130
        hub.stop()
        recorder.stop_trial(status, reason)
        if not recorder.stop(timeout_s=30.0):
            print(f"spectrogui {NAME}: {recorder.last_error}", file=sys.stderr)
            code = 1
    finally:
        station.close()
        recorder.stop(timeout_s=5.0)
        restore_sigterm(previous)
        session.close()
    committed = recorder.committed
    parts = ", ".join(f"{committed.get(n, 0)} {n}" for n in _STREAM_ORDER)
    print(
        f"trial {trial_id} ({args.label or 'unlabelled'}) {status}: {parts} in "
        f"{time.monotonic() - t_start:.1f} s -> {out}",
        flush=True,
    )
    return code


def _references(args, station, session, settings, home):
    """The references the trial records with (``calibration_steps.References``). New ones
    are taken before the recording starts, with the hub running only for them, so the
    trial still holds every sample the recorder stores."""

    def say(line: str) -> None:
        print(line, file=sys.stderr, flush=True)

    def take():
        station.hub.start()
        try:
            return calibration_steps.take_references(
                station.calibration, ask=calibration_steps.asker(station, args), say=say
            )
        finally:
            station.hub.stop()  # started again with the recording

    return calibration_steps.choose_references(
        args,
        session.calibration() if session is not None else None,
        settings,
        take=take,
        say=say,
        max_age_s=calibration_steps.max_age_s(home),
    )


def _trial_in_file(out: Path, trial_id: int) -> tuple[str, dict[str, int]] | None:
    """(status, counts) of the trial as the file holds it, None if it cannot be read."""
    from spectrogui.core.session import Session, SessionError

    try:
        with Session.open(out, read_only=True) as s:
            t = s.trial(trial_id)
            return t.status, dict(t.counts)
    except (SessionError, OSError, ValueError):
        return None


def _progress(recorder, elapsed: float, spectrum_stream: str, warned: str = "") -> str:
    """One progress line on stderr, and once the disk runs low a warning line; returns the
    warning shown so far."""
    st = recorder.stats()
    if st.disk_warning and st.disk_warning != warned:
        print(f"spectrogui {NAME}: warning: {st.disk_warning}", file=sys.stderr, flush=True)
        warned = st.disk_warning
    line = (
        f"{elapsed:5.0f} s  spectra committed {st.committed.get(spectrum_stream, 0):>8}  "
        f"queue {st.queue_depth:>6}  {st.mb_per_s:5.1f} MB/s"
    )
    if st.failing:
        line += f"  WRITE ERROR: {st.last_error}"
    print(line, file=sys.stderr, flush=True)
    return warned
