"""The flags the commands share: ``--workers``, ``--no-avoidance``, ``--hold-object`` /
``--free-object``, ``--law``, ``--max-ticks``,
``--curvature``, ``--regrasps``, ``--executor`` / ``--ray-address`` (:func:`executor_from_args`:
the trial runner they name), and a one-trial command's (:func:`add_trial_arguments`)."""

from __future__ import annotations

import argparse
import os

from graspsim.cli.config_flags import StoreExplicit, add_config_arguments
from graspsim.cli.parser import (
    OneLineParser,
    law_argument,
    law_help,
    non_negative_int,
    object_name,
    positive_float,
    positive_int,
)
from graspsim.trial import TrialConfig


def add_workers_argument(parser: argparse.ArgumentParser, default: int | None = None) -> None:
    """The shared ``--workers`` flag: parallel trial processes (default: every core)."""
    cores = os.cpu_count() or 1
    default = cores if default is None else default
    parser.add_argument(
        "--workers",
        type=positive_int,
        default=default,
        help=f"parallel worker processes (default {default}; this machine has {cores} cores)",
    )


def add_avoidance_argument(parser: argparse.ArgumentParser) -> None:
    """The shared ``--no-avoidance`` flag: the paper's procedure."""
    parser.add_argument(
        "--no-avoidance",
        action="store_true",
        help="the paper's procedure: no collision avoidance in the hybrid layer (a palm or "
        "finger-link contact still stops the trial); default: avoidance on",
    )


def add_object_hold_arguments(parser: argparse.ArgumentParser) -> None:
    """The shared ``--hold-object`` / ``--free-object`` switches (one or neither): whether the
    object is welded in place during grasp synthesis; it stands free by default."""
    group = parser.add_mutually_exclusive_group()
    group.add_argument(
        "--hold-object",
        action="store_true",
        help="hold the object in place with a weld during synthesis (the paper's force loop; "
        "the experiments' default until 2026-12-22, docs/results.md); by default it stands "
        "free on the table and a grasp that tips it over or pushes it 2 cm fails as 'tipped'",
    )
    group.add_argument(
        "--free-object",
        action="store_true",
        help="the object stands free on the table during synthesis (the default; the flag is "
        "kept for command lines written before it was)",
    )


def add_law_argument(parser: argparse.ArgumentParser, default: str) -> None:
    """The shared ``--law`` flag (:func:`law_argument`), a configuration flag."""
    parser.add_argument(
        "--law",
        action=StoreExplicit,
        type=law_argument,
        default=default,
        metavar="LAW",
        help=law_help(default),
    )


def add_max_ticks_argument(parser: argparse.ArgumentParser) -> None:
    """The shared ``--max-ticks`` flag: a trial's timeout in controller ticks."""
    parser.add_argument(
        "--max-ticks",
        action=StoreExplicit,
        type=positive_int,
        default=TrialConfig.max_ticks,
        help=f"a trial's timeout in controller ticks (default {TrialConfig.max_ticks})",
    )


def add_curvature_argument(parser: argparse.ArgumentParser) -> None:
    """The shared ``--curvature`` flag: where eq. 7's shape operators come from."""
    parser.add_argument(
        "--curvature",
        action=StoreExplicit,
        choices=("oracle", "estimated"),
        default=TrialConfig.curvature,
        help="shape operators of the null_space law (eq. 7): the object's analytic ones at the "
        "sensed contacts (oracle, the default) or fitted from the sensed normals and contact "
        "motion (estimated); other laws ignore it",
    )


def add_regrasps_argument(parser: argparse.ArgumentParser) -> None:
    """``--regrasps N``: TrialConfig.regrasps (graspsim/trial/regrasp/)."""
    parser.add_argument(
        "--regrasps",
        action=StoreExplicit,
        type=non_negative_int,
        default=TrialConfig.regrasps,
        metavar="N",
        help="after an attempt that ends blocked, contact_lost, joint_limit or timeout, open the "
        "hand, back off and place again from a pre-grasp chosen with what the attempt sensed, "
        f"up to N times (default {TrialConfig.regrasps}: the paper's single attempt)",
    )


#: The executors a batch command can run its trials on (``--executor``).
EXECUTORS = ("process", "ray")


def add_executor_arguments(parser: argparse.ArgumentParser) -> None:
    """The shared ``--executor`` and ``--ray-address`` flags
    (:mod:`graspsim.batch.ray_executor`)."""
    parser.add_argument(
        "--executor",
        choices=EXECUTORS,
        default="process",
        help="where the trials run: 'process', a process pool on this machine (default), or "
        "'ray', Ray tasks on a local Ray or on the cluster of --ray-address (the cluster extra: "
        'pip install -e ".[cluster]"); the records and the summary are the same',
    )
    parser.add_argument(
        "--ray-address",
        metavar="ADDRESS",
        default=None,
        help="with --executor ray: the cluster to join (e.g. 'auto' on a node of it, or "
        "'HOST:6379'; default the RAY_ADDRESS variable, else a local Ray on --workers CPUs)",
    )


def executor_from_args(parser: OneLineParser, args: argparse.Namespace):
    """The trial runner ``--executor`` names (None: the default process pool); one error line
    and exit code 2 for ``--executor ray`` without Ray, for a cluster address where no Ray
    answers (checked here, before the run writes anything; within 2 * ``PROBE_TIMEOUT_S`` of
    :mod:`graspsim.batch.ray_executor`), or for ``--ray-address`` without ``--executor ray``."""
    if args.executor != "ray":
        if args.ray_address is not None:
            parser.error("argument --ray-address: only with --executor ray")
        return None
    from graspsim.batch.ray_executor import INSTALL_HINT, ray_runner, reach_problem

    try:
        import ray  # noqa: F401
    except ImportError:
        parser.error(f"argument --executor ray: {INSTALL_HINT}")
    problem = reach_problem(args.ray_address)
    if problem is not None:
        parser.error(problem)
    return ray_runner(args.ray_address)


def add_trial_arguments(parser: argparse.ArgumentParser, seed_help: str) -> None:
    """The flags of a one-trial command (``experiments.trial``, ``experiments.view``): the
    object, contacts, law, seed, timeout, rate, force setpoint, noise, hold, avoidance, curvature
    and ``--set`` / ``--config``; defaults are TrialConfig's."""
    parser.add_argument(
        "--object",
        action=StoreExplicit,
        type=object_name,
        default=TrialConfig.object,
        help="towel_roll (default), squirt_bottle (squirt), detergent_bottle (detergent), the "
        "shipped mug, rounded_box, hex_bottle, egg, cup, flower_pot, or a PATH: a mesh (.obj, "
        ".stl, .ply) or an MJCF file with one body (its make: --set object.mass=0.3, "
        "object.scale=0.001, object.friction, object.density, object.rest=as_given, object.axis; "
        "or [object] in --config)",
    )
    parser.add_argument(
        "--contacts",
        action=StoreExplicit,
        type=int,
        choices=(2, 3),
        default=TrialConfig.contacts,
        help="2 (default): F1+F2 as one virtual finger against F3 (Exp. 1, 3); 3: tripod (Exp. 2)",
    )
    add_law_argument(parser, TrialConfig.law)
    parser.add_argument("--seed", type=non_negative_int, default=0, help=seed_help)
    add_max_ticks_argument(parser)
    parser.add_argument(
        "--rate",
        action=StoreExplicit,
        type=positive_float,
        default=TrialConfig.control_hz,
        help=f"controller rate in Hz, a divisor of the 500 Hz physics "
        f"(default {TrialConfig.control_hz:g})",
    )
    parser.add_argument(
        "--force",
        action=StoreExplicit,
        type=positive_float,
        default=TrialConfig.force_setpoint,
        help=f"inward normal force setpoint per fingertip in N "
        f"(default {TrialConfig.force_setpoint:g})",
    )
    parser.add_argument("--no-noise", action="store_true", help="ideal load cells (no noise/bias)")
    add_object_hold_arguments(parser)
    add_avoidance_argument(parser)
    add_config_arguments(parser)
    add_curvature_argument(parser)
    add_regrasps_argument(parser)
