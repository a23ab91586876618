"""The one atomic writer (graspsim/files.py), through its public functions: what it writes, and
that a failing write leaves the old file and no temporary one."""

from __future__ import annotations

import os

import pytest

from graspsim import files


def _names(folder) -> list[str]:
    return sorted(path.name for path in folder.iterdir())


def test_bytes_and_text_are_written_whole(tmp_path):
    assert files.write_atomically(tmp_path / "a.bin", b"\x00\x01") == tmp_path / "a.bin"
    files.write_atomically(tmp_path / "b.txt", "grasp ε\n")
    assert (tmp_path / "a.bin").read_bytes() == b"\x00\x01"
    assert (tmp_path / "b.txt").read_bytes() == "grasp ε\n".encode()
    assert _names(tmp_path) == ["a.bin", "b.txt"]


def test_an_existing_file_is_replaced_with_ordinary_permissions(tmp_path):
    path = tmp_path / "summary.json"
    path.write_text("old\n")
    files.write_json(path, {"rate": 0.5, "seeds": [1, 2]})
    assert path.read_text() == '{\n "rate": 0.5,\n "seeds": [\n  1,\n  2\n ]\n}\n'
    umask = os.umask(0)
    os.umask(umask)
    assert path.stat().st_mode & 0o777 == 0o666 & ~umask
    assert _names(tmp_path) == ["summary.json"]


def test_json_refuses_nan_and_writes_nothing(tmp_path):
    with pytest.raises(ValueError):
        files.write_json(tmp_path / "summary.json", {"rate": float("nan")})
    assert _names(tmp_path) == []


def test_the_callback_gets_a_temporary_path_with_the_suffix(tmp_path):
    seen = []

    def write(temporary):
        seen.append(temporary)
        assert temporary.parent == tmp_path and temporary.suffix == ".png"
        assert temporary.name.startswith(".figure.") and temporary.exists()
        temporary.write_bytes(b"png")
        return "done"

    assert files.write_with(tmp_path / "figure.png", write) == "done"
    assert (tmp_path / "figure.png").read_bytes() == b"png"
    assert not seen[0].exists()
    assert _names(tmp_path) == ["figure.png"]


@pytest.mark.parametrize("error", [RuntimeError("encoder failed"), KeyboardInterrupt()])
def test_a_callback_that_raises_leaves_the_old_file_and_no_temporary(tmp_path, error):
    path = tmp_path / "clip.mp4"
    path.write_bytes(b"old")

    def write(temporary):
        temporary.write_bytes(b"half a vid")
        raise error

    with pytest.raises(type(error)):
        files.write_with(path, write)
    assert path.read_bytes() == b"old"
    assert _names(tmp_path) == ["clip.mp4"]


def test_a_failing_rename_names_the_target_and_cleans_up(tmp_path, monkeypatch):
    path = tmp_path / "table.csv"
    path.write_text("old\n")

    def replace(source, target):
        raise OSError(28, os.strerror(28))

    monkeypatch.setattr(files.os, "replace", replace)
    for write in (
        lambda: files.write_atomically(path, "new\n"),
        lambda: files.write_with(path, lambda temporary: temporary.write_text("new\n")),
    ):
        with pytest.raises(OSError) as raised:
            write()
        assert raised.value.errno == 28 and raised.value.filename == str(path)
        assert path.read_text() == "old\n"
        assert _names(tmp_path) == ["table.csv"]


def test_an_oserror_of_the_writer_names_the_target(tmp_path):
    def write(temporary):
        raise PermissionError(13, "Permission denied", str(temporary))

    with pytest.raises(PermissionError) as raised:
        files.write_with(tmp_path / "trace.rrd", write)
    assert raised.value.filename == str(tmp_path / "trace.rrd")
    assert _names(tmp_path) == []


def test_a_missing_folder_is_an_oserror_naming_the_file(tmp_path):
    path = tmp_path / "absent" / "summary.json"
    with pytest.raises(FileNotFoundError) as raised:
        files.write_atomically(path, "{}")
    assert raised.value.filename == str(path)
    assert not (tmp_path / "absent").exists()


def test_writers_of_the_same_file_do_not_share_a_temporary(tmp_path):
    path = tmp_path / "pieces.npz"
    inner = []

    def outer(temporary):
        # A second writer of the same file while the first is still writing (as two
        # processes filling one cache): each has its own temporary, the last rename wins.
        files.write_with(path, lambda other: inner.append(other) or other.write_text("second"))
        assert temporary != inner[0] and temporary.exists()
        temporary.write_text("first")

    files.write_with(path, outer)
    assert path.read_text() == "first"
    assert _names(tmp_path) == ["pieces.npz"]
