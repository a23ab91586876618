"""Watch one grasp-synthesis trial live in MuJoCo's passive viewer, the sensed contact normals
drawn as arrows (the viewer: :mod:`graspsim.media.viewer`).

    python -m experiments.view --object towel_roll --contacts 2 --seed 3 [--speed 0.5]

The flags are :mod:`experiments.trial`'s (``--object``, ``--contacts``, ``--law``, ``--seed``,
``--max-ticks``, ``--rate``, ``--force``, ``--no-noise``, ``--hold-object``,
``--no-avoidance``, ``--set NAME=VALUE``, ``--config FILE.toml``) and ``--speed`` (the
real-time factor). The window opens when control starts and stays open on the final state until
it is closed, unless ``--exit``. Closing the window stops the trial with one line ("viewer closed
at tick N: trial stopped"). After the trial's report a line says which ticks the window was
given. Without a display (neither ``DISPLAY`` nor ``WAYLAND_DISPLAY`` set) it is one error line
and exit code 2, as for bad input.
"""

from __future__ import annotations

import sys
from collections.abc import Callable

from graspsim.cli.config_flags import config_from_args
from graspsim.cli.flags import add_trial_arguments
from graspsim.cli.parser import OneLineParser, positive_float
from graspsim.media.viewer import ViewerClosed, ViewerObserver, display_error, launch_passive
from graspsim.trial import TrialRecord, run_trial


def build_parser() -> OneLineParser:
    parser = OneLineParser(
        prog="python -m experiments.view",
        description="Watch one grasp-synthesis trial in MuJoCo's passive viewer (needs a "
        "display), the sensed contact normals drawn as arrows.",
    )
    add_trial_arguments(parser, "trial seed (default 0)")
    parser.add_argument(
        "--speed",
        type=positive_float,
        default=1.0,
        help="playback speed as a multiple of real time (default 1; 0.25 is four times slower)",
    )
    parser.add_argument(
        "--exit",
        action="store_true",
        help="close the window when the trial ends (default: keep it)",
    )
    return parser


def _report(record: TrialRecord) -> str:
    reason = f" ({record.reason})" if record.reason else ""
    return (
        f"{record.object} contacts={record.contacts} law={record.law} seed={record.seed}: "
        f"{record.outcome}{reason} after {record.ticks} ticks"
    )


def main(argv: list[str] | None = None, launch: Callable | None = None) -> int:
    """The command; ``launch`` replaces ``mujoco.viewer.launch_passive`` (tests)."""
    parser = build_parser()
    args = parser.parse_args(argv)
    config = config_from_args(parser, args)
    if launch is None:
        problem = display_error()
        if problem is not None:
            parser.error(problem)
        launch = launch_passive
    observer = ViewerObserver(args.speed, launch)
    try:
        record = run_trial(config, args.seed, [observer])
        print(_report(record))
        print(observer.shown_line())
        sys.stdout.flush()
        observer.finish(record, wait=not args.exit)
    except ViewerClosed as closed:
        print(f"{closed}: trial stopped")
        return 0
    except KeyboardInterrupt:
        print("\ninterrupted", file=sys.stderr)
        return 130
    finally:
        observer.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
