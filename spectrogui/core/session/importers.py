"""Importers: spectra from other layouts into a new session file.

Three sources, each into a new ``.sgsession`` file (never into an existing one):

:func:`import_labcsv` - the original lab's recording layout (``reference/hardware.md``)
    One folder per dataset, per sample id ``spectral/{id}.csv`` (an index column, ``time``
    in seconds, then one column per wavelength in nm, one row per spectrum),
    ``finger_pos/{id}.csv`` (``time,pos,force``), ``torque/{id}.csv`` (``time,x,y,z``),
    ``img_close/{id}.png`` (endoscope) and ``img_full/{id}.png`` (scene camera).

    * One trial per sample id (the union of the ids found in the five folders, in natural
      order: ``2`` before ``10``), status ``completed``, from the earliest to the latest
      time in any of its files. Trial ``source`` is the sample's file relative to the
      folder (``spectral/{id}.csv``), which is how the exporter names it again.
    * Labels: ``label=`` (``--label CLASS``) labels every trial. Without it an optional
      ``labels.csv`` in the folder, columns ``id,label`` and optionally ``object_id`` and
      ``rotation_deg``, labels the trials it names (empty cells: no label). Without either
      the trials are unlabelled (label None).
    * Times: ``time`` seconds are read as exact decimals and kept to the nanosecond as
      ``t_ns``. Times that look like Unix seconds (1e9..4e9) also set the trial's wall-clock
      start. Trials keep the lab's clock, so they may overlap if it restarted per sample.
    * Spectra: stream ``spectrometer``, float64 counts exactly as written, the index column
      kept as ``device_seq`` (when it holds whole numbers); integration time is not in the
      layout and is stored as 0 ms (unknown). Every spectral file must have the same
      wavelengths (one axis per stream); columns out of order are sorted.
    * ``finger_pos``: gripper states, ``pos`` as ``position_mm`` (and as ``requested_mm``),
      ``force`` as ``force_n``, the other gripper columns 0 (unknown).
    * ``torque``: events of kind ``"torque"`` (stream ``"torque"``), message the JSON
      ``{"x": .., "y": .., "z": ..}`` of the row, so nothing of the layout is lost.
    * Images: frames of stream ``endoscope`` (``img_close``) and ``scene`` (``img_full``) at
      the trial's start, re-encoded as JPEG quality 95 with full-resolution colour (4:4:4).
      This is the one lossy step: pixels come back within a few grey levels, not bit-exact
      (the frames table holds JPEG).

:func:`import_spectra_csv` - generic spectra CSV, one spectrum per row
    Columns with numeric headers (``400``, ``400.5``, ``400.5 nm``) are the wavelengths in nm;
    ``label_column`` names the label column; other columns are ignored (listed in a note).

    * Without ``group_column`` every row is its own trial (so "each row is its own group"
      downstream). With it, one trial per distinct group value in order of first
      appearance, the group value as the trial's ``object_id``; a row with an empty group
      cell is a trial of its own. A trial's label is its
      rows' most common label (the first one on a tie); rows labelled otherwise get a
      sample-range label at their own time, so every spectrum keeps its own label.
      Empty label cells mean unlabelled.
    * Times: ``time_column`` (or a column named ``t_s``, as :mod:`.exporters` writes) in
      seconds, kept to the ns; without one, rows are 1 ms apart in file order.
    * Wavelength columns not in increasing order are sorted (a note says so); duplicate
      wavelengths are refused. Comma-separated; a file whose header has no comma but tabs or
      semicolons is read with that separator. UTF-8 (a BOM is fine).

:func:`import_slurp` - the SLURP dataset (``../shared/data/slurp``)
    * One trial per ``data/container_content/<ID>.csv`` file, in natural order. The trial
      label is the container material, its ``object_id`` the file ID; material, content
      (``Empty`` for a bare container letter, as the table's own header says) and container
      letter are kept as trial attributes (:func:`trial_attributes`), read from the table
      ``data/container_substrate.csv`` (``N/A`` cells: combinations not recorded).
    * Stream ``spectrometer``: Hamamatsu C12880MA ``Pixel 2 .. Pixel 288`` as int32 counts,
      wavelengths ``np.linspace(340, 850, 288)[k - 1]`` for ``Pixel k`` (the axis by pixel
      index, ``Pixel 1`` being its first entry), integration time from ``Integration_Time``.
    * Stream ``mantispectra``: the 16 SpectraPod channels as a second spectrum stream
      without a wavelength axis (channel names in its identity).
    * The Hamamatsu white and dark references (``calibration/hamamatsu_{white,black}_ref
      .csv``, aligned to the data by column name) are the session calibration (a
      :class:`~spectrogui.core.calibration.Calibration` dict, integration time from the data).
      The Mantispectra references are kept in metadata ``mantispectra_references``.
    * ``Lamp_Power``, ``Humidity``, ``Temperature``: an ``environment`` event (JSON) at the
      first spectrum of a file and wherever one of them changes.
    * The files hold no times: trial ``k`` (0-based) starts at ``k * 10 s``, its spectra
      100 ms apart.

Every problem is one :class:`~.errors.SessionError` naming the file and what is wrong. The
input is only ever read; the output is written to a temporary file beside ``out`` and renamed
into place when complete, so a failed import leaves nothing behind. Samples are inserted
with ``executemany`` in a single transaction.
"""

from __future__ import annotations

import csv
import io
import json
import math
import os
import re
import sqlite3
import time
from collections import Counter
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field
from decimal import Decimal, InvalidOperation, ROUND_HALF_EVEN
from operator import itemgetter
from pathlib import Path
from typing import Any

import numpy as np

from .errors import SessionError
from .store import Session

__all__ = ["ImportResult", "import_labcsv", "import_spectra_csv", "import_slurp",
           "trial_attributes", "TRIAL_ATTRIBUTES_KEY", "TORQUE_EVENT", "ENVIRONMENT_EVENT",
           "LAB_FOLDERS", "IMPORT_AUTHOR", "JPEG_QUALITY", "seconds_to_ns", "ns_to_seconds"]

#: Metadata key holding ``{str(trial_id): {name: value}}``: per-trial facts of an imported
#: dataset that are not label fields (SLURP's material/content, ...). Not annotations: they
#: record what the source said and are never edited.
TRIAL_ATTRIBUTES_KEY = "trial_attributes"
#: Event kind of the lab layout's torque rows (message: JSON ``{"x", "y", "z"}``).
TORQUE_EVENT = "torque"
#: Event kind of SLURP's lamp power / humidity / temperature readings (message: JSON).
ENVIRONMENT_EVENT = "environment"
#: The lab layout's folders, their file suffix, and what they become.
LAB_FOLDERS = {"spectral": ".csv", "finger_pos": ".csv", "torque": ".csv",
               "img_close": ".png", "img_full": ".png"}
#: Author of the label events an import writes.
IMPORT_AUTHOR = "import"
#: JPEG quality of images re-encoded into frames.
JPEG_QUALITY = 95
#: Stream name of the (main) spectrometer, as the recorder names it.
SPECTRUM_STREAM = "spectrometer"

_INT64_MAX_S = Decimal(9_223_372_036)   # |seconds| whose ns fit in SQLite's int64
_NS = Decimal(1_000_000_000)
_NUMERIC_HEADER = re.compile(r"^[+-]?(?:\d+(?:\.\d*)?|\.\d+)(?:[eE][+-]?\d+)?(?:\s*nm)?$",
                             re.IGNORECASE)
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
        raise SessionError(path, f"is not a CSV text file (binary data: a NUL byte at offset "
                                 f"{nul}).")
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError as err:
        raise SessionError(path, f"is not UTF-8 text (byte 0x{data[err.start]:02x} at offset "
                                 f"{err.start} is not valid UTF-8): save it as UTF-8 CSV."
                           ) from None
    if not text.strip():
        raise SessionError(path, "is empty (no header, no rows).")
    return text


def _read_csv(path: Path, text: str) -> tuple[list[str], list[list[str]], list[int]]:
    """Header (stripped names), data rows and their line numbers; ragged rows refused."""
    first = text.lstrip("\r\n").split("\n", 1)[0]
    delimiter = ","
    if "," not in first:
        if "\t" in first:
            delimiter = "\t"
        elif ";" in first:
            delimiter = ";"
    reader = csv.reader(io.StringIO(text, newline=""), delimiter=delimiter)
    header: list[str] | None = None
    rows: list[list[str]] = []
    lines: list[int] = []
    try:
        for row in reader:
            if not row or (len(row) == 1 and not row[0].strip()):
                continue  # blank line
            if header is None:
                header = [h.strip() for h in row]
                continue
            if len(row) != len(header):
                raise SessionError(path, f"line {reader.line_num} has {len(row)} fields but "
                                         f"the header has {len(header)} (ragged rows): "
                                         "every row needs one value per column.")
            rows.append(row)
            lines.append(reader.line_num)
    except csv.Error as err:
        raise SessionError(path, f"is not a readable CSV file (line {reader.line_num}: "
                                 f"{err}).") from None
    if header is None:
        raise SessionError(path, "is empty (no header, no rows).")
    return header, rows, lines


def _float_block(path: Path, rows: list[list[str]], lines: list[int], cols: Sequence[int],
                 names: Sequence[str]) -> np.ndarray:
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
                    raise SessionError(path, f"line {lines[i]}, column {names[j]!r}: the "
                                             f"value {what}.") from None
        raise SessionError(path, "has values that are not numbers.") from None
    if arr.shape != (len(rows), len(cols)):
        raise SessionError(path, "has values that are not numbers.")
    bad = ~np.isfinite(arr)
    if bad.any():
        i, j = (int(x) for x in np.argwhere(bad)[0])
        raise SessionError(path, f"line {lines[i]}, column {names[j]!r}: the value "
                                 f"{_short(sub[i][j])} is not finite (NaN or infinity); "
                                 "fix or remove that row.")
    return arr


def _short(text: str, n: int = 40) -> str:
    text = text.strip()
    return repr(text if len(text) <= n else text[:n] + "...")


def _times_ns(path: Path, rows: list[list[str]], lines: list[int], col: int,
              name: str) -> list[int]:
    out = []
    for r, line in zip(rows, lines):
        t = seconds_to_ns(r[col])
        if t is None:
            what = "is empty" if not r[col].strip() else \
                f"{_short(r[col])} is not a finite time in seconds"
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
        raise SessionError(path, f"column {column + 1} header {header!r} is not a wavelength "
                                 "(wavelength headers must be positive numbers in nm).")
    return value


def _wavelength_columns(path: Path, names: Sequence[str], skip: set[int]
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
            raise SessionError(path, f"column {i + 1} header {h!r} looks like a wavelength but "
                                     "is not a plain number (wavelength headers are numbers "
                                     "in nm, e.g. 400.5).")
        else:
            others.append(i)
    if not idx:
        raise SessionError(path, "has no wavelength columns (headers that are numbers in nm, "
                                 f"e.g. 400.5); its columns are: {_describe(names)}.")
    inside = [i for i in others if idx[0] < i < idx[-1]]
    if inside:
        i = inside[0]
        raise SessionError(path, f"column {i + 1} header {names[i]!r} sits among the "
                                 "wavelength columns but is not a number in nm: fix the "
                                 "header (a typo drops a wavelength).")
    arr = np.array(wl, dtype=np.float64)
    seen: dict[float, int] = {}
    for i, v in zip(idx, wl):
        if v in seen:
            raise SessionError(path, f"has the wavelength {v:g} nm twice (columns "
                                     f"{names[seen[v]]!r} and {names[i]!r}): duplicate "
                                     "wavelength headers.")
        seen[v] = i
    return idx, arr, [names[i] for i in others]


def _sorted_axis(wl: np.ndarray, block: np.ndarray, notes: list[str], where: str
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
                raise SessionError(out, f"could not be written ({err.strerror or err})."
                                   ) from None
            finally:
                if not ok:
                    for p in sidecars:
                        p.unlink(missing_ok=True)
        else:
            for p in sidecars:
                p.unlink(missing_ok=True)


def _import_meta(fmt: str, src: Path, **extra: Any) -> dict[str, Any]:
    return {"rig": "imported",
            "import": {"format": fmt, "source": str(src.resolve()), "imported_at": time.time(),
                       **extra}}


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


# ------------------------------------------------------------------------ generic spectra CSV
def import_spectra_csv(src: str | os.PathLike, out: str | os.PathLike, *, label_column: str,
                       group_column: str | None = None, time_column: str | None = None
                       ) -> ImportResult:
    """Import a generic spectra CSV (one spectrum per row) into a new session ``out``.

    ``label_column``: the column holding each spectrum's class. ``group_column``: rows of
    one group value form one trial (without it each row is its own trial). ``time_column``:
    seconds (default: a column named ``t_s`` if there is one). See the module docstring for
    the rules; every bad input is one :class:`SessionError` naming the file.
    """
    t0 = time.perf_counter()
    src = Path(src)
    _check_src_file(src)
    header, rows, lines = _read_csv(src, _read_text(src))
    names = header
    notes: list[str] = []

    def find(name: str, what: str, option: str) -> int:
        hits = [i for i, h in enumerate(names) if h == name.strip()]
        if not hits:
            raise SessionError(src, f"has no {what} column {name!r} ({option}); its columns "
                                    f"are: {_describe(names)}.")
        if len(hits) > 1:
            raise SessionError(src, f"has {len(hits)} columns named {name!r}; the {what} "
                                    "column must be unique.")
        return hits[0]

    li = find(label_column, "label", "--label-column")
    gi = find(group_column, "group", "--group-column") if group_column else None
    if time_column:
        ti = find(time_column, "time", "--time-column")
    else:
        hits = [i for i, h in enumerate(names) if h == "t_s" and i not in (li, gi)]
        ti = hits[0] if len(hits) == 1 else None
    special = {i for i in (li, gi, ti) if i is not None}
    wl_idx, wl, others = _wavelength_columns(src, names, special)
    if not rows:
        raise SessionError(src, "has a header but no spectra (no data rows).")
    block = _float_block(src, rows, lines, wl_idx, [names[i] for i in wl_idx])
    wl, block, _ = _sorted_axis(wl, block, notes, src.name)
    if others:
        notes.append(f"{src.name}: ignored {len(others)} column(s) that are not wavelengths: "
                     f"{_describe(others, 8)}.")
    labels = [r[li].strip() or None for r in rows]
    if ti is not None:
        t_ns = _times_ns(src, rows, lines, ti, names[ti])
        if ti not in (li, gi) and names[ti] == "t_s" and not time_column:
            notes.append(f"{src.name}: times taken from column 't_s' (seconds).")
    else:
        t_ns = [i * 1_000_000 for i in range(len(rows))]
    n_unlabelled = sum(lab is None for lab in labels)
    if n_unlabelled:
        notes.append(f"{src.name}: {n_unlabelled} row(s) have an empty label: unlabelled.")

    # (group value or None, row indices); a row without a group value is its own trial
    group_list: list[tuple[str | None, list[int]]] = []
    if gi is None:
        group_list = [(None, [i]) for i in range(len(rows))]
    else:
        where: dict[str, int] = {}
        n_alone = 0
        for i, r in enumerate(rows):
            g = r[gi].strip()
            if not g:
                group_list.append((None, [i]))
                n_alone += 1
            elif g in where:
                group_list[where[g]][1].append(i)
            else:
                where[g] = len(group_list)
                group_list.append((g, [i]))
        if n_alone:
            notes.append(f"{src.name}: {n_alone} row(s) have no {names[gi]!r} value: each is "
                         "its own trial.")

    meta = _import_meta("csv", src, label_column=label_column, group_column=group_column,
                        time_column=names[ti] if ti is not None else None)
    with _new_session(out, meta) as s:
        s.register_stream(SPECTRUM_STREAM, "spectrum",
                          identity={"source": src.name, "format": "spectra csv"},
                          wavelengths=wl)
        now = time.time()
        spectra_rows = []
        seq = 0
        for gval, idxs in group_list:
            ts = [t_ns[i] for i in idxs]
            labs = [labels[i] for i in idxs]
            main = Counter(labs).most_common(1)[0][0]
            source = src.name if gval is not None else f"{src.name}:{lines[idxs[0]]}"
            tid = s.begin_trial(t_ns=min(ts), label=main, object_id=gval, source=source,
                                author=IMPORT_AUTHOR, started_at=now)
            at_time: dict[int, tuple[str | None, int]] = {}
            for i in idxs:
                spectra_rows.append((SPECTRUM_STREAM, tid, seq, t_ns[i], None, None, 0.0, 1,
                                     None, block[i]))
                seq += 1
                prev = at_time.setdefault(t_ns[i], (labels[i], lines[i]))
                if prev[0] != labels[i]:
                    raise SessionError(src, f"lines {prev[1]} and {lines[i]} are in the same "
                                            f"group at the same time but labelled "
                                            f"{prev[0]!r} and {labels[i]!r}: a time can "
                                            "have one label per group.")
                if labels[i] != main:
                    s._insert_label_event(tid, "label", main, labels[i], "imported",
                                          IMPORT_AUTHOR, t_ns[i], t_ns[i])
            s.end_trial(tid, t_ns=max(ts), status="completed")
        s.insert_spectra(spectra_rows)
        s.set_meta("import", {**meta["import"], "notes": notes})
    return ImportResult(Path(out), len(group_list), {SPECTRUM_STREAM: len(rows)}, 0, notes,
                        time.perf_counter() - t0)


# ------------------------------------------------------------------------------ lab layout
@dataclass
class _LabSample:
    sid: str
    spectra_t: list[int] = field(default_factory=list)
    index: list[int] | None = None
    counts: np.ndarray | None = None
    finger: tuple[list[int], np.ndarray, np.ndarray] | None = None
    torque: tuple[list[int], np.ndarray] | None = None
    images: dict[str, tuple[bytes, int, int]] = field(default_factory=dict)
    source: str = ""


def _find_columns(path: Path, names: Sequence[str], wanted: Sequence[str]) -> list[int]:
    lower = [n.lower() for n in names]
    out = []
    for w in wanted:
        hits = [i for i, n in enumerate(lower) if n == w]
        if not hits:
            raise SessionError(path, f"has no {w!r} column (expected {','.join(wanted)}); its "
                                     f"columns are: {_describe(names)}.")
        if len(hits) > 1:
            raise SessionError(path, f"has {len(hits)} columns named {w!r}.")
        out.append(hits[0])
    return out


def _read_lab_spectral(path: Path, rel: str, notes: list[str]
                       ) -> tuple[list[int], list[int] | None, np.ndarray, np.ndarray]:
    """(t_ns, index or None, counts (n, px) float64, wavelengths nm) of a spectral file."""
    names, rows, lines = _read_csv(path, _read_text(path))
    (ti,) = _find_columns(path, names, ("time",))
    wl_names = names[ti + 1:]
    if not wl_names:
        raise SessionError(path, "has no wavelength columns after 'time' (the lab layout: "
                                 "index, time, then one column per wavelength in nm).")
    for j, h in enumerate(wl_names):
        if not _NUMERIC_HEADER.match(h):
            raise SessionError(path, f"column {ti + 2 + j} header {h!r} is not a wavelength "
                                     "(after 'time' every header must be a number in nm).")
    idx, wl, _ = _wavelength_columns(path, names, set(range(ti + 1)))
    t_ns = _times_ns(path, rows, lines, ti, names[ti])
    block = _float_block(path, rows, lines, idx, [names[i] for i in idx])
    wl, block, _ = _sorted_axis(wl, block, notes, rel)
    index = None
    if ti > 0 and rows and all(_INT_TEXT.match(r[0]) for r in rows):
        index = [int(r[0]) for r in rows]
    return t_ns, index, block, wl


def _read_lab_table(path: Path, wanted: Sequence[str]) -> tuple[list[int], np.ndarray]:
    """(t_ns, float64 (n, len(wanted)-1)) of a finger_pos/torque file (columns by name)."""
    names, rows, lines = _read_csv(path, _read_text(path))
    cols = _find_columns(path, names, wanted)
    t_ns = _times_ns(path, rows, lines, cols[0], names[cols[0]])
    values = _float_block(path, rows, lines, cols[1:], [names[i] for i in cols[1:]])
    return t_ns, values


def _read_png(path: Path) -> tuple[bytes, int, int]:
    """(JPEG bytes, width, height) of a PNG file re-encoded at :data:`JPEG_QUALITY`."""
    import cv2

    try:
        data = path.read_bytes()
    except OSError as err:
        raise SessionError(path, f"cannot be read ({err.strerror or err}).") from None
    if not data.startswith(_PNG_MAGIC):
        raise SessionError(path, "is not a PNG image." if data else "is empty: not a PNG image.")
    img = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_COLOR)
    if img is None or img.size == 0:
        raise SessionError(path, "is a damaged PNG image (it cannot be decoded).")
    ok, jpeg = cv2.imencode(".jpg", img, [cv2.IMWRITE_JPEG_QUALITY, JPEG_QUALITY,
                                          cv2.IMWRITE_JPEG_SAMPLING_FACTOR,
                                          cv2.IMWRITE_JPEG_SAMPLING_FACTOR_444])
    if not ok:
        raise SessionError(path, "could not be re-encoded as JPEG.")
    return jpeg.tobytes(), int(img.shape[1]), int(img.shape[0])


def _read_lab_labels(path: Path) -> dict[str, dict[str, Any]]:
    """``{sample id: {"label", "object_id", "rotation_deg"}}`` from a labels.csv."""
    names, rows, lines = _read_csv(path, _read_text(path))
    id_col, label_col = _find_columns(path, names, ("id", "label"))
    lower = [n.lower() for n in names]
    oc = lower.index("object_id") if "object_id" in lower else None
    rc = lower.index("rotation_deg") if "rotation_deg" in lower else None
    out: dict[str, dict[str, Any]] = {}
    for r, line in zip(rows, lines):
        sid = r[id_col].strip()
        if not sid:
            raise SessionError(path, f"line {line}: the id is empty.")
        if sid in out:
            raise SessionError(path, f"line {line}: id {sid!r} is listed twice.")
        rot = None
        if rc is not None and r[rc].strip():
            try:
                rot = float(r[rc])
            except ValueError:
                rot = math.nan
            if not math.isfinite(rot):
                raise SessionError(path, f"line {line}, column 'rotation_deg': "
                                         f"{_short(r[rc])} is not a finite number of degrees.")
        out[sid] = {"label": r[label_col].strip() or None,
                    "object_id": (r[oc].strip() or None) if oc is not None else None,
                    "rotation_deg": rot}
    return out


def import_labcsv(src: str | os.PathLike, out: str | os.PathLike, *,
                  label: str | None = None) -> ImportResult:
    """Import a folder in the original lab's recording layout into a new session ``out``.

    ``label`` labels every trial (else ``labels.csv`` in ``src``, else none). See the module
    docstring for what each file becomes.
    """
    t0 = time.perf_counter()
    src = Path(src)
    _check_src_dir(src, "the lab's recordings (spectral/, finger_pos/, ...)")
    present = [f for f in LAB_FOLDERS if (src / f).is_dir()]
    if not present:
        raise SessionError(src, "is not the lab's recording layout (no spectral/, "
                                "finger_pos/, torque/, img_close/ or img_full/ folder).")
    notes: list[str] = []
    files: dict[str, dict[str, Path]] = {}
    for folder in present:
        suffix = LAB_FOLDERS[folder]
        found, skipped = {}, 0
        for p in sorted((src / folder).iterdir()):
            if p.name.startswith(".") or not p.is_file():
                continue
            if p.suffix.lower() != suffix:
                skipped += 1
                continue
            found[p.stem] = p
        if skipped:
            notes.append(f"{folder}/: ignored {skipped} file(s) not ending in {suffix}.")
        files[folder] = found
    ids = sorted({sid for found in files.values() for sid in found}, key=_natural_key)
    if not ids:
        raise SessionError(src, "holds no recordings (its spectral/, finger_pos/, torque/, "
                                "img_close/ and img_full/ folders are empty).")
    labels: dict[str, dict[str, Any]] = {}
    labels_path = src / "labels.csv"
    if label is not None:
        if labels_path.is_file():
            notes.append("labels.csv ignored: --label labels every trial.")
    elif labels_path.is_file():
        labels = _read_lab_labels(labels_path)
        unknown = sorted(set(labels) - set(ids), key=_natural_key)
        if unknown:
            notes.append(f"labels.csv names {len(unknown)} id(s) with no recording: "
                         f"{_describe(unknown, 8)}.")

    samples: list[_LabSample] = []
    axis: np.ndarray | None = None
    axis_file = ""
    for sid in ids:
        smp = _LabSample(sid)
        for folder in LAB_FOLDERS:
            if sid in files.get(folder, {}):
                smp.source = f"{folder}/{files[folder][sid].name}"
                break
        if sid in files.get("spectral", {}):
            path = files["spectral"][sid]
            rel = f"spectral/{path.name}"
            t_ns, index, block, wl = _read_lab_spectral(path, rel, notes)
            if axis is None:
                axis, axis_file = wl, rel
            elif wl.shape != axis.shape or not np.array_equal(wl, axis):
                raise SessionError(path, f"has other wavelengths than {axis_file} "
                                         f"({wl.size} columns, {wl[0]:g}-{wl[-1]:g} nm, vs "
                                         f"{axis.size}, {axis[0]:g}-{axis[-1]:g} nm): a session "
                                         "holds one wavelength axis per spectrometer.")
            smp.spectra_t, smp.index, smp.counts = t_ns, index, block
        if sid in files.get("finger_pos", {}):
            t_ns, v = _read_lab_table(files["finger_pos"][sid], ("time", "pos", "force"))
            smp.finger = (t_ns, v[:, 0], v[:, 1])
        if sid in files.get("torque", {}):
            smp.torque = _read_lab_table(files["torque"][sid], ("time", "x", "y", "z"))
        for folder, stream in (("img_close", "endoscope"), ("img_full", "scene")):
            if sid in files.get(folder, {}):
                smp.images[stream] = _read_png(files[folder][sid])
        samples.append(smp)

    all_t = [t for smp in samples for t in
             (smp.spectra_t + (smp.finger[0] if smp.finger else [])
              + (smp.torque[0] if smp.torque else []))]
    unix = bool(all_t) and all(1e18 <= t <= 4e18 for t in all_t)
    meta = _import_meta("labcsv", src, label=label,
                        labels_file="labels.csv" if labels else None)
    if unix:
        meta.update({"monotonic_origin_ns": 0, "wall_origin": 0.0})
    counts = Counter()
    n_events = 0
    with _new_session(out, meta) as s:
        if axis is not None:
            s.register_stream(SPECTRUM_STREAM, "spectrum",
                              identity={"source": "lab csv layout"}, wavelengths=axis)
        if any(smp.finger for smp in samples):
            s.register_stream("gripper", "gripper", identity={"source": "lab csv finger_pos"})
        for stream in ("endoscope", "scene"):
            if any(stream in smp.images for smp in samples):
                s.register_stream(stream, "frame", identity={"source": "lab csv png"})
        now = time.time()
        spectra_rows, frame_rows, gripper_rows = [], [], []
        for smp in samples:
            times = smp.spectra_t + (smp.finger[0] if smp.finger else []) + \
                (smp.torque[0] if smp.torque else [])
            start, stop = (min(times), max(times)) if times else (0, 0)
            lab = labels.get(smp.sid, {})
            tid = s.begin_trial(
                t_ns=start, label=label if label is not None else lab.get("label"),
                object_id=lab.get("object_id"), rotation_deg=lab.get("rotation_deg"),
                source=smp.source, author=IMPORT_AUTHOR,
                started_at=start / 1e9 if unix and times else now)
            for stream in ("scene", "endoscope"):
                if stream in smp.images:
                    jpeg, w, h = smp.images[stream]
                    frame_rows.append((stream, tid, counts[stream], start, None, w, h, jpeg))
                    counts[stream] += 1
            if smp.counts is not None:
                for k, t in enumerate(smp.spectra_t):
                    dev = smp.index[k] if smp.index is not None else None
                    spectra_rows.append((SPECTRUM_STREAM, tid, counts[SPECTRUM_STREAM], t, dev,
                                         None, 0.0, 1, None, smp.counts[k]))
                    counts[SPECTRUM_STREAM] += 1
            if smp.finger:
                for t, pos, force in zip(smp.finger[0], smp.finger[1].tolist(),
                                         smp.finger[2].tolist()):
                    gripper_rows.append((tid, counts["gripper"], t, pos, pos, force, 0.0, 0, 1,
                                         0, 0))
                    counts["gripper"] += 1
            if smp.torque:
                for t, (x, y, z) in zip(smp.torque[0], smp.torque[1].tolist()):
                    s.add_event(TORQUE_EVENT, json.dumps({"x": x, "y": y, "z": z}), t_ns=t,
                                stream="torque", trial_id=tid)
                    n_events += 1
            s.end_trial(tid, t_ns=stop, status="completed")
        s.insert_spectra(spectra_rows)
        s.insert_frames(frame_rows)
        s.insert_gripper_states(gripper_rows)
        s.set_meta("import", {**meta["import"], "notes": notes})
    return ImportResult(Path(out), len(samples), dict(counts), n_events, notes,
                        time.perf_counter() - t0)


# ----------------------------------------------------------------------------------- SLURP
#: The Hamamatsu C12880MA axis of the SLURP README: ``Pixel k`` is at ``SLURP_AXIS[k - 1]``.
SLURP_AXIS = np.linspace(340.0, 850.0, 288)
#: Synthetic times of SLURP (its files hold none), ns: trial k starts at k times this ...
SLURP_TRIAL_SPACING_NS = 10_000_000_000
#: ... and its spectra are this far apart.
SLURP_SPECTRUM_SPACING_NS = 100_000_000
_PIXEL = re.compile(r"^Pixel (\d+)$")
_CHANNEL = re.compile(r"^Channel_(\d+)$")
_ENV_COLUMNS = {"Lamp_Power": "lamp_power", "Humidity": "humidity",
                "Temperature": "temperature"}


def _read_slurp_table(path: Path) -> dict[str, tuple[str, str, str]]:
    """``{file ID: (material, content, container letter)}`` from container_substrate.csv."""
    if not path.is_file():
        raise SessionError(path, "is missing: it maps the data files to container material "
                                 "and content.")
    _, rows, lines = _read_csv(path, _read_text(path))
    contents: list[str] | None = None
    out: dict[str, tuple[str, str, str]] = {}
    for r, line in zip(rows, lines):
        head = r[0].strip()
        if contents is None:
            if head.lower().startswith("container"):
                contents = [c.strip() for c in r]
            continue
        if not head:
            continue
        for j in range(1, len(r)):
            cell = r[j].strip()
            if not cell or cell.upper() in ("N/A", "NA"):
                continue
            if cell in out:
                raise SessionError(path, f"line {line}: file ID {cell!r} appears twice.")
            letter = re.match(r"[A-Za-z]*", cell).group(0)
            out[cell] = (head, contents[j] if j < len(contents) else "", letter)
    if contents is None or not out:
        raise SessionError(path, "is not the SLURP container/content table (no row starting "
                                 "'container / substrate' followed by one row per material).")
    return out


def _read_slurp_reference(path: Path, wanted: Sequence[str], kind: str, it_ms: float):
    """A :class:`~spectrogui.core.calibration.Reference` from a SLURP reference file's
    ``wanted`` columns (aligned by name)."""
    from ..calibration import Reference
    from ..spectrum import SpectrumError

    names, rows, lines = _read_csv(path, _read_text(path))
    missing = [w for w in wanted if w not in names]
    if missing:
        raise SessionError(path, f"has no column {missing[0]!r} (the data files have "
                                 f"{wanted[0]} .. {wanted[-1]}).")
    if not rows:
        raise SessionError(path, "has a header but no readings.")
    cols = [names.index(w) for w in wanted]
    block = _float_block(path, rows, lines, cols, list(wanted))
    try:
        return Reference.from_scans(kind, block, integration_time_ms=it_ms,
                                    acquired_at=path.stat().st_mtime,
                                    device_serial="SLURP")
    except SpectrumError as err:
        raise SessionError(path, f"is not a usable {kind} reference ({err}).") from None


def import_slurp(src: str | os.PathLike, out: str | os.PathLike) -> ImportResult:
    """Import the SLURP dataset folder ``src`` (holding ``data/`` and ``calibration/``).

    276 files of 30 spectra become 276 trials, 8,280 spectra per stream; see the module
    docstring for labels, streams, calibration and times.
    """
    from ..calibration import Calibration
    from ..spectrum import SpectrumError

    t0 = time.perf_counter()
    src = Path(src)
    _check_src_dir(src, "the SLURP dataset (holding data/ and calibration/)")
    data_dir = src / "data" / "container_content"
    if not data_dir.is_dir():
        raise SessionError(src, "is not the SLURP dataset folder (no "
                                "data/container_content/ folder in it).")
    table = _read_slurp_table(src / "data" / "container_substrate.csv")
    files = sorted((p for p in data_dir.iterdir() if p.suffix.lower() == ".csv"
                    and not p.name.startswith(".")), key=lambda p: _natural_key(p.stem))
    if not files:
        raise SessionError(data_dir, "holds no .csv data files.")
    notes: list[str] = []
    pixel_names: list[str] | None = None
    channel_names: list[str] = []
    parsed = []
    for path in files:
        if path.stem not in table:
            raise SessionError(path, "is not in the container/content table "
                                     "data/container_substrate.csv: no material known.")
        names, rows, lines = _read_csv(path, _read_text(path))
        px = [n for n in names if _PIXEL.match(n)]
        ch = [n for n in names if _CHANNEL.match(n)]
        if pixel_names is None:
            if not px:
                raise SessionError(path, "has no 'Pixel N' columns (Hamamatsu counts).")
            pixel_names, channel_names = px, ch
            first = path
        elif px != pixel_names or ch != channel_names:
            raise SessionError(path, f"has other pixel or channel columns than {first.name}.")
        if "Integration_Time" not in names:
            raise SessionError(path, "has no 'Integration_Time' column.")
        if not rows:
            raise SessionError(path, "has a header but no spectra.")
        block = _float_block(path, rows, lines, range(len(names)), names)
        parsed.append((path, names, block))

    pix_numbers = [int(_PIXEL.match(n).group(1)) for n in pixel_names]
    if min(pix_numbers) < 1 or max(pix_numbers) > SLURP_AXIS.size:
        raise SessionError(first, f"has pixels outside Pixel 1..{SLURP_AXIS.size}.")
    wavelengths = SLURP_AXIS[np.array(pix_numbers) - 1]
    it_all = np.concatenate([b[:, n.index("Integration_Time")] for _, n, b in parsed])
    it_ms = float(it_all[0])
    if not np.all(it_all == it_ms):
        notes.append(f"integration times differ between spectra ({np.unique(it_all)} ms); "
                     f"the references are taken as {it_ms:g} ms.")

    cal_dir = src / "calibration"
    calibration = None
    try:
        dark = _read_slurp_reference(cal_dir / "hamamatsu_black_ref.csv", pixel_names, "dark",
                                     it_ms)
        white = _read_slurp_reference(cal_dir / "hamamatsu_white_ref.csv", pixel_names,
                                      "white", it_ms)
        calibration = Calibration(dark, white)
        notes.extend(f"calibration: {w}" for w in calibration.warnings)
    except SessionError as err:
        if not Path(err.path or "").exists():
            notes.append(f"no calibration stored: {err}")
        else:
            raise
    except SpectrumError as err:
        notes.append(f"no calibration stored: the Hamamatsu references are unusable ({err}).")
    manti_refs = {}
    if channel_names:
        for kind, name in (("dark", "mantispectra_black_ref.csv"),
                           ("white", "mantispectra_white_ref.csv")):
            path = cal_dir / name
            if path.is_file():
                manti_refs[kind] = _read_slurp_reference(path, channel_names, kind,
                                                         it_ms).to_dict()

    meta = _import_meta("slurp", src, citation="Hanson et al., SLURP! Spectroscopy of Liquids "
                                               "Using Robot Pre-Touch Sensing, 2022")
    if manti_refs:
        meta["mantispectra_references"] = manti_refs
    counts = Counter()
    n_events = 0
    attributes: dict[str, dict[str, str]] = {}
    with _new_session(out, meta) as s:
        s.register_stream(SPECTRUM_STREAM, "spectrum",
                          identity={"model": "Hamamatsu C12880MA", "source": "SLURP",
                                    "pixels": pixel_names[0] + " .. " + pixel_names[-1]},
                          wavelengths=wavelengths)
        if channel_names:
            s.register_stream("mantispectra", "spectrum",
                              identity={"model": "Mantispectra SpectraPod", "source": "SLURP",
                                        "channels": channel_names})
        cid = None
        if calibration is not None:
            cid = s.add_calibration(calibration.to_dict(), t_ns=0)
        now = time.time()
        spectra_rows = []
        for k, (path, names, block) in enumerate(parsed):
            material, content, letter = table[path.stem]
            start = k * SLURP_TRIAL_SPACING_NS
            tid = s.begin_trial(t_ns=start, label=material, object_id=path.stem,
                                calibration_id=cid, source=f"data/container_content/{path.name}",
                                author=IMPORT_AUTHOR, started_at=now)
            attributes[str(tid)] = {"material": material, "content": content,
                                    "container": letter}
            col = {n: i for i, n in enumerate(names)}
            px = _as_stored_counts(block[:, [col[n] for n in pixel_names]])
            ch = _as_stored_counts(block[:, [col[n] for n in channel_names]]) \
                if channel_names else None
            it = block[:, col["Integration_Time"]].tolist()
            env_cols = [(key, col[n]) for n, key in _ENV_COLUMNS.items() if n in col]
            last_env = None
            for i in range(block.shape[0]):
                t = start + i * SLURP_SPECTRUM_SPACING_NS
                spectra_rows.append((SPECTRUM_STREAM, tid, counts[SPECTRUM_STREAM], t, i, None,
                                     it[i], 1, None, px[i]))
                counts[SPECTRUM_STREAM] += 1
                if ch is not None:
                    spectra_rows.append(("mantispectra", tid, counts["mantispectra"], t, i,
                                         None, it[i], 1, None, ch[i]))
                    counts["mantispectra"] += 1
                env = {key: _number(block[i, j]) for key, j in env_cols}
                if env and env != last_env:
                    s.add_event(ENVIRONMENT_EVENT, json.dumps(env, sort_keys=True), t_ns=t,
                                stream="slurp", trial_id=tid)
                    n_events += 1
                    last_env = env
            s.end_trial(tid, t_ns=start + block.shape[0] * SLURP_SPECTRUM_SPACING_NS,
                        status="completed")
        s.insert_spectra(spectra_rows)
        s.set_meta(TRIAL_ATTRIBUTES_KEY, attributes)
        s.set_meta("import", {**meta["import"], "notes": notes})
    return ImportResult(Path(out), len(parsed), dict(counts), n_events, notes,
                        time.perf_counter() - t0)


def _number(x: float) -> int | float:
    x = float(x)
    return int(x) if x.is_integer() else x
