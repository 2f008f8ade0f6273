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

Loading uses ``allow_pickle=False`` (an object array cannot even be read), checks the
format and version, that the arrays are exactly the manifest's with the listed dtypes and
shapes, recomputes the checksum, and rebuilds the model through its validating
constructor. Any failure is one :class:`ModelFileError` saying what is wrong. The checksum
is an integrity check against damage and casual edits, not a signature.
"""

from __future__ import annotations

import io
import json
import os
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
        with np.load(io.BytesIO(raw), allow_pickle=False) as npz:
            names = list(npz.files)
            if "meta.json" not in names:
                raise ModelFileError(f"{where}: is not a SpectroGUI model file (no meta.json).")
            data = {n: npz[n] for n in names}
    except ModelFileError:
        raise
    except (zipfile.BadZipFile, zlib.error, EOFError, OSError, ValueError, KeyError) as err:
        raise ModelFileError(f"{where}: is damaged or was modified ({err}).") from None
    try:
        doc = json.loads(data.pop("meta.json").tobytes().decode("utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError, ValueError):
        raise ModelFileError(f"{where}: its settings are damaged (not valid JSON).") from None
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
    if content_hash(arrays, meta) != doc.get("checksum"):
        raise ModelFileError(
            f"{where}: checksum mismatch: the file was modified or damaged; "
            "train the model again or restore the original file."
        )
    try:
        model = _build(arrays, meta)
    except (ValueError, KeyError, TypeError, ChainError, IndexError) as err:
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
