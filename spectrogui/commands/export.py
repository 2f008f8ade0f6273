"""``spectrogui export FILE --format hdf5|csv|labcsv --out DIR``: a session for other tools.

Each layout is documented in its module of :mod:`spectrogui.core.session.exporters`
(``hdf5``, ``spectra_csv``, ``labcsv``; the HDF5 file also describes itself in its
attributes). The session is only read, so exporting a session that is
still being recorded is safe. Existing output files are never overwritten.
"""

from __future__ import annotations

import sys

NAME = "export"
HELP = "export a session to HDF5 (h5py/MATLAB), spectra CSV, or the lab's CSV layout"


def add_arguments(parser) -> None:
    """Arguments: FILE, ``--format`` and ``--out DIR``."""
    parser.add_argument("file", metavar="FILE", help="session file (.sgsession)")
    parser.add_argument(
        "--format",
        choices=("hdf5", "csv", "labcsv"),
        default="hdf5",
        help="hdf5 (default): <DIR>/<name>.h5; csv: <DIR>/<name>.csv, one "
        "spectrum per row; labcsv: the lab's layout written into DIR",
    )
    parser.add_argument("--out", required=True, metavar="DIR", help="output folder")


def run(args) -> int:
    """Run the export; returns the exit code (SessionError is reported by the caller)."""
    from spectrogui.core.session.errors import damage_is_session_error
    from spectrogui.core.session.exporters import export_session

    with damage_is_session_error(args.file):
        res = export_session(args.file, args.format, args.out)
    for note in res.notes:
        print(f"note: {note}", file=sys.stderr)
    for path in res.paths:
        print(f"wrote {path}")
    return 0
