"""Laws of one's own (issue 34): ``--law module:NAME`` and ``--law path/to/file.py:NAME`` on the
commands and in ``TrialConfig(law=...)``, laws an installed package registers through the
``graspsim.laws`` entry points, the checks before the first trial (one line, exit 2, nothing
written), the ``error`` outcome of a law that raises in a trial while the batch goes on, the
file's source shipped to a worker that lacks the file, and the law's reference in the records
and ``run.json`` that ``--resume`` and ``trial --from`` run again. (The worked example of
docs/usage.md runs in tests/test_demo_and_compare_laws.py, on Ray in tests/test_ray_executor.py.)
"""

from __future__ import annotations

import json
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from controllers import LAW_SPECS, LAWS, Contacts, LawSpec, force_law
from controllers.registry import (
    ENTRY_POINT_GROUP,
    LawError,
    LawRaised,
    UnknownLaw,
    check_contacts,
    guarded,
    velocity_problem,
)
from experiments import robustness, towel_roll
from experiments import trial as trial_command
from graspsim.batch.records import RECORDS, read_records, run_one
from graspsim.trial import OUTCOMES, Outcome, TrialConfig

ROOT = Path(__file__).resolve().parents[1]

#: A file of laws, good and bad, as a researcher would write them.
LAWS_SOURCE = '''
import numpy as np

from controllers import LawSpec, force_law

ARMED = False
NOT_A_LAW = 3


def gentle(contacts, *, gain: float = 0.5, escape: bool = True):
    """Eq. 3 at a constant gain."""
    return gain * force_law(contacts, escape=escape)


def raises_when_armed(contacts):
    if ARMED:
        raise ZeroDivisionError("the law gave up")
    return force_law(contacts)


def wrong_shape(contacts):
    return np.zeros(3)


def not_finite(contacts):
    return np.full(contacts.positions.shape, np.nan)


def along_normals(contacts):
    return contacts.normals.copy()


def raises(contacts):
    raise RuntimeError("boom")


def two_positional(contacts, other):
    return force_law(contacts)


def no_contacts():
    return None


def needs_gain(contacts, *, gain):
    return gain * force_law(contacts)


SPEC = LawSpec("gentle_force", "eq. 3, gain 0.5", gentle)
'''


@pytest.fixture(scope="module")
def laws_file(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("mylaws") / "mylaws.py"
    path.write_text(LAWS_SOURCE)
    return path


def _one_error_line(capsys) -> str:
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    return err[0]


# -- resolving -------------------------------------------------------------------------------


def test_a_file_law_resolves_to_its_spec_and_a_function_gets_one(laws_file, tmp_path):
    spec = LAW_SPECS[f"{laws_file}:SPEC"]
    assert (spec.name, spec.equation) == ("gentle_force", "eq. 3, gain 0.5")
    plain = LAW_SPECS[f"{laws_file}:gentle"]
    assert plain.name == "gentle" and not plain.needs_curvature and not plain.closed_loop_params
    contacts = check_contacts()[0]
    np.testing.assert_allclose(plain.law(contacts), 0.5 * force_law(contacts))
    assert LAWS[f"{laws_file}:gentle"] is plain.law
    # The paper's laws still come first, by name; a reference is not one of the keys.
    assert list(LAW_SPECS)[:5] == [
        "force",
        "moment",
        "null_space",
        "switching",
        "approx_null_space",
    ]
    assert f"{laws_file}:SPEC" in LAW_SPECS and f"{laws_file}:nope" not in LAW_SPECS


def test_a_file_reference_is_kept_with_its_absolute_path(laws_file, monkeypatch):
    monkeypatch.chdir(laws_file.parent)
    config = TrialConfig(law="mylaws.py:SPEC")
    assert config.law == f"{laws_file}:SPEC"
    assert TrialConfig(law=config.law) == config  # idempotent: run.json's value loads again
    assert TrialConfig(law="force").law == "force"


def test_a_module_law(tmp_path, monkeypatch):
    (tmp_path / "my_module_law.py").write_text(LAWS_SOURCE)
    monkeypatch.syspath_prepend(str(tmp_path))
    config = TrialConfig(law="my_module_law:gentle", law_params={"gain": 0.3})
    assert config.law == "my_module_law:gentle"
    assert LAW_SPECS[config.law].law.__module__ == "my_module_law"


@pytest.fixture
def installed_package(tmp_path, monkeypatch):
    """A package that registers a law through the entry points, as ``pip install`` leaves it."""
    (tmp_path / "demo_laws.py").write_text(LAWS_SOURCE)
    info = tmp_path / "demo_laws-0.1.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: demo-laws\nVersion: 0.1\n")
    (info / "entry_points.txt").write_text(
        f"[{ENTRY_POINT_GROUP}]\ngentle_force = demo_laws:SPEC\nforce = demo_laws:gentle\n"
        "broken = demo_laws_missing:SPEC\n"
    )
    monkeypatch.syspath_prepend(str(tmp_path))
    LAW_SPECS.refresh()
    yield tmp_path
    monkeypatch.undo()
    LAW_SPECS.refresh()


def test_an_installed_law_is_named_and_offered_in_help(installed_package, capsys):
    assert LAW_SPECS.installed() == {
        "broken": "demo_laws_missing:SPEC",
        "gentle_force": "demo_laws:SPEC",
    }  # "force" stays the paper's law
    assert LAW_SPECS["force"].equation == "eq. 3"
    assert "gentle_force" in LAW_SPECS.names() and "gentle_force" in LAWS
    assert TrialConfig(law="gentle_force").law == "gentle_force"
    assert LAW_SPECS.label("gentle_force") == "gentle_force"
    help_text = " ".join(towel_roll.build_parser().format_help().split())
    assert "installed: broken, gentle_force" in help_text
    with pytest.raises(SystemExit):
        towel_roll.main(["--law", "broken", "--out", str(installed_package / "out")])
    line = _one_error_line(capsys)
    assert "entry point demo_laws_missing:SPEC" in line and "No module named" in line
    assert not (installed_package / "out").exists()


def test_without_the_package_its_name_is_unknown():
    with pytest.raises(UnknownLaw, match="unknown law 'gentle_force'"):
        LAW_SPECS["gentle_force"]
    with pytest.raises(KeyError):  # a Mapping's KeyError too
        LAW_SPECS["gentle_force"]


# -- the checks before the first trial -------------------------------------------------------

BAD_LAWS = [
    ("missing.py:law", ["no such file", "missing.py"]),
    ("no_such_module_xyz:law", ["cannot import no_such_module_xyz", "No module named"]),
    ("{dir}/importerr.py:law", ["cannot import", "No module named 'not_a_module_xyz'"]),
    ("{dir}/syntax.py:law", ["cannot import", "SyntaxError", "syntax.py:1"]),
    ("{file}:nope", ["has no 'nope'", "it defines", "gentle"]),
    ("{file}:NOT_A_LAW", ["is of type int, not a law"]),
    ("{file}:no_contacts", ["no_contacts: law() cannot be called as law(contacts)"]),
    ("{file}:two_positional", ["the two_positional", "law needs other (no default)"]),
    ("{file}:wrong_shape", ["returns shape (3,) for 2 contacts, not (2, 3)"]),
    ("{file}:not_finite", ["non-finite velocities"]),
    ("{file}:along_normals", ["not tangent to the contacts"]),
    ("{file}:raises", ["raises RuntimeError: boom (mylaws.py:", "test contacts"]),
    ("{file}:needs_gain", ["needs gain (no default)"]),
    ("{file}:bad name", ["a reference is MODULE:NAME or PATH.py:NAME"]),
]


@pytest.mark.parametrize(("law", "words"), BAD_LAWS, ids=[law for law, _ in BAD_LAWS])
def test_a_bad_law_is_one_error_line_and_nothing_is_written(laws_file, law, words, capsys):
    folder = laws_file.parent
    (folder / "importerr.py").write_text("import not_a_module_xyz\n")
    (folder / "syntax.py").write_text("def law(contacts:\n")
    out = folder / "out"
    law = law.format(file=laws_file, dir=folder)
    with pytest.raises(SystemExit) as exit_info:
        towel_roll.main(["--trials", "1", "--max-ticks", "5", "--law", law, "--out", str(out)])
    assert exit_info.value.code == 2
    line = _one_error_line(capsys)
    for word in words:
        assert word in line, line
    assert not out.exists()
    # TrialConfig refuses it as the command does.
    with pytest.raises(ValueError):
        TrialConfig(law=law)


@pytest.mark.parametrize(
    ("params", "words"),
    [
        ('{"gian": 2}', ["the gentle_force", "law takes gain, escape, not 'gian'"]),
        ('{"gain": true}', ["gain of the gentle_force", "must be like its default 0.5"]),
        ('{"escape": 1}', ["escape of the gentle_force"]),
    ],
)
def test_law_params_must_match_the_law_s_signature(laws_file, params, words, capsys, tmp_path):
    argv = ["--law", f"{laws_file}:SPEC", "--set", f"law_params={params}"]
    with pytest.raises(SystemExit) as exit_info:
        towel_roll.main([*argv, "--out", str(tmp_path / "out")])
    assert exit_info.value.code == 2
    line = _one_error_line(capsys)
    for word in words:
        assert word in line, line
    assert not (tmp_path / "out").exists()
    config = TrialConfig(law=f"{laws_file}:SPEC", law_params={"gain": 2.0})
    assert config.law_params == {"gain": 2.0}


def test_robustness_checks_the_law_before_running(laws_file, capsys, tmp_path):
    argv = ["--law", f"{laws_file}:wrong_shape", "--trials", "1", "--out", str(tmp_path / "o")]
    with pytest.raises(SystemExit) as exit_info:
        robustness.main(argv)
    assert exit_info.value.code == 2
    assert "returns shape (3,)" in _one_error_line(capsys)
    assert not (tmp_path / "o").exists()


def test_a_bad_law_is_refused_within_5_s_from_a_fresh_process(laws_file, tmp_path):
    start = time.perf_counter()
    law = f"{laws_file}:along_normals"
    result = subprocess.run(
        [sys.executable, "-m", "experiments.trial", "--law", law, "--out", str(tmp_path / "r")],
        capture_output=True,
        text=True,
        cwd=ROOT,
        timeout=60,
    )
    wall = time.perf_counter() - start
    assert result.returncode == 2 and result.stdout == ""
    assert len(result.stderr.strip().splitlines()) == 1 and "not tangent" in result.stderr
    assert wall < 5.0, wall
    assert not (tmp_path / "r").exists()


def test_the_paper_s_laws_pass_the_checks():
    for name in LAW_SPECS.builtin:
        spec = LAW_SPECS[name]
        for batch in (False, True):
            for contacts in check_contacts(spec.needs_curvature, batch):
                assert velocity_problem(spec.law(contacts), contacts) is None, name


# -- during a trial ---------------------------------------------------------------------------


def test_the_guard_turns_what_a_law_raises_into_law_raised():
    contacts = check_contacts()[0]

    def flaky(c: Contacts, *, gain: float = 1.0) -> np.ndarray:
        raise np.linalg.LinAlgError("singular")

    spec = guarded(LawSpec("flaky", "-", flaky))
    with pytest.raises(LawRaised, match=r"the flaky law raised LinAlgError: singular \(") as info:
        spec.law(contacts)
    assert info.value.calls == 1
    # A law of one's own is held to finite (k, 3) velocities on every call.
    odd = guarded(LawSpec("odd", "-", lambda c: [[0.0] * 3]), check_output=True)
    with pytest.raises(LawRaised, match="returns shape"):
        odd.law(contacts)
    listed = guarded(LawSpec("listed", "-", lambda c: force_law(c).tolist()), check_output=True)
    assert isinstance(listed.law(contacts), np.ndarray)


def test_a_law_that_raises_ends_the_trial_with_outcome_error(laws_file, tmp_path):
    assert Outcome.ERROR == "error" and OUTCOMES[-1] == "error"
    law = f"{laws_file}:raises_when_armed"
    config = TrialConfig(law=law, max_ticks=40)  # checked (and the check cached) unarmed
    module_globals = LAW_SPECS[law].law.__globals__
    module_globals["ARMED"] = True
    try:
        record = run_one(config, 0)
        # The batch goes on: both trials recorded, the summary counts them.
        out = tmp_path / "run"
        argv = ["--trials", "2", "--workers", "2", "--max-ticks", "40", "--quiet"]
        assert towel_roll.main([*argv, "--law", law, "--out", str(out)]) == 0
    finally:
        module_globals["ARMED"] = False
    assert record["outcome"] == "error" and record["law"] == law
    assert record["reason"].startswith(
        "the raises_when_armed law raised ZeroDivisionError: the law gave up (mylaws.py:"
    )
    assert record["ticks"] >= 1 and record["orientation_final"] is not None
    records = read_records(out / RECORDS)
    assert sorted(r["seed"] for r in records) == [0, 1]
    assert {r["outcome"] for r in records} == {"error"}
    summary = json.loads((out / "summary.json").read_text())
    assert summary["outcomes"]["error"] == 2 and summary["law"] == law


def test_a_worker_that_cannot_load_the_law_records_an_error(tmp_path):
    path = tmp_path / "gone.py"
    path.write_text(LAWS_SOURCE)
    config = TrialConfig(law=f"{path}:gentle", max_ticks=5)
    # What a worker on another machine meets: the law not loaded yet, the file absent.
    path.unlink()
    LAW_SPECS.forget(config.law)
    record = run_one(config, 0)
    assert record["outcome"] == "error" and "no such file" in record["reason"]


def test_a_shipped_source_loads_where_the_file_is_absent(tmp_path):
    path = tmp_path / "shipped.py"
    path.write_text(LAWS_SOURCE)
    law = f"{path}:SPEC"
    shipment = LAW_SPECS.shipment(law)
    assert shipment == {str(path): LAWS_SOURCE}
    assert LAW_SPECS.shipment("force") == {}
    path.unlink()
    LAW_SPECS.forget(law)
    LAW_SPECS.receive(shipment)
    assert LAW_SPECS[law].name == "gentle_force"
    # A changed source replaces the law loaded from the one before.
    changed = LAWS_SOURCE.replace('"gentle_force"', '"gentler_force"')
    LAW_SPECS.receive({str(path): changed})
    assert LAW_SPECS[law].name == "gentler_force"


# -- the record, run.json, --resume and trial --from -----------------------------------------


def test_resume_and_trial_from_run_the_same_law_again(laws_file, tmp_path, monkeypatch, capsys):
    (tmp_path / "here").mkdir()
    monkeypatch.chdir(tmp_path / "here")
    (tmp_path / "here" / "law.py").write_text(LAWS_SOURCE)
    out = tmp_path / "run"
    argv = ["--trials", "1", "--workers", "1", "--max-ticks", "20", "--quiet", "--out", str(out)]
    assert towel_roll.main([*argv, "--law", "law.py:SPEC"]) == 0
    reference = f"{tmp_path / 'here' / 'law.py'}:SPEC"
    assert json.loads((out / "run.json").read_text())["config"]["law"] == reference
    assert read_records(out / RECORDS)[0]["law"] == reference
    capsys.readouterr()
    # From another folder: the absolute reference resumes the run, trial --from re-runs it.
    monkeypatch.chdir(tmp_path)
    resume = [*argv[:1], "2", *argv[2:], "--resume", "--law", reference]
    assert towel_roll.main(resume) == 0
    assert [r["seed"] for r in read_records(out / RECORDS)] == [0, 1]
    capsys.readouterr()
    assert trial_command.main(["--from", str(out), "--seed", "1"]) == 0
    assert "matches the stored record of seed 1" in capsys.readouterr().out
    # Another law is another configuration.
    with pytest.raises(SystemExit):
        towel_roll.main([*resume, "--law", f"{laws_file}:SPEC"])
    assert "different configuration (law)" in _one_error_line(capsys)


def test_the_default_folder_is_named_by_the_law_s_spec(laws_file):
    from graspsim.batch.experiment import experiment_name

    assert experiment_name(TrialConfig(law=f"{laws_file}:SPEC")) == "towel_roll_2_gentle_force"
    assert experiment_name(TrialConfig(law=f"{laws_file}:gentle")) == "towel_roll_2_gentle"
    assert experiment_name(TrialConfig(law="force")) == "towel_roll_2_force"


def test_law_error_is_a_value_error_of_one_line():
    error = LawError("first\nsecond   third")
    assert isinstance(error, ValueError) and str(error) == "first second third"
    assert str(UnknownLaw("unknown law 'x'")) == "unknown law 'x'"  # not KeyError's repr
