"""maglev_env.fileio: atomic writes, writability checks and the marked output folders."""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
import pytest

from maglev_env.fileio import (
    MARKER,
    OutputFolderError,
    atomic_path,
    atomic_write_bytes,
    atomic_write_text,
    check_output_folder,
    check_writable,
    make_temp_folder,
    read_marker,
    replace_folder,
    write_marker,
)


def _entries(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir())


def test_atomic_write_replaces_and_leaves_no_temporary(tmp_path: Path) -> None:
    path = tmp_path / "a.txt"
    atomic_write_text(path, "one")
    atomic_write_text(path, "two")
    assert path.read_text() == "two"
    atomic_write_bytes(tmp_path / "b.bin", b"\x00\x01")
    assert (tmp_path / "b.bin").read_bytes() == b"\x00\x01"
    assert _entries(tmp_path) == ["a.txt", "b.bin"]


def test_a_failed_write_keeps_the_old_file(tmp_path: Path) -> None:
    path = tmp_path / "old.npz"
    np.savez(path, x=np.arange(3))
    before = path.read_bytes()
    with pytest.raises(KeyboardInterrupt), atomic_path(path) as tmp:
        assert tmp.parent == tmp_path and tmp.suffix == ".npz" and tmp.name.startswith(".")
        with open(tmp, "wb") as fh:  # half a file, then Ctrl-C
            fh.write(before[: len(before) // 2])
        raise KeyboardInterrupt
    assert path.read_bytes() == before
    assert _entries(tmp_path) == ["old.npz"]


def test_atomic_path_needs_a_written_file(tmp_path: Path) -> None:
    with pytest.raises(FileNotFoundError), atomic_path(tmp_path / "x.png"):
        pass
    assert not any(tmp_path.iterdir())


def test_check_writable(tmp_path: Path, readonly_dir: Path) -> None:
    assert check_writable(tmp_path) == tmp_path
    assert not any(p for p in tmp_path.iterdir() if p.name != "readonly")
    with pytest.raises(PermissionError, match="not writable"):
        check_writable(readonly_dir)
    with pytest.raises(FileNotFoundError, match="does not exist"):
        check_writable(tmp_path / "missing")
    (tmp_path / "file").write_text("x")
    with pytest.raises(NotADirectoryError, match="not a folder"):
        check_writable(tmp_path / "file")


def test_marker_round_trip(tmp_path: Path) -> None:
    write_marker(tmp_path, "run", tool="train.py")
    marker = read_marker(tmp_path)
    assert marker is not None and marker["kind"] == "run" and marker["tool"] == "train.py"
    (tmp_path / MARKER).write_text("not json")
    assert read_marker(tmp_path) is None
    (tmp_path / MARKER).write_text(json.dumps([1, 2]))
    assert read_marker(tmp_path) is None


def test_output_folder_checks(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    new = tmp_path / "new"
    assert check_output_folder(new, "run", overwrite=False) is False
    new.mkdir()
    assert check_output_folder(new, "run", overwrite=False) is False  # empty
    (new / "data.txt").write_text("user data")
    with pytest.raises(FileExistsError, match="--overwrite"):
        check_output_folder(new, "run", overwrite=False)
    with pytest.raises(OutputFolderError, match="no marker"):
        check_output_folder(new, "run", overwrite=True)
    write_marker(new, "published")
    with pytest.raises(OutputFolderError, match="'published' marker"):
        check_output_folder(new, "run", overwrite=True)
    write_marker(new, "run")
    assert check_output_folder(new, "run", overwrite=True) is True
    # Folders written before the marker: only when every entry is a known name.
    (new / MARKER).unlink()
    assert check_output_folder(new, "run", True, known_layout=["data.txt"]) is True
    with pytest.raises(OutputFolderError):
        check_output_folder(new, "run", True, known_layout=["other.txt"])
    write_marker(new, "published")  # another tool's folder, whatever its entries
    with pytest.raises(OutputFolderError, match="'published' marker"):
        check_output_folder(new, "run", True, known_layout=["data.txt"])

    # A folder of run folders, even marked itself.
    parent = tmp_path / "runs"
    (parent / "a").mkdir(parents=True)
    write_marker(parent / "a", "run")
    write_marker(parent, "run")
    with pytest.raises(OutputFolderError, match="holds other output folders"):
        check_output_folder(parent, "run", overwrite=True)

    (tmp_path / "file").write_text("x")
    with pytest.raises(OutputFolderError, match="is a file"):
        check_output_folder(tmp_path / "file", "run", overwrite=True)
    (tmp_path / "link").symlink_to(new)
    with pytest.raises(OutputFolderError, match="symbolic link"):
        check_output_folder(tmp_path / "link", "run", overwrite=True)

    monkeypatch.chdir(new)
    write_marker(new, "run")
    for path in (Path("."), new, tmp_path, Path("..")):
        with pytest.raises(OutputFolderError, match="current folder"):
            check_output_folder(path, "run", overwrite=True)
    with pytest.raises(OutputFolderError, match="is or contains"):
        check_output_folder(parent / "a", "run", overwrite=True, protected=[parent / "a" / "x"])
    project = tmp_path / "project"
    project.mkdir()
    (project / "pyproject.toml").write_text("")
    with pytest.raises(OutputFolderError, match="project folder"):
        check_output_folder(project, "run", overwrite=True)


def test_replace_folder_swaps_and_keeps_nothing_else(tmp_path: Path) -> None:
    dest = tmp_path / "run"
    dest.mkdir()
    (dest / "old.txt").write_text("old")
    new = make_temp_folder(dest, "run", tool="test")
    assert new.parent == tmp_path and new.name.startswith(".run.partial-")
    assert read_marker(new) is not None
    (new / "new.txt").write_text("new")
    assert replace_folder(new, dest) == dest
    assert _entries(dest) == [MARKER, "new.txt"]
    assert _entries(tmp_path) == ["run"]
    # Onto a missing or an empty folder.
    other = make_temp_folder(tmp_path / "fresh", "run")
    replace_folder(other, tmp_path / "fresh")
    empty = tmp_path / "empty"
    empty.mkdir()
    replace_folder(make_temp_folder(empty, "run"), empty)
    assert _entries(empty) == [MARKER]
    assert _entries(tmp_path) == ["empty", "fresh", "run"]


def test_a_failed_swap_puts_the_old_folder_back(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    dest = tmp_path / "run"
    dest.mkdir()
    (dest / "old.txt").write_text("old")
    new = make_temp_folder(dest, "run")
    real_replace = os.replace
    calls: list[tuple[str, str]] = []

    def failing_second(src: os.PathLike[str], dst: os.PathLike[str]) -> None:
        calls.append((str(src), str(dst)))
        if len(calls) == 2:
            raise OSError("disk gone")
        real_replace(src, dst)

    monkeypatch.setattr(os, "replace", failing_second)
    with pytest.raises(OSError, match="disk gone"):
        replace_folder(new, dest)
    assert (dest / "old.txt").read_text() == "old"
    assert new.is_dir()
