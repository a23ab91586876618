"""Every TrialConfig field from the command line (``--set NAME=VALUE``) or a TOML file
(``--config``): typed by the field, unknown names and bad values refused in one line, the
precedence of file, flags and --set, and the effective configuration in run.json that --resume
holds a run to."""

from __future__ import annotations

import dataclasses
import json
from dataclasses import MISSING, fields

import pytest

import graspsim.batch.settings as cli
from experiments import bottles, towel_roll
from experiments import trial as trial_command
from graspsim.batch.settings import config_fields
from graspsim.cli.config_flags import add_config_arguments, config_from_args
from graspsim.cli.parser import OneLineParser
from graspsim.trial import TrialConfig


def _default(f: dataclasses.Field):
    return f.default_factory() if f.default is MISSING else f.default


def _text(value) -> str:
    """A value as a user types it after ``--set NAME=``."""
    if value is None:
        return "none"
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, dict | list | tuple):
        return json.dumps(value)
    return repr(float(value)) if isinstance(value, float) else str(value)


def _toml(value) -> str:
    """A value as TOML (the scalars and flat tables TrialConfig's fields hold)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return json.dumps(value)
    if isinstance(value, dict):
        return "{" + ", ".join(f"{k} = {_toml(v)}" for k, v in value.items()) + "}"
    if isinstance(value, list | tuple):
        return "[" + ", ".join(_toml(v) for v in value) + "]"
    return repr(float(value)) if isinstance(value, float) else repr(value)


def _parser() -> OneLineParser:
    parser = OneLineParser(prog="test")
    add_config_arguments(parser)
    return parser


def _config(argv: list[str], **fixed) -> TrialConfig:
    parser = _parser()
    return config_from_args(parser, parser.parse_args(argv), **fixed)


def _refused(capsys, call) -> str:
    """The one error line of a refused command line (exit code 2)."""
    with pytest.raises(SystemExit) as exit_info:
        call()
    assert exit_info.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "error" in err[0], err
    return err[0]


@pytest.mark.parametrize("f", fields(TrialConfig), ids=lambda f: f.name)
def test_every_field_can_be_set_to_its_default_on_the_command_line(f):
    """Generic over the dataclass: a field added to TrialConfig is settable without code."""
    assert _config(["--set", f"{f.name}={_text(_default(f))}"]) == TrialConfig()


def test_every_field_from_a_toml_file(tmp_path):
    lines = [
        f"{f.name} = {_toml(_default(f))}" for f in fields(TrialConfig) if _default(f) is not None
    ]
    path = tmp_path / "exp.toml"
    path.write_text("\n".join(lines) + "\n")
    assert _config(["--config", str(path)]) == TrialConfig()


def test_values_are_typed_by_the_field(tmp_path):
    config = _config(
        [
            "--set",
            "speed_gain=0.02",
            "--set",
            "force_setpoint=2",  # an integer for a float field
            "--set",
            "max_ticks=40",
            "--set",
            "noise=0",
            "--set",
            "validate=FALSE",
            "--set",
            'law_params={"escape": false}',
            "--set",
            "object=squirt",  # the shared short names
        ]
    )
    assert config.speed_gain == 0.02
    assert config.force_setpoint == 2.0 and isinstance(config.force_setpoint, float)
    assert config.max_ticks == 40 and isinstance(config.max_ticks, int)
    assert config.noise is False and config.validate is False
    assert config.law_params == {"escape": False}
    assert config.object == "squirt_bottle"
    # The last --set of a name wins.
    assert _config(["--set", "speed_gain=0.01", "--set", "speed_gain=0.04"]).speed_gain == 0.04


@pytest.mark.parametrize(
    ("assignment", "words"),
    [
        ("bogus=1", ["unknown TrialConfig field 'bogus'", "speed_gain", "law_params"]),
        ("speed_gain", ["NAME=VALUE"]),
        ("speed_gain=fast", ["speed_gain must be a number"]),
        ("speed_gain=nan", ["finite"]),
        ("force_setpoint=inf", ["finite"]),
        ("max_ticks=2.5", ["max_ticks must be an integer"]),
        ("noise=maybe", ["noise must be true, false, 1 or 0"]),
        ("law_params={bad", ["law_params must be JSON"]),
        ("law_params=[1]", ["law_params must be a dict"]),
        ("hold_object=none", ["hold_object must be true, false, 1 or 0"]),
        # TrialConfig's own checks, as one line
        ("speed_gain=-1", ["speed_gain must be a positive number"]),
        ("contacts=4", ["contacts must be 2 or 3"]),
        ("law=nonsense", ["unknown law 'nonsense'", "MODULE:NAME or PATH.py:NAME"]),
        ("law=/nonexistent/mylaw.py:law", ["no such file /nonexistent/mylaw.py"]),
        ("law=no_such_module_xyz:law", ["cannot import no_such_module_xyz"]),
        ("object=banana", ["banana"]),
        # law_params the law's function does not take, or of the wrong type
        ('law_params={"bogus": 1}', ["the approx_null_space law takes damping, rcond, escape"]),
        ('law_params={"escape": "no"}', ["escape of the approx_null_space law must be like"]),
        ('law_params={"damping": true}', ["damping of the approx_null_space law"]),
    ],
)
def test_bad_assignments_are_one_error_line(assignment, words, capsys):
    line = _refused(capsys, lambda: _config(["--set", assignment]))
    for word in words:
        assert word in line
    if assignment.startswith("bogus"):
        for f in fields(TrialConfig):  # the list of known names, all of them
            assert f.name in line


@pytest.mark.parametrize(
    ("text", "words"),
    [
        ("speed_gain = 0.02\nbogus = 1\n", ["unknown TrialConfig field 'bogus'"]),
        ('speed_gain = "fast"\n', ["speed_gain must be a number"]),
        ("max_ticks = 2.5\n", ["max_ticks must be an integer"]),
        ("noise = 1\n", ["noise must be true or false"]),
        ("speed_gain = \n", ["is not TOML"]),
        ("contacts = 5\n", ["contacts must be 2 or 3"]),
    ],
)
def test_bad_toml_files_are_one_error_line(text, words, tmp_path, capsys):
    path = tmp_path / "exp.toml"
    path.write_text(text)
    line = _refused(capsys, lambda: _config(["--config", str(path)]))
    for word in words:
        assert word in line
    missing = str(tmp_path / "absent.toml")
    assert "cannot read" in _refused(capsys, lambda: _config(["--config", missing]))


@pytest.mark.parametrize("command", [trial_command, towel_roll], ids=["trial", "towel_roll"])
def test_precedence_defaults_file_flags_and_set(command, tmp_path, capsys):
    path = tmp_path / "exp.toml"
    path.write_text('speed_gain = 0.01\nlaw = "switching"\nhold_object = false\nmax_ticks = 7\n')
    parser = command.build_parser()

    def config(*argv: str) -> TrialConfig:
        return config_from_args(parser, parser.parse_args(["--config", str(path), *argv]))

    from_file = config()
    assert (from_file.speed_gain, from_file.law, from_file.hold_object) == (
        0.01,
        "switching",
        False,
    )
    assert from_file.max_ticks == 7  # the --max-ticks default does not override the file
    assert config("--set", "speed_gain=0.02").speed_gain == 0.02  # --set over the file
    assert config("--law", "force").law == "force"  # a flag over the file
    assert config("--max-ticks", "9").max_ticks == 9
    assert config("--law", "force", "--set", "law=force").law == "force"  # agreeing: fine
    line = _refused(capsys, lambda: config("--law", "force", "--set", "law=null_space"))
    assert "contradicts --law" in line
    # Switches: given, they win over the file; not given, the file's value stands.
    assert config("--free-object").hold_object is False
    path.write_text("hold_object = true\navoidance = false\n")
    assert config().hold_object is True and config().avoidance is False
    assert config("--free-object").hold_object is False
    line = _refused(capsys, lambda: config("--free-object", "--set", "hold_object=true"))
    assert "contradicts --free-object" in line
    path.write_text("avoidance = false\n")
    assert config().hold_object is False  # the default: the object stands free
    assert config("--hold-object").hold_object is True
    line = _refused(capsys, lambda: config("--hold-object", "--set", "hold_object=false"))
    assert "contradicts --hold-object" in line
    line = _refused(capsys, lambda: config("--hold-object", "--free-object"))
    assert "not allowed with argument" in line


@pytest.mark.parametrize("command", [trial_command, towel_roll], ids=["trial", "towel_roll"])
def test_curvature_flag_sets_the_field_and_leaves_the_file_alone(command, tmp_path, capsys):
    path = tmp_path / "exp.toml"
    path.write_text('law = "null_space"\ncurvature = "estimated"\n')
    parser = command.build_parser()

    def config(*argv: str) -> TrialConfig:
        return config_from_args(parser, parser.parse_args(list(argv)))

    assert config().curvature == "oracle"
    assert config("--curvature", "estimated").curvature == "estimated"
    assert config("--config", str(path)).curvature == "estimated"  # not given: the file's
    assert config("--config", str(path), "--curvature", "oracle").curvature == "oracle"
    line = _refused(capsys, lambda: config("--curvature", "oracle", "--set", "curvature=estimated"))
    assert "contradicts --curvature" in line


def test_what_a_command_fixes_cannot_be_set_otherwise(capsys):
    parser = towel_roll.build_parser()
    args = parser.parse_args(["--set", "object=squirt_bottle"])
    line = _refused(capsys, lambda: config_from_args(parser, args, object="towel_roll"))
    assert "object is 'towel_roll' in this command" in line
    args = parser.parse_args(["--set", "object=towel_roll", "--contacts", "3"])
    assert config_from_args(parser, args, object="towel_roll").contacts == 3
    # The bottles command takes other fields, contacts included.
    parser = bottles.build_parser()
    args = parser.parse_args(["--object", "squirt", "--set", "contacts=3", "--law", "force"])
    config = config_from_args(parser, args)
    assert (config.object, config.contacts, config.law) == ("squirt_bottle", 3, "force")


def test_a_new_field_needs_no_code(monkeypatch):
    """What another helper adds to TrialConfig works at once (here a subclass stands for it)."""

    @dataclasses.dataclass(frozen=True)
    class Extended(TrialConfig):
        curvature: str = "estimated"
        friction_scale: float | None = None
        samples: int = 3

    monkeypatch.setattr(cli, "TrialConfig", Extended)
    assert set(config_fields()) == {f.name for f in fields(Extended)}
    config = _config(
        ["--set", "curvature=oracle", "--set", "friction_scale=0.5", "--set", "samples=4"]
    )
    assert (config.curvature, config.friction_scale, config.samples) == ("oracle", 0.5, 4)
    assert _config(["--set", "friction_scale=none"]).friction_scale is None


def test_help_of_every_batch_command_names_its_own_output_folder():
    towel = towel_roll.build_parser().format_help()
    bottle = bottles.build_parser().format_help()
    assert "out/towel_roll_2" in towel and "--set" in towel and "--config" in towel
    assert "out/squirt_bottle" in bottle and "out/detergent_bottle" in bottle
    assert "towel_roll_2" not in bottle


def _run(out, *argv: str) -> int:
    base = ["--trials", "1", "--workers", "1", "--max-ticks", "5", "--quiet", "--out", str(out)]
    return towel_roll.main([*base, *argv])


def test_run_json_holds_the_effective_configuration_and_resume_holds_to_it(tmp_path, capsys):
    out = tmp_path / "run"
    assert _run(out, "--set", "speed_gain=0.02", "--set", "noise=false") == 0
    stored = json.loads((out / "run.json").read_text())["config"]
    assert stored["speed_gain"] == 0.02 and stored["noise"] is False
    assert stored["max_ticks"] == 5 and stored["contacts"] == 2
    assert set(stored) == {f.name for f in fields(TrialConfig)}
    records = (out / "trials.jsonl").read_text()
    # A different configuration (here the defaults) is refused, naming what differs.
    line = _refused(capsys, lambda: _run(out, "--resume", "--trials", "2"))
    assert "different configuration" in line and "noise" in line and "speed_gain" in line
    assert (out / "trials.jsonl").read_text() == records
    # The same configuration, from a TOML file this time, continues the run.
    path = tmp_path / "same.toml"
    path.write_text("speed_gain = 0.02\nnoise = false\n")
    assert _run(out, "--resume", "--trials", "2", "--config", str(path)) == 0
    lines = (out / "trials.jsonl").read_text().splitlines()
    assert [json.loads(line)["seed"] for line in lines] == [0, 1]
    assert json.loads((out / "run.json").read_text())["config"] == stored


def test_only_the_configuration_flags_count(capsys):
    """A command's own flag that shares a name (here an overwrite switch ``--force``) sets no
    field; a value flag counts only when given (its default leaves the file's value)."""
    parser = _parser()
    parser.add_argument("--force", action="store_true")
    parser.add_argument("--law", default="force")  # not StoreExplicit: never a configuration flag
    config = config_from_args(parser, parser.parse_args(["--force", "--law", "switching"]))
    assert config == TrialConfig()


def test_trial_config_itself_checks_law_params():
    """A batch built in Python is refused at once, as the command line refuses it, instead of
    recording ``unstable`` trials on their first tick."""
    with pytest.raises(ValueError, match="not 'bogus'"):
        TrialConfig(law_params={"bogus": 1})
    with pytest.raises(ValueError, match="like its default"):
        TrialConfig(law_params={"parallel_tol": "wide"})
    assert TrialConfig(law_params={"parallel_tol": 0.3}).law_params == {"parallel_tol": 0.3}
