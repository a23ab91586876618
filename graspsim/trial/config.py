"""What a trial depends on besides its seed: :class:`TrialConfig`, and the rates it implies.

Gains (how the law's output becomes a contact speed): the law sees contact positions divided by
the grasp's size ``L`` (the largest distance between the contacts when control starts), so its
moment term is dimensionless and comparable to the force term; its output ``u`` is turned into a
speed ``speed_gain · u`` (m/s per unit), scaled down as a whole when its fastest contact would
exceed ``speed_cap``. With ``speed_gain = 0.03`` a typical start (|u| ≈ 0.3 .. 1) moves the
contacts at 1-2 cm/s, so the 5-10 cm they travel on the towel roll take a few hundred 50 Hz
ticks, the paper's time scale. Along the normal an admittance ``v_n = k_a (N - N*)`` (capped at
``normal_speed_cap``) regulates the sensed normal force ``N`` to the small inward setpoint
``N*``. ``k_a = 0.005 m/s/N``: the loop's stiffness depends on which joints the QP moves (a
finger servo ≈ 500 N/m, the arm far stiffer), and over towel-roll seeds 0-11 the share of
sliding ticks within ±50 % of ``N*`` was best there (median 0.93, against 0.88 at 0.01 and 0.85
at 0.02).

Convergence: the SENSED |f| < ``f_tolerance`` and |m| < ``m_tolerance`` (positions in units of
``L``) for ``converge_ticks`` consecutive ticks.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from controllers import LAW_SPECS
from graspsim.grasp_contacts import FINGER_GROUPS
from graspsim.model_files import is_variant, object_spec
from graspsim.qp.limits.collision_avoidance import DETECTION_DISTANCE, GAIN, MINIMUM_DISTANCE
from graspsim.qp.limits.support_plane import PAD_DISTANCE
from graspsim.scene import physics_timestep
from graspsim.user_objects import (
    ObjectOptions,
    is_object_path,
    object_key,
)

#: Sources of the shape operators for a law that needs curvature (``TrialConfig.curvature``).
CURVATURE_SOURCES = ("oracle", "estimated")
#: Where the servo setpoints lead by the velocity (``TrialConfig.servo_lead``).
SERVO_LEADS = ("all", "arm", "none")
#: The force loops (``TrialConfig.force_loop``).
FORCE_LOOPS = ("auto", "scheduled", "paper")


@dataclass(frozen=True)
class ForceLoop:
    """A force loop's settings (docs/design.md 1.2.1): the schedule's floor (N; at
    ``force_setpoint`` the schedule is off), the admittance's and the arm-normal task's weights,
    and where the servos lead (``SERVO_LEADS``), for how many ticks a contact the cells stop
    sensing holds its place before it goes back in (``reapproach_delay``), and how many ticks
    without a sensed grasp end the trial ``contact_lost`` (``lost_ticks``: a light loop takes
    longer to find a lost contact again)."""

    name: str
    min_force_setpoint: float | None
    admittance_weight: float
    arm_normal_weight: float
    servo_lead: str
    reapproach_delay: int = 0
    lost_ticks: int = 25


#: The presets: "scheduled", designed on free towel rolls (docs/results.md, "The object standing
#: free"), and "paper", the loop the held experiments' figures and references were measured with
#: (its floor None: the trial's ``force_setpoint``, so no schedule).
FORCE_LOOP_PRESETS = {
    "scheduled": ForceLoop(
        "scheduled", 0.15, 1000.0, 1.0, "none", reapproach_delay=1, lost_ticks=50
    ),
    "paper": ForceLoop("paper", None, 10.0, 0.0, "all"),
}
#: Slowest control rate accepted (Hz).
MIN_CONTROL_HZ = 1.0


def substeps(control_hz: float) -> int:
    """Physics steps per control tick; ValueError unless ``1 / control_hz`` is a whole number
    (at least one) of physics steps: the QP integrates over the tick the physics runs."""
    step = physics_timestep()
    if not (np.isfinite(control_hz) and control_hz >= MIN_CONTROL_HZ):
        raise ValueError(f"control_hz must be at least {MIN_CONTROL_HZ:g} Hz, got {control_hz!r}")
    ratio = 1.0 / (control_hz * step)
    count = round(ratio)
    if count < 1 or abs(ratio - count) > 1e-9 * max(count, 1):
        raise ValueError(
            f"control_hz {control_hz:g} Hz does not divide the physics step of {step * 1e3:g} ms "
            f"(rates of {1 / step:g} Hz / n, e.g. 25, 50, 100, 125, 250 Hz)"
        )
    return count


#: The fields that make a mesh object (graspsim/user_objects.py ObjectOptions).
OBJECT_MAKE_FIELDS = (
    "object_mass",
    "object_density",
    "object_friction",
    "object_file_scale",
    "object_rest",
    "object_axis",
)


def scene_object(config: TrialConfig) -> str:
    """The object key the robot's scene is built of: ``config.object``, with a mesh's
    ``object_*`` fields folded in (:func:`graspsim.user_objects.object_key`)."""
    if not is_object_path(config.object):
        return config.object
    return object_key(config.object, config.object_options())


def check_law_params(law: str, params: dict) -> None:
    """ValueError unless ``law`` loads and ``params`` are keyword parameters of its function, each
    of the type of its default (a trial would otherwise fail on its first tick); a law of one's
    own must also return finite velocities tangent to the contacts on a few test contact sets
    (:meth:`controllers.registry.LawRegistry.check`, the one owner of these checks)."""
    LAW_SPECS.check(law, params)


@dataclass(frozen=True)
class TrialConfig:
    """Everything a trial depends on besides its seed."""

    object: str = "towel_roll"
    contacts: int = 2
    #: The grasp control law: a built-in or installed law's name, or a reference to one's own,
    #: ``module:NAME`` or ``path/to/file.py:NAME`` (controllers/registry.py).
    law: str = "approx_null_space"
    law_params: dict = field(default_factory=dict)
    #: Where a law that needs curvature (eq. 7, ``LawSpec.needs_curvature``) gets its shape
    #: operators: "oracle" (the object's analytic ones, graspsim/oracle_curvature.py) or
    #: "estimated" (from the sensed contacts, controllers/shape_estimate.py).
    curvature: str = "oracle"
    control_hz: float = 50.0
    max_ticks: int = 3000
    force_setpoint: float = 1.0
    #: The force loop (docs/design.md 1.2.1), a preset of the four fields below it that are
    #: None: "scheduled" (designed for the object standing free: the setpoint scheduled on the
    #: grasp's balance, force first, no servo lead, the arm-normal task), "paper" (the loop the
    #: paper's held experiments were measured with: every contact at ``force_setpoint``,
    #: admittance weight 10, the servo lead on every joint), or "auto": "scheduled" when the
    #: object stands free (``hold_object=False``), "paper" when it is held.
    force_loop: str = "auto"
    #: The schedule (graspsim/trial/force_schedule.py): ``min_force_setpoint`` (N) while the
    #: sensed balance ``max(|f|, |m|)`` is above ``balance_high``, rising linearly to
    #: ``force_setpoint`` as it falls to ``balance_low`` (``min_force_setpoint >=
    #: force_setpoint``: every contact at ``force_setpoint`` throughout, the paper's).
    #: None: the force loop's (0.15 N scheduled, ``force_setpoint`` paper).
    min_force_setpoint: float | None = None
    balance_high: float = 0.15
    balance_low: float = 0.05
    #: The normal admittance's weight relative to contact tracking (weight 1); None: the force
    #: loop's (1000 scheduled: force first; 10 paper).
    admittance_weight: float | None = None
    #: The weight of the arm's share of the contacts' normal speeds (``ArmNormalTask``: the
    #: fingers regulate the force, the arm carries the hand tangentially; 0: off); None: the
    #: force loop's (1 scheduled, 0 paper).
    arm_normal_weight: float | None = None
    #: The servo setpoints' velocity lead ``q_target + ℓ q̇`` (TrialRobot.step), on "all" joints,
    #: on the "arm" only (the fingers, which regulate the normal force, get none) or "none";
    #: None: the force loop's ("none" scheduled, "all" paper).
    servo_lead: str | None = None
    #: Ticks a tracked contact that the cells stop sensing holds its place along its normal
    #: before it goes back in at the nominal setpoint's speed (a pad contact that flickers for a
    #: tick is not pushed in; docs/design.md 1.2.1); None: the force loop's (1 scheduled, 0
    #: paper).
    reapproach_delay: int | None = None
    admittance_gain: float = 0.005
    speed_gain: float = 0.03
    speed_cap: float = 0.02
    normal_speed_cap: float = 0.01
    f_tolerance: float = 0.05
    m_tolerance: float = 0.05
    converge_ticks: int = 25
    contact_threshold: float = 0.1
    #: Ticks in a row without a sensed grasp that end the trial ``contact_lost``; None: the
    #: force loop's (50 scheduled, 25 paper; docs/design.md 1.2.1).
    lost_ticks: int | None = None
    memory_ticks: int = 8
    pad_roll_gain: float = 1.0
    pad_dead_band: float = np.radians(35.0)
    limit_ticks: int = 100
    closing_speed: float = 0.6
    max_closing_s: float = 4.0
    noise: bool = True
    #: The object welded in place during synthesis (the paper's figures' setting until
    #: 2026-12-22); False, the default: it stands free on the table (docs/results.md, "The
    #: object standing free").
    hold_object: bool = False
    validate: bool = True
    avoidance: bool = True
    avoidance_distance: float = MINIMUM_DISTANCE
    avoidance_detection: float = DETECTION_DISTANCE
    avoidance_gain: float = GAIN
    #: The hand kept above the table top as a plane from the scene's model
    #: (graspsim/qp/limits/support_plane.py), in place of its pairs with the top's box; with
    #: avoidance only. The pads keep ``support_pad_distance`` (m), the links the avoidance's.
    support_plane: bool = False
    support_pad_distance: float = PAD_DISTANCE
    #: Regrasps after an attempt that ended blocked, contact_lost, joint_limit or timeout: open,
    #: back off, place again from a pre-grasp chosen with what the attempt sensed
    #: (graspsim/trial/regrasp/); 0 (the paper's procedure): every trial is its first attempt.
    regrasps: int = 0
    # Perturbations (the robustness sweep, experiments/robustness.py). The defaults leave a trial
    # bit for bit as it was; the models are those of graspsim/load_cell_noise.py
    # (PerturbedLoadCellNoise), graspsim/scene.py (pad friction) and graspsim/model_files.py
    # (object variants), applied by graspsim/trial/run.py.
    #: Factor on the load cells' per-tick noise σ and on their per-trial offset σ (0: ideal cells).
    noise_scale: float = 1.0
    #: Linear drift of each cell's offset after the tare (N/s; torque 0.01 m times that, N·m/s),
    #: in a random direction per cell and trial.
    bias_drift: float = 0.0
    #: Share of readings a cell loses (per cell and read): the controller gets the cell's last
    #: delivered reading again (a stale sample), in [0, 1).
    dropout: float = 0.0
    #: Sliding friction μ of the fingertip pads (their contact priority makes it the contact's μ);
    #: None: the model's (1.0).
    friction: float | None = None
    #: The pads' contact impedance, MuJoCo's solimp (dmin, dmax, width in m; lower is softer,
    #: graspsim/scene.py ``pad_impedance``); None: the model's.
    pad_solimp: tuple[float, float, float] | None = None
    #: Factor on the object's cross-section (x, y: radius), height kept, in the simulated model
    #: and in the model the robot knows from vision (pre-grasp, avoidance, oracle curvature).
    object_scale: float = 1.0
    #: Factor on the object's mass (and inertia), shape kept.
    mass_scale: float = 1.0
    #: Added to every robot joint angle (rad) when control starts: a last-bit perturbation
    #: (e.g. 1e-12) that measures how the regression's checks fare under pure numerical noise
    #: (experiments/regression.py); 0 leaves the trial as it was.
    state_jitter: float = 0.0
    # A mesh object's make (graspsim/user_objects.py; ``[object]`` in a TOML config): its mass
    # (kg; None: density times the mesh's volume), density (kg/m³), sliding μ, the factor from
    # its file's units to metres, its rest on the table ("stable" or "as_given") and its major
    # axis ("inertia", or "x", "y", "z" of the file). For built-in objects they stay at defaults.
    # (Their defaults are ObjectOptions', the one owner.)
    object_mass: float | None = ObjectOptions.mass
    object_density: float = ObjectOptions.density
    object_friction: float = ObjectOptions.friction
    object_file_scale: float = ObjectOptions.scale
    object_rest: str = ObjectOptions.rest
    object_axis: str = ObjectOptions.axis

    def __post_init__(self) -> None:
        self._check_object()
        if self.contacts not in FINGER_GROUPS:
            raise ValueError(f"contacts must be 2 or 3, got {self.contacts!r}")
        # A name, or a reference to a law of one's own kept with a file's absolute path.
        object.__setattr__(self, "law", LAW_SPECS.canonical(self.law))
        if not isinstance(self.law_params, dict):
            raise ValueError(f"law_params must be a dict, got {self.law_params!r}")
        check_law_params(self.law, self.law_params)
        if self.curvature not in CURVATURE_SOURCES:
            raise ValueError(
                f"curvature must be one of {', '.join(CURVATURE_SOURCES)}, got {self.curvature!r}"
            )
        if not 0.0 <= self.balance_low < self.balance_high:
            raise ValueError(
                f"need 0 <= balance_low < balance_high, got {self.balance_low!r}, "
                f"{self.balance_high!r}"
            )
        if self.force_loop not in FORCE_LOOPS:
            raise ValueError(
                f"force_loop must be one of {', '.join(FORCE_LOOPS)}, got {self.force_loop!r}"
            )
        for name in (
            "admittance_weight",
            "arm_normal_weight",
        ):
            value = getattr(self, name)
            if value is None:
                continue
            if not (isinstance(value, int | float) and np.isfinite(value) and value >= 0):
                raise ValueError(f"{name} must be a finite number >= 0, got {value!r}")
        if self.reapproach_delay is not None and not (
            isinstance(self.reapproach_delay, int)
            and not isinstance(self.reapproach_delay, bool)
            and self.reapproach_delay >= 0
        ):
            raise ValueError(
                f"reapproach_delay must be an integer >= 0, got {self.reapproach_delay!r}"
            )
        if self.pad_solimp is not None:
            solimp = tuple(self.pad_solimp)
            if not (
                len(solimp) == 3
                and all(isinstance(v, int | float) and np.isfinite(v) for v in solimp)
                and 0.0 < solimp[0] <= solimp[1] < 1.0
                and solimp[2] > 0.0
            ):
                raise ValueError(
                    "pad_solimp must be (dmin, dmax, width) with 0 < dmin <= dmax < 1 and "
                    f"width > 0, got {self.pad_solimp!r}"
                )
            object.__setattr__(self, "pad_solimp", tuple(float(v) for v in solimp))
        if self.servo_lead is not None and self.servo_lead not in SERVO_LEADS:
            raise ValueError(
                f"servo_lead must be one of {', '.join(SERVO_LEADS)}, got {self.servo_lead!r}"
            )
        for name in (
            "control_hz",
            "force_setpoint",
            "min_force_setpoint",
            "speed_gain",
            "speed_cap",
        ):
            value = getattr(self, name)
            if value is None and name == "min_force_setpoint":
                continue
            if not np.isfinite(value) or value <= 0:
                raise ValueError(f"{name} must be a positive number, got {value!r}")
        substeps(self.control_hz)  # the rate must divide the physics step
        if self.max_ticks <= 0:
            raise ValueError(f"max_ticks must be positive, got {self.max_ticks!r}")
        if self.lost_ticks is not None and not (
            isinstance(self.lost_ticks, int)
            and not isinstance(self.lost_ticks, bool)
            and self.lost_ticks >= 0
        ):
            raise ValueError(f"lost_ticks must be an integer >= 0, got {self.lost_ticks!r}")
        if not 0.0 <= self.avoidance_distance < self.avoidance_detection:
            raise ValueError("need 0 <= avoidance_distance < avoidance_detection")
        if not 0.0 <= self.support_pad_distance < self.avoidance_detection:
            raise ValueError("need 0 <= support_pad_distance < avoidance_detection")
        if not 0.0 < self.avoidance_gain <= 1.0:
            raise ValueError(f"avoidance_gain must be in (0, 1], got {self.avoidance_gain!r}")
        if not (isinstance(self.regrasps, int) and not isinstance(self.regrasps, bool)) or (
            self.regrasps < 0
        ):
            raise ValueError(f"regrasps must be a whole number >= 0, got {self.regrasps!r}")
        self._check_perturbations()

    def force_loop_settings(self) -> ForceLoop:
        """The force loop's settings: each of :class:`ForceLoop`'s fields as given, or the
        preset's of :attr:`force_loop` ("auto": "scheduled" free, "paper" held) where None."""
        name = self.force_loop
        if name == "auto":
            name = "paper" if self.hold_object else "scheduled"
        preset = FORCE_LOOP_PRESETS[name]
        given = {
            "min_force_setpoint": self.min_force_setpoint,
            "admittance_weight": self.admittance_weight,
            "arm_normal_weight": self.arm_normal_weight,
            "servo_lead": self.servo_lead,
            "reapproach_delay": self.reapproach_delay,
            "lost_ticks": self.lost_ticks,
        }
        values = {
            key: (value if value is not None else getattr(preset, key))
            for key, value in given.items()
        }
        if values["min_force_setpoint"] is None:  # the paper's: no schedule
            values["min_force_setpoint"] = self.force_setpoint
        return ForceLoop(name=name, **values)

    def object_options(self) -> ObjectOptions:
        """The ``object_*`` fields as :class:`graspsim.user_objects.ObjectOptions`."""
        return ObjectOptions(
            mass=self.object_mass,
            density=self.object_density,
            friction=self.object_friction,
            scale=self.object_file_scale,
            rest=self.object_rest,
            axis=self.object_axis,
        )

    def _check_object(self) -> None:
        """ValueError unless the object (and a file object's make) is one; a mesh or MJCF
        object has no analytic curvature for a law that needs it."""
        if not isinstance(self.object, str):
            raise ValueError(f"object must be a name or a file path, got {self.object!r}")
        options = self.object_options()
        if not is_object_path(self.object) and options.non_default():
            raise ValueError(
                f"object {self.object!r} is built in: the object_* fields "
                f"({', '.join(options.non_default())}) are for a mesh given by its path"
            )
        spec = object_spec(scene_object(self))
        if not spec.analytic and (self.object_scale, self.mass_scale) != (1.0, 1.0):
            raise ValueError(
                f"object_scale and mass_scale vary the paper's objects; for {self.object!r} give "
                "object_file_scale and object_mass"
            )
        if not spec.analytic and self.curvature == "oracle" and LAW_SPECS[self.law].needs_curvature:
            raise ValueError(
                f"curvature oracle: {self.object!r} has no analytic shape operator (a mesh or "
                f"MJCF object); the {self.law} law needs curvature estimated"
            )

    def _check_perturbations(self) -> None:
        """ValueError unless the perturbation fields (the robustness sweep's) are in range."""
        if not (isinstance(self.state_jitter, int | float) and np.isfinite(self.state_jitter)):
            raise ValueError(f"state_jitter must be a finite number, got {self.state_jitter!r}")
        for name in ("noise_scale", "bias_drift"):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and np.isfinite(value) and value >= 0):
                raise ValueError(f"{name} must be a finite number >= 0, got {value!r}")
        if not (isinstance(self.dropout, int | float) and 0.0 <= self.dropout < 1.0):
            raise ValueError(f"dropout must be a share in [0, 1), got {self.dropout!r}")
        scales = ["object_scale", "mass_scale"] + ([] if self.friction is None else ["friction"])
        for name in scales:
            value = getattr(self, name)
            if not (isinstance(value, int | float) and np.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be a finite number > 0, got {value!r}")
        if (self.object_scale, self.mass_scale) != (1.0, 1.0) and is_variant(self.object):
            raise ValueError(
                f"object {self.object!r} is already a variant: give the base object and "
                "object_scale / mass_scale"
            )
