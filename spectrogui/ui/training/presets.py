"""Training presets ("Quick", "Full") and the ``TrainingConfig`` the tab trains with.

A preset is a set of values for the tab's settings (models, NMF components, folds,
preprocessings). Choosing one writes those values into the settings; editing any of them
afterwards turns the choice into "Custom". The choice itself is a persistent setting
(``training.preset``), so the tab opens as it was left.

:func:`config_from_values` is the one place the tab's settings become a
``TrainingConfig`` (the bench times exactly this). Qt-free.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from spectrogui.core.settings import Setting, SettingsStore
from spectrogui.ui.training.settings import MODEL_NAMES

__all__ = [
    "Preset",
    "PRESETS",
    "PRESET_CHOICES",
    "preset_settings",
    "preset_values",
    "matching_preset",
    "config_from_values",
]


@dataclass(frozen=True)
class Preset:
    """Values of the tab's settings for one preset; ``label`` and ``hint`` are shown."""

    label: str
    hint: str
    models: tuple[str, ...]
    components_min: int
    components_max: int
    components_step: int
    folds: int
    all_preprocessings: bool


#: The presets offered, in the order of the combo box ("custom" is added after them).
PRESETS: dict[str, Preset] = {
    "quick": Preset(
        label="Quick",
        hint="Under a minute on 10,000 spectra (about 15 s on two cores).",
        models=("logistic", "rbf_svm"),
        components_min=4,
        components_max=12,
        components_step=4,
        folds=3,
        all_preprocessings=False,
    ),
    "full": Preset(
        label="Full",
        hint="The paper's wide grid, every preprocessing: about ten minutes on 10,000 spectra.",
        models=("logistic", "linear_svm", "rbf_svm", "mlp"),
        components_min=2,
        components_max=20,
        components_step=1,
        folds=5,
        all_preprocessings=True,
    ),
}
PRESET_CHOICES: tuple[tuple[str, str], ...] = tuple(
    (name, p.label) for name, p in PRESETS.items()
) + (("custom", "Custom"),)


def preset_settings(store: SettingsStore) -> dict[str, Setting]:
    """The preset's own settings in ``store`` (added the first time), keyed by short name:
    ``preset`` ("quick", "full" or "custom"), ``components_step`` (NMF sizes tried are
    from, from + step, ... up to to) and ``all_preprocessings`` (search mean, SNV, MSC and
    the Savitzky-Golay derivatives, or mean normalisation only)."""
    wanted = [
        Setting(
            "training.preset",
            "quick",
            choices=tuple(name for name, _l in PRESET_CHOICES),
            label="Preset",
            description="Quick: under a minute on 10,000 spectra. Full: the wide grid "
            "(about ten minutes). Custom: your own settings below.",
        ),
        Setting(
            "training.components_step",
            4,
            minimum=1,
            maximum=50,
            label="NMF components step",
            description="Try every this many NMF components between 'from' and 'to'.",
        ),
        Setting(
            "training.all_preprocessings",
            False,
            label="Search all preprocessings",
            description="Also try SNV, MSC and Savitzky-Golay 1st/2nd derivatives "
            "besides mean normalisation (five times the work).",
        ),
    ]
    out: dict[str, Setting] = {}
    for s in wanted:
        setting = store[s.name] if s.name in store else store.add(s)
        out[s.name.removeprefix("training.")] = setting
    return out


def preset_values(name: str) -> dict[str, Any]:
    """``{short setting name: value}`` that preset ``name`` sets (KeyError if unknown)."""
    p = PRESETS[name]
    values: dict[str, Any] = {f"model.{m}": m in p.models for m, _l in MODEL_NAMES}
    values.update(
        components_min=p.components_min,
        components_max=p.components_max,
        components_step=p.components_step,
        folds=p.folds,
        all_preprocessings=p.all_preprocessings,
    )
    return values


def matching_preset(values: Mapping[str, Any]) -> str:
    """The preset whose values ``values`` (short names) has, else "custom"."""
    for name in PRESETS:
        if all(values.get(k) == v for k, v in preset_values(name).items()):
            return name
    return "custom"


def components_of(lo: int, hi: int, step: int) -> tuple[int, ...]:
    """NMF sizes lo, lo + step, ... up to hi (hi itself included when the steps miss it:
    4..10 step 4 is (4, 8, 10))."""
    sizes = list(range(lo, hi + 1, max(1, step)))
    if sizes and sizes[-1] != hi:
        sizes.append(hi)
    return tuple(sizes)


def config_from_values(values: Mapping[str, Any], *, n_jobs: int = 2):
    """A ``TrainingConfig`` from the tab's settings (short names, as in
    :func:`~spectrogui.ui.training.settings.training_settings` plus :func:`preset_settings`).
    ValueError says what is wrong, in the tab's words."""
    from spectrogui.core.model.chain import PREPROCESSINGS
    from spectrogui.core.model.training import TrainingConfig

    models = tuple(name for name, _l in MODEL_NAMES if values.get(f"model.{name}"))
    if not models:
        raise ValueError("Choose at least one model to train.")
    lo, hi = int(values["components_min"]), int(values["components_max"])
    if lo > hi:
        raise ValueError(f"NMF components: 'from' ({lo}) is larger than 'to' ({hi}).")
    preps = tuple(PREPROCESSINGS) if values.get("all_preprocessings", True) else ("mean",)
    return TrainingConfig(
        models=models,
        components=components_of(lo, hi, int(values.get("components_step", 1))),
        folds=int(values["folds"]),
        split=str(values["split"]),
        test_size=float(values["test_size"]),
        seed=int(values["seed"]),
        preprocessings=preps,
        baselines=True,
        n_jobs=n_jobs,
    )
