"""Dark/white calibration for the headless commands (``collect``, ``record``, ``calibrate``).

The steps are the GUI's: the Qt-free :class:`~spectrogui.core.spectra.calibration_procedure.
CalibrationFlow` of the station (same checks: a saturated white reference or one with too
little signal is refused with the message the GUI shows; masked pixels are reported). On a
rig with a simulated table (sim, emulated) the flow places the probe cap and the white tile
itself; on a real rig (or with ``--prompt-calibration``) the terminal asks::

    Cover the probe with its cap, then press Enter
    Hold the white tile against the probe, then press Enter

:func:`choose_references` decides what a session records with: references it already holds
(valid for the current integration time and averaging, not older than the app's
``calibration.max_age_min``), ``--calibration FILE`` (another session, a calibration file, or
``home``: the app's stored calibration), new ones, or none (``--no-calibration``: raw counts on
purpose, written into the session's metadata so ``info`` and ``train`` can say so).
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

__all__ = [
    "CalibrationFailed",
    "TERMINAL_PROMPTS",
    "META_CALIBRATION",
    "RAW",
    "add_arguments",
    "add_spectrometer_arguments",
    "ask_terminal",
    "asker",
    "configure",
    "spectrometer_settings",
    "take_references",
    "choose_references",
    "load_references",
    "describe",
]

#: Session meta key saying how the session's spectra are calibrated: "references" or "none".
META_CALIBRATION = "calibration"
#: Its value for a session recorded with ``--no-calibration``.
RAW = "none"

#: Seconds a reference may take to collect before the spectrometer is declared silent.
REFERENCE_TIMEOUT_S = 30.0


#: The terminal's prompt per step (the GUI's say "press Record dark/white").
TERMINAL_PROMPTS = {
    "dark_prompt": "Cover the probe with its cap (no light may reach it), then press Enter",
    "white_prompt": "Hold the white tile against the probe, then press Enter",
}


class CalibrationFailed(Exception):
    """The references could not be taken or used; ``str(err)`` is one line."""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """``--calibration FILE|home``, ``--no-calibration`` and the spectrometer arguments."""
    group = parser.add_mutually_exclusive_group()
    group.add_argument(
        "--calibration",
        metavar="FILE|home",
        help="reuse dark/white references instead of taking new ones: from another session "
        "(.sgsession, its latest), a calibration file (.json), or 'home' (the app's stored "
        "calibration, as the GUI or 'spectrogui calibrate --home' saved it)",
    )
    group.add_argument(
        "--no-calibration",
        action="store_true",
        help="record raw counts on purpose, without references ('info' labels the session "
        "raw; 'train' refuses it)",
    )
    add_spectrometer_arguments(parser)


def add_spectrometer_arguments(parser: argparse.ArgumentParser) -> None:
    """``--prompt-calibration``, ``--integration-time MS``, ``--scans-to-average N``."""
    parser.add_argument(
        "--prompt-calibration",
        action="store_true",
        help="ask on the terminal before each reference also on a rig whose simulated table "
        "places the probe cap and the white tile itself",
    )
    parser.add_argument(
        "--integration-time",
        type=float,
        metavar="MS",
        help="spectrometer integration time in ms (default: short enough for --rate)",
    )
    parser.add_argument(
        "--scans-to-average",
        type=int,
        default=1,
        metavar="N",
        help="scans the spectrometer averages into one spectrum (default 1)",
    )


def check_arguments(args) -> str:
    """The problem with the spectrometer arguments, or "" when they are fine."""
    it = getattr(args, "integration_time", None)
    if it is not None and not (0 < it <= 65535):
        return f"--integration-time must be between 0 and 65535 ms, not {it:g}."
    n = getattr(args, "scans_to_average", 1)
    if not 1 <= n <= 1000:
        return f"--scans-to-average must be from 1 to 1000, not {n}."
    return ""


def ask_terminal(prompt: str) -> str:
    """Ask on the terminal; the end of input is :class:`CalibrationFailed`."""
    try:
        return input(prompt + " ").strip()
    except EOFError:
        raise CalibrationFailed("no answer (end of input) at the calibration prompt.") from None


def asker(station, args) -> Callable[[str], str] | None:
    """Who answers the calibration prompts: nobody where the simulated table places the
    references (unless ``--prompt-calibration``), else the terminal."""
    if station.places_references and not getattr(args, "prompt_calibration", False):
        return None
    return ask_terminal


def spectrometer_settings(args, rate_hz: float) -> tuple[float, int]:
    """(integration time ms, scans to average) the command runs with: ``--integration-time``
    (default: short enough for ``rate_hz``) and ``--scans-to-average``."""
    from spectrogui.commands.record import integration_for

    it = getattr(args, "integration_time", None)
    return (
        integration_for(rate_hz) if it is None else float(it),
        int(getattr(args, "scans_to_average", 1)),
    )


def configure(hub, settings: tuple[float, int]) -> None:
    """Queue ``settings`` (:func:`spectrometer_settings`) for the hub's spectrometer."""
    hub.configure_spectrometer(integration_time_ms=settings[0], scans_to_average=settings[1])


def take_references(
    flow,
    *,
    ask: Callable[[str], str] | None,
    say: Callable[[str], None],
    timeout_s: float = REFERENCE_TIMEOUT_S,
):
    """Take a dark and a white reference with ``flow`` (a started hub must feed it) and
    return the new :class:`~spectrogui.core.spectra.calibration.Calibration`.

    ``ask(prompt)`` waits for the operator and returns the answer ("q" quits); None: nobody
    is asked (the simulated table places the cap and the tile). A refused reference is
    reported with ``say`` and asked for again; without ``ask`` it ends the calibration.
    Raises :class:`CalibrationFailed` (one line); the flow is left idle.
    """
    from spectrogui.core.spectra.calibration_procedure import CalibrationStep

    prompts = {CalibrationStep(k): text for k, text in TERMINAL_PROMPTS.items()}
    flow.start()
    try:
        while flow.step is not CalibrationStep.DONE:
            step = flow.step
            if step in prompts:
                kind = "dark" if step is CalibrationStep.DARK_PROMPT else "white"
                if flow.error:
                    say(f"{kind} reference refused: {flow.error}")
                    if ask is None:
                        raise CalibrationFailed(f"the {kind} reference was refused: {flow.error}")
                if ask is not None:
                    answer = ask(prompts[step] + " (q to quit):")
                    if answer.strip().lower().startswith("q"):
                        raise CalibrationFailed("calibration stopped by the operator.")
                else:
                    what = "probe cap" if kind == "dark" else "white tile"
                    say(f"{kind} reference: the simulated table holds the {what}")
                flow.record()
                deadline = time.monotonic() + timeout_s
            elif flow.recording:
                if time.monotonic() > deadline:
                    raise CalibrationFailed(
                        f"no spectra for the reference within {timeout_s:g} s: is the "
                        "spectrometer connected and running?"
                    )
                flow.wait_for(CalibrationStep.DONE, 0.01)  # it advances by itself
            else:  # IDLE: cancelled from elsewhere
                raise CalibrationFailed("the calibration was cancelled.")
    finally:
        if flow.step is not CalibrationStep.DONE:
            flow.cancel()
    cal = flow.calibration
    say("calibrated: " + describe(cal))
    for warning in cal.warnings:
        say(f"warning: {warning}")
    return cal


def describe(cal) -> str:
    """``"8 ms x 1, 2048 of 2048 pixels usable, taken 09:41:07"``."""
    taken = time.strftime(
        "%H:%M:%S", time.localtime(min(cal.dark.acquired_at, cal.white.acquired_at))
    )
    masked = cal.n_pixels - cal.n_usable
    return (
        f"{cal.integration_time_ms:g} ms x {cal.scans_to_average}, {cal.n_usable} of "
        f"{cal.n_pixels} pixels usable"
        + (f" ({masked} masked)" if masked else "")
        + f", taken {taken}"
    )


def load_references(source: str, home: str | None = None):
    """The calibration ``--calibration`` names: a session's latest, a calibration file, or
    ``home`` (the app's stored calibration). Raises :class:`CalibrationFailed`."""
    from spectrogui.composition import app_home
    from spectrogui.core.session import SESSION_SUFFIX, Session, SessionError
    from spectrogui.core.spectra.calibration import Calibration
    from spectrogui.core.spectra.spectrum import SpectrumError

    path = app_home(home) / "calibration.json" if source == "home" else Path(source)
    if source == "home" and not path.exists():
        raise CalibrationFailed(
            f"the app has no stored calibration ({path}): run 'spectrogui calibrate --home' "
            "or calibrate in the app."
        )
    if path.suffix == SESSION_SUFFIX:
        try:
            with Session.open(path, read_only=True) as s:
                data = s.calibration()
        except SessionError as err:
            raise CalibrationFailed(str(err)) from None
        if data is None:
            raise CalibrationFailed(f"{path}: holds no calibration to reuse.")
        try:
            return Calibration.from_dict(data)
        except SpectrumError as err:
            raise CalibrationFailed(f"{path}: its calibration is unusable ({err})") from None
    try:
        return Calibration.load(path)
    except SpectrumError as err:
        raise CalibrationFailed(str(err)) from None


@dataclass
class References:
    """What a session records with: ``calibration`` (None: raw counts) and ``new`` (True
    when it must be stored in the session: taken now or brought in by ``--calibration``)."""

    calibration: Any
    new: bool
    source: str  # "taken", "file", "session", "none"


def choose_references(
    args,
    stored: dict | None,
    settings: tuple[float, int],
    *,
    take: Callable[[], Any],
    say: Callable[[str], None],
    max_age_s: float,
) -> References:
    """The references a session records with (see the module docstring).

    ``stored`` is the session's latest calibration dict (None if it has none); ``settings``
    the (integration time ms, scans to average) the spectrometer runs with; ``take()``
    takes new references (:func:`take_references`), called only when they are needed.
    Raises :class:`CalibrationFailed` when ``--calibration`` names unusable references or
    new ones cannot be taken.
    """
    from spectrogui.core.spectra.calibration import Calibration
    from spectrogui.core.spectra.spectrum import SpectrumError

    if getattr(args, "no_calibration", False):
        say("no calibration (--no-calibration): the session records raw counts")
        return References(None, False, "none")
    it, n = settings
    source = getattr(args, "calibration", None)
    if source:
        cal = load_references(source, getattr(args, "home", None))
        mismatch = cal.staleness(integration_time_ms=it, scans_to_average=n, max_age_s=1e12)
        if mismatch:
            raise CalibrationFailed(f"{source}: cannot be used: {'; '.join(mismatch)}.")
        old = cal.staleness(max_age_s=max_age_s)
        say(f"calibration from {source}: {describe(cal)}" + (f" ({old[0]})" if old else ""))
        return References(cal, True, "file")
    if stored is not None:
        try:
            cal = Calibration.from_dict(stored)
        except SpectrumError as err:
            cal, reasons = None, [f"its stored calibration is unusable ({err})"]
        else:
            reasons = cal.staleness(integration_time_ms=it, scans_to_average=n, max_age_s=max_age_s)
        if not reasons:
            say(f"calibration stored in the session: {describe(cal)}")
            return References(cal, True, "session")
        say(f"calibrating again: {'; '.join(reasons)}")
    return References(take(), True, "taken")


def max_age_s(home: str | None) -> float:
    """The app's ``calibration.max_age_min`` setting (read from its home), in seconds."""
    return float(_setting(home, "calibration.max_age_min")) * 60.0


def n_scans(home: str | None) -> int:
    """The app's ``calibration.n_scans`` setting: readings averaged per reference."""
    return int(_setting(home, "calibration.n_scans"))


def _setting(home: str | None, key: str):
    from spectrogui.composition import app_home, make_settings

    path = app_home(home) / "settings.json"
    return make_settings(path if path.exists() else None)[key].value
