"""Make the contact sheet of a run's final grasps from its ``snapshots/`` folder (written by a
batch command with ``--snapshots``):

    python -m experiments.snapshots out/towel_roll_2        # -> out/towel_roll_2/contact_sheet.png

The pictures, the sheet and the videos are :mod:`graspsim.media`'s. Bad input on the command line
is one error line and exit code 2.
"""

from __future__ import annotations

import sys

from graspsim.cli.parser import OneLineParser, output_path, positive_int
from graspsim.media.snapshots import CONTACT_SHEET, SnapshotError, write_contact_sheet


def build_parser() -> OneLineParser:
    parser = OneLineParser(
        prog="python -m experiments.snapshots",
        description="Make the contact sheet of a run's final grasps from its snapshots/ "
        "(written by a batch command with --snapshots).",
    )
    parser.add_argument(
        "run", type=output_path, metavar="OUT", help="the run folder (or its snapshots/)"
    )
    parser.add_argument(
        "--sheet",
        type=output_path,
        metavar="FILE.png",
        help=f"write here (default OUT/{CONTACT_SHEET})",
    )
    parser.add_argument(
        "--columns", type=positive_int, help="tiles per row (default: a near-square grid)"
    )
    parser.add_argument(
        "--tile-width",
        type=positive_int,
        default=240,
        help="thumbnail width in pixels (default 240)",
    )
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        path = write_contact_sheet(args.run, args.sheet, args.columns, args.tile_width)
    except SnapshotError as error:
        parser.error(str(error))
    except OSError as error:
        parser.error(f"cannot write {error.filename or 'the sheet'}: {error.strerror or error}")
    print(f"contact sheet: {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
