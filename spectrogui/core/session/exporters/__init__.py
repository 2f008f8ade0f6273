"""Exporters: a session file to HDF5, to spectra CSV, and to the original lab's CSV layout.

Every exporter reads the session read-only inside one read transaction (a consistent
snapshot even while another process is still recording into it) and writes into the folder
``out_dir``, through temporary files renamed into place, so a failure leaves no half file.
Existing outputs are never overwritten.

One module per format, like :mod:`~spectrogui.core.session.importers`:

:mod:`.hdf5` - :func:`export_hdf5`, ``<out_dir>/<session name>.h5``, self-describing
:mod:`.spectra_csv` - :func:`export_csv`, ``<out_dir>/<session name>.csv``, one spectrum a row
:mod:`.labcsv` - :func:`export_labcsv`, the original lab's layout (what ``import labcsv`` reads)
:mod:`.parquet` - :func:`export_parquet`, sessions into ONE partitioned Parquet dataset, the
folder ``out_dir`` itself (pandas, Polars, DuckDB, Dask, Spark; ``spectrogui train DIR``)
:mod:`.common` - :class:`ExportResult`, the read snapshot and the atomic output files

Each module's docstring documents its layout. :data:`FORMATS` maps the ``--format`` names
of ``spectrogui export`` to the exporters; :func:`export_session` runs one.
"""

from __future__ import annotations

import os
from collections.abc import Callable

from spectrogui.core.session.exporters.common import SPECTRUM_STREAM, ExportResult
from spectrogui.core.session.exporters.hdf5 import HDF5_FORMAT, HDF5_FORMAT_VERSION, export_hdf5
from spectrogui.core.session.exporters.labcsv import export_labcsv
from spectrogui.core.session.exporters.parquet import export_parquet
from spectrogui.core.session.exporters.spectra_csv import export_csv

__all__ = [
    "ExportResult",
    "export_session",
    "export_hdf5",
    "export_csv",
    "export_labcsv",
    "export_parquet",
    "FORMATS",
    "MULTI_SESSION_FORMATS",
    "HDF5_FORMAT",
    "HDF5_FORMAT_VERSION",
    "SPECTRUM_STREAM",
]


#: ``--format`` name -> exporter.
FORMATS: dict[str, Callable[..., ExportResult]] = {
    "hdf5": export_hdf5,
    "csv": export_csv,
    "labcsv": export_labcsv,
    "parquet": export_parquet,
}
#: Formats that write several sessions into one output (the others: one output per session).
MULTI_SESSION_FORMATS = ("parquet",)


def export_session(path: str | os.PathLike, fmt: str, out_dir: str | os.PathLike) -> ExportResult:
    """Export the session file ``path`` as ``fmt`` (a key of :data:`FORMATS`) into ``out_dir``
    (for ``parquet``, ``path`` may be a list of sessions and ``out_dir`` is the dataset)."""
    if fmt not in FORMATS:
        raise ValueError(f"unknown export format {fmt!r}; choose from {', '.join(FORMATS)}")
    return FORMATS[fmt](path, out_dir)
