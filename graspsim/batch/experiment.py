"""A named batch (:class:`Experiment`: a trial configuration, how many trials, the base seed), the
seed of each of its trials and the default name of its run."""

from __future__ import annotations

from dataclasses import dataclass

from controllers import LAW_SPECS
from graspsim.trial import TrialConfig

#: Trial ``i`` of a run with base seed ``S`` has seed ``S * SEED_STRIDE + i``.
SEED_STRIDE = 100_000
#: The default law: TrialConfig's (one owner).
DEFAULT_LAW = TrialConfig.law


@dataclass(frozen=True)
class Experiment:
    """A named batch: the trial configuration, how many trials and the base seed."""

    name: str
    config: TrialConfig
    trials: int
    seed: int = 0

    def seeds(self) -> list[int]:
        return [trial_seed(self.seed, i) for i in range(self.trials)]


def trial_seed(base: int, index: int) -> int:
    """The seed of trial ``index`` of a run with base seed ``base``."""
    if not 0 <= index < SEED_STRIDE:
        raise ValueError(f"at most {SEED_STRIDE} trials per run")
    return base * SEED_STRIDE + index


def experiment_name(config: TrialConfig) -> str:
    """``towel_roll_2``, ``squirt_bottle``, ...; a non-default law (its name; a law of one's own:
    its spec's name), a held object, no avoidance or regrasps are appended
    (:func:`variant_suffix`)."""
    name = f"towel_roll_{config.contacts}" if config.object == "towel_roll" else config.object
    if config.object != "towel_roll" and config.contacts != 2:
        name += f"_{config.contacts}"
    return name + variant_suffix(config)


def variant_suffix(config: TrialConfig) -> str:
    """What sets a run apart from its object's default one: ``_<law>`` for a non-default law,
    ``_held``, ``_no_avoidance``, ``_regrasps<N>``, in that order ("" for the defaults)."""
    suffix = ""
    if config.law != DEFAULT_LAW:
        suffix += f"_{LAW_SPECS.label(config.law)}"
    if config.hold_object:
        suffix += "_held"
    if not config.avoidance:
        suffix += "_no_avoidance"
    if config.regrasps:
        suffix += f"_regrasps{config.regrasps}"
    return suffix
