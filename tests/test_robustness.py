"""The robustness sweep (graspsim/batch/sweep.py, the command experiments/robustness.py) and the
perturbations it sets (TrialConfig noise_scale, bias_drift, dropout, friction, object_scale,
mass_scale)."""

from __future__ import annotations

import csv
import json
import math

import mujoco
import numpy as np
import pytest

from experiments import robustness as robustness_command
from graspsim.batch import sweep as robustness
from graspsim.contact_sensing import ContactSensor
from graspsim.load_cell_noise import LoadCellNoise, PerturbedLoadCellNoise
from graspsim.load_cells import raw_readings
from graspsim.model_files import object_spec, variant_name
from graspsim.oracle_curvature import oracle_shape_operators
from graspsim.scene import SceneConfig, build_scene, pad_friction, pad_impedance
from graspsim.trial import TrialConfig, TrialObserver, run_trial, scene_for
from graspsim.trial.run import robot_config

RAW = np.arange(18, dtype=float).reshape(3, 6) * 0.01


# -- the load cells ---------------------------------------------------------------------------


def test_default_perturbation_is_the_plain_noise() -> None:
    """Scale 1, no drift, no dropout: the same numbers as the trial's own cells, bit for bit."""
    plain = LoadCellNoise(np.random.default_rng(4))
    wrapped = PerturbedLoadCellNoise(LoadCellNoise(np.random.default_rng(4)))
    for _ in range(5):
        np.testing.assert_array_equal(wrapped.corrupt(RAW), plain.corrupt(RAW))


def test_noise_scale_zero_gives_noise_free_readings() -> None:
    scene = scene_for("towel_roll")
    scene.reset()
    noise = PerturbedLoadCellNoise(LoadCellNoise(np.random.default_rng(1)), noise_scale=0.0)
    sensor = ContactSensor(scene.model, scene.robot, noise)
    np.testing.assert_array_equal(sensor.raw(scene.data), raw_readings(scene.data, scene.robot))
    noisy = ContactSensor(scene.model, scene.robot, LoadCellNoise(np.random.default_rng(1)))
    assert np.abs(noisy.raw(scene.data) - raw_readings(scene.data, scene.robot)).max() > 1e-3


def test_noise_scale_scales_noise_and_offset() -> None:
    plain = LoadCellNoise(np.random.default_rng(2))
    scaled = PerturbedLoadCellNoise(LoadCellNoise(np.random.default_rng(2)), noise_scale=3.0)
    np.testing.assert_allclose(scaled.bias, 3.0 * plain.bias)
    np.testing.assert_allclose(scaled.corrupt(RAW) - RAW, 3.0 * (plain.corrupt(RAW) - RAW))


def test_bias_drift_grows_linearly_with_the_clock() -> None:
    clock = {"t": 0.0}
    ideal = LoadCellNoise(np.random.default_rng(0), enabled=False)
    drift = PerturbedLoadCellNoise(
        ideal, bias_drift=0.01, clock=lambda: clock["t"], fault_rng=np.random.default_rng(3)
    )
    np.testing.assert_array_equal(drift.corrupt(RAW), RAW)
    clock["t"] = 10.0
    offset = drift.corrupt(RAW) - RAW
    np.testing.assert_allclose(np.linalg.norm(offset[:, :3], axis=1), 0.1)  # 0.01 N/s for 10 s
    np.testing.assert_allclose(np.linalg.norm(offset[:, 3:], axis=1), 0.001)  # times 0.01 m
    clock["t"] = 20.0
    np.testing.assert_allclose(drift.corrupt(RAW) - RAW, 2 * offset)
    with pytest.raises(ValueError, match="clock"):
        PerturbedLoadCellNoise(ideal, bias_drift=0.01)


def test_dropout_drops_the_stated_share_and_repeats_the_last_reading() -> None:
    noise = PerturbedLoadCellNoise(
        LoadCellNoise(np.random.default_rng(5)), dropout=0.2, fault_rng=np.random.default_rng(6)
    )
    readings = np.array([noise.corrupt(RAW) for _ in range(2001)])
    # With noise on, a fresh reading never equals the previous one: equal rows are the dropped.
    repeated = np.all(readings[1:] == readings[:-1], axis=2)
    share = repeated.mean()
    assert abs(share - 0.2) < 0.02  # 6000 cell readings: 3 sigma is 0.016
    assert repeated.sum() == noise.dropped
    # The first reading is always delivered (there is no earlier one to repeat).
    for seed in range(20):
        lossy = PerturbedLoadCellNoise(
            LoadCellNoise(np.random.default_rng(5)),
            dropout=0.9,
            fault_rng=np.random.default_rng(seed),
        )
        fresh = LoadCellNoise(np.random.default_rng(5)).corrupt(RAW)
        np.testing.assert_array_equal(lossy.corrupt(RAW), fresh)


# -- the model and the vision model ---------------------------------------------------------------


def test_object_scale_scales_the_model_and_the_vision_model() -> None:
    config = robot_config(TrialConfig(object_scale=1.3, mass_scale=0.7))
    assert config.object == variant_name("towel_roll", 1.3, 0.7)
    base = scene_for("towel_roll")
    scene = scene_for(config.object)
    body, geom = scene.object_body, scene.object_geoms[0]
    # The simulated object: 1.3 times as wide, as tall, 0.7 times as heavy.
    np.testing.assert_allclose(scene.model.geom_size[geom], [0.065, 0.065, 0.1])
    np.testing.assert_allclose(scene.model.body_mass[body], 0.7 * base.model.body_mass[body])
    # The pre-grasp planner's model (placement hands it object_spec of the robot's object).
    assert object_spec(config.object).radius == pytest.approx(0.065)
    assert object_spec(config.object).half_height == object_spec("towel_roll").half_height
    # What the robot's rays and distance queries see: the surface 6.5 cm from the axis (the ray
    # meets the mesh at one of its vertices).
    centre = scene.data.xpos[body]
    objects = np.array([1, 0, 0, 0, 0, 0], dtype=np.uint8)  # group 0: the objects
    start, direction = centre - np.array([0.5, 0.0, 0.0]), np.array([1.0, 0.0, 0.0])
    hit = mujoco.mj_ray(
        scene.model, scene.data, start, direction, objects, 1, -1, np.zeros(1, np.int32)
    )
    assert hit == pytest.approx(0.5 - 0.065, abs=1e-3)
    # The oracle curvature of the side: 1 / 6.5 cm.
    point = centre + np.array([0.065, 0.0, 0.0])
    shape = oracle_shape_operators(scene, point[None], np.array([[1.0, 0.0, 0.0]]))
    assert np.linalg.eigvalsh(shape[0]).max() == pytest.approx(1 / 0.065, rel=1e-6)


def test_object_variant_keeps_every_other_object_size() -> None:
    plain = build_scene(SceneConfig(object="squirt_bottle"))
    wide = build_scene(SceneConfig(object=variant_name("squirt_bottle", radius_scale=0.7)))
    np.testing.assert_allclose(
        wide.model.geom_size[wide.object_geoms][:, 0],
        0.7 * plain.model.geom_size[plain.object_geoms][:, 0],
    )
    np.testing.assert_array_equal(
        wide.model.body_mass[wide.object_body], plain.model.body_mass[plain.object_body]
    )


def test_pad_friction_sets_and_restores_the_pads_mu() -> None:
    scene = scene_for("towel_roll")
    pads = scene.robot.tip_geoms
    before = scene.model.geom_friction[pads].copy()
    assert np.all(before[:, 0] == 1.0)  # the sweep's default level 1.0 is the model's
    with pad_friction(scene, 0.4):
        np.testing.assert_array_equal(scene.model.geom_friction[pads, 0], 0.4)
        np.testing.assert_array_equal(scene.model.geom_friction[pads, 1:], before[:, 1:])
    np.testing.assert_array_equal(scene.model.geom_friction[pads], before)


def test_pad_impedance_sets_and_restores_the_pads_solimp() -> None:
    scene = scene_for("towel_roll")
    pads = scene.robot.tip_geoms
    before = scene.model.geom_solimp[pads].copy()
    with pad_impedance(scene, (0.6, 0.85, 0.002)):
        np.testing.assert_array_equal(scene.model.geom_solimp[pads, :3], [[0.6, 0.85, 0.002]] * 3)
        np.testing.assert_array_equal(scene.model.geom_solimp[pads, 3:], before[:, 3:])
    np.testing.assert_array_equal(scene.model.geom_solimp[pads], before)
    with pad_impedance(scene, None):
        np.testing.assert_array_equal(scene.model.geom_solimp[pads], before)


def test_a_softer_pad_presses_deeper_for_the_same_force() -> None:
    """A free 12 g sphere with the pads' solref and solimp pressed on a plane by 0.5 N.
    MuJoCo's soft contact balances a force F on a body of mass m at the violation
    r = (1 - d)/d · (F/m) · dmax² τ² ζ² (its regulariser R = (1 - d)/d · 1/m against the
    reference stiffness k = 1/(dmax² τ² ζ²); d = dmax once r exceeds solimp's width). The
    stiff pad (dmax 0.95, the pads' τ = 0.03 s, ζ = 1): 1.78 mm; dmax 0.9: 3.37 mm, a ratio of
    1.90."""

    def depth(solimp: tuple[float, float, float]) -> float:
        scene = scene_for("towel_roll")
        pad = int(scene.robot.tip_geoms[0])
        with pad_impedance(scene, solimp):
            spec = mujoco.MjSpec()
            spec.option.timestep = scene.model.opt.timestep
            body = spec.worldbody.add_body(pos=[0, 0, 0.0125])
            body.add_freejoint()
            body.add_geom(
                type=mujoco.mjtGeom.mjGEOM_SPHERE,
                size=[0.012, 0, 0],
                mass=0.012,
                solref=scene.model.geom_solref[pad],
                solimp=scene.model.geom_solimp[pad],
                priority=1,
            )
        spec.worldbody.add_geom(type=mujoco.mjtGeom.mjGEOM_PLANE, size=[1, 1, 0.1])
        model = spec.compile()
        data = mujoco.MjData(model)
        for _ in range(2000):  # 4 s: settled
            data.xfrc_applied[1, 2] = -(0.5 - 0.012 * 9.81)  # 0.5 N on the plane, weight included
            mujoco.mj_step(model, data)
        return 0.012 - float(data.qpos[2])

    stiff, soft = depth((0.9, 0.95, 0.001)), depth((0.7, 0.9, 0.001))
    assert 1.78e-3 * 0.9 < stiff < 1.78e-3 * 1.15
    assert 1.90 * 0.9 < soft / stiff < 1.90 * 1.15


class _Start(TrialObserver):
    """What the model and the contacts are when control starts."""

    def __init__(self, object_name: str) -> None:
        self.object = object_name

    def control_started(self, model: mujoco.MjModel, data: mujoco.MjData) -> None:
        scene = scene_for(self.object)
        pads = set(scene.robot.tip_geoms.tolist())
        self.pad_mu = model.geom_friction[scene.robot.tip_geoms, 0].copy()
        self.contact_mu = [
            float(data.contact.friction[i, 0])
            for i in range(data.ncon)
            if pads & {int(data.contact.geom[i, 0]), int(data.contact.geom[i, 1])}
        ]
        self.radius = float(model.geom_size[scene.object_geoms[0], 0])


def test_a_trial_runs_on_the_perturbed_model_and_restores_it() -> None:
    config = TrialConfig(friction=0.4, object_scale=0.7, max_ticks=2, validate=False)
    watch = _Start(robot_config(config).object)
    record = run_trial(config, 0, observers=[watch])
    assert record.object == "towel_roll"
    np.testing.assert_array_equal(watch.pad_mu, 0.4)
    assert watch.contact_mu and all(mu == 0.4 for mu in watch.contact_mu)
    assert watch.radius == pytest.approx(0.035)
    pads = scene_for(watch.object).robot.tip_geoms
    np.testing.assert_array_equal(scene_for(watch.object).model.geom_friction[pads, 0], 1.0)


def test_defaults_run_the_robot_on_the_config_itself() -> None:
    config = TrialConfig()
    assert robot_config(config) is config


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("noise_scale", -1.0),
        ("noise_scale", math.inf),
        ("bias_drift", -0.1),
        ("dropout", 1.0),
        ("dropout", -0.05),
        ("friction", 0.0),
        ("object_scale", math.nan),
        ("mass_scale", 0.0),
    ],
)
def test_bad_perturbations_are_refused(field: str, value: float) -> None:
    with pytest.raises(ValueError, match=field):
        TrialConfig(**{field: value})


def test_a_variant_object_takes_no_further_scale() -> None:
    with pytest.raises(ValueError, match="already a variant"):
        TrialConfig(object=variant_name("towel_roll", 1.3), object_scale=1.3)
    with pytest.raises(ValueError, match="bad object variant"):
        TrialConfig(object="towel_roll@radius=-1,mass=1")


# -- the sweep ----------------------------------------------------------------------------------


def test_wilson_interval_against_hand_computed_values() -> None:
    # 8 of 10: the textbook 95 % Wilson interval (0.490, 0.943).
    low, high = robustness.wilson_interval(8, 10)
    assert (low, high) == pytest.approx((0.4902, 0.9433), abs=1e-4)
    # 0 of 2: centre = half = (z²/4) / (1 + z²/2), so (0, 2 z²/4 / (1 + z²/2)) = (0, 0.6576).
    assert robustness.wilson_interval(0, 2) == pytest.approx((0.0, 0.65762), abs=1e-5)
    assert all(math.isnan(v) for v in robustness.wilson_interval(0, 0))
    # None or all: the bound on the share's side is the share itself, exactly.
    for n in range(1, 60):
        assert robustness.wilson_interval(0, n)[0] == 0.0
        assert robustness.wilson_interval(n, n)[1] == 1.0


def test_figure_of_all_and_none_converged(tmp_path) -> None:
    rows = []
    for level, converged in ((0.4, 10), (0.7, 0), (1.0, 7)):
        low, high = robustness.wilson_interval(converged, 10)
        rows.append(
            {"factor": "friction", "level": level, "contacts": 2, "trials": 10,
             "converged_share": converged / 10, "ci_low": low, "ci_high": high}
        )  # fmt: skip
    (path,) = robustness.write_figures(rows, tmp_path, "approx_null_space")
    assert path.name == "robustness_friction.png" and path.stat().st_size > 10_000


def test_rate_factor_keeps_the_time_budgets() -> None:
    fast = robustness.FACTORS["rate"].config(TrialConfig(), 100)
    assert (fast.control_hz, fast.max_ticks, fast.converge_ticks, fast.memory_ticks) == (
        100,
        6000,
        50,
        16,
    )
    assert robustness.FACTORS["rate"].config(TrialConfig(), 50) == TrialConfig()


def test_every_factor_changes_the_config_except_at_its_default() -> None:
    base = TrialConfig()
    for factor in robustness.FACTORS.values():
        for level in factor.levels:
            changed = factor.config(base, level) != base
            assert changed == (level != factor.default), (factor.name, level)


def test_reduced_sweep_writes_the_table_and_the_figure(tmp_path, capsys) -> None:
    out = tmp_path / "robustness"
    argv = ["--factors", "friction", "--contacts", "2", "--trials", "2", "--max-ticks", "3"]
    argv += ["--workers", "2", "--out", str(out), "--quiet"]
    assert robustness_command.main(argv) == 0
    rows = json.loads((out / "robustness.json").read_text())
    with open(out / "robustness.csv") as handle:
        table = list(csv.DictReader(handle))
    # One row per cell (3 levels x 1 contact count), the CSV and the JSON alike.
    assert [(r["factor"], r["level"], r["contacts"]) for r in rows] == [
        ("friction", 0.4, 2),
        ("friction", 0.7, 2),
        ("friction", 1.0, 2),
    ]
    assert [(r["factor"], float(r["level"]), int(r["contacts"])) for r in table] == [
        (r["factor"], r["level"], r["contacts"]) for r in rows
    ]
    assert list(table[0]) == list(robustness.COLUMNS)
    for r, line in zip(rows, table, strict=True):
        assert r["trials"] == 2 and int(line["trials"]) == 2
        assert r["converged"] == 0  # 3 ticks cannot converge (25 are needed)
        assert (r["ci_low"], r["ci_high"]) == pytest.approx((0.0, 0.65762), abs=1e-5)
        assert float(line["ci_high"]) == pytest.approx(r["ci_high"])
        assert sum(r["outcomes"].values()) == 2
        assert len((out / r["folder"] / "trials.jsonl").read_text().splitlines()) == 2
    assert [r["folder"] for r in rows] == ["friction/0.4/2", "friction/0.7/2", "baseline/2"]
    assert [r["default"] for r in rows] == [False, False, True]
    run = json.loads((out / "friction" / "0.4" / "2" / "run.json").read_text())
    assert run["config"]["friction"] == 0.4 and run["config"]["max_ticks"] == 3
    figure = out / "robustness_friction.png"
    assert figure.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and figure.stat().st_size > 10_000
    capsys.readouterr()
    # Resuming runs nothing and writes the same table; a second plain run is refused.
    assert robustness_command.main([*argv, "--resume"]) == 0
    assert json.loads((out / "robustness.json").read_text()) == rows
    with pytest.raises(SystemExit) as stop:
        robustness_command.main(argv)
    assert stop.value.code == 2
    assert len(capsys.readouterr().err.strip().splitlines()) == 1


@pytest.mark.parametrize(
    "argv",
    [["--factors", "nosie"], ["--contacts", "4"], ["--trials", "0"], ["--law", "magic"]],
)
def test_bad_input_is_one_error_line(argv, capsys) -> None:
    with pytest.raises(SystemExit) as stop:
        robustness_command.main(argv)
    assert stop.value.code == 2
    assert len(capsys.readouterr().err.strip().splitlines()) == 1
