"""The free object's tipping moment (graspsim.force_plant): over a free-object trial, the moment
of the sensed contact forces about the object's base, split into its normal and tangential
(friction) parts."""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from graspsim.force_plant.loop_model import moment_parts
from graspsim.model_files import object_spec
from graspsim.trial.config import TrialConfig
from graspsim.trial.robot import scene_for
from graspsim.trial.run import run_trial

#: Ticks of a free-object trial the tipping moment is averaged over.
TIPPING_TICKS = 200


@dataclass(frozen=True)
class TippingParts:
    """The tipping moment of the sensed contact forces about the object's base centre as
    placed, averaged over a free-object trial's first ``ticks`` control ticks (N·m): of the
    whole forces, of their normal parts and of their tangential (friction) parts; and the
    object's ``m g R`` (N·m, from the model: the moment its weight resists with)."""

    seed: int
    ticks: int
    total: float
    normal: float
    tangential: float
    weight_moment: float
    outcome: str


def tipping_parts(
    seed: int, ticks: int = TIPPING_TICKS, config: TrialConfig | None = None
) -> TippingParts:
    """The tipping moment's parts (:class:`TippingParts`, :func:`moment_parts` per tick) over
    the first ``ticks`` ticks of trial ``seed`` with the object standing free (the real
    synthesis, graspsim.trial.run_trial; ``config`` default TrialConfig's with
    ``hold_object=False``, no validation, ``max_ticks=ticks``)."""
    config = config or TrialConfig(hold_object=False)
    config = replace(config, hold_object=False, validate=False, max_ticks=ticks)
    record = run_trial(config, seed)
    scene = scene_for(config.object).config
    obj = object_spec(config.object)
    base = np.array([*scene.object_xy, scene.table_pos[2]])
    parts = np.array(
        [
            moment_parts(
                frame["sensed_positions"],
                frame["sensed_normals"],
                frame["sensed_forces"],
                frame["sensed_active"],
                base,
            )
            for frame in record.trace[:ticks]
        ]
    ).reshape(-1, 3)
    model = scene_for(config.object).model
    body = model.body(obj.name).id
    weight = float(model.body_mass[body] * np.linalg.norm(model.opt.gravity) * obj.radius)
    means = parts.mean(axis=0) if len(parts) else np.full(3, np.nan)
    return TippingParts(seed, len(parts), *map(float, means), weight, str(record.outcome))
