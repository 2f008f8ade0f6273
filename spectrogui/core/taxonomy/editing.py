"""The taxonomy a technician edits in the app: add a variety, rename it, change its colour.

:class:`TaxonomyStore` holds the taxonomy in use, starting from the user's own file (in the
app's home folder) when there is one, else the shipped default. Every edit is validated by
:func:`~spectrogui.core.taxonomy.classes.parse_taxonomy` (so an edit can never produce a file the app
cannot read again), written atomically, and announced to listeners. Class ids never change
on a rename (sessions store ids), only display names and colours.
"""

from __future__ import annotations

import colorsys
import logging
import re
from collections.abc import Callable
from pathlib import Path

from spectrogui.atomic_file import atomic_write_text, set_aside
from spectrogui.core.taxonomy.classes import (
    TAXONOMY_FORMAT,
    Taxonomy,
    TaxonomyError,
    default_taxonomy,
    load_taxonomy,
    parse_taxonomy,
)

log = logging.getLogger(__name__)

__all__ = [
    "TAXONOMY_FILE",
    "TaxonomyStore",
    "taxonomy_to_dict",
    "taxonomy_to_toml",
    "variety_id_for",
]

#: The edited taxonomy's file name in the app home.
TAXONOMY_FILE = "taxonomy.toml"


def taxonomy_to_dict(taxonomy: Taxonomy) -> dict:
    """``taxonomy`` as the data of a taxonomy file (what :func:`parse_taxonomy` reads)."""
    return {
        "format": TAXONOMY_FORMAT,
        "version": 1,
        "kinds": list(taxonomy.kinds),
        "varieties": [{"id": v.id, "name": v.name, "colour": v.colour} for v in taxonomy.varieties],
        "profiles": taxonomy.profiles.to_dict(),
    }


def _quote(text: str) -> str:
    return '"' + text.replace("\\", "\\\\").replace('"', '\\"') + '"'


def taxonomy_to_toml(taxonomy: Taxonomy) -> str:
    """``taxonomy`` as the text of a taxonomy file."""
    lines = [
        "# SpectroGUI class taxonomy, edited in the app (Labelling panel).",
        '# Class ids are "<variety id>/<kind>"; renaming changes names, never ids.',
        "",
        f"format = {_quote(TAXONOMY_FORMAT)}",
        "version = 1",
        "kinds = [" + ", ".join(_quote(k) for k in taxonomy.kinds) + "]",
    ]
    for v in taxonomy.varieties:
        lines += [
            "",
            "[[varieties]]",
            f"id = {_quote(v.id)}",
            f"name = {_quote(v.name)}",
            f"colour = {_quote(v.colour)}",
        ]
    lines += [
        "",
        "# Grasp profile per class (grip force 20-235 N, finger speed 0-1, lift m/s, hold s);",
        "# default: unknown, undecided and classes without their own (the gentlest).",
    ]
    for cid, table in taxonomy.profiles.to_dict().items():
        lines += ["", f"[profiles.{_quote(cid)}]"]
        lines += [f"{k} = {float(v)!r}" for k, v in table.items()]
    return "\n".join(lines) + "\n"


def variety_id_for(name: str) -> str:
    """A variety id from a display name: ``"Blood Orange"`` -> ``"blood orange"``."""
    return re.sub(r"[^a-z0-9 _\-]", "", name.strip().lower()).strip(" _-")


def _free_colour(used: set[str]) -> str:
    """A colour not in ``used``: golden-angle hues at a readable saturation/lightness."""
    for i in range(1, 400):
        h = (i * 0.61803398875) % 1.0
        r, g, b = colorsys.hls_to_rgb(h, 0.45, 0.65)
        colour = f"#{int(r * 255):02x}{int(g * 255):02x}{int(b * 255):02x}"
        if colour not in used:
            return colour
    raise TaxonomyError("<taxonomy>", "no free colour left")


class TaxonomyStore:
    """The editable taxonomy, saved to ``path`` (``None``: edits live in memory only).

    ``taxonomy`` is the current :class:`Taxonomy`; edits raise :class:`TaxonomyError` (its
    message is one line for the operator) and leave everything unchanged on failure.
    """

    def __init__(self, path: str | Path | None = None) -> None:
        self.path = Path(path) if path is not None else None
        self.load_error = ""
        self.taxonomy: Taxonomy = default_taxonomy()
        if self.path is not None and self.path.exists():
            try:
                self.taxonomy = load_taxonomy(self.path)
            except TaxonomyError as err:  # keep working on the default, say why
                # Set aside, so the next edit does not overwrite what the user may repair.
                aside = set_aside(self.path)
                moved = f" It was moved to {aside}." if aside else ""
                self.load_error = f"{err}{moved} The shipped taxonomy is used instead."
                log.warning("%s", self.load_error)
        self._listeners: list[Callable[[Taxonomy], None]] = []

    def add_listener(self, fn: Callable[[Taxonomy], None]) -> Callable[[], None]:
        """Call ``fn(taxonomy)`` after every edit; returns a function that removes it."""
        self._listeners.append(fn)
        return lambda: self._listeners.remove(fn) if fn in self._listeners else None

    # -- edits -------------------------------------------------------------------------------
    def add_variety(self, name: str, colour: str | None = None) -> str:
        """Add a variety called ``name`` (one class per kind); returns its id."""
        name = str(name).strip()
        vid = variety_id_for(name)
        if not vid:
            raise TaxonomyError(
                "taxonomy", f"{name!r} is not a usable variety name: use letters or digits."
            )
        data = taxonomy_to_dict(self.taxonomy)
        used = {v["colour"] for v in data["varieties"]}
        data["varieties"].append(
            {"id": vid, "name": name, "colour": (colour or _free_colour(used)).lower()}
        )
        self._apply(data)
        return vid

    def rename(self, variety_id: str, name: str) -> None:
        """Show variety ``variety_id`` as ``name`` from now on (its ids stay)."""
        self._edit(variety_id, "name", str(name).strip())

    def recolour(self, variety_id: str, colour: str) -> None:
        """Give variety ``variety_id`` the colour ``"#rrggbb"``."""
        self._edit(variety_id, "colour", str(colour).lower())

    def set_profile(self, class_id: str, profile) -> None:
        """Give ``class_id`` the grasp profile ``profile`` (a ``GraspProfile``; None: back
        to the default); ``"default"`` sets the profile of unknown and undecided."""
        from spectrogui.core.taxonomy.grasp_profiles import DEFAULT_KEY

        data = taxonomy_to_dict(self.taxonomy)
        if profile is None:
            if class_id == DEFAULT_KEY:
                raise TaxonomyError("taxonomy", "the default profile cannot be removed.")
            data["profiles"].pop(class_id, None)
        else:
            data["profiles"][class_id] = profile.to_dict()
        self._apply(data)

    def _edit(self, variety_id: str, key: str, value: str) -> None:
        data = taxonomy_to_dict(self.taxonomy)
        for v in data["varieties"]:
            if v["id"] == variety_id:
                v[key] = value
                break
        else:
            raise TaxonomyError("taxonomy", f"there is no variety {variety_id!r}.")
        self._apply(data)

    def _apply(self, data: dict) -> None:
        source = str(self.path) if self.path is not None else "taxonomy"
        new = parse_taxonomy(data, source)  # raises TaxonomyError naming the problem
        if self.path is not None:
            try:
                atomic_write_text(self.path, taxonomy_to_toml(new))
            except OSError as err:
                raise TaxonomyError(
                    source, f"could not be saved ({err.strerror or err})."
                ) from None
        self.taxonomy = new
        for fn in list(self._listeners):
            fn(new)
