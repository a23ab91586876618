"""Where the MJCF files live and which objects exist.

The MJCF files live in the repository's ``models/`` folder, next to the packages (graspsim is
installed editable, ``pip install -e .``). The robot file ``models/wam_bhand.xml`` is the single
source of the robot's kinematics: MuJoCo simulates it and Pinocchio builds the controller's
kinematic model from the same file.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

MODELS_DIR = Path(__file__).resolve().parent.parent / "models"
ROBOT_XML = MODELS_DIR / "wam_bhand.xml"
TABLE_XML = MODELS_DIR / "table.xml"


@dataclass(frozen=True)
class ObjectSpec:
    """An object of the paper's experiments.

    Attributes:
        name: body name in its MJCF and key in :data:`OBJECTS`.
        xml: path of the object's MJCF (one free body, frame at mid-height, z = major axis).
        half_height: distance from the body frame to the object's base (m).
        radius: radius of the circle that bounds the cross-section (m), for pre-grasp placement.
    """

    name: str
    xml: Path
    half_height: float
    radius: float


OBJECTS: dict[str, ObjectSpec] = {
    "towel_roll": ObjectSpec("towel_roll", MODELS_DIR / "towel_roll.xml", 0.10, 0.05),
    "squirt_bottle": ObjectSpec("squirt_bottle", MODELS_DIR / "squirt_bottle.xml", 0.11, 0.035),
    "detergent_bottle": ObjectSpec(
        "detergent_bottle", MODELS_DIR / "detergent_bottle.xml", 0.125, 0.085
    ),
}


def object_spec(name: str) -> ObjectSpec:
    """The :class:`ObjectSpec` called ``name``; a ``ValueError`` listing the known ones if not."""
    try:
        return OBJECTS[name]
    except KeyError:
        known = ", ".join(sorted(OBJECTS))
        raise ValueError(f"unknown object {name!r} (known: {known})") from None
