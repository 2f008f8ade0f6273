"""What the importers share: reading text and CSV, wavelength headers, times, and
writing a new session file atomically."""

from __future__ import annotations

import csv
import io
import math
import os
import re
import sqlite3
import time
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field
from decimal import ROUND_HALF_EVEN, Decimal, InvalidOperation
from operator import itemgetter
from pathlib import Path
from typing import Any

import numpy as np

from spectrogui.core.session.csv_dialect import CsvDialect, comma_to_point, detect_dialect
from spectrogui.core.session.errors import SessionError
from spectrogui.core.session.store import Session

#: Metadata key holding ``{str(trial_id): {name: value}}``: per-trial facts of an imported
#: dataset that are not label fields (SLURP's material/content, ...). Not annotations: they
#: record what the source said and are never edited.
TRIAL_ATTRIBUTES_KEY = "trial_attributes"
#: Event kind of the lab layout's torque rows (message: JSON ``{"x", "y", "z"}``).
TORQUE_EVENT = "torque"
#: Event kind of SLURP's lamp power / humidity / temperature readings (message: JSON).
ENVIRONMENT_EVENT = "environment"
#: The lab layout's folders, their file suffix, and what they become.
LAB_FOLDERS = {
    "spectral": ".csv",
    "finger_pos": ".csv",
    "torque": ".csv",
    "img_close": ".png",
    "img_full": ".png",
}
#: Author of the label events an import writes.
IMPORT_AUTHOR = "import"
#: JPEG quality of images re-encoded into frames.
JPEG_QUALITY = 95
#: Stream name of the (main) spectrometer, as the recorder names it.
SPECTRUM_STREAM = "spectrometer"

_INT64_MAX_S = Decimal(9_223_372_036)  # |seconds| whose ns fit in SQLite's int64
_NS = Decimal(1_000_000_000)
_NUMERIC_HEADER = re.compile(
    r"^[+-]?(?:\d+(?:\.\d*)?|\.\d+)(?:[eE][+-]?\d+)?(?:\s*nm)?$", re.IGNORECASE
)
_LOOKS_NUMERIC = re.compile(r"^[+-]?\.?\d")
_INT_TEXT = re.compile(r"^\s*[+-]?\d{1,18}\s*$")
_PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


@dataclass
class ImportResult:
    """What an import wrote.

    ``path``: the new session file; ``trials``: trials created; ``samples``: samples per
    stream (spectra, frames, ``gripper``); ``events``: events written; ``notes``: things
    the user should know (ignored columns, sorted wavelengths, calibration warnings);
    ``seconds``: wall time of the import.
    """

    path: Path
    trials: int
    samples: dict[str, int] = field(default_factory=dict)
    events: int = 0
    notes: list[str] = field(default_factory=list)
    seconds: float = 0.0


# ---------------------------------------------------------------------------------- helpers
def _natural_key(text: str) -> tuple[list, str]:
    """Sort key putting ``A2`` before ``A10`` (digit runs compare as numbers)."""
    parts = re.split(r"(\d+)", text)
    return [int(p) if i % 2 else p.lower() for i, p in enumerate(parts)], text


def seconds_to_ns(text: str) -> int | None:
    """Exact decimal seconds (``"12.345678901"``) to integer ns; None if not a finite time.

    Rounds half to even below 1 ns; refuses magnitudes whose ns do not fit in int64.
    """
    try:
        d = Decimal(text.strip())
    except (InvalidOperation, ValueError):
        return None
    if not d.is_finite() or d.copy_abs() > _INT64_MAX_S:
        return None
    return int((d * _NS).to_integral_value(rounding=ROUND_HALF_EVEN))


def ns_to_seconds(t_ns: int) -> str:
    """Integer ns as exact decimal seconds text, trailing zeros dropped (``1500000000`` ->
    ``"1.5"``); :func:`seconds_to_ns` reads it back to the same integer."""
    t = int(t_ns)
    sign = "-" if t < 0 else ""
    s, ns = divmod(abs(t), 1_000_000_000)
    frac = f"{ns:09d}".rstrip("0")
    return f"{sign}{s}.{frac}" if frac else f"{sign}{s}"


def _describe(names: Sequence[str], limit: int = 12) -> str:
    shown = [repr(n) for n in names[:limit]]
    if len(names) > limit:
        shown.append(f"... ({len(names)} in all)")
    return ", ".join(shown) if shown else "(none)"


def _read_text(path: Path) -> str:
    """The file as text: one clear :class:`SessionError` if it is missing, binary or not UTF-8."""
    try:
        data = path.read_bytes()
    except FileNotFoundError:
        raise SessionError(path, "does not exist.") from None
    except IsADirectoryError:
        raise SessionError(path, "is a folder, not a CSV file.") from None
    except OSError as err:
        raise SessionError(path, f"cannot be read ({err.strerror or err}).") from None
    if not data.strip():
        raise SessionError(path, "is empty (no header, no rows).")
    nul = data.find(b"\x00")
    if nul >= 0:
        raise SessionError(
            path, f"is not a CSV text file (binary data: a NUL byte at offset {nul})."
        )
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError as err:
        raise SessionError(
            path,
            f"is not UTF-8 text (byte 0x{data[err.start]:02x} at offset "
            f"{err.start} is not valid UTF-8): save it as UTF-8 CSV.",
        ) from None
    if not text.strip():
        raise SessionError(path, "is empty (no header, no rows).")
    return text


def _read_csv(
    path: Path, text: str, sep: str | None = None, decimal: str | None = None
) -> tuple[list[str], list[list[str]], list[int]]:
    """Header (stripped names), data rows and their line numbers; ragged rows refused.

    The separator and decimal mark are detected (:func:`~.csv_dialect.detect_dialect`)
    unless given; decimal-comma numbers are returned with a point."""
    dialect = detect_dialect(text[:200_000].splitlines()[:50], sep, decimal)
    rows_, lines_ = _csv_rows(path, io.StringIO(text, newline=""), dialect)
    if not rows_:
        raise SessionError(path, "is empty (no header, no rows).")
    header = [h.strip() for h in rows_[0]]
    return header, rows_[1:], lines_[1:]


def _csv_rows(path: Path, fh, dialect: CsvDialect) -> tuple[list[list[str]], list[int]]:
    """Every non-blank row of ``fh`` (header first) with its line number."""
    rows, lines = [], []
    for line, row in iter_csv(path, fh, dialect):
        rows.append(row)
        lines.append(line)
    return rows, lines


def iter_csv(
    path: Path, fh, dialect: CsvDialect, *, points: bool = True
) -> Iterator[tuple[int, list[str]]]:
    """``(line number, fields)`` of each non-blank row of the open text file ``fh``, header
    first; ragged rows are a :class:`SessionError` naming the line and the likely fix.
    ``points``: turn decimal-comma numbers into point ones (else the caller does, for the
    numeric columns only)."""
    reader = csv.reader(fh, delimiter=dialect.sep)
    width = None
    fix = (
        "if the file uses another separator or decimal mark, say so with --sep ';' / --decimal ','"
    )
    try:
        for row in reader:
            if not row or (len(row) == 1 and not row[0].strip()):
                continue  # blank line
            if points and dialect.decimal == ",":
                row = [comma_to_point(c) for c in row]
            if width is None:
                width = len(row)
            elif len(row) != width:
                raise SessionError(
                    path,
                    f"line {reader.line_num} has {len(row)} fields but "
                    f"the header has {width} (ragged rows; read as {dialect.describe()}): "
                    f"every row needs one value per column; {fix}.",
                )
            yield reader.line_num, row
    except csv.Error as err:
        raise SessionError(
            path, f"is not a readable CSV file (line {reader.line_num}: {err})."
        ) from None


def check_text_file(path: Path) -> None:
    """Refuse a missing, empty, binary or non-UTF-8 file without reading it all into memory
    (1 MB at a time): the same messages as :func:`_read_text`."""
    import codecs

    decoder = codecs.getincrementaldecoder("utf-8")()
    offset = 0
    seen_text = False
    try:
        with open(path, "rb") as fh:
            while chunk := fh.read(1 << 20):
                nul = chunk.find(b"\x00")
                if nul >= 0:
                    raise SessionError(
                        path,
                        f"is not a CSV text file (binary data: a NUL byte at offset "
                        f"{offset + nul}).",
                    )
                try:
                    text = decoder.decode(chunk)
                except UnicodeDecodeError as err:
                    at = offset + err.start
                    raise SessionError(
                        path,
                        f"is not UTF-8 text (byte 0x{chunk[err.start]:02x} at offset {at} is "
                        "not valid UTF-8): save it as UTF-8 CSV.",
                    ) from None
                seen_text = seen_text or bool(text.replace("\ufeff", "").strip())
                offset += len(chunk)
            decoder.decode(b"", final=True)
    except FileNotFoundError:
        raise SessionError(path, "does not exist.") from None
    except IsADirectoryError:
        raise SessionError(path, "is a folder, not a CSV file.") from None
    except UnicodeDecodeError:
        raise SessionError(path, "is not UTF-8 text (it ends inside a character).") from None
    except OSError as err:
        raise SessionError(path, f"cannot be read ({err.strerror or err}).") from None
    if not seen_text:
        raise SessionError(path, "is empty (no header, no rows).")


def open_csv(
    path: Path, sep: str | None = None, decimal: str | None = None
) -> tuple[Any, CsvDialect]:
    """The checked text file ``path`` open for :func:`iter_csv`, and its dialect."""
    check_text_file(path)
    with open(path, encoding="utf-8-sig", newline="") as fh:
        head = [line for _, line in zip(range(50), fh)]
    dialect = detect_dialect(head, sep, decimal)
    return open(path, encoding="utf-8-sig", newline=""), dialect


def float_row(
    path: Path,
    row: Sequence[str],
    line: int,
    cols: Sequence[int],
    names: Sequence[str],
    decimal: str = ".",
) -> np.ndarray:
    """float64 of the given cells of one row (``decimal``: the file's decimal mark); names
    the cell of a bad value."""
    if decimal == ",":
        row = list(row)
        for j in cols:
            row[j] = comma_to_point(row[j])
    try:
        arr = np.array([row[j] for j in cols], dtype=np.float64)
    except (ValueError, TypeError, OverflowError):
        for k, j in enumerate(cols):
            v = row[j]
            try:
                float(v)
            except (ValueError, TypeError, OverflowError):
                what = "is empty" if not v.strip() else f"{_short(v)} is not a number"
                hint = ""
                if "," in v and _LOOKS_NUMERIC.match(v.strip()):
                    hint = " (a decimal comma? say --decimal ',')"
                raise SessionError(
                    path, f"line {line}, column {names[k]!r}: the value {what}{hint}."
                ) from None
        raise SessionError(path, f"line {line} has values that are not numbers.") from None
    bad = ~np.isfinite(arr)
    if bad.any():
        k = int(np.argmax(bad))
        raise SessionError(
            path,
            f"line {line}, column {names[k]!r}: the value {_short(row[cols[k]])} is not "
            "finite (NaN or infinity); fix or remove that row.",
        )
    return arr


def _float_block(
    path: Path, rows: list[list[str]], lines: list[int], cols: Sequence[int], names: Sequence[str]
) -> np.ndarray:
    """float64 (n_rows, len(cols)) of the given columns; names the cell of any bad value."""
    cols = list(cols)
    if not rows or not cols:
        return np.empty((len(rows), len(cols)), dtype=np.float64)
    if len(cols) == 1:
        j0 = cols[0]
        sub = [[r[j0]] for r in rows]
    else:
        get = itemgetter(*cols)
        sub = [get(r) for r in rows]
    try:
        arr = np.array(sub, dtype=np.float64)
    except (ValueError, TypeError, OverflowError):
        for i, r in enumerate(sub):
            for j, v in enumerate(r):
                try:
                    float(v)
                except (ValueError, TypeError, OverflowError):
                    what = "is empty" if not v.strip() else f"{_short(v)} is not a number"
                    raise SessionError(
                        path, f"line {lines[i]}, column {names[j]!r}: the value {what}."
                    ) from None
        raise SessionError(path, "has values that are not numbers.") from None
    if arr.shape != (len(rows), len(cols)):
        raise SessionError(path, "has values that are not numbers.")
    bad = ~np.isfinite(arr)
    if bad.any():
        i, j = (int(x) for x in np.argwhere(bad)[0])
        raise SessionError(
            path,
            f"line {lines[i]}, column {names[j]!r}: the value "
            f"{_short(sub[i][j])} is not finite (NaN or infinity); "
            "fix or remove that row.",
        )
    return arr


def _short(text: str, n: int = 40) -> str:
    text = text.strip()
    return repr(text if len(text) <= n else text[:n] + "...")


def _times_ns(
    path: Path, rows: list[list[str]], lines: list[int], col: int, name: str
) -> list[int]:
    out = []
    for r, line in zip(rows, lines):
        t = seconds_to_ns(r[col])
        if t is None:
            what = (
                "is empty"
                if not r[col].strip()
                else f"{_short(r[col])} is not a finite time in seconds"
            )
            raise SessionError(path, f"line {line}, column {name!r}: the value {what}.")
        out.append(t)
    return out


def _wavelength(path: Path, header: str, column: int) -> float:
    """A wavelength header as float nm, or a clear error."""
    text = header.strip()
    if text.lower().endswith("nm"):
        text = text[:-2].strip()
    value = float(text)
    if not math.isfinite(value) or value <= 0:
        raise SessionError(
            path,
            f"column {column + 1} header {header!r} is not a wavelength "
            "(wavelength headers must be positive numbers in nm).",
        )
    return value


def _wavelength_columns(
    path: Path, names: Sequence[str], skip: set[int]
) -> tuple[list[int], np.ndarray, list[str]]:
    """Columns whose headers are wavelengths: (indices, float64 nm, ignored other names).

    Refuses headers that look like numbers but are not, non-numeric headers between
    wavelength columns, and duplicate wavelengths.
    """
    idx: list[int] = []
    wl: list[float] = []
    others: list[int] = []
    for i, h in enumerate(names):
        if i in skip:
            continue
        if _NUMERIC_HEADER.match(h):
            idx.append(i)
            wl.append(_wavelength(path, h, i))
        elif _LOOKS_NUMERIC.match(h):
            raise SessionError(
                path,
                f"column {i + 1} header {h!r} looks like a wavelength but "
                "is not a plain number (wavelength headers are numbers "
                "in nm, e.g. 400.5).",
            )
        else:
            others.append(i)
    if not idx:
        raise SessionError(
            path,
            "has no wavelength columns (headers that are numbers in nm, "
            f"e.g. 400.5); its columns are: {_describe(names)}.",
        )
    inside = [i for i in others if idx[0] < i < idx[-1]]
    if inside:
        i = inside[0]
        raise SessionError(
            path,
            f"column {i + 1} header {names[i]!r} sits among the "
            "wavelength columns but is not a number in nm: fix the "
            "header (a typo drops a wavelength).",
        )
    arr = np.array(wl, dtype=np.float64)
    seen: dict[float, int] = {}
    for i, v in zip(idx, wl):
        if v in seen:
            raise SessionError(
                path,
                f"has the wavelength {v:g} nm twice (columns "
                f"{names[seen[v]]!r} and {names[i]!r}): duplicate "
                "wavelength headers.",
            )
        seen[v] = i
    return idx, arr, [names[i] for i in others]


def _sorted_axis(
    wl: np.ndarray, block: np.ndarray, notes: list[str], where: str
) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """Sort wavelength columns increasing; returns (wl, block, order or None if unchanged)."""
    if wl.size < 2 or bool(np.all(np.diff(wl) > 0)):
        return wl, block, None
    order = np.argsort(wl, kind="stable")
    notes.append(f"{where}: wavelength columns were not in increasing order; sorted them.")
    return wl[order], block[:, order], order


@contextmanager
def _new_session(out: str | os.PathLike, metadata: dict[str, Any]) -> Iterator[Session]:
    """A new session written to a temporary file and renamed to ``out`` on success."""
    out = Path(out)
    if out.exists() or out.is_symlink():
        raise SessionError(out, "already exists: choose another output file or remove it.")
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise SessionError(out, f"cannot be created ({err.strerror or err}).") from None
    tmp = out.with_name(f".{out.name}.{os.getpid()}.importing")
    sidecars = [tmp, tmp.with_name(tmp.name + "-wal"), tmp.with_name(tmp.name + "-shm")]
    for p in sidecars:
        p.unlink(missing_ok=True)
    try:
        session = Session.create(tmp, metadata=metadata)
    except SessionError as err:
        raise SessionError(out, f"cannot be created ({err.problem})") from None
    ok = False
    try:
        try:
            yield session
            session.commit()
            ok = True
        except sqlite3.Error as err:
            raise SessionError(out, f"could not be written ({err}).") from None
        except OSError as err:
            raise SessionError(out, f"could not be written ({err.strerror or err}).") from None
    finally:
        try:
            session.close()
        except sqlite3.Error:
            ok = False
        if ok:
            try:
                os.replace(tmp, out)
            except OSError as err:
                ok = False
                raise SessionError(out, f"could not be written ({err.strerror or err}).") from None
            finally:
                if not ok:
                    for p in sidecars:
                        p.unlink(missing_ok=True)
        else:
            for p in sidecars:
                p.unlink(missing_ok=True)


def _import_meta(fmt: str, src: Path, **extra: Any) -> dict[str, Any]:
    return {
        "rig": "imported",
        "import": {
            "format": fmt,
            "source": str(src.resolve()),
            "imported_at": time.time(),
            **extra,
        },
    }


def _as_stored_counts(block: np.ndarray) -> np.ndarray:
    """int32 when every value is a whole number that fits (raw ADC counts), else float64."""
    if block.size and np.all(block == np.round(block)) and np.abs(block).max() < 2**31:
        return block.astype("<i4")
    return block.astype("<f8", copy=False)


def trial_attributes(session: Session) -> dict[int, dict[str, Any]]:
    """Per-trial attributes an importer stored (``{trial_id: {name: value}}``, may be empty).

    SLURP trials have ``material``, ``content`` and ``container``.
    """
    raw = session.meta.get(TRIAL_ATTRIBUTES_KEY) or {}
    out: dict[int, dict[str, Any]] = {}
    if isinstance(raw, dict):
        for k, v in raw.items():
            try:
                out[int(k)] = dict(v)
            except (TypeError, ValueError):
                continue
    return out


def _check_src_file(path: Path) -> None:
    if not path.exists():
        raise SessionError(path, "does not exist.")
    if path.is_dir():
        raise SessionError(path, "is a folder; give the CSV file.")


def _check_src_dir(path: Path, what: str) -> None:
    if not path.exists():
        raise SessionError(path, "does not exist.")
    if not path.is_dir():
        raise SessionError(path, f"is a file; give the folder of {what}.")
