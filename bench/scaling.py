"""Training time and peak memory against the size of a Parquet dataset: 10k, 100k, 1M spectra.

For each size N, in child processes (each one's peak RSS is its own ``ru_maxrss``, read with
``os.wait4``):

1. **generate**: N simulated spectra x 2,048 wavelengths (the rig's materials and detector,
   :func:`spectrogui.core.model.synthetic.make_sim_dataset`; 8 classes, trials of 256
   spectra, 16,384 spectra per session partition) written chunk by chunk (4,096 spectra)
   straight into the layout of ``spectrogui export --format parquet``, with the exporter's
   own writer - never all in memory;
2. **read**: ``load_dataset([DIR])``, what ``spectrogui train DIR`` reads: two streaming
   passes, a stratified sample of at most ``--max-train-spectra`` (default 20,000);
3. **train**: ``spectrogui train DIR`` itself, on a small grid (``--models logistic
   --components 5,10 --folds 3 --preprocessing mean``; the sweep's own speed is
   ``bench/training.py``'s subject) - time includes the read;
4. **load-all baseline** (N <= ``--baseline-max``, default 100k): what reading the folder
   without streaming costs - ``pyarrow.dataset.dataset(DIR).to_table()`` then the
   reflectance as one float64 array, as ``train SESSION...`` holds every spectrum.

The dataset is deleted after each size (``--keep`` keeps it). Peak RSS must be flat from
100k on (the sample is capped); the baseline grows with N::

    nice python bench/scaling.py [--sizes 10k,100k,1M] [--wavelengths 2048] [--json]

``--json`` ends with one JSON object: ``{"rows": [{"n", "disk_gb", "generate_s",
"generate_peak_mb", "read_s", "read_peak_mb", "train_s", "train_peak_mb", "trained_on",
"test_accuracy", "load_all_peak_mb"}, ...], "import_baseline_mb": ...}``.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np  # noqa: E402

CLASSES = 8
TRIAL_SPECTRA = 256
CHUNK = 4096
SESSION_SPECTRA = 16_384
TRAIN_ARGS = (
    "--models",
    "logistic",
    "--components",
    "5,10",
    "--folds",
    "3",
    "--preprocessing",
    "mean",
)


def parse_size(text: str) -> int:
    """``"10k"`` -> 10000, ``"1M"`` -> 1000000, ``"2500"`` -> 2500."""
    t = text.strip().lower()
    mult = {"k": 1_000, "m": 1_000_000}.get(t[-1:], 1)
    return int(float(t[:-1] if mult > 1 else t) * mult)


def generate(n: int, out: Path, n_wl: int, seed: int = 0) -> None:
    """Write ``n`` simulated spectra x ``n_wl`` wavelengths as a Parquet dataset ``out``
    (the exporter's layout and writer), ``CHUNK`` spectra at a time."""
    from spectrogui.core.model.synthetic import make_sim_dataset
    from spectrogui.core.session.exporters.parquet import (
        finish_dataset,
        new_target_dir,
        spectra_schema,
        spectra_table,
        write_partition,
    )
    from spectrogui.devices.sim.materials import material_ids
    from spectrogui.devices.sim.optics import wavelength_axis

    wl = wavelength_axis()
    if n_wl != wl.size:
        wl = np.linspace(wl[0], wl[-1], n_wl)
    classes = material_ids()[:CLASSES]
    schema = spectra_schema(wl)
    tmp = new_target_dir(out)
    next_trial = [0]

    def chunks(first: int, count: int, session: int):
        for a in range(first, first + count, CHUNK):
            m = min(CHUNK, first + count - a)
            trials = max(2, m // (CLASSES * TRIAL_SPECTRA))
            d = make_sim_dataset(
                m,
                classes=classes,
                trials_per_class=trials,
                seed=seed * 1_000_003 + a,
                detector_seed=seed,
                wavelengths=wl,
            )
            _, local = np.unique(d.groups, return_inverse=True)
            trial_ids = (local + next_trial[0]).tolist()
            next_trial[0] += int(local.max()) + 1
            yield spectra_table(
                schema,
                d.X,
                {
                    "label": d.y.tolist(),
                    "trial_id": trial_ids,
                    "spectrum_id": np.arange(a - first, a - first + m),
                    "t_ns": np.arange(a - first, a - first + m, dtype=np.int64) * 10_000_000,
                    "phase": ["hold"] * m,
                },
            )

    for k, first in enumerate(range(0, n, SESSION_SPECTRA)):
        count = min(SESSION_SPECTRA, n - first)
        write_partition(tmp, f"sim-{k:05d}", chunks(first, count, k))
    finish_dataset(tmp, out, schema)


def run_child(args: list[str]) -> tuple[float, float, int, str]:
    """(peak RSS MB, seconds, exit code, stdout) of ``python ARGS`` in a child process; the
    peak is the child's own ``ru_maxrss`` (reaped with ``os.wait4``)."""
    with tempfile.TemporaryFile() as out, tempfile.TemporaryFile() as err:
        t0 = time.perf_counter()
        proc = subprocess.Popen([sys.executable, *args], stdout=out, stderr=err)
        _, status, usage = os.wait4(proc.pid, 0)
        seconds = time.perf_counter() - t0
        proc.returncode = code = os.waitstatus_to_exitcode(status)
        out.seek(0)
        err.seek(0)
        if code != 0:
            sys.stderr.write(err.read().decode(errors="replace")[-2000:])
        return usage.ru_maxrss / 1024.0, seconds, code, out.read().decode(errors="replace")


_READ = (
    "import sys, json; from spectrogui.core.model.dataset import load_dataset; "
    "d = load_dataset([sys.argv[1]], max_spectra=int(sys.argv[2]) or None); "
    "print(json.dumps({'n': len(d), 'notes': d.notes}))"
)
_LOAD_ALL = (
    "import sys, numpy as np, pyarrow.dataset as pads; "
    "t = pads.dataset(sys.argv[1], format='parquet', partitioning='hive').to_table("
    "columns=['reflectance', 'label', 'trial_id']); "
    "c = t.column('reflectance').combine_chunks(); "
    "X = c.values.to_numpy().astype(np.float64).reshape(len(c), -1); print(X.shape[0])"
)
_IMPORTS = "import spectrogui.commands.train, spectrogui.core.model.training, pyarrow.parquet"


def measure(n: int, root: Path, a) -> dict:
    """One size: generate, read, train, baseline; the figures of its table row."""
    ds = root / f"ds{n}"
    me = str(Path(__file__).resolve())
    row: dict = {"n": n}
    peak, s, code, _ = run_child([me, "--generate", str(n), str(ds), "--wavelengths", str(a.wl)])
    if code != 0:
        raise SystemExit(f"generating {n} spectra failed (exit {code})")
    row["disk_gb"] = sum(f.stat().st_size for f in ds.rglob("*") if f.is_file()) / 1e9
    row["generate_s"], row["generate_peak_mb"] = s, peak
    peak, s, code, out = run_child(["-c", _READ, str(ds), str(a.max_train_spectra)])
    row["read_s"], row["read_peak_mb"] = s, peak
    row["trained_on"] = json.loads(out.strip().splitlines()[-1])["n"] if code == 0 else None
    model = root / f"m{n}.sgmodel"
    peak, s, code, out = run_child(
        [
            "-m",
            "spectrogui",
            "train",
            str(ds),
            "--out",
            str(model),
            *TRAIN_ARGS,
            "--max-train-spectra",
            str(a.max_train_spectra),
            "--json",
        ]
    )
    if code != 0:
        raise SystemExit(f"spectrogui train on {n} spectra failed (exit {code})")
    row["train_s"], row["train_peak_mb"] = s, peak
    row["test_accuracy"] = json.loads(out.strip().splitlines()[-1])["test_accuracy"]
    row["load_all_peak_mb"] = None
    if n <= a.baseline_max:
        peak, s, code, _ = run_child(["-c", _LOAD_ALL, str(ds)])
        row["load_all_peak_mb"] = peak if code == 0 else None
        row["load_all_s"] = s
    if not a.keep:
        shutil.rmtree(ds, ignore_errors=True)
        model.unlink(missing_ok=True)
    return row


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--sizes", default="10k,100k,1M", help="comma-separated (default 10k,100k,1M)")
    p.add_argument("--wavelengths", dest="wl", type=int, default=2048, help="default 2048")
    p.add_argument("--max-train-spectra", type=int, default=20_000, help="default 20000")
    p.add_argument(
        "--baseline-max", type=parse_size, default=100_000, help="load-all baseline up to N"
    )
    p.add_argument("--dir", default=None, help="where to write the datasets (default: /tmp)")
    p.add_argument("--keep", action="store_true", help="keep the datasets")
    p.add_argument("--json", action="store_true")
    p.add_argument("--generate", nargs=2, metavar=("N", "DIR"), help=argparse.SUPPRESS)
    a = p.parse_args()
    if a.generate:
        generate(int(a.generate[0]), Path(a.generate[1]), a.wl)
        return 0
    sizes = [parse_size(s) for s in a.sizes.split(",") if s.strip()]
    need = max(sizes) * a.wl * 4 / 1e9
    root = Path(tempfile.mkdtemp(prefix="scaling.", dir=a.dir))
    free = shutil.disk_usage(root).free / 1e9
    if need > 0.8 * free:
        shutil.rmtree(root)
        raise SystemExit(
            f"{max(sizes)} x {a.wl} float32 needs ~{need:.1f} GB but {root.parent} has "
            f"{free:.1f} GB free: use --wavelengths or --dir"
        )
    base, _, _, _ = run_child(["-c", _IMPORTS])
    print(
        f"{a.wl} wavelengths, {CLASSES} classes, trials of {TRIAL_SPECTRA}; train: "
        f"{' '.join(TRAIN_ARGS)} --max-train-spectra {a.max_train_spectra}; "
        f"imports alone {base:.0f} MB"
    )
    head = (
        f"{'spectra':>9} {'disk GB':>8} {'gen s':>7} {'gen MB':>7} {'read s':>7} "
        f"{'read MB':>8} {'train s':>8} {'train MB':>9} {'trained':>8} {'acc':>6} "
        f"{'load-all MB':>12}"
    )
    print(head, flush=True)
    rows = []
    try:
        for n in sizes:
            r = measure(n, root, a)
            rows.append(r)
            la = r["load_all_peak_mb"]
            print(
                f"{n:>9} {r['disk_gb']:>8.2f} {r['generate_s']:>7.1f} "
                f"{r['generate_peak_mb']:>7.0f} {r['read_s']:>7.1f} {r['read_peak_mb']:>8.0f} "
                f"{r['train_s']:>8.1f} {r['train_peak_mb']:>9.0f} {r['trained_on']:>8} "
                f"{r['test_accuracy']:>6.3f} {'-' if la is None else f'{la:.0f}':>12}",
                flush=True,
            )
    finally:
        if not a.keep:
            shutil.rmtree(root, ignore_errors=True)
    if len(rows) > 1:
        big = [r for r in rows if r["n"] >= 100_000] or rows[-1:]
        lo, hi = big[0], big[-1]
        print(
            f"train peak RSS {lo['n']} -> {hi['n']} spectra: {lo['train_peak_mb']:.0f} -> "
            f"{hi['train_peak_mb']:.0f} MB ({hi['train_peak_mb'] / lo['train_peak_mb']:.2f}x "
            f"for {hi['n'] / lo['n']:.0f}x the data)"
        )
    if a.json:
        print(json.dumps({"rows": rows, "import_baseline_mb": base}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
