"""Atomic writes leave either the complete new file or the untouched old one."""

from __future__ import annotations

import errno
import os
import tempfile
from pathlib import Path

import pytest

from formats.atomic import atomic_write, output_folder
from formats.errors import OutputError


def _fail(err: int):
    def raiser(*args, **kwargs):
        raise OSError(err, os.strerror(err))

    return raiser


def test_replaces_the_target_completely(tmp_path):
    target = tmp_path / "gains.yaml"
    target.write_text("old\n")
    atomic_write(target, lambda tmp: tmp.write_text("new\n"))
    assert target.read_text() == "new\n"
    assert list(tmp_path.iterdir()) == [target]


def test_failed_write_keeps_the_old_file_and_leaves_no_temporary(tmp_path):
    target = tmp_path / "gains.yaml"
    target.write_text("old\n")

    def broken(tmp):
        tmp.write_text("half")
        raise OSError(28, "No space left on device")

    with pytest.raises(OutputError, match="No space left"):
        atomic_write(target, broken)
    assert target.read_text() == "old\n"
    assert list(tmp_path.iterdir()) == [target]


def test_missing_folders_are_created(tmp_path):
    target = tmp_path / "a" / "b" / "x.txt"
    atomic_write(target, lambda tmp: tmp.write_text("x\n"))
    assert target.read_text() == "x\n"
    assert sorted(p.name for p in target.parent.iterdir()) == ["x.txt"]


def test_failed_write_removes_the_folders_it_created(tmp_path):
    (tmp_path / "a").mkdir()
    target = tmp_path / "a" / "b" / "c" / "x.txt"
    with pytest.raises(OutputError, match="No space left"):
        atomic_write(target, _fail(errno.ENOSPC))
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a"]  # the existing folder stays
    assert list((tmp_path / "a").iterdir()) == []


@pytest.mark.parametrize(
    ("patch", "err"),
    [
        ((tempfile, "mkstemp"), errno.EACCES),  # read-only folder: no temporary file
        ((os, "replace"), errno.EROFS),  # read-only file system at the rename
        ((Path, "chmod"), errno.EPERM),
    ],
)
def test_every_step_fails_as_one_output_error(tmp_path, monkeypatch, patch, err):
    target = tmp_path / "x.txt"
    target.write_bytes(b"old")
    monkeypatch.setattr(*patch, _fail(err))
    with pytest.raises(OutputError) as caught:
        atomic_write(target, lambda tmp: tmp.write_text("new"))
    assert str(caught.value) == f"{target}: cannot write ({os.strerror(err)})"
    assert target.read_bytes() == b"old"
    assert list(tmp_path.iterdir()) == [target]


def test_folder_that_cannot_be_created(tmp_path, monkeypatch):
    monkeypatch.setattr(Path, "mkdir", _fail(errno.EACCES))
    target = tmp_path / "new" / "x.txt"
    with pytest.raises(OutputError, match=r"cannot create folder .*new \(Permission denied\)"):
        atomic_write(target, lambda tmp: tmp.write_text("x"))
    assert list(tmp_path.iterdir()) == []


def test_a_file_in_the_way_of_a_folder(tmp_path):
    (tmp_path / "f").write_text("")
    with pytest.raises(OutputError, match=r"f is not a folder"):
        atomic_write(tmp_path / "f" / "x.txt", lambda tmp: tmp.write_text("x"))


@pytest.mark.parametrize(
    ("inside", "expected"),
    [
        (False, r"loop: (cannot resolve the link|symbolic link loop)"),
        (True, "loop is not a folder"),
    ],
)
def test_symlink_loops_are_output_errors(tmp_path, inside, expected):
    loop = tmp_path / "loop"
    loop.symlink_to(loop)
    target = loop / "x.txt" if inside else loop
    with pytest.raises(OutputError, match=expected) as caught:
        atomic_write(target, lambda tmp: tmp.write_text("x"))
    assert "\n" not in str(caught.value)
    assert list(tmp_path.iterdir()) == [loop]
    assert loop.is_symlink()


def test_a_symlink_keeps_pointing_at_the_replaced_file(tmp_path):
    real = tmp_path / "real.txt"
    real.write_text("old")
    link = tmp_path / "link.txt"
    link.symlink_to(real)
    atomic_write(link, lambda tmp: tmp.write_text("new"))
    assert link.is_symlink()
    assert real.read_text() == "new"


def test_a_folder_is_not_replaced(tmp_path):
    with pytest.raises(OutputError, match="is a folder"):
        atomic_write(tmp_path, lambda tmp: tmp.write_text("x"))


def test_output_folder_removes_only_what_it_created_and_only_on_failure(tmp_path):
    with output_folder(tmp_path / "a" / "b") as folder:
        (folder / "x").write_text("")
    assert (tmp_path / "a" / "b" / "x").exists()
    with pytest.raises(ValueError, match="boom"), output_folder(tmp_path / "c" / "d"):
        raise ValueError("boom")
    with pytest.raises(ValueError, match="boom"), output_folder(tmp_path / "a" / "e"):
        raise ValueError("boom")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a"]
    assert sorted(p.name for p in (tmp_path / "a").iterdir()) == ["b"]
