"""The training tab's persistent settings, registered in the app's :class:`SettingsStore`.

Registered on first use (``SettingsStore.add`` picks up values already in the file), so the
composition root needs no change when the tab is added.
"""

from __future__ import annotations

from spectrogui.core.settings import Setting, SettingsStore

__all__ = ["MODEL_NAMES", "training_settings"]

#: Estimators the training offers: ``(name used by core.model.training, label on screen)``.
MODEL_NAMES: tuple[tuple[str, str], ...] = (
    ("logistic", "Logistic regression"),
    ("linear_svm", "Linear SVM"),
    ("rbf_svm", "RBF SVM"),
    ("mlp", "MLP"),
    ("plsda", "PLS-DA"),
    ("snv_logistic", "SNV + logistic"),
)


def training_settings(store: SettingsStore) -> dict[str, Setting]:
    """The tab's settings in ``store`` (added the first time), keyed by short name:
    ``model.<name>`` (bool), ``components_min``/``components_max`` (NMF components),
    ``folds`` (cross-validation folds), ``split`` ("auto", "object", "trial" or "spectrum"), ``test_size``
    (fraction held out), ``seed``, ``label_column`` / ``group_column`` (CSV column names,
    "" for automatic)."""
    wanted = [
        Setting(
            f"training.model.{name}",
            True,  # every model is a candidate: the best by CV is kept
            label=label,
            description=f"Train and compare {label} models.",
        )
        for name, label in MODEL_NAMES
    ]
    wanted += [
        Setting(
            "training.components_min",
            2,
            minimum=1,
            maximum=100,
            label="NMF components from",
            description="Smallest number of NMF components tried.",
        ),
        Setting(
            "training.components_max",
            20,
            minimum=1,
            maximum=100,
            label="NMF components to",
            description="Largest number of NMF components tried.",
        ),
        Setting(
            "training.folds",
            5,
            minimum=2,
            maximum=20,
            label="CV folds",
            description="Folds of the cross-validated grid search.",
        ),
        Setting(
            "training.split",
            "auto",
            choices=("auto", "object", "trial", "spectrum"),
            label="Split by",
            description="Hold out whole objects (honest: in use every object is new), "
            "whole trials (the same objects on both sides), or single spectra (the paper's "
            "protocol; optimistic). Auto: objects when the data names them, else trials.",
        ),
        Setting(
            "training.test_size",
            0.2,
            minimum=0.05,
            maximum=0.5,
            label="Test fraction",
            description="Fraction of the data held out for the test scores.",
        ),
        Setting("training.seed", 0, minimum=0, maximum=2**31 - 1, label="Random seed"),
        Setting(
            "training.label_column",
            "",
            label="CSV label column",
            description="Column of a spectra CSV that holds the class; empty: a column "
            "named label or class.",
        ),
        Setting(
            "training.group_column",
            "",
            label="CSV group column",
            description="Column of a spectra CSV whose rows belong together (trial or "
            "object id), never split apart by the grouped test split; empty: "
            "a column named group, trial, trial_id or object_id, else each "
            "row is its own group.",
        ),
    ]
    out: dict[str, Setting] = {}
    for s in wanted:
        setting = store[s.name] if s.name in store else store.add(s)
        out[s.name.removeprefix("training.")] = setting
    return out
