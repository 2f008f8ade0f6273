"""How long the Training tab's presets take on ~10k spectra, headless.

Data: 10,443 simulated spectra x 2,048 pixels of all 32 classes (5 trials each, seeded,
1 ms integration), as ``bench/training.py``. Each preset is turned into a
``TrainingConfig`` by ``spectrogui.ui.training.presets.config_from_values`` - the same
call the tab makes when Train is pressed - with the tab's defaults for the split, test
fraction and seed, and trained with ``spectrogui.core.model.train`` on 2 threads.

"Quick" (the tab's default) runs to the end. "Full" (the old default, the wide grid) is
stopped after ``--full-seconds`` and its total extrapolated from the fraction of the work
done (the ETA the tab shows), for the side-by-side ratio.

    nice python bench/training_tab.py [--json] [--n N] [--full-seconds S] [--repeat R]

Wall seconds depend on what else the machine runs; CPU seconds (all threads of this
process) do not, and CPU / 2 is about the wall time on two idle cores. The load average
is printed beside them.

With --json the last line is one JSON object with keys quick_seconds (median wall),
quick_cpu_seconds (median), quick_runs, full_projected_seconds, full_fraction_done,
ratio, best_model, best_test_accuracy, load_average.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import threading
import time


def _values(preset: str) -> dict:
    from spectrogui.core.settings import SettingsStore
    from spectrogui.ui.training.presets import preset_settings, preset_values
    from spectrogui.ui.training.settings import training_settings

    store = SettingsStore(None)
    values = {k: s.value for k, s in training_settings(store).items()}
    values.update({k: s.value for k, s in preset_settings(store).items()})
    values.update(preset_values(preset))
    return values


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--n", type=int, default=10443, help="spectra (default 10443)")
    ap.add_argument("--repeat", type=int, default=1, help="Quick runs timed (default 1)")
    ap.add_argument(
        "--full-seconds",
        type=float,
        default=60.0,
        help="run Full this long, then extrapolate (default 60; 0 skips it)",
    )
    args = ap.parse_args()

    from spectrogui.core.model import train
    from spectrogui.core.model.synthetic import make_sim_dataset
    from spectrogui.core.model.training import TrainingCancelled
    from spectrogui.ui.training.presets import config_from_values

    t0 = time.perf_counter()
    ds = make_sim_dataset(args.n, trials_per_class=5, seed=0, integration_time_ms=1.0)
    print(
        f"data: {ds.X.shape[0]} x {ds.X.shape[1]} simulated spectra, "
        f"{len(ds.classes)} classes, {time.perf_counter() - t0:.1f} s to make",
        flush=True,
    )

    quick, quick_cpu = [], []
    result = None
    for r in range(args.repeat):
        config = config_from_values(_values("quick"))
        t1, c1 = time.perf_counter(), time.process_time()
        result = train(ds, config)
        quick.append(time.perf_counter() - t1)
        quick_cpu.append(time.process_time() - c1)
        print(
            f"quick run {r + 1}: {quick[-1]:.1f} s wall, {quick_cpu[-1]:.1f} s CPU "
            f"(load average {os.getloadavg()[0]:.1f})",
            flush=True,
        )
    print(result.format_table())

    projected = fraction = float("nan")
    if args.full_seconds > 0:
        config = config_from_values(_values("full"))
        cancel = threading.Event()
        done = [0.0]

        def progress(frac, _msg):
            done[0] = max(done[0], frac)

        timer = threading.Timer(args.full_seconds, cancel.set)
        t1 = time.perf_counter()
        timer.start()
        try:
            train(ds, config, progress=progress, cancel=cancel)
        except TrainingCancelled:
            pass
        timer.cancel()
        spent = time.perf_counter() - t1
        fraction = done[0]
        projected = spent / fraction if fraction > 0 else float("inf")
        print(
            f"full: {100 * fraction:.1f} % after {spent:.0f} s -> about {projected:.0f} s",
            flush=True,
        )

    med = statistics.median(quick)
    med_cpu = statistics.median(quick_cpu)
    ratio = projected / med if med > 0 else float("nan")
    print(f"{'preset':<8}{'wall s':>10}{'CPU s':>10}")
    print(f"{'quick':<8}{med:>10.1f}{med_cpu:>10.1f}")
    print(f"{'full':<8}{projected:>10.0f}{'':>10}  (projected; {ratio:.0f}x quick)")
    if args.json:
        print(
            json.dumps(
                {
                    "quick_seconds": med,
                    "quick_cpu_seconds": med_cpu,
                    "quick_runs": quick,
                    "load_average": os.getloadavg()[0],
                    "full_projected_seconds": projected,
                    "full_fraction_done": fraction,
                    "ratio": ratio,
                    "best_model": result.best.model,
                    "best_test_accuracy": result.best.test_accuracy,
                }
            )
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
