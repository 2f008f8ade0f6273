"""``spectrogui info FILE [--json]``: what a session or model file holds.

Prints the format and app version, time span, streams with their sample counts, exit
statuses, labels, and one line per trial (id, label, object, status, duration, samples per
stream). ``--json`` prints one JSON object instead (see :func:`summarize`). The file is opened
read-only, so it may be still recording; a missing, empty, truncated, foreign or newer file is
one line naming the file and the problem (exit status 1) and is left untouched. A model file
(``.sgmodel``) prints its format, the SpectroGUI version that wrote it, its estimator,
classes and metrics (see :func:`summarize_model`).
"""

from __future__ import annotations

import json
import math
import sqlite3
import sys
import time
from collections import Counter
from typing import Any

NAME = "info"
HELP = (
    "print a session's trials, labels, counts per stream, time span and exit statuses "
    "(or a model file's version, classes and metrics)"
)


def add_arguments(parser) -> None:
    """Arguments: FILE and ``--json``."""
    parser.add_argument(
        "file", metavar="FILE", help="session file (.sgsession) or model file (.sgmodel)"
    )
    parser.add_argument(
        "--json",
        action="store_true",
        help="print one JSON object (schema_version, streams, trials, ...)",
    )


def summarize(session) -> dict[str, Any]:
    """A session as one JSON-serialisable dict.

    Keys: ``file``, ``schema_version``, ``app_version``, ``created_at`` (Unix s), ``rig``,
    ``time_span_ns`` ([first, last] or None), ``duration_s``, ``streams`` ({stream: total
    samples}, every declared stream included), ``stream_details`` ({stream: {kind, count,
    n_pixels, wavelength_min_nm, wavelength_max_nm}}), ``events``, ``statuses`` ({status:
    trials}), ``labels`` ([{label, trials, spectra}], label None = unlabelled), ``trials``
    ([{id, label, object_id, rotation_deg, status, reason, start_ns, stop_ns, duration_s,
    excluded, source, counts: {stream: samples}, attributes}]), ``calibrations``, ``notes``,
    ``recorder_progress``, ``predictions`` ([{model_id, name, classes, predictions,
    trials}] of the live classifier), ``references`` ([{id, integration_time_ms,
    scans_to_average, n_pixels, acquired_at, device_serial, trials}]: every stored
    calibration and the trial ids recorded with it; each trial also has its
    ``calibration_id``), ``raw_counts`` (True for a session recorded with
    ``--no-calibration``).
    """
    from spectrogui.core.session.importers import trial_attributes

    meta = session.meta
    declared = session.streams()
    totals = session.counts()
    names = list(dict.fromkeys([*declared, *totals]))
    streams = {n: int(totals.get(n, 0)) for n in names}
    details = {}
    for n in names:
        d = declared.get(n) or {}
        info: dict[str, Any] = {"kind": d.get("kind") or _kind_of(n), "count": streams[n]}
        wl = d.get("wavelengths")
        row = session.conn.execute(
            "SELECT n_pixels FROM spectra WHERE stream=? LIMIT 1", (n,)
        ).fetchone()
        if row is not None:
            info["n_pixels"] = int(row[0])
        if wl is not None and len(wl):
            info["wavelength_min_nm"] = float(wl.min())
            info["wavelength_max_nm"] = float(wl.max())
        details[n] = info
    trials = session.trials()
    calibration_of = dict(session.conn.execute("SELECT id, calibration_id FROM trials"))
    attrs = trial_attributes(session)
    span = session.time_span()
    by_label: dict[Any, list[int]] = {}
    for t in trials:
        entry = by_label.setdefault(t.label, [0, 0])
        entry[0] += 1
        entry[1] += sum(
            v for k, v in t.counts.items() if details.get(k, {}).get("kind") == "spectrum"
        )
    return {
        "file": str(session.path),
        "schema_version": session.schema_version,
        "app_version": meta.get("app_version"),
        "created_at": meta.get("created_at"),
        "rig": meta.get("rig"),
        "time_span_ns": list(span) if span else None,
        "duration_s": (span[1] - span[0]) / 1e9 if span else None,
        "streams": streams,
        "stream_details": details,
        "events": int(session.conn.execute("SELECT count(*) FROM events").fetchone()[0]),
        "statuses": dict(Counter(t.status for t in trials)),
        "labels": [
            {"label": lab, "trials": n, "spectra": m}
            for lab, (n, m) in sorted(by_label.items(), key=lambda kv: (kv[0] is None, str(kv[0])))
        ],
        "trials": [
            {
                "id": t.id,
                "label": t.label,
                "object_id": t.object_id,
                "rotation_deg": t.rotation_deg,
                "status": t.status,
                "reason": t.reason,
                "start_ns": t.start_ns,
                "stop_ns": t.stop_ns,
                "duration_s": t.duration_s,
                "excluded": t.excluded,
                "source": t.source,
                "calibration_id": calibration_of.get(t.id),
                "counts": {n: int(t.counts.get(n, 0)) for n in names},
                "attributes": attrs.get(t.id, {}),
            }
            for t in trials
        ],
        "calibrations": int(
            session.conn.execute("SELECT count(*) FROM calibrations").fetchone()[0]
        ),
        "references": _references(session, calibration_of),
        "raw_counts": meta.get("calibration") == "none",
        "notes": len(session.notes()),
        "recorder_progress": session.recorder_progress(),
        "predictions": _predictions(session),
        "adaptive": _adaptive(session),
    }


def _adaptive(session) -> list[dict[str, Any]]:
    """Per class of the adaptive trials: decisions before contact, median decision time,
    opening and distance still to close at the decision (empty without adaptive trials)."""
    import dataclasses
    import math

    from spectrogui.core.review.decisions import decision_overview

    out = []
    for c in decision_overview(session):
        d = dataclasses.asdict(c)
        d["grip_force_n"] = list(c.grip_force_n)
        out.append(
            {k: (None if isinstance(v, float) and math.isnan(v) else v) for k, v in d.items()}
        )
    return out


def _references(session, calibration_of: dict) -> list[dict[str, Any]]:
    """Every stored calibration: settings of its references and the trials that used it."""
    used: dict[int, list[int]] = {}
    for tid, cid in calibration_of.items():
        if cid is not None:
            used.setdefault(int(cid), []).append(int(tid))
    out = []
    for cid, data in session.conn.execute("SELECT id, data FROM calibrations ORDER BY id"):
        try:
            d = json.loads(data)
            dark, white = d["dark"], d["white"]
            entry = {
                "id": int(cid),
                "integration_time_ms": float(dark["integration_time_ms"]),
                "scans_to_average": int(dark["scans_to_average"]),
                "n_pixels": len(dark["counts"]),
                "acquired_at": min(float(dark["acquired_at"]), float(white["acquired_at"])),
                "device_serial": dark.get("device_serial", ""),
            }
        except (ValueError, TypeError, KeyError):
            entry = {"id": int(cid), "error": "not a readable calibration record"}
        entry["trials"] = sorted(used.get(int(cid), []))
        out.append(entry)
    return out


def _id_ranges(ids: list[int]) -> str:
    """``[1, 2, 3, 5]`` -> ``"1-3, 5"``."""
    parts: list[list[int]] = []
    for i in ids:
        if parts and i == parts[-1][1] + 1:
            parts[-1][1] = i
        else:
            parts.append([i, i])
    return ", ".join(str(a) if a == b else f"{a}-{b}" for a, b in parts)


def _predictions(session) -> list[dict[str, Any]]:
    """Live-classifier predictions stored per model: ``[{model_id, name, classes,
    predictions, trials}]`` (empty for files before session format 2)."""
    if session.schema_version < 2:
        return []
    models = session.models()
    out = []
    for mid, n, trials in session.conn.execute(
        "SELECT model_id, count(*), count(DISTINCT trial_id) FROM predictions "
        "GROUP BY model_id ORDER BY min(id)"
    ):
        m = models.get(mid)
        out.append(
            {
                "model_id": mid,
                "name": m.name if m else "",
                "predictions": int(n),
                "classes": len(m.classes) if m else None,
                "trials": int(trials),
            }
        )
    return out


def _kind_of(stream: str) -> str:
    return {"gripper": "gripper", "arm": "arm"}.get(stream, "")


def _duration(seconds: float | None) -> str:
    if seconds is None:
        return "-"
    if seconds < 120:
        return f"{seconds:.1f} s"
    if seconds < 7200:
        return f"{seconds / 60:.1f} min"
    return f"{seconds / 3600:.1f} h"


def _table(rows: list[list[str]], right: set[int]) -> list[str]:
    widths = [max(len(r[i]) for r in rows) for i in range(len(rows[0]))]
    return [
        "  "
        + "  ".join(
            c.rjust(w) if i in right else c.ljust(w) for i, (c, w) in enumerate(zip(r, widths))
        ).rstrip()
        for r in rows
    ]


def render(summary: dict[str, Any]) -> str:
    """The human-readable report of :func:`summarize`'s dict."""
    out = [summary["file"]]
    created = summary.get("created_at")
    when = (
        time.strftime("%Y-%m-%d %H:%M:%S", time.localtime(created))
        if isinstance(created, (int, float))
        else "?"
    )
    out.append(
        f"  session format {summary['schema_version']}, SpectroGUI "
        f"{summary.get('app_version') or '?'}, created {when}"
        + (f", rig {summary['rig']}" if summary.get("rig") else "")
    )
    out.append(
        f"  time span {_duration(summary['duration_s'])}"
        if summary["duration_s"] is not None
        else "  no samples"
    )
    out.append("streams")
    if summary["streams"]:
        rows = []
        for name, d in summary["stream_details"].items():
            extra = []
            if "n_pixels" in d:
                unit = "px" if "wavelength_min_nm" in d else "channels"
                extra.append(f"{d['n_pixels']} {unit}")
            if "wavelength_min_nm" in d:
                extra.append(f"{d['wavelength_min_nm']:.1f}-{d['wavelength_max_nm']:.1f} nm")
            rows.append([name, d["kind"], f"{d['count']:,}", ", ".join(extra)])
        out += _table(rows, {2})
    else:
        out.append("  (none)")
    if summary["events"]:
        out.append(f"  events {summary['events']:,}")
    for m in summary.get("predictions", []):
        out.append(
            f"  predictions {m['predictions']:,} by {m['name'] or 'model'} "
            f"(id {m['model_id']}) in {m['trials']:,} trial(s)"
        )
    for c in summary.get("adaptive", []):
        if c["decided"]:
            out.append(
                f"  adaptive {c['label']}: decided before contact in {c['decided']}/"
                f"{c['trials']} ({c['right']} right), {1000 * c['time_s']:.0f} ms after CLOSE "
                f"began, fingers at {c['opening_mm']:.1f} mm, {c['distance_mm']:.1f} mm before "
                f"contact; grip {', '.join(f'{f:g}' for f in c['grip_force_n'])} N"
            )
        else:
            out.append(f"  adaptive {c['label']}: never decided before contact ({c['trials']})")
    if summary.get("raw_counts"):
        out.append("calibration: none, raw counts (recorded with --no-calibration)")
    for ref in summary.get("references", []):
        if "error" in ref:
            out.append(f"calibration {ref['id']}: {ref['error']}")
            continue
        when = time.strftime("%Y-%m-%d %H:%M:%S", time.localtime(ref["acquired_at"]))
        used = ref["trials"]
        out.append(
            f"calibration {ref['id']}: {ref['integration_time_ms']:g} ms x "
            f"{ref['scans_to_average']}, {ref['n_pixels']} px, taken {when}, "
            + (f"used by trial(s) {_id_ranges(used)}" if used else "used by no trial")
        )
    trials = summary["trials"]
    statuses = ", ".join(f"{k} {v:,}" for k, v in sorted(summary["statuses"].items()))
    out.append(f"exit statuses: {statuses or '(no trials)'}")
    labels = ", ".join(
        f"{lab['label'] if lab['label'] is not None else '(unlabelled)'} {lab['trials']:,}"
        for lab in summary["labels"]
    )
    out.append(f"labels (trials): {labels or '(none)'}")
    out.append(f"trials ({len(trials):,})")
    if trials:
        names = list(summary["streams"])
        # imported attributes (SLURP content, ...) unless they just repeat the label
        extra = [
            a
            for a in dict.fromkeys(k for t in trials for k in t["attributes"])
            if any(t["attributes"].get(a) != t["label"] for t in trials)
        ]
        head = ["id", "label", *extra, "object", "status", "duration", *names]
        rows = [head] + [
            [
                str(t["id"]),
                t["label"] or "-",
                *(str(t["attributes"].get(a, "-")) for a in extra),
                t["object_id"] or "-",
                t["status"] + (" (excluded)" if t["excluded"] else ""),
                _duration(t["duration_s"]),
                *(f"{t['counts'][n]:,}" for n in names),
            ]
            for t in trials
        ]
        k = 5 + len(extra)
        out += _table(rows, {0, k - 1, *range(k, k + len(names))})
    return "\n".join(out)


def _is_model_file(path: str) -> bool:
    from spectrogui.core.model.model_file import MODEL_SUFFIX

    if path.endswith(MODEL_SUFFIX):
        return True
    try:
        with open(path, "rb") as fh:
            return fh.read(8) == b"SGMODEL1"
    except OSError:
        return False


def summarize_model(model, path: str) -> dict[str, Any]:
    """A loaded model file as one JSON-serialisable dict: ``file``, ``kind`` ("model"),
    ``format_version``, ``app_version`` (the SpectroGUI that wrote it, None if older),
    ``model_id``, ``name``, ``estimator``, ``n_components``, ``classes``, ``wavelength_min_nm``,
    ``wavelength_max_nm``, ``n_wavelengths``, ``metrics`` (numbers only), ``data_sha256``."""
    from spectrogui.core.model.model_file import MODEL_VERSION

    wl = model.wavelengths
    return {
        "file": path,
        "kind": "model",
        "format_version": MODEL_VERSION,
        "app_version": model.app_version,
        "model_id": model.model_id,
        "name": model.name,
        "estimator": model.estimator,
        "n_components": int(model.n_components),
        "classes": list(model.classes),
        "n_wavelengths": int(len(wl)),
        "wavelength_min_nm": float(wl.min()),
        "wavelength_max_nm": float(wl.max()),
        "metrics": {
            k: float(v)
            for k, v in model.metrics.items()
            if isinstance(v, (int, float)) and not isinstance(v, bool)
        },
        "data_sha256": model.data_sha256,
    }


def render_model(summary: dict[str, Any]) -> str:
    """The human-readable report of :func:`summarize_model`'s dict."""
    metrics = ", ".join(f"{k} {v:.3g}" for k, v in sorted(summary["metrics"].items()))
    return "\n".join(
        [
            summary["file"],
            f"  model file format {summary['format_version']}, SpectroGUI "
            f"{summary['app_version'] or '? (written before versions were stored)'}",
            f"  {summary['name'] or summary['estimator']} (id {summary['model_id']})",
            f"  {len(summary['classes'])} classes, {summary['n_components']} NMF components, "
            f"{summary['n_wavelengths']} wavelengths "
            f"{summary['wavelength_min_nm']:.1f}-{summary['wavelength_max_nm']:.1f} nm",
            f"  metrics: {metrics or '(none)'}",
        ]
    )


def _run_model(args) -> int:
    from spectrogui.core.model.model_file import ModelFileError, load_model

    try:
        model = load_model(args.file)
    except ModelFileError as err:
        print(f"spectrogui info: {err}", file=sys.stderr)
        return 1
    summary = summarize_model(model, str(args.file))
    print(json.dumps(summary) if args.json else render_model(summary))
    return 0


def _finite(value: Any) -> Any:
    """``value`` with every non-finite float replaced by None (JSON has no NaN)."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {str(k): _finite(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_finite(v) for v in value]
    if isinstance(value, (str, int, bool)) or value is None:
        return value
    return str(value)


def run(args) -> int:
    """Print the report; returns the exit code (SessionError is reported by the caller)."""
    if _is_model_file(str(args.file)):
        return _run_model(args)
    from spectrogui.core.session import Session, SessionError
    from spectrogui.core.session.errors import damage_is_session_error

    session = Session.open(args.file, read_only=True)
    try:
        with damage_is_session_error(args.file):
            summary = summarize(session)
            text = None if args.json else render(summary)
    except sqlite3.DatabaseError as err:
        raise SessionError(args.file, f"is damaged or truncated ({err}).") from None
    finally:
        try:
            session.close()
        except sqlite3.Error:
            pass
    if args.json:
        # Strict JSON: a NaN or infinity stored in the file becomes null, not bare NaN.
        print(json.dumps(_finite(summary), sort_keys=False, allow_nan=False))
    else:
        print(text)
    return 0
