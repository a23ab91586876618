"""The force loop's plant, measured: what the normal admittance regulates, on the simulated robot.

Each control tick (``dt`` = 1 / ``control_hz``) the hybrid layer asks each tracked pad to move
along the contact's outward normal at ``v_n = k_a (N − N*)`` (graspsim/qp/tasks/
normal_admittance.py), the QP's velocities are integrated into the servo targets, and the
position servos (``kp``, ``kv`` of models/wam_bhand/wam_bhand.xml) move the joints. Between the
servo target and the force sits a chain of compliances in series, and a first-order discrete loop::

    N_{k+1} − N* = (1 − g) (N_k − N*),   g = k_a dt K_series,   τ = −1 / ln(1 − g) ticks.

This package measures that chain on a held object (the object's weld on, the law off: every
tangential velocity zero) and the loop's response, as a study of the plant (the command is
experiments/force_loop.py):

- :func:`measure_stiffness`: the change of the contact's normal deflection between two fixed
  setpoints, split into the elements of the chain: the hand's servos (spread and flexion:
  encoder minus setpoint through the tip Jacobian, along the normal), the fingers' coupling
  (the outer joint's equality), the arm's servos likewise, the pad's penetration (MuJoCo's
  contact ``dist``) and the object's give on its weld; ``K = ΔN / Δdeflection`` per element and
  in series;
- :func:`step_response`: the sensed force after a setpoint step, fitted by
  :func:`fit_step` against :func:`model_response`;
- :func:`period2_run`: the period-2 (half the control rate) component of a held contact's force
  (:func:`period2_amplitude`) at a given servo lead and admittance gain; the servo lead
  ``q_target + ℓ ẋ`` multiplies the loop gain at that frequency by :func:`lead_factor`;
- :func:`tipping_parts`: over a free-object trial, the tipping moment of the sensed contact
  forces about the object's base (graspsim/trial/force_schedule.py ``tipping_moment``), split
  into the part of the normal forces and that of the tangential (friction) forces
  (:func:`moment_parts`).

Ground truth (MuJoCo's contacts, the object's pose, the encoders against the servo setpoints)
is read here for measurement only; no controller reads this package.

The package, read top-down: the loop model's pure functions (``loop_model``), the held contact
(``held_contact``), the chain's stiffness (``stiffness``), the loop's response
(``loop_response``), the free object's tipping moment (``tipping``), the measured loop against
its model (``measured_loop``) and the study over seeds with its summaries (``study``); every
name is importable from ``graspsim.force_plant``.
"""

from __future__ import annotations

from graspsim.force_plant.held_contact import (
    fixed_setpoint_config,
    held_robot,
    hold_tick,
    pad_contacts,
    set_setpoint,
)
from graspsim.force_plant.loop_model import (
    StepFit,
    fit_step,
    lead_factor,
    model_response,
    moment_parts,
    overshoot,
    period2_amplitude,
    servo_leads,
    time_constant,
)
from graspsim.force_plant.loop_response import (
    PRE_STEP_TICKS,
    SETTLE_TICKS,
    STEP_TICKS,
    WINDOW_TICKS,
    Period2Run,
    StepResponse,
    period2_run,
    step_response,
)
from graspsim.force_plant.measured_loop import (
    ISOLATED_SHARE,
    LoopComparison,
    LoopSummary,
    compare_loop,
    loop_comparison,
    summarise_loops,
)
from graspsim.force_plant.stiffness import (
    AVERAGE_TICKS,
    ELEMENTS,
    HOLD_TICKS,
    ContactStiffness,
    measure_stiffness,
)
from graspsim.force_plant.study import (
    LIMIT_CYCLE,
    ElementSummary,
    Period2Cell,
    PlantStudy,
    lead_groups,
    period2_table,
    plant_study,
    summarise_stiffness,
)
from graspsim.force_plant.tipping import TIPPING_TICKS, TippingParts, tipping_parts

__all__ = [
    "AVERAGE_TICKS",
    "ELEMENTS",
    "HOLD_TICKS",
    "ISOLATED_SHARE",
    "LIMIT_CYCLE",
    "PRE_STEP_TICKS",
    "SETTLE_TICKS",
    "STEP_TICKS",
    "TIPPING_TICKS",
    "WINDOW_TICKS",
    "ContactStiffness",
    "ElementSummary",
    "LoopComparison",
    "LoopSummary",
    "Period2Cell",
    "Period2Run",
    "PlantStudy",
    "StepFit",
    "StepResponse",
    "TippingParts",
    "compare_loop",
    "fit_step",
    "fixed_setpoint_config",
    "held_robot",
    "hold_tick",
    "lead_factor",
    "lead_groups",
    "loop_comparison",
    "measure_stiffness",
    "model_response",
    "moment_parts",
    "overshoot",
    "pad_contacts",
    "period2_amplitude",
    "period2_run",
    "period2_table",
    "plant_study",
    "servo_leads",
    "set_setpoint",
    "step_response",
    "summarise_loops",
    "summarise_stiffness",
    "time_constant",
    "tipping_parts",
]
