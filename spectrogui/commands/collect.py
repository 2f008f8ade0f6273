"""``spectrogui collect``: run a dataset plan's grasps one after another, headless.

``spectrogui collect --rig sim|emulated|FILE --plan PLAN.toml --out SESSION [--yes]
[--roll S | --record-all] [--speed M/S] [--hold S] [--grip-speed F] [--rate HZ] [--frame-rate HZ]
[--seed N] [--time-scale X]`` runs
every trial of the plan (see ``resources/example_plan.toml``) with the grasp sequence on the
rig (on ``--rig replay:SESSION`` the plan's trials are SESSION's recorded trials of the same
classes, replayed at ``--time-scale``: see :mod:`spectrogui.commands.collect_replay`), recording every stream into SESSION during each trial plus ``--roll`` seconds (0.5)
before and after it; between trials nothing is written (``--record-all`` keeps everything). Before each trial (so also before the first
motion) it asks on the terminal: "Place Kiwi (real), rotated 20°, then press Enter".
``--yes`` answers every prompt (allowed only on the simulated rig). On the simulated rig,
placing the object is done for you (the simulated table gets the class's material). With a
rig file the waypoints, motion limits and grip force threshold come from the file.

Before the first trial the session gets dark/white references (see
:mod:`spectrogui.commands.calibration_steps`): the ones it holds while they are valid for
``--integration-time`` and ``--scans-to-average``, else new ones (placed by the simulated table
on the sim and emulated rigs, asked for on the terminal on a real one), or ``--calibration
FILE|home``; ``--no-calibration`` records raw counts on purpose. A plan with
``recalibrate_every`` ("5 trials", "30 min") re-takes them between trials.

An existing SESSION holding the same plan is resumed at the first trial that has not
completed; failed trials are offered again ("r" retry, "s" skip with a reason, "q" quit).
Ctrl+C (or SIGTERM) aborts the trial in progress: the arm stops, the trial is stored as
"aborted" with its data, and the command exits with 130.

Progress lines go to stdout: ``trial 3/4 kiwi/fake rotated 0°: CLOSE`` while running and
``trial 3/4 kiwi/fake rotated 0°: completed in 2.1 s`` after each. Exit codes: 0 plan done
(or stopped by "q" with nothing failed), 1 an error (device, file, a failed trial left),
2 bad arguments or plan file, 130 interrupted. No Qt is imported.
"""

from __future__ import annotations

import argparse
import sys
import threading
import time
from pathlib import Path

from spectrogui.commands import calibration_steps
from spectrogui.commands.arg_types import (
    add_sim_rig_arguments,
    sim_rig_values,
    time_scale_problem,
)
from spectrogui.commands.termination import Terminated, install_sigterm, restore_sigterm

NAME = "collect"
HELP = "run a dataset plan's grasps on the rig, headless, resuming an unfinished plan"

#: Attempts per plan entry when --yes answers "retry" by itself.
_AUTO_RETRIES = 2


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Arguments of ``spectrogui collect``."""
    parser.add_argument(
        "--rig",
        metavar="sim|emulated|FILE",
        default=argparse.SUPPRESS,
        help="rig to drive: 'sim' (default) is the simulated rig, 'emulated' "
        "the real gripper/arm drivers on protocol emulators, FILE a rig "
        "file (waypoints, limits and force come from it)",
    )
    parser.add_argument(
        "--plan",
        required=True,
        metavar="PLAN.toml",
        help="dataset plan (see resources/example_plan.toml)",
    )
    parser.add_argument(
        "--out",
        required=True,
        metavar="SESSION",
        help="session file (.sgsession); an existing one is resumed",
    )
    parser.add_argument(
        "--yes", action="store_true", help="answer every prompt (simulated rig only)"
    )
    parser.add_argument(
        "--speed", type=float, default=0.1, metavar="M/S", help="arm speed in m/s (default 0.1)"
    )
    parser.add_argument(
        "--hold", type=float, default=1.0, metavar="S", help="HOLD duration in seconds (default 1)"
    )
    parser.add_argument(
        "--grip-speed",
        type=float,
        default=0.5,
        metavar="F",
        help="finger speed, 0-1 of the maximum (default 0.5)",
    )
    parser.add_argument(
        "--no-held-check",
        dest="check_held",
        action="store_false",
        help="do not fail a trial when the object slips out of the fingers "
        "during LIFT, HOLD or LOWER",
    )
    parser.add_argument(
        "--roll",
        type=float,
        default=0.5,
        metavar="S",
        help="seconds recorded before each trial's start and after its stop (default 0.5); "
        "the time between trials is not recorded",
    )
    parser.add_argument(
        "--record-all",
        action="store_true",
        help="record every stream all the time, also between trials",
    )
    parser.add_argument(
        "--frame-rate",
        type=float,
        default=10.0,
        metavar="HZ",
        help="camera frames stored per second per camera (default 10; 0 stores every frame)",
    )
    add_sim_rig_arguments(parser)
    parser.add_argument(
        "--adaptive",
        action="store_true",
        help="adaptive grasp: close slowly while --model classifies; a decision before "
        "contact grips with that class's grasp profile (taxonomy), else the gentlest",
    )
    parser.add_argument("--model", metavar="MODEL", help="model file (.sgmodel) for --adaptive")
    parser.add_argument(
        "--force-cap",
        type=float,
        default=235.0,
        metavar="N",
        help="the plan's grip force cap in N for --adaptive (default 235): a grasp profile "
        "above it is refused",
    )
    parser.add_argument(
        "--approach-speed",
        type=float,
        default=0.05,
        metavar="0-1",
        help="finger speed while undecided, for --adaptive (default 0.05)",
    )
    calibration_steps.add_arguments(parser)


class _Quit(Exception):
    """The operator answered "q" (or the input ended)."""


def _fail(message: str, code: int = 2) -> int:
    print(f"spectrogui {NAME}: {message}", file=sys.stderr, flush=True)
    return code


def _ask(prompt: str, yes: bool, answer: str = "") -> str:
    """Ask on the terminal; with ``yes`` print the prompt and return ``answer``."""
    if yes:
        print(f"{prompt} [--yes]", flush=True)
        return answer
    try:
        return input(prompt + " ").strip()
    except EOFError:
        raise _Quit(
            "no answer (end of input); use --yes on the simulated rig to answer "
            "prompts automatically."
        ) from None


class _Calibrating:
    """The references the trials use: stored with the recording, re-taken between trials
    when the plan's ``recalibrate_every`` (or their staleness) asks for it."""

    def __init__(self, policy, settings, take, say, recorder, max_age_s: float) -> None:
        self.policy = policy
        self.max_age_s = max_age_s
        self.settings = settings
        self.take = take
        self.say = say
        self.recorder = recorder
        self.calibration = None
        self.since = time.monotonic()
        self.trials_since = 0

    def use(self, refs) -> None:
        """Record with ``refs`` (a ``calibration_steps.References``) from now on."""
        from spectrogui.commands.calibration_steps import META_CALIBRATION, RAW

        if refs.calibration is None:
            self.recorder.set_meta(META_CALIBRATION, RAW)
            return
        if refs.new:  # queued before the next trial: it refers to these references
            self.recorder.add_calibration(refs.calibration)
        self.recorder.set_meta(META_CALIBRATION, "references")
        self.calibration = refs.calibration
        self.since = time.monotonic()
        self.trials_since = 0

    def between_trials(self) -> None:
        """Re-take the references if the plan asks for it now (none with --no-calibration)."""
        if self.policy is None or self.calibration is None or self.trials_since == 0:
            return
        from spectrogui.commands.calibration_steps import References

        reasons = []
        if self.policy.due(self.trials_since, time.monotonic() - self.since):
            reasons.append(f"the plan re-takes them every {self.policy}")
        it, n = self.settings
        reasons += self.calibration.staleness(
            integration_time_ms=it, scans_to_average=n, max_age_s=self.max_age_s
        )
        if reasons:
            self.say(f"calibrating again: {'; '.join(reasons)}")
            self.use(References(self.take(), True, "taken"))


def run(args) -> int:
    """Run the plan; see the module docstring for the exit codes. ``--out`` on a network
    folder is recorded locally and moved there when finished."""
    from spectrogui.commands.staged_output import run_staged

    return run_staged(args, NAME, _run_owning)


def _run_owning(args) -> int:
    owned: list = []  # the station (the emulated rig's emulators too) and the live
    try:  # classifier, stopped on every way out, the classifier first
        return _run(args, owned)
    finally:
        for thing in owned:
            stop = getattr(thing, "close", None) or thing.stop
            stop()


def _rig_config(rig_name: str):
    """The RigConfig of ``--rig FILE`` (None for "sim", "emulated" and a replay)."""
    if rig_name in ("sim", "emulated") or str(rig_name).startswith("replay:"):
        return None
    from spectrogui.devices.config import RigConfig

    return RigConfig.load(rig_name)


def _run(args, owned: list) -> int:
    rig_name = getattr(args, "rig", "sim")
    replay = str(rig_name).startswith("replay:")
    if args.yes and not replay and rig_name != "sim":
        return _fail(
            "--yes is allowed only on the simulated rig ('--rig sim'): on a real "
            "rig the operator answers every prompt."
        )
    from spectrogui.devices.base import DeviceError

    try:
        rig_config = _rig_config(rig_name)
    except ValueError as err:  # RigConfigError: one line naming the file and key
        return _fail(str(err))
    rig_sequence = rig_config.sequence_settings() if rig_config is not None else {}
    if rig_config is not None and rig_sequence["waypoints"] is None and not rig_config.arm.is_sim:
        return _fail(
            f"{rig_name}: [waypoints] is missing: a real arm needs HOME, PRE_GRASP "
            "and GRASP (teach them in the grasp wizard or write them in the file)."
        )
    try:
        seed, rate, scale = sim_rig_values(args)
    except ValueError as err:
        return _fail(str(err))
    problem = time_scale_problem(rig_name, scale)
    if problem:
        return _fail(problem)
    if not (args.frame_rate >= 0 and args.frame_rate < float("inf")):
        return _fail(f"--frame-rate must be 0 or more frames/s, not {args.frame_rate:g}.")
    roll = float(getattr(args, "roll", 0.5))
    if not 0 <= roll < float("inf"):
        return _fail(f"--roll must be 0 or more seconds, not {roll:g}.")
    if replay:  # the plan's trials are the recorded ones, replayed (see collect_replay)
        from spectrogui.commands.collect_replay import run_replay_collect

        return run_replay_collect(
            args, rig_name, speed=scale if scale is not None else 1.0, roll=roll
        )
    problem = calibration_steps.check_arguments(args)
    if problem:
        return _fail(problem)

    from spectrogui.core.grasp.plan import PlanError, attach_plan, entry_status, load_plan
    from spectrogui.core.grasp.sequence import SequenceConfig
    from spectrogui.core.taxonomy.classes import default_taxonomy

    model = None
    adaptive = {}
    if getattr(args, "adaptive", False):
        if not args.model:
            return _fail("--adaptive needs --model MODEL (a .sgmodel file).")
        from spectrogui.composition import app_home
        from spectrogui.core.model.model_file import load_model
        from spectrogui.core.taxonomy.classes import TaxonomyError
        from spectrogui.core.taxonomy.editing import TAXONOMY_FILE, TaxonomyStore

        try:
            model = load_model(args.model)
        except (OSError, ValueError) as err:
            return _fail(f"--model {args.model}: {err}")
        try:
            store = TaxonomyStore(app_home(getattr(args, "home", None)) / TAXONOMY_FILE)
        except TaxonomyError as err:
            return _fail(str(err))
        adaptive = {
            "adaptive": True,
            "profiles": store.taxonomy.profiles,
            "force_cap_n": args.force_cap,
            "approach_speed": args.approach_speed,
        }
    elif getattr(args, "model", None):
        return _fail("--model is used by --adaptive: add --adaptive.")
    try:
        config = SequenceConfig(
            **adaptive,
            speed_m_s=args.speed,
            hold_s=args.hold,
            grip_speed=args.grip_speed,
            check_held=args.check_held,
            **rig_sequence,
        ).checked()
    except ValueError as err:
        return _fail(f"bad motion setting: {err}.")
    try:
        plan = load_plan(args.plan)
    except PlanError as err:
        return _fail(str(err))
    taxonomy = default_taxonomy()

    from spectrogui.composition import SessionRecording, build_station
    from spectrogui.core.session import Session
    from spectrogui.core.session.recorder import Recorder

    out = Path(args.out)
    home = getattr(args, "home", None)
    try:
        station = build_station(
            rig_config if rig_config is not None else rig_name,
            seed=seed,
            spectrometer_rate_hz=rate,
            n_scans=calibration_steps.n_scans(home),
            time_scale=scale,
        )
    except DeviceError as err:
        return _fail(str(err), 1)
    owned.append(station)
    rig, hub = station.rig, station.hub
    existed = out.exists()
    metadata = {"rig": rig.name, "seed": seed, "created_by": "spectrogui collect"}
    if rig_config is not None:
        metadata["rig_config"] = rig_config.to_dict()
    session = Session.open(out) if existed else Session.create(out, metadata=metadata)
    try:
        attach_plan(session, plan)
    except PlanError as err:
        session.close()
        return _fail(str(err), 1)
    status = entry_status(session, plan)
    total = len(plan)
    todo = [e for e in plan.entries if status[e.index] not in ("completed", "skipped")]
    done = total - len(todo)
    name = f" {plan.name!r}" if plan.name else ""
    if not todo:
        session.close()
        print(f"plan{name} is already complete in {out}: {total} of {total} trials.", flush=True)
        return 0
    first = todo[0]
    if existed and done:
        print(
            f"resuming plan{name} in {out} at trial {first.index + 1} of {total} "
            f"({done} done"
            + (
                f", the last attempt {status[first.index]}"
                if status[first.index] not in ("pending",)
                else ""
            )
            + ")",
            flush=True,
        )
    else:
        print(f"plan{name}: {total} trials into {out}", flush=True)

    settings = calibration_steps.spectrometer_settings(args, rate)
    calibration_steps.configure(hub, settings)
    stored = session.calibration()  # read now: once recording, the writer owns the session
    recorder = Recorder(
        hub,
        session,
        frame_rate_hz=args.frame_rate or None,
        trial_roll_s=None if getattr(args, "record_all", False) else roll,
    )
    current = {"tag": ""}
    print_lock = threading.Lock()

    def on_change(state, message) -> None:
        if state.value == "running" and message.isupper():
            with print_lock:
                print(f"{current['tag']}: {message}", flush=True)

    def say(line: str) -> None:
        with print_lock:
            print(line, flush=True)

    ask = calibration_steps.asker(station, args)
    if ask is not None and args.yes:
        ask = lambda prompt: _ask(prompt, True)  # noqa: E731

    def take():
        return calibration_steps.take_references(station.calibration, ask=ask, say=say)

    max_age_s = calibration_steps.max_age_s(home)
    calibrating = _Calibrating(plan.recalibrate_every, settings, take, say, recorder, max_age_s)

    # The simulated table (also the emulated rig's) gets each trial's object.
    run = station.plan_run(
        plan, SessionRecording(recorder, session), config=config, taxonomy=taxonomy
    )
    seq = run.sequence
    seq.on_change = on_change
    live = None
    if model is not None:
        from spectrogui.core.model.live_engine import LiveClassification

        live = LiveClassification(
            hub,
            lambda: calibrating.calibration,
            predictions=recorder,
            phases=recorder.timeline,
            taxonomy=taxonomy,
        )
        live.set_model(model)
        seq.decision = live.decision_since
        owned.insert(0, live)
    run.confirm_first_motion()  # the terminal prompt before every trial is the confirmation
    previous = install_sigterm()
    code = 0
    try:
        try:
            recorder.start()
            hub.start()
            if live is not None:
                live.start()
            refs = calibration_steps.choose_references(
                args, stored, settings, take=take, say=say, max_age_s=max_age_s
            )
            calibrating.use(refs)
            attempts: dict[int, int] = {}
            while (entry := run.current) is not None:
                calibrating.between_trials()
                tag = (
                    f"trial {entry.index + 1}/{total} {entry.label} rotated {entry.rotation_deg:g}°"
                )
                current["tag"] = tag
                attempts[entry.index] = attempts.get(entry.index, 0) + 1
                answer = _ask(
                    f"Place {entry.describe(taxonomy)}, then press Enter (q to quit):", args.yes
                )
                if answer.lower().startswith("q"):
                    raise _Quit("stopped by the operator")
                run.start_current()
                calibrating.trials_since += 1
                while (result := run.wait(0.05)) is None:  # Ctrl+C gets through
                    pass
                if result.status == "completed":
                    print(f"{tag}: completed in {result.duration_s:.1f} s", flush=True)
                    if seq.last_decision is not None:
                        d = seq.last_decision
                        print(
                            f"{tag}: decided {d['decided_class'] or 'nothing'}"
                            f"{' before contact' if d['decided_before_contact'] else ''}, "
                            f"gripped with {d['grip_force_n']:g} N ({d['profile']} profile)",
                            flush=True,
                        )
                    continue
                print(f"{tag}: {result.status}: {result.reason}", flush=True)
                if args.yes:
                    if attempts[entry.index] > _AUTO_RETRIES:
                        raise _Quit(
                            f"trial {entry.index + 1} failed {attempts[entry.index]} "
                            "times; stopping."
                        )
                    choice = _ask("[r]etry, [s]kip or [q]uit?", True, "r")
                else:
                    choice = _ask("[r]etry, [s]kip or [q]uit?", False).lower()
                if choice.startswith("s"):
                    reason = (
                        _ask("Reason for skipping:", args.yes, "skipped")
                        or "skipped by the operator"
                    )
                    run.skip(reason)  # stored in the session by the recorder
                    print(f"{tag}: skipped ({reason})", flush=True)
                elif choice.startswith("q"):
                    raise _Quit(f"stopped after trial {entry.index + 1} {result.status}")
                else:
                    run.confirm_safe()  # the operator's answer confirms the retry
        except (KeyboardInterrupt, Terminated):
            if seq.running:
                seq.abort("interrupted by the operator (Ctrl+C)")
                seq.join(10.0)
            code = 130
            print(
                f"spectrogui {NAME}: interrupted; the trial in progress is stored as aborted",
                file=sys.stderr,
                flush=True,
            )
        except calibration_steps.CalibrationFailed as err:
            code = 1
            print(f"spectrogui {NAME}: {err}", file=sys.stderr, flush=True)
        except _Quit as err:
            code = (
                1
                if seq.needs_confirmation or "failed" in str(err) or "no answer" in str(err)
                else 0
            )
            print(f"spectrogui {NAME}: {err}", file=sys.stderr, flush=True)
        run.close()
        if live is not None:
            live.stop()  # before the recorder: its last predictions are stored
        hub.stop()
        complete = recorder.stop(timeout_s=30.0)
        if not complete:
            print(
                f"spectrogui {NAME}: {recorder.queue_depth} samples could not be written: "
                f"{recorder.last_error}",
                file=sys.stderr,
                flush=True,
            )
            code = code or 1
    finally:
        run.close()
        hub.stop()
        recorder.stop(timeout_s=5.0)
        restore_sigterm(previous)
        session.close()
    if code == 0:
        with Session.open(out, read_only=True) as s:
            st = entry_status(s, plan)
        n_done = sum(v in ("completed", "skipped") for v in st.values())
        print(f"plan{name}: {n_done} of {total} trials done -> {out}", flush=True)
    return code
