"""What the training tab and the live panel bring back after a restart: the training files
listed and the model live classification used.

Kept in the app's settings (``training.files``, ``live.model_path``). The live model is
saved as a copy in the app's home when it is put to use (a model trained in the window has
no file of its own), and loaded from there at the next start unless ``--model`` chose one.
"""

from __future__ import annotations

import logging
from pathlib import Path

from spectrogui.core.settings import Setting

__all__ = ["LIVE_MODEL_FILE", "restore_training_and_live"]

log = logging.getLogger(__name__)

#: The copy of the live model in the app's home.
LIVE_MODEL_FILE = "live_model.sgmodel"


def _setting(settings, name: str, label: str) -> Setting:
    if name not in settings:
        settings.add(Setting(name, "", label=label))
    return settings[name]


def restore_training_and_live(ctx, tab, panel) -> None:
    """Give ``tab`` (the TrainingTab) back its files and the live engine of ``ctx`` its
    model, and keep both in the settings from now on. ``panel`` is the LivePanel or None."""
    files = _setting(ctx.settings, "training.files", "Training files")
    _restore_files(files, tab)
    if panel is None:
        return
    model_path = _setting(ctx.settings, "live.model_path", "Live model")
    engine = ctx.live
    if engine.model is None and model_path.value:
        _restore_model(model_path, engine, tab)

    def in_use(model) -> None:
        if engine.model is not model:
            return  # refused: the old one stays, and so does its file
        from spectrogui.core.model.model_file import save_model

        path = Path(ctx.home) / LIVE_MODEL_FILE
        try:
            save_model(model, path)
        except OSError as err:
            log.warning("could not keep the live model for the next start: %s", err)
            return
        model_path.set(str(path))

    tab.useForLive.connect(in_use)  # after install's own handler: the model is in use
    panel.stop_button.clicked.connect(lambda: model_path.set(""))


def _restore_files(files: Setting, tab) -> None:
    data = tab.data
    missing = []
    for path in [p for p in files.value.split("\n") if p]:
        if Path(path).exists():
            data.add_file(path)
        else:
            missing.append(Path(path).name)
    if missing:
        tab.messages.show_message(
            "Training files of the last run no longer found: " + ", ".join(missing), True
        )

    def save() -> None:
        if not data.loading:  # a partial list while files are still being read
            files.set("\n".join(data.paths()))

    data.changed.connect(save)


def _restore_model(model_path: Setting, engine, tab) -> None:
    from spectrogui.core.model.model_file import load_model

    try:
        model = load_model(model_path.value)
        engine.set_model(model)
    except Exception as err:  # a damaged or incompatible copy: say so, start without
        tab.messages.show_message(f"The live model of the last run was not restored: {err}", True)
        model_path.set("")
        return
    tab.messages.show_message(
        f"Live classification uses {getattr(model, 'name', 'the model')} again (from the "
        "last run).",
        False,
    )
