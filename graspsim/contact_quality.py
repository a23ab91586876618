"""How well the hybrid layer keeps its contacts: figures of one trial's per-tick trace.

The closed loop should keep every (virtual) finger on the object while it slides, press with
the paper's small inward force, and realise the law's tangential displacements. From a
:class:`graspsim.trial.TrialRecord`'s trace (ground truth, for measurement only):

- ``contact_share``: share of control ticks, after the first contact transient, on which every
  (virtual) finger has a true contact force of at least ``min_force`` (a virtual finger has one
  when any of its members has);
- ``over_force_share``: share of control ticks on which some fingertip's true force exceeds
  ``over_factor`` times the setpoint;
- ``force_in_band``: over sliding (finger, tick) pairs (the finger commanded faster than
  ``SLIDING_SPEED`` and touching), the share whose true normal force is within ±50 % of the
  setpoint;
- ``tracking_in_band``: over moving (finger, tick) pairs with no QP bound or row shaping the
  tick, the share whose true tangential displacement over the tick is within 20 % in magnitude
  and 15° in direction of the commanded one;
- ``cone_saturated``: over the sliding pairs, the share whose true contact force lies on the
  friction cone (tangential part at least 95 % of ``μ`` times the normal part), when the pads'
  ``friction`` μ is given.

The setpoint of a tick is the one the hybrid layer regulated to on that tick (the trace's
``force_setpoint``: the force schedule lowers it while the grasp is unbalanced,
graspsim/trial/force_schedule.py), else ``setpoint``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from graspsim.grasp_contacts import FINGER_GROUPS

#: Control ticks at the start of control excluded as the first contact transient.
SETTLE_TICKS = 10
#: A finger commanded faster than this (m/s) slides.
SLIDING_SPEED = 0.002


@dataclass(frozen=True)
class ContactQuality:
    """The figures of one trial (see the module docstring); ``ticks`` counted after settling."""

    ticks: int
    contact_share: float
    over_force_share: float
    sliding_pairs: int
    force_in_band: float
    tracking_pairs: int
    tracking_in_band: float
    cone_saturated: float = float("nan")


def contact_quality(
    trace: list[dict],
    contacts: int,
    setpoint: float,
    dt: float,
    min_force: float = 0.05,
    over_factor: float = 3.0,
    friction: float | None = None,
) -> ContactQuality:
    """The figures of a trial's per-tick trace (``TrialRecord.trace``)."""
    frames = trace[SETTLE_TICKS:]
    groups = FINGER_GROUPS[contacts]
    kept = over = 0
    in_band: list[bool] = []
    saturated: list[bool] = []
    tracked: list[bool] = []
    previous = trace[SETTLE_TICKS - 1] if len(trace) >= SETTLE_TICKS else None
    for frame in frames:
        force = np.linalg.norm(frame["true_forces"], axis=1) * frame["true_touching"]
        kept += all((force[list(group)] >= min_force).any() for group in groups)
        tick_setpoint = frame.get("force_setpoint", setpoint)
        over += bool((force > over_factor * tick_setpoint).any())
        command = frame["commanded_velocities"]
        speed = np.linalg.norm(command, axis=1)
        for i in np.flatnonzero((speed > SLIDING_SPEED) & frame["true_touching"]):
            normal_force = abs(frame["true_forces"][i] @ frame["true_normals"][i])
            in_band.append(abs(normal_force - tick_setpoint) <= 0.5 * tick_setpoint)
            if friction is not None:
                tangential = np.sqrt(max(force[i] ** 2 - normal_force**2, 0.0))
                saturated.append(tangential >= 0.95 * friction * normal_force)
        if previous is not None and frame.get("qp_path", "unconstrained") == "unconstrained":
            both = previous["true_touching"] & frame["true_touching"]
            for i in np.flatnonzero(both & (speed * dt > 4e-5)):
                normal = previous["true_normals"][i]
                step = frame["true_positions"][i] - previous["true_positions"][i]
                step = step - normal * (step @ normal)
                commanded = command[i] * dt
                ratio = np.linalg.norm(step) / np.linalg.norm(commanded)
                cosine = (
                    step @ commanded / max(np.linalg.norm(step) * np.linalg.norm(commanded), 1e-18)
                )
                angle = np.degrees(np.arccos(np.clip(cosine, -1.0, 1.0)))
                tracked.append(abs(ratio - 1.0) <= 0.2 and angle <= 15.0)
        previous = frame
    n = len(frames)
    return ContactQuality(
        ticks=n,
        contact_share=kept / n if n else float("nan"),
        over_force_share=over / n if n else float("nan"),
        sliding_pairs=len(in_band),
        force_in_band=float(np.mean(in_band)) if in_band else float("nan"),
        tracking_pairs=len(tracked),
        tracking_in_band=float(np.mean(tracked)) if tracked else float("nan"),
        cone_saturated=float(np.mean(saturated)) if saturated else float("nan"),
    )
