"""The class taxonomy: which materials exist, their ids, display names and colours.

A taxonomy is a list of varieties (kiwi, banana, ...), each giving one class per *kind*
(``real``, ``fake``): class id ``"<variety>/<kind>"`` (``"kiwi/real"``), display name
``"<Name> (<kind>)"`` (``"Kiwi (real)"``). The default ships as ``resources/taxonomy.toml``
(:func:`default_taxonomy`); :func:`load_taxonomy` reads another file. Every problem with a
file is a :class:`TaxonomyError` naming the file and the entry.

Labels stored in sessions are class ids, but a session may also hold labels that are not in
the taxonomy (an imported dataset's own names): :meth:`Taxonomy.display_name` and
:meth:`Taxonomy.colour` still answer for them, so the review never fails on a label.
"""

from __future__ import annotations

import functools
import os
import re
from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from typing import Any

from spectrogui.core.toml_file import read_toml

__all__ = [
    "TaxonClass",
    "Variety",
    "Taxonomy",
    "TaxonomyError",
    "load_taxonomy",
    "parse_taxonomy",
    "default_taxonomy",
    "TAXONOMY_FORMAT",
    "UNLABELLED_NAME",
    "UNKNOWN_COLOUR",
]

#: The ``format`` key a taxonomy file must carry.
TAXONOMY_FORMAT = "spectrogui-taxonomy"
_VERSION = 1
#: What a trial without a label is called on screen.
UNLABELLED_NAME = "unlabelled"
#: Colour of labels that are not in the taxonomy.
UNKNOWN_COLOUR = "#808080"
_COLOUR = re.compile(r"^#[0-9a-fA-F]{6}$")
_ID = re.compile(r"^[a-z0-9][a-z0-9 _\-]*$")


class TaxonomyError(ValueError):
    """A taxonomy file that cannot be used; ``str(err)`` is ``"<file>: <problem>"``."""

    def __init__(self, source: str, problem: str) -> None:
        self.source = source
        self.problem = problem
        super().__init__(f"{source}: {problem}")


@dataclass(frozen=True)
class TaxonClass:
    """One class: ``id`` ``"kiwi/real"``, ``display_name`` ``"Kiwi (real)"``, its variety's
    ``colour`` (``"#rrggbb"``) and its ``index`` in taxonomy order."""

    id: str
    variety: str
    kind: str
    display_name: str
    colour: str
    index: int


@dataclass(frozen=True)
class Variety:
    """One variety and its classes (one per kind, in kind order)."""

    id: str
    name: str
    colour: str
    classes: tuple[TaxonClass, ...]

    def class_of(self, kind: str) -> TaxonClass:
        """The class of this variety of ``kind`` (``KeyError`` if the kind is not used)."""
        for c in self.classes:
            if c.kind == kind:
                return c
        raise KeyError(f"{self.id!r} has no {kind!r} class")


class Taxonomy:
    """An ordered set of classes grouped by variety; look up by class id."""

    def __init__(
        self,
        varieties: Iterable[Variety],
        kinds: Iterable[str],
        source: str = "<taxonomy>",
        profiles=None,
    ) -> None:
        from spectrogui.core.taxonomy.grasp_profiles import GraspProfiles

        #: Grasp profile per class, and the gentlest default for unknown and undecided.
        self.profiles: GraspProfiles = profiles if profiles is not None else GraspProfiles()
        self.varieties: tuple[Variety, ...] = tuple(varieties)
        self.kinds: tuple[str, ...] = tuple(kinds)
        self.source = source
        self.classes: tuple[TaxonClass, ...] = tuple(c for v in self.varieties for c in v.classes)
        self._by_id = {c.id: c for c in self.classes}
        self._varieties = {v.id: v for v in self.varieties}

    # -- lookups ---------------------------------------------------------------------------
    @property
    def ids(self) -> list[str]:
        """Every class id in taxonomy order."""
        return [c.id for c in self.classes]

    def __len__(self) -> int:
        return len(self.classes)

    def __iter__(self) -> Iterator[TaxonClass]:
        return iter(self.classes)

    def __contains__(self, class_id: object) -> bool:
        return class_id in self._by_id

    def __getitem__(self, class_id: str) -> TaxonClass:
        try:
            return self._by_id[class_id]
        except KeyError:
            raise KeyError(f"{class_id!r} is not a class of {self.source}") from None

    def get(self, class_id: str | None) -> TaxonClass | None:
        """The class with this id, or None."""
        return self._by_id.get(class_id) if class_id is not None else None

    def variety(self, variety_id: str) -> Variety:
        """A variety by id (``KeyError`` if unknown)."""
        try:
            return self._varieties[variety_id]
        except KeyError:
            raise KeyError(f"{variety_id!r} is not a variety of {self.source}") from None

    def variety_of(self, label: str | None) -> str | None:
        """The variety id of a label: from the taxonomy, else the part before ``/``."""
        cls = self.get(label)
        if cls is not None:
            return cls.variety
        if label and "/" in label:
            return label.split("/", 1)[0]
        return None

    def display_name(self, label: str | None) -> str:
        """What to show for a stored label: ``"Kiwi (real)"``; unknown labels as they are."""
        if label is None or label == "":
            return UNLABELLED_NAME
        cls = self._by_id.get(label)
        return cls.display_name if cls is not None else str(label)

    def colour(self, label: str | None) -> str:
        """``"#rrggbb"`` of a label's variety (grey for labels outside the taxonomy)."""
        cls = self.get(label)
        if cls is not None:
            return cls.colour
        variety = self._varieties.get(self.variety_of(label) or "")
        return variety.colour if variety is not None else UNKNOWN_COLOUR

    def order_key(self, label: str | None) -> tuple[int, str]:
        """Sort key: taxonomy order first, then other labels by name, unlabelled last."""
        if label is None or label == "":
            return (len(self.classes) + 1, "")
        cls = self._by_id.get(label)
        return (cls.index, "") if cls is not None else (len(self.classes), str(label))

    def search(self, text: str) -> list[TaxonClass]:
        """Classes matching every word of ``text`` (case-insensitive, in display name or id).

        Classes whose display name starts with the text come first, then the rest, each in
        taxonomy order. An empty text matches every class.
        """
        words = text.lower().split()
        if not words:
            return list(self.classes)
        hits = [
            c for c in self.classes if all(w in f"{c.display_name} {c.id}".lower() for w in words)
        ]
        lead = text.strip().lower()
        return sorted(hits, key=lambda c: (not c.display_name.lower().startswith(lead), c.index))


# -- loading -------------------------------------------------------------------------------
def parse_taxonomy(data: dict[str, Any], source: str = "<taxonomy>") -> Taxonomy:
    """Build a :class:`Taxonomy` from the parsed TOML ``data``; :class:`TaxonomyError` if
    anything is missing, of the wrong type, or repeated."""
    if not isinstance(data, dict):
        raise TaxonomyError(source, "is not a table of settings.")
    fmt = data.get("format")
    if fmt != TAXONOMY_FORMAT:
        raise TaxonomyError(
            source,
            f"is not a SpectroGUI taxonomy (format = {fmt!r}, expected {TAXONOMY_FORMAT!r}).",
        )
    version = data.get("version")
    if not isinstance(version, int) or isinstance(version, bool):
        raise TaxonomyError(source, f"needs an integer 'version', got {version!r}.")
    if version > _VERSION:
        raise TaxonomyError(
            source,
            f"is version {version}, newer than this app reads ({_VERSION}): update SpectroGUI.",
        )
    kinds = data.get("kinds")
    if (
        not isinstance(kinds, list)
        or not kinds
        or not all(isinstance(k, str) and _ID.match(k) for k in kinds)
    ):
        raise TaxonomyError(
            source,
            f'needs \'kinds\', a list of lowercase names such as ["real", "fake"], got {kinds!r}.',
        )
    if len(set(kinds)) != len(kinds):
        raise TaxonomyError(source, f"lists a kind twice in 'kinds' {kinds}.")
    entries = data.get("varieties")
    if not isinstance(entries, list) or not entries:
        raise TaxonomyError(source, "has no [[varieties]] entries.")
    varieties: list[Variety] = []
    seen_ids: dict[str, int] = {}
    seen_names: dict[str, int] = {}
    seen_colours: dict[str, int] = {}
    index = 0
    for n, entry in enumerate(entries, start=1):
        where = f"variety {n}"
        if not isinstance(entry, dict):
            raise TaxonomyError(source, f"{where} is not a table.")
        unknown = set(entry) - {"id", "name", "colour"}
        if unknown:
            raise TaxonomyError(
                source, f"{where} has unknown keys {sorted(unknown)} (use id, name, colour)."
            )
        vid = entry.get("id")
        if not isinstance(vid, str) or not _ID.match(vid):
            raise TaxonomyError(
                source,
                f"{where} needs an 'id' in lowercase letters, "
                f"digits, spaces, '-' or '_', got {vid!r}.",
            )
        where = f"variety {n} ({vid!r})"
        name = entry.get("name")
        if not isinstance(name, str) or not name.strip():
            raise TaxonomyError(source, f"{where} needs a 'name' to show, got {name!r}.")
        colour = entry.get("colour")
        if not isinstance(colour, str) or not _COLOUR.match(colour):
            raise TaxonomyError(
                source, f"{where} needs a 'colour' like \"#8c6d31\", got {colour!r}."
            )
        colour = colour.lower()
        for key, table, what in (
            (vid, seen_ids, "id"),
            (name.strip().lower(), seen_names, "name"),
            (colour, seen_colours, "colour"),
        ):
            if key in table:
                raise TaxonomyError(source, f"{where} repeats the {what} of variety {table[key]}.")
            table[key] = n
        classes = []
        for kind in kinds:
            classes.append(
                TaxonClass(
                    id=f"{vid}/{kind}",
                    variety=vid,
                    kind=kind,
                    display_name=f"{name.strip()} ({kind})",
                    colour=colour,
                    index=index,
                )
            )
            index += 1
        varieties.append(Variety(vid, name.strip(), colour, tuple(classes)))
    from spectrogui.core.taxonomy.grasp_profiles import GraspProfileError, GraspProfiles

    known = {c.id for v in varieties for c in v.classes}
    try:
        profiles = GraspProfiles.from_dict(data.get("profiles"), known)
    except GraspProfileError as err:
        raise TaxonomyError(source, str(err)) from None
    return Taxonomy(varieties, kinds, source, profiles)


def load_taxonomy(path: str | os.PathLike | None = None) -> Taxonomy:
    """Read a taxonomy file (default: the shipped ``taxonomy.toml``).

    Raises :class:`TaxonomyError` for a missing, unreadable or invalid file.
    """
    if path is None:
        from spectrogui.resources import resource_path

        path = resource_path("taxonomy.toml")
    data = read_toml(path, TaxonomyError, "taxonomy")
    source = str(path)
    return parse_taxonomy(data, source)


@functools.lru_cache(maxsize=1)
def default_taxonomy() -> Taxonomy:
    """The shipped taxonomy (16 varieties x real/fake = 32 classes), read once."""
    return load_taxonomy()
