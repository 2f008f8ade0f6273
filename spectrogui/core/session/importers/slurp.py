"""The SLURP dataset into a new session (see the package docstring)."""

from __future__ import annotations

import json
import os
import re
import time
from collections import Counter
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from spectrogui.core.session.errors import SessionError
from spectrogui.core.session.importers.common import (
    ENVIRONMENT_EVENT,
    IMPORT_AUTHOR,
    SPECTRUM_STREAM,
    TRIAL_ATTRIBUTES_KEY,
    ImportResult,
    _as_stored_counts,
    _check_src_dir,
    _float_block,
    _import_meta,
    _natural_key,
    _new_session,
    _read_csv,
    _read_text,
)

# ----------------------------------------------------------------------------------- SLURP
#: The Hamamatsu C12880MA axis of the SLURP README: ``Pixel k`` is at ``SLURP_AXIS[k - 1]``.
SLURP_AXIS = np.linspace(340.0, 850.0, 288)
#: Synthetic times of SLURP (its files hold none), ns: trial k starts at k times this ...
SLURP_TRIAL_SPACING_NS = 10_000_000_000
#: ... and its spectra are this far apart.
SLURP_SPECTRUM_SPACING_NS = 100_000_000
_PIXEL = re.compile(r"^Pixel (\d+)$")
_CHANNEL = re.compile(r"^Channel_(\d+)$")
_ENV_COLUMNS = {"Lamp_Power": "lamp_power", "Humidity": "humidity", "Temperature": "temperature"}


def _read_slurp_table(path: Path) -> dict[str, tuple[str, str, str]]:
    """``{file ID: (material, content, container letter)}`` from container_substrate.csv."""
    if not path.is_file():
        raise SessionError(
            path, "is missing: it maps the data files to container material and content."
        )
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
        raise SessionError(
            path,
            "is not the SLURP container/content table (no row starting "
            "'container / substrate' followed by one row per material).",
        )
    return out


def _read_slurp_reference(path: Path, wanted: Sequence[str], kind: str, it_ms: float):
    """A :class:`~spectrogui.core.spectra.calibration.Reference` from a SLURP reference file's
    ``wanted`` columns (aligned by name)."""
    from spectrogui.core.spectra.calibration import Reference
    from spectrogui.core.spectra.spectrum import SpectrumError

    names, rows, lines = _read_csv(path, _read_text(path))
    missing = [w for w in wanted if w not in names]
    if missing:
        raise SessionError(
            path, f"has no column {missing[0]!r} (the data files have {wanted[0]} .. {wanted[-1]})."
        )
    if not rows:
        raise SessionError(path, "has a header but no readings.")
    cols = [names.index(w) for w in wanted]
    block = _float_block(path, rows, lines, cols, list(wanted))
    try:
        return Reference.from_scans(
            kind,
            block,
            integration_time_ms=it_ms,
            acquired_at=path.stat().st_mtime,
            device_serial="SLURP",
        )
    except SpectrumError as err:
        raise SessionError(path, f"is not a usable {kind} reference ({err}).") from None


def import_slurp(src: str | os.PathLike, out: str | os.PathLike) -> ImportResult:
    """Import the SLURP dataset folder ``src`` (holding ``data/`` and ``calibration/``).

    276 files of 30 spectra become 276 trials, 8,280 spectra per stream; see the module
    docstring for labels, streams, calibration and times.
    """
    from spectrogui.core.spectra.calibration import Calibration, Reference
    from spectrogui.core.spectra.spectrum import SpectrumError

    t0 = time.perf_counter()
    black_reference = None
    src = Path(src)
    _check_src_dir(src, "the SLURP dataset (holding data/ and calibration/)")
    data_dir = src / "data" / "container_content"
    if not data_dir.is_dir():
        raise SessionError(
            src, "is not the SLURP dataset folder (no data/container_content/ folder in it)."
        )
    table = _read_slurp_table(src / "data" / "container_substrate.csv")
    files = sorted(
        (
            p
            for p in data_dir.iterdir()
            if p.suffix.lower() == ".csv" and not p.name.startswith(".")
        ),
        key=lambda p: _natural_key(p.stem),
    )
    if not files:
        raise SessionError(data_dir, "holds no .csv data files.")
    notes: list[str] = []
    pixel_names: list[str] | None = None
    channel_names: list[str] = []
    parsed = []
    for path in files:
        if path.stem not in table:
            raise SessionError(
                path,
                "is not in the container/content table "
                "data/container_substrate.csv: no material known.",
            )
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
        notes.append(
            f"integration times differ between spectra ({np.unique(it_all)} ms); "
            f"the references are taken as {it_ms:g} ms."
        )

    cal_dir = src / "calibration"
    calibration = None
    try:
        black = _read_slurp_reference(
            cal_dir / "hamamatsu_black_ref.csv", pixel_names, "dark", it_ms
        )
        white = _read_slurp_reference(
            cal_dir / "hamamatsu_white_ref.csv", pixel_names, "white", it_ms
        )
        # The dark is the data's floor (each pixel's lowest reading over every file), as
        # load_slurp takes it: the black reference reads ~215 counts, above the darkest data
        # (~130) and the white itself where the lamp gives nothing, so with it half of all
        # reflectance values come out negative. The black reference is kept in metadata.
        floor = np.min(
            [b[:, [n.index(p) for p in pixel_names]].min(axis=0) for _, n, b in parsed], axis=0
        )
        dark = Reference.from_scans(
            "dark",
            floor,
            integration_time_ms=it_ms,
            acquired_at=black.acquired_at,
            device_serial="SLURP",
        )
        calibration = Calibration(dark, white, min_signal_fraction=0.05)
        black_reference = black.to_dict()
        notes.append(
            "calibration: dark = lowest reading per pixel over the data files "
            "(hamamatsu_black_ref.csv is above the data floor; kept in metadata)."
        )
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
        for kind, name in (
            ("dark", "mantispectra_black_ref.csv"),
            ("white", "mantispectra_white_ref.csv"),
        ):
            path = cal_dir / name
            if path.is_file():
                manti_refs[kind] = _read_slurp_reference(path, channel_names, kind, it_ms).to_dict()

    meta = _import_meta(
        "slurp",
        src,
        citation="Hanson et al., SLURP! Spectroscopy of Liquids "
        "Using Robot Pre-Touch Sensing, 2022",
    )
    if manti_refs:
        meta["mantispectra_references"] = manti_refs
    if black_reference is not None:
        meta["hamamatsu_black_reference"] = black_reference
    counts = Counter()
    n_events = 0
    attributes: dict[str, dict[str, str]] = {}
    with _new_session(out, meta) as s:
        s.register_stream(
            SPECTRUM_STREAM,
            "spectrum",
            identity={
                "model": "Hamamatsu C12880MA",
                "source": "SLURP",
                "pixels": pixel_names[0] + " .. " + pixel_names[-1],
            },
            wavelengths=wavelengths,
        )
        if channel_names:
            s.register_stream(
                "mantispectra",
                "spectrum",
                identity={
                    "model": "Mantispectra SpectraPod",
                    "source": "SLURP",
                    "channels": channel_names,
                },
            )
        cid = None
        if calibration is not None:
            cid = s.add_calibration(calibration.to_dict(), t_ns=0)
        now = time.time()
        spectra_rows = []
        for k, (path, names, block) in enumerate(parsed):
            material, content, letter = table[path.stem]
            start = k * SLURP_TRIAL_SPACING_NS
            tid = s.begin_trial(
                t_ns=start,
                label=material,
                object_id=letter,  # the physical object: one container, many contents
                calibration_id=cid,
                source=f"data/container_content/{path.name}",
                author=IMPORT_AUTHOR,
                started_at=now,
            )
            attributes[str(tid)] = {"material": material, "content": content, "container": letter}
            col = {n: i for i, n in enumerate(names)}
            px = _as_stored_counts(block[:, [col[n] for n in pixel_names]])
            ch = (
                _as_stored_counts(block[:, [col[n] for n in channel_names]])
                if channel_names
                else None
            )
            it = block[:, col["Integration_Time"]].tolist()
            env_cols = [(key, col[n]) for n, key in _ENV_COLUMNS.items() if n in col]
            last_env = None
            for i in range(block.shape[0]):
                t = start + i * SLURP_SPECTRUM_SPACING_NS
                spectra_rows.append(
                    (
                        SPECTRUM_STREAM,
                        tid,
                        counts[SPECTRUM_STREAM],
                        t,
                        i,
                        None,
                        it[i],
                        1,
                        None,
                        px[i],
                    )
                )
                counts[SPECTRUM_STREAM] += 1
                if ch is not None:
                    spectra_rows.append(
                        (
                            "mantispectra",
                            tid,
                            counts["mantispectra"],
                            t,
                            i,
                            None,
                            it[i],
                            1,
                            None,
                            ch[i],
                        )
                    )
                    counts["mantispectra"] += 1
                env = {key: _number(block[i, j]) for key, j in env_cols}
                if env and env != last_env:
                    s.add_event(
                        ENVIRONMENT_EVENT,
                        json.dumps(env, sort_keys=True),
                        t_ns=t,
                        stream="slurp",
                        trial_id=tid,
                    )
                    n_events += 1
                    last_env = env
            s.end_trial(
                tid, t_ns=start + block.shape[0] * SLURP_SPECTRUM_SPACING_NS, status="completed"
            )
        s.insert_spectra(spectra_rows)
        s.set_meta(TRIAL_ATTRIBUTES_KEY, attributes)
        s.set_meta("import", {**meta["import"], "notes": notes})
    return ImportResult(
        Path(out), len(parsed), dict(counts), n_events, notes, time.perf_counter() - t0
    )


def _number(x: float) -> int | float:
    x = float(x)
    return int(x) if x.is_integer() else x
