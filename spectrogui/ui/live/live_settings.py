"""The live classifier's persistent settings (decision threshold, sample limit, in-view
level), registered in the app's :class:`SettingsStore` and applied to the engine."""

from __future__ import annotations

import logging
from collections.abc import Callable

from spectrogui.core.settings import Setting, SettingsStore

log = logging.getLogger(__name__)

__all__ = ["live_settings", "apply_live_settings"]


def live_settings(store: SettingsStore) -> dict[str, Setting]:
    """``{"kappa", "max_samples", "min_level"}`` settings in ``store`` (added once)."""
    wanted = [
        Setting(
            "live.kappa",
            0.95,
            minimum=0.5,
            maximum=1.0,
            label="Decide at",
            description="Belief (kappa) at which a class is announced.",
        ),
        Setting(
            "live.max_samples",
            30,
            minimum=1,
            maximum=10000,
            label="or after",
            unit="spectra",
            description="Announce the most believed class after this many spectra even "
            "below kappa.",
        ),
        Setting(
            "live.min_level",
            0.1,
            minimum=0.01,
            maximum=2.0,
            label="In view above",
            description="Until the empty probe's reading is known (learnt at PRE-GRASP): "
            "median reflectance over 450-1000 nm above which an object counts as in view "
            "(the empty gripper reads about 0.01). Once it is known, any change from it "
            "counts, so dim metal and glass are seen too.",
        ),
    ]
    return {
        s.name.removeprefix("live."): (store[s.name] if s.name in store else store.add(s))
        for s in wanted
    }


def apply_live_settings(settings: dict[str, Setting], engine) -> list[Callable[[], None]]:
    """Apply the settings to ``engine`` now and on every change; returns the functions
    that stop listening."""

    def apply(_value=None) -> None:
        try:
            engine.configure(
                kappa=settings["kappa"].value,
                max_samples=settings["max_samples"].value,
                min_level=settings["min_level"].value,
            )
        except ValueError as err:
            log.warning("live classification settings refused: %s", err)

    apply()
    return [s.add_listener(apply) for s in settings.values()]
