"""Trial records on disk (graspsim/batch/records.py) by their behaviour, with the expected bytes,
messages and counts written out by hand: the JSON-ready copy, failure and crash records, one
trial into a record (its faults, trace and snapshots, with the trial and the writers replaced by
fakes), the reader's refusals, and the append-only log (whole lines only, undone writes, the
lock, what a forked child inherits). Written against the one-line bugs mutation testing plants
(issue 33). No trial runs; the file takes about a second.
"""

from __future__ import annotations

import errno
import json
import os
import sys
import types
from pathlib import Path

import numpy as np
import pytest

from controllers.registry import LawError, LawRaised
from graspsim.batch import records as record_files
from graspsim.batch.records import (
    CRASH_REASON,
    RECORDS,
    BatchError,
    RecordLog,
    crash_record,
    failure_record,
    finite,
    is_crash,
    latest,
    read_records,
    run_one,
    trial_outputs,
)
from graspsim.trial import Outcome, TrialConfig, TrialRecord

NAN, INF = float("nan"), float("inf")
ADVICE = "refusing to resume (the file is left as it is: repair or move it)"


def _config(**changes):
    # Explicit hold_object: the test does not depend on the default (changed 2026-12-22).
    return TrialConfig(**({"object": "towel_roll", "contacts": 3, "hold_object": True} | changes))


# -- JSON-ready values and failure records ---------------------------------------------------------


def test_finite_replaces_non_finite_floats_with_none_at_any_depth():
    value = {
        "a": NAN,
        "b": [1.0, INF, (2.0, -INF)],
        "c": np.float64("nan"),
        "d": np.float32(1.5),
        "e": np.int64(3),
        "f": "text",
        "g": None,
        "h": True,
        "i": {"deep": [{"x": -INF, "y": 0.5}]},
    }
    copy = finite(value)
    assert copy == {
        "a": None,
        "b": [1.0, None, [2.0, None]],  # a tuple becomes a list
        "c": None,
        "d": 1.5,
        "e": 3,
        "f": "text",
        "g": None,
        "h": True,
        "i": {"deep": [{"x": None, "y": 0.5}]},
    }
    assert type(copy["e"]) is int and type(copy["d"]) is float  # plain Python numbers
    json.dumps(copy, allow_nan=False)  # strict JSON
    assert value["a"] != value["a"]  # the input is not changed (NaN still)


def test_a_failure_record_has_the_trial_record_schema_and_no_non_finite_values():
    config = _config(avoidance=False)
    record = failure_record(config, 17, "exception ValueError: x", wall_s=1.5)
    schema = TrialRecord.failed(config, 17, "r", 0.0).to_json(with_history=True)
    assert list(record) == list(schema)  # the history included
    assert record["seed"] == 17 and record["outcome"] == "unstable"
    assert record["reason"] == "exception ValueError: x" and record["wall_s"] == 1.5
    assert (record["object"], record["contacts"], record["avoidance"]) == ("towel_roll", 3, False)
    assert record["ticks"] == 0 and record["final_contacts"] == []
    assert record["orientation_initial"] is None and record["eps_f_final"] is None  # NaN -> None
    json.dumps(record, allow_nan=False)
    assert failure_record(config, 1, "law", outcome=Outcome.ERROR)["outcome"] == "error"
    assert failure_record(config, 1, "law")["wall_s"] == 0.0


def test_crash_records_are_recognised_and_nothing_else_is():
    config = _config()
    # The text of logs already on disk: resume must still recognise their crashes.
    assert CRASH_REASON == "the trial's worker process died (crash)"
    plain = crash_record(config, 5)
    assert (plain["seed"], plain["outcome"], plain["reason"]) == (5, "unstable", CRASH_REASON)
    detailed = crash_record(config, 6, "WorkerCrashedError")
    assert detailed["reason"] == "the trial's worker process died (crash): WorkerCrashedError"
    assert is_crash(plain) and is_crash(detailed)
    # An executor's own detail after the prefix is a crash too.
    assert is_crash({"outcome": "unstable", "reason": "the trial's worker process died: SIGKILL"})
    # Not crashes: another outcome, another reason, the phrase not at the start, no reason.
    assert not is_crash({"outcome": "error", "reason": CRASH_REASON})
    assert not is_crash({"outcome": "unstable", "reason": "exception RuntimeError: boom"})
    assert not is_crash({"outcome": "unstable", "reason": f"after {CRASH_REASON}"})
    assert not is_crash({"outcome": "unstable", "reason": None})
    assert not is_crash({"outcome": "unstable"})
    assert not is_crash({})
    assert not is_crash(failure_record(config, 7, "exception X"))


def test_latest_keeps_the_last_record_of_each_seed():
    log = [
        {"seed": 1, "outcome": "unstable", "n": 0},
        {"seed": 2, "outcome": "converged", "n": 1},
        {"seed": 1, "outcome": "converged", "n": 2},
    ]
    by_seed = latest(log)
    assert list(by_seed) == [1, 2]
    assert by_seed[1]["n"] == 2 and by_seed[2]["n"] == 1
    assert latest([]) == {}


def test_trial_outputs_name_the_trace_by_seed(tmp_path):
    assert trial_outputs(7, None, None) == (None, None)
    traces, pictures = tmp_path / "traces", tmp_path / "pictures"
    assert trial_outputs(7, traces, pictures) == (str(traces / "seed_7.rrd"), str(pictures))
    assert trial_outputs(12, str(traces), None) == (str(traces / "seed_12.rrd"), None)
    assert trial_outputs(3, None, pictures) == (None, str(pictures))


# -- one trial into a record ---------------------------------------------------------------------


class _Clock:
    """perf_counter reading 10.0 at the trial's start and 12.5 after it: 2.5 s of wall time."""

    def __init__(self):
        self.readings = iter([10.0, 12.5])

    def perf_counter(self):
        return next(self.readings)


def _raising(error):
    def deeper():
        raise error

    def run_trial(config, seed, observers=()):
        deeper()

    return run_trial


#: The line of the innermost frame's raise (in ``deeper``), which the record's reason names.
RAISE_LINE = _raising.__code__.co_firstlineno + 2


def test_a_trial_that_raises_becomes_an_unstable_record_naming_where(monkeypatch):
    monkeypatch.setattr(record_files, "time", _Clock())
    monkeypatch.setattr(record_files, "run_trial", _raising(ValueError("bad pad")))
    record = run_one(_config(), 4)
    assert record["outcome"] == "unstable" and record["seed"] == 4
    name = Path(__file__).name
    assert record["reason"] == f"exception ValueError: bad pad ({name}:{RAISE_LINE})"
    assert record["wall_s"] == 2.5  # 12.5 - 10.0


@pytest.mark.parametrize("error", [LawError("no such law: x"), LawRaised("the law raised: y", 3)])
def test_a_law_that_cannot_be_used_becomes_an_error_record(monkeypatch, error):
    monkeypatch.setattr(record_files, "time", _Clock())
    monkeypatch.setattr(record_files, "run_trial", _raising(error))
    record = run_one(_config(), 9)
    assert record["seed"] == 9
    assert record["outcome"] == "error" and record["reason"] == str(error)
    assert record["wall_s"] == 2.5


def _fake_trial(calls):
    def run_trial(config, seed, observers=()):
        calls.append(list(observers))
        return TrialRecord.failed(config, seed, "a fake trial", 0.25, Outcome.TIMEOUT)

    return run_trial


def _fake_module(monkeypatch, name, **functions):
    module = types.ModuleType(name)
    for key, function in functions.items():
        setattr(module, key, function)
    monkeypatch.setitem(sys.modules, name, module)


def test_a_trial_becomes_its_json_ready_record_without_trace_or_pictures(monkeypatch):
    calls = []
    monkeypatch.setattr(record_files, "run_trial", _fake_trial(calls))
    config = _config()
    record = run_one(config, 3)
    expected = TrialRecord.failed(config, 3, "a fake trial", 0.25, Outcome.TIMEOUT)
    assert record == finite(expected.to_json(with_history=True))
    assert record["orientation_final"] is None  # NaN -> None
    assert calls == [[]]  # no observers
    assert "trace" not in record and "trace_error" not in record


def test_a_trial_with_a_trace_and_pictures_writes_both(monkeypatch, tmp_path):
    calls, written = [], []
    monkeypatch.setattr(record_files, "run_trial", _fake_trial(calls))
    observer = object()
    _fake_module(
        monkeypatch,
        "graspsim.media.snapshots",
        # as the real one: an observer only when there is a folder for the pictures
        snapshot_observers=lambda folder: [] if folder is None else [observer],
        save_snapshots=lambda observers, result, folder, config: written.append(
            ("pictures", observers, result["seed"], folder, config)
        ),
    )
    _fake_module(
        monkeypatch,
        "graspsim.recording",
        write_trace=lambda record, config, path: written.append(
            ("trace", record.seed, config, path)
        ),
    )
    trace = str(tmp_path / "seed_3.rrd")
    config = _config()
    record = run_one(config, 3, trace=trace, snapshots=str(tmp_path))
    assert calls == [[observer]]  # the trial ran with the snapshot observer
    assert written == [
        ("pictures", [observer], 3, str(tmp_path), config),
        ("trace", 3, config, trace),
    ]
    assert record["trace"] == "seed_3.rrd"  # the file's name, next to the records
    assert "trace_error" not in record


def test_a_trace_that_cannot_be_written_is_the_records_trace_error(monkeypatch, tmp_path):
    monkeypatch.setattr(record_files, "run_trial", _fake_trial([]))

    def write_trace(record, config, path):
        raise OSError(errno.ENOSPC, "No space left on device")

    _fake_module(monkeypatch, "graspsim.recording", write_trace=write_trace)
    record = run_one(_config(), 3, trace=str(tmp_path / "seed_3.rrd"))
    assert record["trace_error"] == "OSError: [Errno 28] No space left on device"
    assert "trace" not in record
    assert record["outcome"] == "timeout"  # the trial's own record, not a failure


# -- reading a log --------------------------------------------------------------------------------


def _line(seed, outcome="converged", **extra):
    return json.dumps({"seed": seed, "outcome": outcome} | extra) + "\n"


def test_read_records_returns_the_logs_records(tmp_path):
    path = tmp_path / RECORDS
    assert RECORDS == "trials.jsonl"
    assert read_records(path) == []  # no log yet
    path.write_text("")
    assert read_records(path) == []
    path.write_text(_line(1, ticks=5) + _line(2, "timeout", reason=None))
    assert read_records(path) == [
        {"seed": 1, "outcome": "converged", "ticks": 5},
        {"seed": 2, "outcome": "timeout", "reason": None},
    ]


def test_a_truncated_log_is_refused_and_left_as_it_is(tmp_path):
    path = tmp_path / RECORDS
    text = _line(1) + '{"seed": 2, "outc'
    path.write_text(text)
    with pytest.raises(BatchError) as error:
        read_records(path)
    # Two lines, the second without its newline.
    assert str(error.value) == f"{path} is truncated (line 2 is incomplete); {ADVICE}"
    assert path.read_text() == text


@pytest.mark.parametrize(
    ("bad", "number"),
    [
        ("not json\n", 2),
        ('{"seed": "3", "outcome": "converged"}\n', 2),  # the seed a string
        ('{"seed": 3, "outcome": 1}\n', 2),  # the outcome not a string
        ('{"seed": 3}\n', 2),  # no outcome
        ('{"outcome": "converged"}\n', 2),  # no seed
        ('[3, "converged"]\n', 2),  # not an object
        ("\n", 2),  # an empty line
    ],
)
def test_a_line_that_is_not_a_record_is_refused_with_its_number(tmp_path, bad, number):
    path = tmp_path / RECORDS
    path.write_text(_line(1) + bad + _line(3))
    with pytest.raises(BatchError) as error:
        read_records(path)
    assert str(error.value) == f"{path} line {number} is not a trial record; {ADVICE}"


def test_a_log_that_cannot_be_read_is_a_batch_error(tmp_path):
    folder = tmp_path / "a_folder"
    folder.mkdir()
    with pytest.raises(BatchError, match=f"^cannot read {folder}: "):
        read_records(folder)
    binary = tmp_path / RECORDS
    binary.write_bytes(b'{"seed": 1, "outcome": "\xff"}\n')  # not UTF-8
    with pytest.raises(BatchError, match=f"^cannot read {binary}: .*utf-8"):
        read_records(binary)


# -- writing a log --------------------------------------------------------------------------------


def test_appended_records_are_whole_lines_and_the_size_follows(tmp_path):
    path = tmp_path / RECORDS
    path.write_text(_line(0))  # a log from an earlier session: appended to, not replaced
    first, second = {"seed": 1, "outcome": "converged", "x": 0.5}, {"seed": 2, "outcome": "timeout"}
    with RecordLog(path) as log:
        assert log.size == len(_line(0))
        log.append(first)
        log.append(second)
        assert log.appended == 2
        expected = _line(0) + json.dumps(first) + "\n" + json.dumps(second) + "\n"
        assert log.size == len(expected.encode())
    assert path.read_text() == expected
    assert read_records(path)[1:] == [first, second]


def test_a_new_log_is_created_with_the_usual_permissions(tmp_path):
    path = tmp_path / RECORDS
    umask = os.umask(0)
    os.umask(umask)
    with RecordLog(path):
        pass
    assert path.stat().st_mode & 0o777 == 0o666 & ~umask  # 0o644 with the usual umask 022


def test_a_record_with_nan_is_refused_before_anything_is_written(tmp_path):
    path = tmp_path / RECORDS
    with RecordLog(path) as log:
        with pytest.raises(ValueError):
            log.append({"seed": 1, "outcome": "converged", "x": NAN})
        assert log.appended == 0 and log.size == 0
    assert path.read_bytes() == b""


def test_short_writes_are_continued_until_the_line_is_whole(tmp_path, monkeypatch):
    sizes = []

    def write(fd, data):
        sizes.append(len(data))
        return os.write(fd, bytes(data[:6]))  # at most 6 bytes a call

    monkeypatch.setattr(record_files, "_write", write)
    path = tmp_path / RECORDS
    record = {"seed": 12, "outcome": "converged"}
    # '{"seed": 12, ' 13 bytes, '"outcome": ' 11, '"converged"}' 12, the newline 1: 37 bytes,
    # written 6 at a time and a last single byte (a write of one byte is progress).
    line = json.dumps(record) + "\n"
    with RecordLog(path) as log:
        log.append(record)
    assert path.read_text() == line
    assert len(line.encode()) == 37
    assert sizes == [37, 31, 25, 19, 13, 7, 1]  # what was left of the line at each call


def test_a_write_that_makes_no_progress_is_undone(tmp_path, monkeypatch):
    path = tmp_path / RECORDS
    with RecordLog(path) as log:
        log.append({"seed": 1, "outcome": "converged"})
        size = log.size

        calls = []

        def write(fd, data):  # five bytes of the line, then no progress
            calls.append(len(data))
            return os.write(fd, bytes(data[:5])) if len(calls) == 1 else 0

        monkeypatch.setattr(record_files, "_write", write)
        with pytest.raises(BatchError) as error:
            log.append({"seed": 2, "outcome": "timeout"})
        assert str(error.value) == (
            f"cannot append to {path}: the write made no progress; the record of seed 2 is not "
            "written, the 1 written before it in this session are kept; make room and continue "
            "with --resume"
        )
        assert path.read_text() == _line(1)  # the five bytes removed again
        assert (log.size, log.appended) == (size, 1)
        # Space again: the next record follows the last whole line.
        monkeypatch.setattr(record_files, "_write", os.write)
        log.append({"seed": 3, "outcome": "converged"})
    assert path.read_text() == _line(1) + _line(3)


def test_a_failing_fsync_is_undone_and_reported_with_its_error(tmp_path, monkeypatch):
    def fsync(fd):
        raise OSError(errno.EIO, os.strerror(errno.EIO))

    monkeypatch.setattr(record_files, "_fsync", fsync)
    path = tmp_path / RECORDS
    path.write_text(_line(0))
    with RecordLog(path) as log:
        with pytest.raises(BatchError) as error:
            log.append({"seed": 4, "outcome": "converged"})
        assert log.appended == 0
    assert str(error.value).startswith(f"cannot append to {path}: Input/output error; ")
    assert "the record of seed 4 is not written, the 0 written before it" in str(error.value)
    assert path.read_text() == _line(0)  # truncated back to the earlier session's line


def test_a_partial_line_that_cannot_be_removed_is_reported(tmp_path, monkeypatch):
    def write(fd, data):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    def ftruncate(fd, length):
        raise OSError(errno.EIO, os.strerror(errno.EIO))

    monkeypatch.setattr(record_files, "_write", write)
    monkeypatch.setattr(os, "ftruncate", ftruncate)
    with RecordLog(tmp_path / RECORDS) as log:
        with pytest.raises(BatchError) as error:
            log.append({"seed": 8, "outcome": "converged"})
    assert str(error.value) == (
        f"cannot append to {tmp_path / RECORDS}: No space left on device; the record of seed 8 "
        "is not written, the 0 written before it in this session are kept; and the partial "
        "line could not be removed (Input/output error): delete the file's last line before "
        "resuming; make room and continue with --resume"
    )


def _open_descriptors() -> int:
    return len(os.listdir("/proc/self/fd"))


@pytest.mark.skipif(not Path("/proc/self/fd").is_dir(), reason="counts descriptors in /proc")
def test_one_log_at_a_time_and_a_refused_one_holds_no_descriptor(tmp_path):
    path = tmp_path / RECORDS
    with RecordLog(path) as log:
        before = _open_descriptors()
        with pytest.raises(BatchError) as error:
            RecordLog(path)
        assert str(error.value) == f"another run is writing to {path}; wait for it"
        assert _open_descriptors() == before
        log.append({"seed": 1, "outcome": "converged"})
    with RecordLog(path) as again:  # the lock went with the first log
        again.append({"seed": 2, "outcome": "converged"})
    assert read_records(path) == [
        {"seed": 1, "outcome": "converged"},
        {"seed": 2, "outcome": "converged"},
    ]


def test_a_log_that_cannot_be_opened_is_a_batch_error(tmp_path):
    path = tmp_path / "no_such_folder" / RECORDS
    with pytest.raises(BatchError) as error:
        RecordLog(path)
    assert str(error.value) == f"cannot write {path}: No such file or directory"


def test_closing_twice_is_harmless_and_closes_the_descriptor(tmp_path):
    log = RecordLog(tmp_path / RECORDS)
    fd = log.fd
    log.close()
    assert log.fd == -1
    with pytest.raises(OSError):
        os.fstat(fd)
    log.close()
    with RecordLog(tmp_path / RECORDS) as log:
        pass
    assert log.fd == -1  # the context closes it


@pytest.mark.skipif(not hasattr(os, "fork"), reason="forks a child")
def test_a_forked_child_closes_its_copy_and_leaves_the_lock_to_its_parent(tmp_path):
    path = tmp_path / RECORDS
    with RecordLog(path) as log:
        pid = os.fork()
        if pid == 0:  # the child: exit 0 only if every expectation holds
            code = 1
            try:
                try:
                    os.fstat(log.fd)
                    code = 2  # the inherited descriptor is still open
                except OSError:
                    log.close()  # a no-op in the child
                    try:
                        RecordLog(path)
                        code = 3  # the lock was not the parent's alone
                    except BatchError:
                        code = 0
            finally:
                os._exit(code)
        _, status = os.waitpid(pid, 0)
        assert os.waitstatus_to_exitcode(status) == 0
        log.append({"seed": 1, "outcome": "converged"})  # the parent's log still works
    assert read_records(path) == [{"seed": 1, "outcome": "converged"}]


@pytest.mark.skipif(not hasattr(os, "fork"), reason="forks a child")
def test_a_forked_child_leaves_a_descriptor_that_took_a_closed_logs_number_open(tmp_path):
    log = RecordLog(tmp_path / RECORDS)
    number = log.fd
    log.close()
    # POSIX gives the lowest free number: the other file gets the closed log's.
    other = os.open(tmp_path / "other", os.O_WRONLY | os.O_CREAT)
    try:
        assert other == number
        pid = os.fork()
        if pid == 0:  # the child: exit 0 only if the other file is still open
            code = 1
            try:
                os.fstat(other)
                code = 0
            except OSError:
                code = 2
            finally:
                os._exit(code)
        _, status = os.waitpid(pid, 0)
        assert os.waitstatus_to_exitcode(status) == 0
    finally:
        os.close(other)
