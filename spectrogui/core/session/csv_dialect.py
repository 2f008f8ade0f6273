"""How a CSV file is written: its separator and decimal mark, and spreadsheet-safe text.

European lab software and Excel in many locales write ``;``-separated files with decimal
commas (``0,123``). :func:`detect_dialect` looks at the first lines: the separator is the one
of ``, ; TAB |`` that splits every line into the same number (> 1) of fields (``;`` and TAB
win over ``,`` when both do, since a comma may be a decimal mark), and the decimal mark is a
comma when numeric cells look like ``12,5`` and none like ``12.5``.

Text cells that start with ``= + - @`` (or a tab or CR) are run as formulas by spreadsheets
(CSV injection): :func:`spreadsheet_safe` prefixes them with ``'`` on export and
:func:`unescape_text` removes that quote on import, so labels survive the round trip.
"""

from __future__ import annotations

import csv
import io
import re
from collections.abc import Sequence
from dataclasses import dataclass

__all__ = [
    "CsvDialect",
    "comma_to_point",
    "detect_dialect",
    "parse_sep",
    "spreadsheet_safe",
    "unescape_text",
    "SEPARATORS",
]

#: Separator names accepted by ``--sep`` -> the character.
SEPARATORS = {",": ",", ";": ";", "tab": "\t", "\\t": "\t", "\t": "\t", "|": "|"}
_FORMULA_START = ("=", "+", "-", "@", "\t", "\r")
_NUMBER = re.compile(r"^\s*[+-]?(?:\d+(?:\.\d*)?|\.\d+)(?:[eE][+-]?\d+)?\s*$")
_COMMA_NUMBER = re.compile(r"^\s*[+-]?\d*,\d+(?:[eE][+-]?\d+)?\s*$")
_POINT_DECIMAL = re.compile(r"^\s*[+-]?\d*\.\d+(?:[eE][+-]?\d+)?\s*$")


@dataclass(frozen=True)
class CsvDialect:
    """``sep``: the field separator; ``decimal``: ``"."`` or ``","``."""

    sep: str = ","
    decimal: str = "."

    def describe(self) -> str:
        """``"';' separated, decimal comma"`` for messages."""
        name = {"\t": "tab", ",": "','", ";": "';'", "|": "'|'"}.get(self.sep, repr(self.sep))
        return f"{name} separated, decimal {'comma' if self.decimal == ',' else 'point'}"


def parse_sep(text: str | None) -> str | None:
    """A ``--sep`` value (``,`` ``;`` ``tab`` ``|``) as the character; ValueError if unknown."""
    if text is None:
        return None
    if text in SEPARATORS:
        return SEPARATORS[text]
    raise ValueError(f"unknown separator {text!r}: use ',', ';', 'tab' or '|'")


def _fields(line: str, sep: str) -> list[str] | None:
    try:
        return next(csv.reader(io.StringIO(line), delimiter=sep), [])
    except csv.Error:
        return None


def detect_dialect(
    lines: Sequence[str], sep: str | None = None, decimal: str | None = None
) -> CsvDialect:
    """The dialect of a CSV whose first non-blank ``lines`` (header first) are given;
    ``sep`` / ``decimal`` fix one or both instead of detecting."""
    lines = [ln for ln in lines if ln.strip()][:50]
    if sep is None:
        sep = ","
        consistent = []
        for cand in (";", "\t", "|", ","):
            counts = {len(f) for f in (_fields(ln, cand) for ln in lines) if f is not None}
            if len(counts) == 1 and counts.pop() > 1:
                consistent.append(cand)
        if consistent:
            sep = consistent[0]
        elif lines:
            # No separator is consistent (ragged rows): take the most frequent in the header,
            # the reader then names the ragged line.
            head = lines[0]
            sep = max((";", "\t", "|", ","), key=lambda c: (head.count(c), c == ","))
            if head.count(sep) == 0:
                sep = ","
    if decimal is None:
        decimal = "."
        if sep != ",":
            comma = point = 0
            for ln in lines[1:]:
                for cell in _fields(ln, sep) or []:
                    if _COMMA_NUMBER.match(cell):
                        comma += 1
                    elif _POINT_DECIMAL.match(cell):
                        point += 1
            if comma and not point:
                decimal = ","
    return CsvDialect(sep, decimal)


def comma_to_point(cell: str) -> str:
    """``"12,5"`` -> ``"12.5"`` for a decimal-comma number; any other cell unchanged."""
    return cell.replace(",", ".", 1) if _COMMA_NUMBER.match(cell) else cell


def spreadsheet_safe(text: str) -> str:
    """``text`` with a leading ``'`` if a spreadsheet would read it as a formula; numbers
    (``-1.5``) are left alone."""
    if text.startswith(_FORMULA_START) and not _NUMBER.match(text):
        return "'" + text
    return text


def unescape_text(text: str) -> str:
    """Undo :func:`spreadsheet_safe`."""
    if len(text) > 1 and text[0] == "'" and text[1:].startswith(_FORMULA_START):
        return text[1:]
    return text
