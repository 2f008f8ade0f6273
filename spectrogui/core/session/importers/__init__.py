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
    * Times: ``time_column`` (or a column named ``t_s``, as the spectra CSV exporter
      writes) in seconds, kept to the ns; without one, rows are 1 ms apart in file order.
    * Wavelength columns not in increasing order are sorted (a note says so); duplicate
      wavelengths are refused. Comma-separated; a file whose header has no comma but tabs or
      semicolons is read with that separator. UTF-8 (a BOM is fine).

:func:`import_slurp` - the SLURP dataset (``../shared/data/slurp``)
    * One trial per ``data/container_content/<ID>.csv`` file, in natural order. The trial
      label is the container material, its ``object_id`` the container letter (the
      physical object: one container is filled with many contents); material, content
      (``Empty`` for a bare container letter, as the table's own header says) and container
      letter are kept as trial attributes (:func:`trial_attributes`), read from the table
      ``data/container_substrate.csv`` (``N/A`` cells: combinations not recorded).
    * Stream ``spectrometer``: Hamamatsu C12880MA ``Pixel 2 .. Pixel 288`` as int32 counts,
      wavelengths ``np.linspace(340, 850, 288)[k - 1]`` for ``Pixel k`` (the axis by pixel
      index, ``Pixel 1`` being its first entry), integration time from ``Integration_Time``.
    * Stream ``mantispectra``: the 16 SpectraPod channels as a second spectrum stream
      without a wavelength axis (channel names in its identity).
    * The session calibration (a :class:`~spectrogui.core.spectra.calibration.Calibration`
      dict, integration time from the data, pixels with less than 5 % of the peak white
      signal masked) is the Hamamatsu white reference (``calibration/hamamatsu_white_ref
      .csv``, aligned to the data by column name) with the data's floor as the dark (each
      pixel's lowest reading over all files), the same reflectance as
      :func:`~spectrogui.core.model.dataset.load_slurp`: ``hamamatsu_black_ref.csv`` reads
      above the data floor (half of all reflectance would be negative); it is kept in
      metadata ``hamamatsu_black_reference``.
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

from spectrogui.core.session.importers.common import (
    ENVIRONMENT_EVENT,
    IMPORT_AUTHOR,
    JPEG_QUALITY,
    LAB_FOLDERS,
    TORQUE_EVENT,
    TRIAL_ATTRIBUTES_KEY,
    ImportResult,
    ns_to_seconds,
    seconds_to_ns,
    trial_attributes,
)
from spectrogui.core.session.importers.labcsv import import_labcsv
from spectrogui.core.session.importers.slurp import import_slurp
from spectrogui.core.session.importers.spectra_csv import import_spectra_csv

__all__ = [
    "ImportResult",
    "import_labcsv",
    "import_spectra_csv",
    "import_slurp",
    "trial_attributes",
    "TRIAL_ATTRIBUTES_KEY",
    "TORQUE_EVENT",
    "ENVIRONMENT_EVENT",
    "LAB_FOLDERS",
    "IMPORT_AUTHOR",
    "JPEG_QUALITY",
    "seconds_to_ns",
    "ns_to_seconds",
]
