"""Model files: identical probabilities after a round trip; tampering is refused."""

from __future__ import annotations

import io
import json
import zipfile

import numpy as np
import pytest

from spectrogui.core.model import ModelFileError, load_model, save_model
from spectrogui.core.model.model_file import unwrap_payload, wrap_payload


@pytest.fixture
def models(four_estimators):
    """(dataset, result) of the four estimators trained once per session (conftest.py)."""
    return four_estimators


def test_saved_and_loaded_models_give_identical_probabilities(models, tmp_path):
    ds, res = models
    for name, model in res.models.items():
        path = save_model(model, tmp_path / f"{name}.sgmodel")
        back = load_model(path)
        assert back.classes == model.classes and back.model_id == model.model_id
        assert back.estimator == name and back.metrics["test_accuracy"] == pytest.approx(
            model.metrics["test_accuracy"]
        )
        np.testing.assert_array_equal(back.predict_proba(ds.X), model.predict_proba(ds.X))
        np.testing.assert_array_equal(back.wavelengths, model.wavelengths)
        assert back.display_name("kiwi/real") == "Kiwi (real)"


def _rewrite(src, dst, change):
    """Edit the zip inside a model file and wrap it again with a *valid* outer SHA-256, as a
    careful tamperer would: the inner checks must still refuse it."""
    payload = unwrap_payload(src.read_bytes())
    with zipfile.ZipFile(io.BytesIO(payload)) as z:
        entries = {n: z.read(n) for n in z.namelist()}
    change(entries)
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w") as z:
        for n, data in entries.items():
            z.writestr(n, data)
    dst.write_bytes(wrap_payload(buf.getvalue()))


def test_tampered_model_files_are_refused(models, tmp_path):
    ds, res = models
    good = save_model(res.models["rbf_svm"], tmp_path / "good.sgmodel")
    raw = bytearray(good.read_bytes())

    flipped = tmp_path / "flipped.sgmodel"
    raw2 = bytearray(raw)
    raw2[len(raw2) // 2] ^= 0xFF
    flipped.write_bytes(bytes(raw2))
    with pytest.raises(ModelFileError, match="flipped.sgmodel: checksum mismatch"):
        load_model(flipped)
    for pos in (20, len(raw) - 200, len(raw) - 1):  # digest line, zip directory, last byte
        raw3 = bytearray(raw)
        raw3[pos] ^= 0x01
        flipped.write_bytes(bytes(raw3))
        with pytest.raises(ModelFileError, match="checksum mismatch"):
            load_model(flipped)

    def edit_json(entries):
        arr = np.load(io.BytesIO(entries["meta.json.npy"]))
        doc = json.loads(arr.tobytes())
        doc["model"]["calibration_a"] *= 2
        buf = io.BytesIO()
        np.save(buf, np.frombuffer(json.dumps(doc).encode(), np.uint8))
        entries["meta.json.npy"] = buf.getvalue()

    edited = tmp_path / "edited.sgmodel"
    _rewrite(good, edited, edit_json)
    with pytest.raises(ModelFileError, match="checksum"):
        load_model(edited)

    def swap(entries):
        sv = np.load(io.BytesIO(entries["a.est_support_vectors.npy"]))
        buf = io.BytesIO()
        np.save(buf, sv[:-1])
        entries["a.est_support_vectors.npy"] = buf.getvalue()

    swapped = tmp_path / "swapped.sgmodel"
    _rewrite(good, swapped, swap)
    with pytest.raises(ModelFileError, match="modified"):
        load_model(swapped)

    def pickled(entries):
        buf = io.BytesIO()
        np.save(buf, np.array([{"evil": 1}], dtype=object), allow_pickle=True)
        entries["a.scaler_mean.npy"] = buf.getvalue()

    evil = tmp_path / "evil.sgmodel"
    _rewrite(good, evil, pickled)
    with pytest.raises(ModelFileError):
        load_model(evil)

    text = tmp_path / "text.sgmodel"
    text.write_text("hello")
    with pytest.raises(ModelFileError, match="not a SpectroGUI model"):
        load_model(text)
    with pytest.raises(ModelFileError, match="does not exist"):
        load_model(tmp_path / "missing.sgmodel")
