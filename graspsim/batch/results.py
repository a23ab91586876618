"""Trial records as pandas DataFrames, and their export to CSV or Parquet (the command over it:
``python -m experiments.results``).

    from graspsim.batch.results import load, load_history
    trials = load(["out/compare/towel_roll_2/force", "out/compare/towel_roll_2/switching"])
    trials.groupby("law")["ticks"].median()
    history = load_history("out/towel_roll_2")  # run, seed, tick, eps_f_sensed, ...

    python -m experiments.results out/towel_roll_2 [OUT ...] --csv trials.csv
    python -m experiments.results out/towel_roll_2 --parquet history.parquet --history
    python -m experiments.results out/towel_roll_3_regrasps2 --csv attempts.csv --attempts

:func:`load` takes a run folder (its ``trials.jsonl``), a ``trials.jsonl``, a single record
written by ``python -m experiments.trial --out record.json``, or a list of them, and returns one
row per trial, sorted by input and seed (a seed recorded more than once in one file, a re-run
crash, keeps its last record). Columns:

- the record's fields (``seed``, ``object``, ``contacts``, ``law``, ``outcome``, ``ticks``,
  ``orientation_initial``, ..., ``epsilon``, ``wall_s``, ``reason``), null numbers as NaN;
- ``lift_held``, ``lift_slip_m``, ``lift_slip_rad``, ``lift_lifted_m``, ``lift_reason``
  (NaN / <NA> where no lift test ran);
- ``object_motion_<field>`` (:data:`graspsim.ground_truth.OBJECT_MOTION_FIELDS`: the object's
  translation, tilt, yaw and largest tilt during synthesis, ``tipped``, the net horizontal
  force of the fingertips; ground truth);
- per finger ``f1``, ``f2``, ``f3``: ``final_contacts_<finger>_{position,normal,force}_{x,y,z}``
  and the same for ``initial_contacts`` (object frame, ground truth; NaN for a finger that
  did not touch), and ``final_contacts_count``, ``initial_contacts_count``;
- ``attempts_count`` and ``first_attempt_<field>`` (``outcome``, ``ticks``,
  ``orientation_initial``, ``orientation_final``, ``reason``, ``transit_ticks``, ``avoided``,
  ``sensed_faces``): the trial's first attempt (a run with ``--regrasps N``; without regrasps
  the trial itself, one attempt); every attempt in long format from :func:`load_attempts`;
- any other field a record holds (``trace``, ``trace_error``, ...), nested dicts flattened with
  ``_`` (``pandas.json_normalize``);
- ``run``: the run folder (or the file) the row came from, ``experiment``: the run's name from
  its ``summary.json`` when there is one;
- ``config_<field>`` for every field of the run's ``run.json`` configuration (the
  :class:`graspsim.trial.TrialConfig` the batch ran with, typed by the field; dicts such as
  ``config_law_params`` as JSON text, so that they can be grouped on). Several runs
  concatenate, so a comparison is a ``groupby`` on a ``config_`` column (``dropna=False`` to
  keep a group whose field is None, e.g. ``config_friction``).

:func:`load_history` gives the per-tick history in long format: ``run``, ``seed``, ``tick``
(from 1) and one column per quantity (``eps_f_sensed``, ``eps_m_sensed``, ``eps_f_true``,
``eps_m_true``); join it to :func:`load` on ``run`` and ``seed``.
"""

from __future__ import annotations

import json
import math
import os
import typing
from collections.abc import Iterable
from dataclasses import fields
from pathlib import Path

import numpy as np
import pandas as pd

from graspsim.batch.records import RECORDS, BatchError, read_records
from graspsim.batch.settings import config_fields
from graspsim.files import write_with
from graspsim.ground_truth import OBJECT_MOTION_FIELDS
from graspsim.robot_index import FINGERS
from graspsim.trial import TrialRecord
from graspsim.trial.lift import LiftResult

#: The record fields that do not become columns of :func:`load` (``history`` is
#: :func:`load_history`'s; ``trace`` in a record is the trace file's name and stays).
_NESTED = ("history", "lift", "initial_contacts", "final_contacts", "object_motion", "attempts")
#: The columns of a trial's first attempt (``first_attempt_<field>``) and of
#: :func:`load_attempts` (graspsim/trial/regrasp/ ``Attempt``).
ATTEMPT_FIELDS = {
    "outcome": None,
    "ticks": "Int64",
    "orientation_initial": "float64",
    "orientation_final": "float64",
    "reason": None,
    "transit_ticks": "Int64",
    "avoided": None,
    "sensed_faces": None,
}
_AXES = ("x", "y", "z")
_CONTACT_VECTORS = ("position", "normal", "force")

PathLike = str | os.PathLike


class ResultsError(ValueError):
    """Input that is not a run's records: reported by the command as one line, exit code 2."""


def _source(path: Path) -> tuple[Path, Path | None]:
    """The records file of ``path`` and the run folder whose ``run.json`` describes it (None
    for a single record's JSON)."""
    if path.is_dir():
        records = path / RECORDS
        if not records.is_file():
            raise ResultsError(f"{path} is not a run folder (it has no {RECORDS})")
        return records, path
    if not path.exists():
        raise ResultsError(f"{path} does not exist")
    return path, None if path.suffix == ".json" else path.parent


def _read(records_path: Path) -> list[dict]:
    """The records of a ``trials.jsonl`` (last record per seed) or of a single record JSON."""
    if records_path.suffix == ".json":
        try:
            record = json.loads(records_path.read_text())
        except (OSError, UnicodeDecodeError, json.JSONDecodeError) as error:
            raise ResultsError(f"cannot read {records_path}: {error}") from None
        if not (isinstance(record, dict) and isinstance(record.get("seed"), int)):
            raise ResultsError(f"{records_path} is not a trial record")
        return [record]
    try:
        records = read_records(records_path)
    except BatchError as error:
        raise ResultsError(str(error).split("; refusing")[0]) from None
    by_seed = {record["seed"]: record for record in records}
    return [by_seed[seed] for seed in sorted(by_seed)]


def _run_info(folder: Path | None) -> tuple[dict, str | None]:
    """The ``config`` of the folder's ``run.json`` ({} without one) and the experiment name of
    its ``summary.json`` (None without one)."""
    config: dict = {}
    experiment = None
    if folder is None:
        return config, experiment
    run_path = folder / "run.json"
    if run_path.is_file():
        try:
            config = json.loads(run_path.read_text()).get("config") or {}
        except (OSError, UnicodeDecodeError, json.JSONDecodeError, AttributeError):
            raise ResultsError(f"{run_path} is unreadable") from None
    summary_path = folder / "summary.json"
    if summary_path.is_file():
        try:
            experiment = json.loads(summary_path.read_text()).get("experiment")
        except (OSError, UnicodeDecodeError, json.JSONDecodeError, AttributeError):
            experiment = None
    return config, experiment


def _contacts(contacts: list | None, prefix: str) -> dict:
    """One finger's contact as ``<prefix>_<finger>_<vector>_<axis>`` columns, every finger."""
    flat: dict = {f"{prefix}_count": len(contacts or [])}
    by_finger = {c.get("finger"): c for c in contacts or [] if isinstance(c, dict)}
    for finger in FINGERS:
        contact = by_finger.get(finger, {})
        for vector in _CONTACT_VECTORS:
            values = contact.get(vector) or [None] * len(_AXES)
            for axis, value in zip(_AXES, values, strict=False):
                flat[f"{prefix}_{finger}_{vector}_{axis}"] = value
    return flat


def _lift(lift: dict | None) -> dict:
    flat = {f"lift_{f.name}": None for f in fields(LiftResult)}
    for key, value in (lift or {}).items():
        flat[f"lift_{key}"] = value
    return flat


def _flat(record: dict) -> dict:
    """A record without its history, its nested fields as named columns."""
    flat = {}
    for key, value in record.items():
        if key == "lift":
            flat.update(_lift(value))
        elif key in ("initial_contacts", "final_contacts"):
            flat.update(_contacts(value, key))
        elif key == "object_motion":
            flat.update({f"object_motion_{name}": None for name in OBJECT_MOTION_FIELDS})
            flat.update({f"object_motion_{name}": v for name, v in (value or {}).items()})
        elif key not in ("history", "attempts"):
            flat[key] = value
    flat.update(_attempts(record))
    return flat


def _attempts(record: dict) -> dict:
    """``attempts_count`` and the first attempt as ``first_attempt_<field>`` columns; a record
    without regrasps (no ``attempts``) is its own first and only attempt."""
    attempts = record.get("attempts") or [record]
    first = attempts[0]
    flat = {"attempts_count": len(attempts)}
    for name in ATTEMPT_FIELDS:
        flat[f"first_attempt_{name}"] = first.get(name)
    if not record.get("attempts"):
        flat["first_attempt_transit_ticks"] = 0
    return flat


def _config_columns(config: dict) -> dict:
    return {
        f"config_{name}": json.dumps(value, sort_keys=True)
        if isinstance(value, dict | list)
        else value
        for name, value in config.items()
    }


def _paths(path: PathLike | Iterable[PathLike]) -> list[Path]:
    if isinstance(path, str | os.PathLike):
        return [Path(path)]
    paths = [Path(p) for p in path]
    if not paths:
        raise ResultsError("no run folder or records file given")
    return paths


def _dtype(hint) -> str | None:
    """The column dtype of a record field's type hint (None: leave it to pandas, e.g. text,
    whose dtype differs between pandas 2 and 3)."""
    args = set(typing.get_args(hint)) - {type(None)}
    base = args.pop() if len(args) == 1 else hint
    return {float: "float64", int: "Int64", bool: "boolean"}.get(base)


def _schema() -> dict[str, str | None]:
    """The columns of the flattened record and their dtypes (None: as pandas reads them), from
    TrialRecord's and LiftResult's fields."""
    schema: dict[str, str | None] = {}
    record_hints = typing.get_type_hints(TrialRecord)
    for f in fields(TrialRecord):
        if f.name in _NESTED or f.name == "trace":
            continue
        schema[f.name] = _dtype(record_hints[f.name])
    for name, hint in typing.get_type_hints(LiftResult).items():
        schema[f"lift_{name}"] = _dtype(hint)
    for name, kind in OBJECT_MOTION_FIELDS.items():
        schema[f"object_motion_{name}"] = _dtype(kind)
    schema["attempts_count"] = "Int64"
    for name, dtype in ATTEMPT_FIELDS.items():
        schema[f"first_attempt_{name}"] = dtype
    for prefix in ("initial_contacts", "final_contacts"):
        schema[f"{prefix}_count"] = "Int64"
        for finger in FINGERS:
            for vector in _CONTACT_VECTORS:
                for axis in _AXES:
                    schema[f"{prefix}_{finger}_{vector}_{axis}"] = "float64"
    return schema


def _typed(frame: pd.DataFrame) -> pd.DataFrame:
    """The schema's dtypes, and those of the TrialConfig fields for the ``config_`` columns
    (None as NaN / <NA>); integer columns without a gap as int64 and boolean ones as bool."""
    schema = _schema()
    for name, hint in config_fields().items():
        dtype = _dtype(hint)
        if dtype:
            schema[f"config_{name}"] = dtype
    for column, dtype in schema.items():
        if column not in frame or dtype is None:
            continue
        series = frame[column]
        try:
            frame[column] = series.astype(dtype)
        except (TypeError, ValueError) as error:
            raise ResultsError(f"column {column}: not {dtype} ({error})") from None
        if dtype in ("Int64", "boolean") and not frame[column].isna().any():
            frame[column] = frame[column].astype("int64" if dtype == "Int64" else "bool")
    return frame


def load(path: PathLike | Iterable[PathLike]) -> pd.DataFrame:
    """One row per trial of the runs (or record files) in ``path``, nested fields flattened and
    each run's configuration as ``config_<field>`` columns (see the module docstring).

    Raises ResultsError for a path that is not a run folder or records file, or a truncated or
    corrupt ``trials.jsonl``."""
    rows = []
    for given in _paths(path):
        records_path, folder = _source(given)
        config, experiment = _run_info(folder)
        extra = {"run": str(given), "experiment": experiment, **_config_columns(config)}
        rows.extend({**_flat(record), **extra} for record in _read(records_path))
    frame = pd.json_normalize(rows, sep="_") if rows else pd.DataFrame()
    missing = [c for c in [*_schema(), "run", "experiment"] if c not in frame]
    if missing:
        # At once: one insert per column would fragment the frame (pandas warns past 100).
        empty = pd.DataFrame({c: [None] * len(frame) for c in missing}, index=frame.index)
        frame = pd.concat([frame, empty.astype(object)], axis=1)
    first = [c for c in _column_order() if c in frame]
    config_columns = [c for c in frame.columns if c.startswith("config_")]
    last = ["run", "experiment", *config_columns]
    rest = [c for c in frame.columns if c not in first and c not in last]
    frame = frame[first + rest + last]
    return _typed(frame.reset_index(drop=True))


def _column_order() -> list[str]:
    """The record's fields in TrialRecord order, nested ones expanded in place."""
    schema = _schema()
    order = []
    for f in fields(TrialRecord):
        if f.name in ("initial_contacts", "final_contacts", "lift", "object_motion"):
            order.extend(c for c in schema if c.startswith(f"{f.name}_"))
        elif f.name == "attempts":
            order.extend(c for c in schema if c.startswith(("attempts_", "first_attempt_")))
        elif f.name not in ("history", "trace"):
            order.append(f.name)
    return order


def load_history(path: PathLike | Iterable[PathLike]) -> pd.DataFrame:
    """The per-tick history of every trial in ``path``, long format: ``run``, ``seed``,
    ``tick`` (from 1) and one float column per quantity of the records' ``history`` (null
    values as NaN). A trial without a history (it failed before control) has no rows.

    Raises ResultsError as :func:`load` does, and for a history whose quantities differ in
    length."""
    parts = []
    for given in _paths(path):
        records_path, _ = _source(given)
        for record in _read(records_path):
            history = record.get("history") or {}
            lengths = {len(values) for values in history.values()}
            if len(lengths) > 1:
                raise ResultsError(
                    f"{records_path}: seed {record['seed']}'s history quantities differ in "
                    f"length ({sorted(lengths)})"
                )
            ticks = lengths.pop() if lengths else 0
            if not ticks:
                continue
            part = {
                "run": np.full(ticks, str(given), dtype=object),
                "seed": np.full(ticks, record["seed"], dtype=np.int64),
                "tick": np.arange(1, ticks + 1, dtype=np.int64),
            }
            for name, values in history.items():
                part[name] = np.array([math.nan if v is None else v for v in values], float)
            parts.append(pd.DataFrame(part))
    if not parts:
        return pd.DataFrame(
            {
                "run": pd.Series(dtype=object),
                "seed": pd.Series(dtype="int64"),
                "tick": pd.Series(dtype="int64"),
            }
        )
    return pd.concat(parts, ignore_index=True)


def load_attempts(path: PathLike | Iterable[PathLike]) -> pd.DataFrame:
    """Every attempt of every trial in ``path``, long format: ``run``, ``seed``, ``attempt``
    (from 1) and the :data:`ATTEMPT_FIELDS` (``outcome``, ``ticks``, ``orientation_initial``,
    ``orientation_final``, ``reason``, ``transit_ticks``, ``avoided``, ``sensed_faces``). A
    trial run without regrasps has one row, itself. Join it to :func:`load` on ``run`` and
    ``seed``. Raises ResultsError as :func:`load` does."""
    rows = []
    for given in _paths(path):
        records_path, _ = _source(given)
        for record in _read(records_path):
            attempts = record.get("attempts") or [{**record, "transit_ticks": 0}]
            for number, attempt in enumerate(attempts, start=1):
                row = {"run": str(given), "seed": record["seed"], "attempt": number}
                row.update({name: attempt.get(name) for name in ATTEMPT_FIELDS})
                rows.append(row)
    columns = ["run", "seed", "attempt", *ATTEMPT_FIELDS]
    frame = pd.DataFrame(rows, columns=columns)
    frame["seed"] = frame["seed"].astype("int64")
    frame["attempt"] = frame["attempt"].astype("int64")
    for name, dtype in ATTEMPT_FIELDS.items():
        if dtype:
            frame[name] = frame[name].astype(dtype)
    return frame


def export(frame: pd.DataFrame, path: Path, fmt: str) -> None:
    """Write ``frame`` as ``fmt`` ("csv" or "parquet") to ``path`` atomically
    (:func:`graspsim.files.write_with`): a failure or a kill leaves no partial file."""
    if fmt == "csv":
        write_with(path, lambda temporary: frame.to_csv(temporary, index=False))
    else:
        write_with(path, lambda temporary: frame.to_parquet(temporary, index=False))
