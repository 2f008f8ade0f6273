"""Model files: a trained model as NumPy arrays plus JSON in one ``.npz``, never pickle.

Layout: the line ``SGMODEL1``, the line of the SHA-256 (hex) of the rest of the file (so
any edited byte is refused), then a zip written by ``numpy.savez_compressed`` holding:

* ``a.<name>`` - every array of the model (chain grid and usable pixels, NMF components and
  projection, scaler, estimator parameters: logistic / linear SVM coefficients and
  intercepts, RBF SVM support vectors, dual coefficients, intercepts and gamma, MLP weights
  and biases; the calibration offsets), numeric dtypes only;
* ``meta.json`` - UTF-8 JSON as a uint8 array: ``format``, ``version``, ``app_version`` (the
  SpectroGUI that wrote it; not part of the checksum or the model id), the model settings
  (classes, chain settings, estimator and hyperparameters, calibration slope, metrics,
  training settings, SHA-256 of the training data, taxonomy names and colours), the
  manifest of arrays (dtype and shape of each) and ``checksum``: SHA-256 over the arrays and
  the settings.

Loading never unpacks more than the file says it holds: it refuses files over
``MAX_FILE_BYTES``, unpacks ``meta.json`` alone first (at most ``MAX_META_BYTES``), checks the
format and version and that the zip's entries are exactly the manifest's arrays, with
numeric dtypes and shapes whose total is at most ``MAX_ARRAY_BYTES``; then each array is
unpacked up to its declared size only (a zip bomb or a header claiming 10^12 values is
refused before any memory is spent), its ``.npy`` header checked against the manifest, and
read with ``allow_pickle=False``. Then the checksum is recomputed and the model rebuilt
through its validating constructor. Any failure is one :class:`ModelFileError` saying what
is wrong. The checksums catch damage and accidental edits; they are not a signature (anyone
can recompute them after a deliberate edit), so a model file is as trustworthy as whoever
gave it to you. Loading never runs code from the file.
"""

from __future__ import annotations

import io
import json
import os
import tokenize
import zipfile
import zlib
from pathlib import Path

import numpy as np

from spectrogui.atomic_file import atomic_write_bytes
from spectrogui.core.model.chain import Chain, ChainConfig, ChainError
from spectrogui.core.model.estimators import MODELS, Softmax
from spectrogui.core.model.trained import TrainedModel, content_hash

__all__ = [
    "save_model",
    "load_model",
    "model_bytes",
    "load_model_bytes",
    "wrap_payload",
    "unwrap_payload",
    "ModelFileError",
    "MODEL_FORMAT",
    "MODEL_VERSION",
    "MODEL_SUFFIX",
]

MODEL_FORMAT = "spectrogui-model"
MODEL_VERSION = 1
MODEL_SUFFIX = ".sgmodel"
_MAGIC = b"SGMODEL1\n"
_DTYPES = {"<f8", "<i8", "|b1", "|u1"}
#: Largest model file read at all (bytes); trained models are a few MB.
MAX_FILE_BYTES = 512_000_000
#: Largest ``meta.json`` unpacked (bytes).
MAX_META_BYTES = 16_000_000
#: Largest total of the arrays a model file may declare (bytes, unpacked).
MAX_ARRAY_BYTES = 1_000_000_000
_NPY_HEADER_MAX = 65_536 + 16


class ModelFileError(ValueError):
    """A model file that cannot be used; ``str(err)`` names the file and the problem."""


def model_bytes(model: TrainedModel) -> bytes:
    """The model file's content as bytes."""
    arrays = {k: np.ascontiguousarray(v) for k, v in model.arrays().items()}
    for k, v in arrays.items():
        if v.dtype.str not in _DTYPES:
            arrays[k] = v.astype(np.float64) if v.dtype.kind == "f" else v.astype(np.int64)
    meta = model.meta()
    from spectrogui import __version__

    doc = {
        "format": MODEL_FORMAT,
        "version": MODEL_VERSION,
        "app_version": __version__,
        "model": meta,
        "model_id": model.model_id,
        "arrays": {k: [v.dtype.str, list(v.shape)] for k, v in arrays.items()},
        "checksum": content_hash(arrays, meta),
    }
    payload = {f"a.{k}": v for k, v in arrays.items()}
    payload["meta.json"] = np.frombuffer(
        json.dumps(doc, sort_keys=True, allow_nan=False).encode("utf-8"), dtype=np.uint8
    )
    buf = io.BytesIO()
    np.savez_compressed(buf, **payload)
    return wrap_payload(buf.getvalue())


def wrap_payload(payload: bytes) -> bytes:
    """Magic line + SHA-256 line + ``payload`` (the zip): the bytes of a model file."""
    import hashlib

    return _MAGIC + hashlib.sha256(payload).hexdigest().encode() + b"\n" + payload


def unwrap_payload(raw: bytes, where: str = "model") -> bytes:
    """The zip inside a model file's bytes; :class:`ModelFileError` if the magic line is
    missing or the SHA-256 does not match."""
    import hashlib

    if not raw:
        raise ModelFileError(f"{where}: is empty (0 bytes): not a model file.")
    if not raw.startswith(_MAGIC):
        raise ModelFileError(f"{where}: is not a SpectroGUI model file.")
    head_end = len(_MAGIC) + 65
    digest, payload = raw[len(_MAGIC) : head_end - 1], raw[head_end:]
    if (
        raw[head_end - 1 : head_end] != b"\n"
        or hashlib.sha256(payload).hexdigest().encode() != digest
    ):
        raise ModelFileError(
            f"{where}: checksum mismatch: the file was modified or damaged; "
            "train the model again or restore the original file."
        )
    return payload


def save_model(model: TrainedModel, path: str | os.PathLike) -> Path:
    """Write ``model`` to ``path`` atomically (temporary file + rename); returns the path."""
    path = Path(path)
    atomic_write_bytes(path, model_bytes(model))
    return path


def load_model(path: str | os.PathLike) -> TrainedModel:
    """Read a model written by :func:`save_model`; :class:`ModelFileError` if it is missing,
    not a model file, from a newer app, damaged or modified."""
    path = Path(path)
    where = str(path)
    try:
        size = path.stat().st_size
        if size > MAX_FILE_BYTES and not path.is_dir():
            raise ModelFileError(
                f"{where}: is {size / 1e6:.0f} MB, more than a model file can be "
                f"({MAX_FILE_BYTES / 1e6:.0f} MB): not a model file."
            )
        raw = path.read_bytes()
    except FileNotFoundError:
        raise ModelFileError(f"{where}: does not exist.") from None
    except IsADirectoryError:
        raise ModelFileError(f"{where}: is a folder, not a model file.") from None
    except OSError as err:
        raise ModelFileError(f"{where}: cannot be read ({err.strerror or err}).") from None
    return load_model_bytes(raw, where)


def load_model_bytes(raw: bytes, where: str = "model") -> TrainedModel:
    """:func:`load_model` from bytes; ``where`` names the source in messages."""
    raw = unwrap_payload(raw, where)
    try:
        with zipfile.ZipFile(io.BytesIO(raw)) as zf:
            entries = {i.filename: i for i in zf.infolist()}
            if "meta.json.npy" not in entries:
                raise ModelFileError(f"{where}: is not a SpectroGUI model file (no meta.json).")
            meta_arr = _read_npy(zf, entries["meta.json.npy"], MAX_META_BYTES, where)
            doc = _parse_doc(meta_arr, where)
            manifest = _check_manifest(doc, entries, where)
            data = {
                name: _read_npy(zf, entries[f"a.{name}.npy"], nbytes, where, spec)
                for name, (spec, nbytes) in manifest.items()
            }
    except ModelFileError:
        raise
    except (
        zipfile.BadZipFile,
        zlib.error,
        EOFError,
        OSError,
        ValueError,
        KeyError,
        NotImplementedError,
        RuntimeError,
        # numpy parses a damaged .npy header with ast/tokenize (its Python 2 fallback)
        SyntaxError,
        tokenize.TokenError,
    ) as err:
        raise ModelFileError(f"{where}: is damaged or was modified ({err}).") from None
    return _from_doc(doc, {f"a.{k}": v for k, v in data.items()}, where)


def _read_npy(
    zf: zipfile.ZipFile,
    info: zipfile.ZipInfo,
    nbytes: int,
    where: str,
    spec: tuple[str, tuple[int, ...]] | None = None,
) -> np.ndarray:
    """Unpack one ``.npy`` entry, at most its header plus ``nbytes`` of data, and check its
    header against ``spec`` (dtype, shape) before reading the data."""
    limit = nbytes + _NPY_HEADER_MAX
    if info.file_size > limit:
        raise ModelFileError(
            f"{where}: entry {info.filename!r} claims {info.file_size} bytes, more than "
            "its manifest allows: refused unopened."
        )
    with zf.open(info) as fh:
        blob = fh.read(limit + 1)
    if len(blob) > limit:
        raise ModelFileError(
            f"{where}: entry {info.filename!r} unpacks to more than its manifest allows: refused."
        )
    bio = io.BytesIO(blob)
    version = np.lib.format.read_magic(bio)
    if version == (1, 0):
        shape, fortran, dtype = np.lib.format.read_array_header_1_0(bio)
    elif version == (2, 0):
        shape, fortran, dtype = np.lib.format.read_array_header_2_0(bio)
    else:
        raise ValueError(f"unsupported .npy version {version}")
    if spec is not None and (dtype.str != spec[0] or tuple(shape) != spec[1] or fortran):
        raise ModelFileError(
            f"{where}: array {info.filename[2:-4]!r} has dtype {dtype.str} and shape "
            f"{tuple(shape)}, not what the file lists: it was modified."
        )
    if spec is None and (dtype.str != "|u1" or len(shape) != 1):
        raise ModelFileError(f"{where}: its settings are damaged (not a byte array).")
    bio.seek(0)
    return np.lib.format.read_array(bio, allow_pickle=False)


def _parse_doc(meta_arr: np.ndarray, where: str) -> dict:
    try:
        doc = json.loads(meta_arr.tobytes().decode("utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError, ValueError, RecursionError):
        raise ModelFileError(f"{where}: its settings are damaged (not valid JSON).") from None
    if not isinstance(doc, dict) or doc.get("format") != MODEL_FORMAT:
        raise ModelFileError(f"{where}: is not a SpectroGUI model file.")
    return doc


def _check_manifest(
    doc: dict, entries: dict[str, zipfile.ZipInfo], where: str
) -> dict[str, tuple[tuple[str, tuple[int, ...]], int]]:
    """``{name: ((dtype, shape), bytes)}`` of the manifest, once the zip's entries are
    exactly the manifest's arrays, every dtype numeric and the total within the cap."""
    version = doc.get("version")
    if not isinstance(version, int) or isinstance(version, bool):
        raise ModelFileError(f"{where}: has no valid format version.")
    if version > MODEL_VERSION:
        raise ModelFileError(
            f"{where}: was written by a newer SpectroGUI (format version "
            f"{version}, this app reads up to {MODEL_VERSION}): update."
        )
    manifest = doc.get("arrays")
    if not isinstance(manifest, dict) or not isinstance(doc.get("model"), dict):
        raise ModelFileError(f"{where}: its settings are incomplete.")
    names = set()
    for entry in entries:
        if entry == "meta.json.npy":
            continue
        if not (entry.startswith("a.") and entry.endswith(".npy")):
            raise ModelFileError(f"{where}: holds an unexpected entry {entry[:60]!r}.")
        names.add(entry[2:-4])
    if names != set(manifest):
        extra = sorted(names ^ set(manifest))
        raise ModelFileError(
            f"{where}: its arrays do not match its manifest ({extra[:3]}): the file was modified."
        )
    out = {}
    total = 0
    for name, spec in manifest.items():
        ok = (
            isinstance(spec, list)
            and len(spec) == 2
            and spec[0] in _DTYPES
            and isinstance(spec[1], list)
            and len(spec[1]) <= 8
            and all(isinstance(d, int) and not isinstance(d, bool) and d >= 0 for d in spec[1])
        )
        if not ok:
            raise ModelFileError(f"{where}: the manifest entry of array {name!r} is damaged.")
        shape = tuple(spec[1])
        nbytes = int(np.dtype(spec[0]).itemsize) * int(np.prod(shape, dtype=object))
        total += nbytes
        if total > MAX_ARRAY_BYTES:
            raise ModelFileError(
                f"{where}: its arrays would take more than {MAX_ARRAY_BYTES / 1e9:.0f} GB "
                "unpacked: not a model this app made; refused before unpacking."
            )
        out[name] = ((spec[0], shape), nbytes)
    return out


def _from_doc(doc: dict, data: dict[str, np.ndarray], where: str) -> TrainedModel:
    """Check the settings and the checksum of an unpacked file; rebuild the model."""
    if not isinstance(doc, dict) or doc.get("format") != MODEL_FORMAT:
        raise ModelFileError(f"{where}: is not a SpectroGUI model file.")
    version = doc.get("version")
    if not isinstance(version, int) or isinstance(version, bool):
        raise ModelFileError(f"{where}: has no valid format version.")
    if version > MODEL_VERSION:
        raise ModelFileError(
            f"{where}: was written by a newer SpectroGUI (format version "
            f"{version}, this app reads up to {MODEL_VERSION}): update."
        )
    manifest = doc.get("arrays")
    meta = doc.get("model")
    if not isinstance(manifest, dict) or not isinstance(meta, dict):
        raise ModelFileError(f"{where}: its settings are incomplete.")
    arrays = {}
    for key, arr in data.items():
        if not key.startswith("a."):
            raise ModelFileError(f"{where}: holds an unexpected entry {key!r}.")
        arrays[key[2:]] = arr
    if set(arrays) != set(manifest):
        extra = sorted(set(arrays) ^ set(manifest))
        raise ModelFileError(
            f"{where}: its arrays do not match its manifest ({extra[:3]}): the file was modified."
        )
    for name, arr in arrays.items():
        spec = manifest[name]
        if (
            arr.dtype.str not in _DTYPES
            or not isinstance(spec, list)
            or len(spec) != 2
            or arr.dtype.str != spec[0]
            or list(arr.shape) != list(spec[1])
        ):
            raise ModelFileError(
                f"{where}: array {name!r} has dtype {arr.dtype.str} and shape "
                f"{tuple(arr.shape)}, not what the file lists: it was "
                "modified."
            )
    try:
        digest = content_hash(arrays, meta)
    except (TypeError, ValueError, RecursionError):
        raise ModelFileError(f"{where}: its settings are damaged.") from None
    if digest != doc.get("checksum"):
        raise ModelFileError(
            f"{where}: checksum mismatch: the file was modified or damaged; "
            "train the model again or restore the original file."
        )
    try:
        model = _build(arrays, meta)
    except (
        ValueError,
        KeyError,
        TypeError,
        ChainError,
        IndexError,
        AttributeError,
        OverflowError,
        RecursionError,
    ) as err:
        raise ModelFileError(f"{where}: its contents are inconsistent ({err}).") from None
    written_by = doc.get("app_version")
    model.app_version = written_by if isinstance(written_by, str) else None
    return model


def _build(arrays: dict[str, np.ndarray], meta: dict) -> TrainedModel:
    classes = [str(c) for c in meta["classes"]]
    estimator = meta["estimator"]
    if estimator not in MODELS:
        raise ValueError(f"unknown estimator {estimator!r}")
    chain = Chain.from_arrays(ChainConfig.from_dict(meta["chain"]), arrays)
    est = {k[4:]: v for k, v in arrays.items() if k.startswith("est_")}
    calib = Softmax(float(meta["calibration_a"]), arrays["calibration_b"], len(classes))
    openset = None
    if "openset_means" in arrays:
        from spectrogui.core.model.openset import OpenSet

        thr, res = meta.get("openset_threshold"), meta.get("openset_residual")
        openset = OpenSet(
            arrays["openset_means"],
            arrays["openset_precision"],
            float("inf") if thr is None else float(thr),
            float("inf") if res is None else float(res),
        )
    est = {k: v for k, v in est.items()}
    model = TrainedModel(
        classes=classes,
        chain=chain,
        components=arrays["nmf_components"],
        projection=arrays["nmf_projection"],
        scaler_mean=arrays["scaler_mean"],
        scaler_scale=arrays["scaler_scale"],
        estimator=estimator,
        params=meta.get("params") or {},
        estimator_arrays=est,
        calibration=calib,
        metrics=meta.get("metrics") or {},
        settings=meta.get("settings") or {},
        data_sha256=str(meta.get("data_sha256", "")),
        taxonomy=meta.get("taxonomy"),
        name=meta.get("name"),
        openset=openset,
        class_prior=arrays.get("class_prior"),
        temper=float(meta.get("temper", 1.0)),
        train_rows=arrays.get("train_rows"),
    )
    return model
