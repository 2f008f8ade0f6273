"""``spectrogui import {labcsv,csv,slurp} SRC --out FILE``: other layouts into a new session.

The work is done by :mod:`spectrogui.core.session.importers` (which documents what each
layout becomes); this module is the command line around it. Notes (ignored columns, sorted
wavelengths, calibration warnings) go to stderr, the one-line summary to stdout. Bad input
is one line naming the file and the problem, exit status 1; the input is never modified and
a failed import leaves no output file.
"""

from __future__ import annotations

import sys

NAME = "import"
HELP = "import the lab's CSV layout, a spectra CSV or the SLURP dataset into a new session file"


def add_arguments(parser) -> None:
    """Arguments: a format subcommand (labcsv, csv, slurp), SRC and ``--out FILE``."""
    sub = parser.add_subparsers(dest="source_format", metavar="FORMAT", required=True)
    p = sub.add_parser(
        "labcsv",
        help="the original lab's layout: spectral/, finger_pos/, torque/, "
        "img_close/, img_full/ per sample id",
        description="Import a folder in the original lab's recording layout: one trial per "
        "sample id. Labels come from --label, else from an optional labels.csv "
        "(columns id,label[,object_id,rotation_deg]) in the folder, else none.",
    )
    p.add_argument("src", metavar="SRC", help="the folder holding spectral/, finger_pos/, ...")
    p.add_argument("--out", required=True, metavar="FILE", help="new session file to write")
    p.add_argument("--label", metavar="CLASS", help="label every trial with CLASS")
    p = sub.add_parser(
        "csv",
        help="generic spectra CSV: one spectrum per row, numeric headers = nm",
        description="Import a CSV with one spectrum per row; columns whose headers are numbers "
        "are the wavelengths in nm, other columns are ignored. Without "
        "--group-column every row is its own trial; with it, one trial per group "
        "value.",
    )
    p.add_argument("src", metavar="SRC.csv", help="the CSV file")
    p.add_argument("--out", required=True, metavar="FILE", help="new session file to write")
    p.add_argument(
        "--label-column", required=True, metavar="NAME", help="column holding each spectrum's class"
    )
    p.add_argument(
        "--group-column",
        metavar="NAME",
        help="rows with the same value here form one trial (e.g. object instance)",
    )
    p.add_argument(
        "--sep",
        choices=[",", ";", "tab", "|"],
        help="the file's field separator (default: detected)",
    )
    p.add_argument(
        "--decimal",
        choices=[".", ","],
        help="the file's decimal mark (default: detected; ',' for e.g. 0,123)",
    )
    p.add_argument(
        "--time-column",
        metavar="NAME",
        help="column of times in seconds (default: a column named t_s if any; "
        "else rows are 1 ms apart)",
    )
    p = sub.add_parser(
        "slurp",
        help="the SLURP dataset (../shared/data/slurp)",
        description="Import the SLURP dataset: one trial per data/container_content/<ID>.csv, "
        "label = container material, content and container as trial attributes, "
        "the Hamamatsu white and dark references as the session calibration.",
    )
    p.add_argument("src", metavar="SRC", help="the slurp folder (holding data/, calibration/)")
    p.add_argument("--out", required=True, metavar="FILE", help="new session file to write")


def run(args) -> int:
    """Run the import; returns the exit code (SessionError is reported by the caller)."""
    from spectrogui.core.session import importers
    from spectrogui.core.session.csv_dialect import parse_sep

    fmt = args.source_format
    if fmt == "labcsv":
        res = importers.import_labcsv(args.src, args.out, label=args.label)
    elif fmt == "csv":
        res = importers.import_spectra_csv(
            args.src,
            args.out,
            label_column=args.label_column,
            group_column=args.group_column,
            time_column=args.time_column,
            sep=parse_sep(args.sep),
            decimal=args.decimal,
        )
    else:
        res = importers.import_slurp(args.src, args.out)
    for note in res.notes:
        print(f"note: {note}", file=sys.stderr)
    samples = ", ".join(f"{n:,} {stream}" for stream, n in res.samples.items()) or "no samples"
    events = f", {res.events:,} events" if res.events else ""
    print(
        f"imported {res.trials:,} trials ({samples}{events}) into {res.path} in {res.seconds:.1f} s"
    )
    return 0
