"""Generic spectra CSV, one spectrum per row, into a new session (see the package docstring).

The file is read row by row (never held as text or as Python strings), each row turned into
a float64 vector at once, so an import needs about the memory of the spectra as float64
(roughly the file's size) plus the app. The separator and decimal mark are detected
(``;`` with decimal commas, tabs, ...) unless ``sep`` / ``decimal`` say them."""

from __future__ import annotations

import os
import time
from collections import Counter
from pathlib import Path

import numpy as np

from spectrogui.core.session.csv_dialect import CsvDialect, comma_to_point, unescape_text
from spectrogui.core.session.errors import SessionError
from spectrogui.core.session.importers.common import (
    IMPORT_AUTHOR,
    SPECTRUM_STREAM,
    ImportResult,
    _check_src_file,
    _describe,
    _import_meta,
    _new_session,
    _times_ns,
    _wavelength_columns,
    float_row,
    iter_csv,
    open_csv,
)


# ------------------------------------------------------------------------ generic spectra CSV
def import_spectra_csv(
    src: str | os.PathLike,
    out: str | os.PathLike,
    *,
    label_column: str,
    group_column: str | None = None,
    time_column: str | None = None,
    sep: str | None = None,
    decimal: str | None = None,
) -> ImportResult:
    """Import a generic spectra CSV (one spectrum per row) into a new session ``out``.

    ``label_column``: the column holding each spectrum's class. ``group_column``: rows of
    one group value form one trial (without it each row is its own trial). ``time_column``:
    seconds (default: a column named ``t_s`` if there is one). ``sep`` (``,`` ``;`` tab
    ``|``) and ``decimal`` (``.`` or ``,``): the file's dialect, detected when None. See the
    module docstring for the rules; every bad input is one :class:`SessionError` naming the
    file.
    """
    t0 = time.perf_counter()
    src = Path(src)
    _check_src_file(src)
    fh, dialect = open_csv(src, sep, decimal)
    with fh:
        return _import(src, out, fh, dialect, label_column, group_column, time_column, t0)


def _import(src, out, fh, dialect, label_column, group_column, time_column, t0) -> ImportResult:
    rows_iter = iter_csv(src, fh, dialect, points=False)
    first = next(rows_iter, None)
    if first is None:
        raise SessionError(src, "is empty (no header, no rows).")
    point = comma_to_point if dialect.decimal == "," else str
    names = [point(h.strip()) for h in first[1]]
    notes: list[str] = []
    if dialect != CsvDialect():
        notes.append(f"{src.name}: read as {dialect.describe()}.")

    def find(name: str, what: str, option: str) -> int:
        hits = [i for i, h in enumerate(names) if h == name.strip()]
        if not hits:
            hint = ""
            if len(names) == 1 and any(c in names[0] for c in ";\t|,"):
                hint = (
                    f" (the header was read as one column, {dialect.describe()}: "
                    "say the separator with --sep ';', --sep tab, ...)"
                )
            raise SessionError(
                src,
                f"has no {what} column {name!r} ({option}); its columns are: "
                f"{_describe(names)}{hint}.",
            )
        if len(hits) > 1:
            raise SessionError(
                src, f"has {len(hits)} columns named {name!r}; the {what} column must be unique."
            )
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
    wl_names = [names[i] for i in wl_idx]
    # Only the few text columns are kept as strings; the spectra become float64 at once.
    keep = [i for i in (li, gi, ti) if i is not None]
    rows: list[dict[int, str]] = []
    lines: list[int] = []
    block: list[np.ndarray] = []
    for line, row in rows_iter:
        block.append(float_row(src, row, line, wl_idx, wl_names, dialect.decimal))
        if ti is not None:
            row[ti] = point(row[ti])
        rows.append({i: row[i] for i in keep})
        lines.append(line)
    if not rows:
        raise SessionError(src, "has a header but no spectra (no data rows).")
    order = None
    if wl.size >= 2 and not bool(np.all(np.diff(wl) > 0)):
        order = np.argsort(wl, kind="stable")
        wl = wl[order]
        notes.append(f"{src.name}: wavelength columns were not in increasing order; sorted them.")
    if others:
        notes.append(
            f"{src.name}: ignored {len(others)} column(s) that are not wavelengths: "
            f"{_describe(others, 8)}."
        )
    labels = [unescape_text(r[li].strip()) or None for r in rows]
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
            g = unescape_text(r[gi].strip())
            if not g:
                group_list.append((None, [i]))
                n_alone += 1
            elif g in where:
                group_list[where[g]][1].append(i)
            else:
                where[g] = len(group_list)
                group_list.append((g, [i]))
        if n_alone:
            notes.append(
                f"{src.name}: {n_alone} row(s) have no {names[gi]!r} value: each is its own trial."
            )

    meta = _import_meta(
        "csv",
        src,
        label_column=label_column,
        group_column=group_column,
        time_column=names[ti] if ti is not None else None,
    )
    with _new_session(out, meta) as s:
        s.register_stream(
            SPECTRUM_STREAM,
            "spectrum",
            identity={"source": src.name, "format": "spectra csv"},
            wavelengths=wl,
        )
        now = time.time()
        spectra_rows = []
        seq = 0
        for gval, idxs in group_list:
            ts = [t_ns[i] for i in idxs]
            labs = [labels[i] for i in idxs]
            main = Counter(labs).most_common(1)[0][0]
            source = src.name if gval is not None else f"{src.name}:{lines[idxs[0]]}"
            tid = s.begin_trial(
                t_ns=min(ts),
                label=main,
                object_id=gval,
                source=source,
                author=IMPORT_AUTHOR,
                started_at=now,
            )
            at_time: dict[int, tuple[str | None, int]] = {}
            for i in idxs:
                counts = block[i] if order is None else block[i][order]
                spectra_rows.append(
                    (SPECTRUM_STREAM, tid, seq, t_ns[i], None, None, 0.0, 1, None, counts)
                )
                seq += 1
                prev = at_time.setdefault(t_ns[i], (labels[i], lines[i]))
                if prev[0] != labels[i]:
                    raise SessionError(
                        src,
                        f"lines {prev[1]} and {lines[i]} are in the same "
                        f"group at the same time but labelled "
                        f"{prev[0]!r} and {labels[i]!r}: a time can "
                        "have one label per group.",
                    )
                if labels[i] != main:
                    s.add_label_event(
                        tid,
                        labels[i],
                        old=main,
                        reason="imported",
                        author=IMPORT_AUTHOR,
                        start_ns=t_ns[i],
                        end_ns=t_ns[i],
                    )
            s.end_trial(tid, t_ns=max(ts), status="completed")
        s.insert_spectra(spectra_rows)
        s.set_meta("import", {**meta["import"], "notes": notes})
    return ImportResult(
        Path(out), len(group_list), {SPECTRUM_STREAM: len(rows)}, 0, notes, time.perf_counter() - t0
    )
