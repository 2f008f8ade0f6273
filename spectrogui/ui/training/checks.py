"""What would stop a training, said before Train is pressed, in the tab's words.

:func:`check_training` looks at the data files read so far and the settings on screen and
returns :class:`Problem` s: blocking ones (Train stays disabled) and notes. Where a fix
exists it is named (``fix``, ``fix_label``) so the tab can offer it as a button. The split
is resolved by the same rule as the training (``core.model.splits.resolve_split``), on
the labels and groups only (no spectra are copied). Qt-free.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

__all__ = ["Problem", "check_training", "SPLIT_WORDS"]

#: How the split settings are called on screen.
SPLIT_WORDS = {
    "auto": "Automatic (objects, else trials)",
    "object": "Whole objects",
    "trial": "Whole trials (grouped)",
    "spectrum": "Single spectra (paper)",
}


@dataclass(frozen=True)
class Problem:
    """One finding. ``blocking``: training cannot run as set. ``fix``: what the fix button
    does ("add_data", "spectrum_split", "swap_components", "quick_preset",
    "remove:<path>"), with ``fix_label`` its text; None when only the user can fix it."""

    text: str
    blocking: bool = True
    fix: str | None = None
    fix_label: str = ""


def _names(labels: Sequence[str], name: Callable[[str], str], most: int = 4) -> str:
    shown = [name(c) for c in labels[:most]]
    more = len(labels) - len(shown)
    return ", ".join(shown) + (f" and {more} more" if more > 0 else "")


def check_training(
    datasets: Sequence[tuple[str, object]],
    values: Mapping[str, object],
    *,
    loading: bool = False,
    display_name: Callable[[str], str] = str,
    order_key: Callable[[str], object] = str,
) -> list[Problem]:
    """Problems of training ``datasets`` (``(path, Dataset)`` of every usable file, in
    order) with the tab's settings ``values`` (short names: ``model.<name>``,
    ``components_min``/``components_max``, ``split``). ``loading``: files are still being
    read. ``display_name`` turns a class id into what the screen calls it, ``order_key``
    sorts class ids as the screen lists them. Blocking problems come first."""
    from spectrogui.core.model.dataset import Dataset
    from spectrogui.core.model.splits import resolve_split

    out: list[Problem] = []
    if not any(k.startswith("model.") and v for k, v in values.items()):
        out.append(
            Problem(
                "No model is ticked: choose at least one model to train.",
                fix="quick_preset",
                fix_label="Use the Quick preset",
            )
        )
    lo, hi = values.get("components_min"), values.get("components_max")
    if lo is not None and hi is not None and int(lo) > int(hi):
        out.append(
            Problem(
                f"NMF components: 'from' ({lo}) is larger than 'to' ({hi}).",
                fix="swap_components",
                fix_label="Swap 'from' and 'to'",
            )
        )
    if loading:
        out.append(Problem("Reading the data files… Train is possible when they are read."))
    if not datasets:
        if not loading:
            out.append(
                Problem(
                    "No data yet: add session or CSV files to train on.",
                    fix="add_data",
                    fix_label="Add data…",
                )
            )
        return _ordered(out)

    # wavelength grids: everything is brought onto the first file's grid
    first_path, first = datasets[0]
    wl0 = first.wavelengths
    usable = []
    for path, ds in datasets:
        wl = ds.wavelengths
        name = Path(path).name
        if wl[-1] < wl0[0] or wl[0] > wl0[-1]:
            out.append(
                Problem(
                    f"{name} covers {wl[0]:.0f}-{wl[-1]:.0f} nm, which does not overlap "
                    f"{Path(first_path).name} ({wl0[0]:.0f}-{wl0[-1]:.0f} nm): its spectra "
                    "cannot be compared with the others.",
                    fix=f"remove:{path}",
                    fix_label=f"Remove {name}",
                )
            )
            continue
        if wl.shape != wl0.shape or not np.allclose(wl, wl0):
            out.append(
                Problem(
                    f"{name} was measured on another wavelength grid ({wl.size} points, "
                    f"{wl[0]:.0f}-{wl[-1]:.0f} nm) than {Path(first_path).name} "
                    f"({wl0.size} points): its spectra will be interpolated onto that grid.",
                    blocking=False,
                )
            )
        usable.append(ds)

    y = np.concatenate([ds.y for ds in usable]) if usable else np.array([], dtype=str)
    groups = np.concatenate([ds.groups for ds in usable]) if usable else y
    known = any(ds.objects is not None for ds in usable)
    objects = np.concatenate([ds.object_ids() for ds in usable]) if known else None
    labels, counts = np.unique(y, return_counts=True)
    order = sorted(range(labels.size), key=lambda i: order_key(str(labels[i])))
    labels, counts = labels[order], counts[order]
    if labels.size == 1:
        out.append(
            Problem(
                f"All {int(counts[0])} spectra are of one class, {display_name(labels[0])}: "
                "training needs at least two classes. Add data of another class.",
                fix="add_data",
                fix_label="Add data…",
            )
        )
        return _ordered(out)
    lonely = [str(c) for c, n in zip(labels, counts) if n < 2]
    if lonely:
        out.append(
            Problem(
                f"{_names(lonely, display_name)} {'has' if len(lonely) == 1 else 'have'} "
                "a single spectrum: every class needs at least two. Record more of it, or "
                "add data that has it.",
                fix="add_data",
                fix_label="Add data…",
            )
        )
        return _ordered(out)

    chosen = str(values.get("split", "auto"))
    light = Dataset(
        np.empty((y.size, 0)), np.empty(0), y, groups, objects=objects
    )  # labels only: resolve_split never reads the spectra
    split, units, _notes = resolve_split(chosen, light)
    if chosen == "object" and split != "object":
        out.append(
            Problem(
                "No class has two different objects in this data, so whole trials are held "
                "out for the test instead of whole objects.",
                blocking=False,
            )
        )
    if split == "trial":
        per_class = {str(c): np.unique(units[y == c]).size for c in labels}
        single = [c for c, n in per_class.items() if n < 2]
        if single:
            what = (
                "The automatic split holds out whole trials"
                if chosen == "auto"
                else ("Splitting by whole trials holds out whole trials")
            )
            out.append(
                Problem(
                    f"{_names(single, display_name)} "
                    f"{'has' if len(single) == 1 else 'have'} only one trial. {what} for "
                    "the test, so every class needs at least two. Record more trials, or "
                    "split single spectra instead (optimistic: neighbouring spectra of one "
                    "trial land on both sides).",
                    fix="spectrum_split",
                    fix_label="Use single-spectrum split",
                )
            )
    elif split == "object":
        per_class = {str(c): np.unique(units[y == c]).size for c in labels}
        single = [c for c, n in per_class.items() if n < 2]
        if single:
            out.append(
                Problem(
                    f"{_names(single, display_name)} "
                    f"{'has' if len(single) == 1 else 'have'} a single object: "
                    f"{'it is' if len(single) == 1 else 'they are'} trained on but not "
                    "tested on an object never seen.",
                    blocking=False,
                )
            )
    return _ordered(out)


def _ordered(problems: list[Problem]) -> list[Problem]:
    return [p for p in problems if p.blocking] + [p for p in problems if not p.blocking]
