"""``spectrogui export SESSION... --format hdf5|csv|labcsv|parquet --out DIR``: sessions for
other tools.

Each layout is documented in its module of :mod:`spectrogui.core.session.exporters`
(``hdf5``, ``spectra_csv``, ``labcsv``, ``parquet``; the HDF5 file also describes itself in
its attributes). ``hdf5``, ``csv`` and ``labcsv`` write one output per session into DIR;
``parquet`` writes all the sessions as ONE partitioned Parquet dataset, the folder DIR
itself (what pandas, Polars, DuckDB, Dask, Spark and ``spectrogui train DIR`` read). The
sessions are only read, so exporting a session that is still being recorded is safe.
Existing output files are never overwritten.
"""

from __future__ import annotations

import sys

NAME = "export"
HELP = (
    "export sessions to HDF5 (h5py/MATLAB), spectra CSV, the lab's CSV layout, or one "
    "Parquet dataset (pandas, Polars, DuckDB, Spark)"
)


def add_arguments(parser) -> None:
    """Arguments: FILE..., ``--format`` and ``--out DIR``."""
    parser.add_argument("file", metavar="FILE", nargs="+", help="session file(s) (.sgsession)")
    parser.add_argument(
        "--format",
        choices=("hdf5", "csv", "labcsv", "parquet"),
        default="hdf5",
        help="hdf5 (default): <DIR>/<name>.h5; csv: <DIR>/<name>.csv, one "
        "spectrum per row; labcsv: the lab's layout written into DIR; parquet: every "
        "session into ONE partitioned Parquet dataset, the folder DIR (must not exist)",
    )
    parser.add_argument("--out", required=True, metavar="DIR", help="output folder")


def run(args) -> int:
    """Run the export; returns the exit code (SessionError is reported by the caller)."""
    from spectrogui.core.session.errors import damage_is_session_error
    from spectrogui.core.session.exporters import MULTI_SESSION_FORMATS, export_session

    if args.format in MULTI_SESSION_FORMATS:
        jobs = [list(args.file)]
    else:
        jobs = list(args.file)
    for job in jobs:
        with damage_is_session_error(job[0] if isinstance(job, list) else job):
            res = export_session(job, args.format, args.out)
        for note in res.notes:
            print(f"note: {note}", file=sys.stderr)
        for path in res.paths:
            print(f"wrote {path}")
    return 0
