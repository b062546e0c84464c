"""Safe file writing: atomic replacement, writability checks and tool-owned output folders.

A file is written under a temporary name in its destination folder and moved over the
destination with :func:`os.replace` only once it is complete, so an interrupted or failing
write leaves the previous file, if any, intact and never a truncated one (the rename is atomic
within one file system).

Output folders written by the project's tools (train.py run folders, published policies) carry
a small JSON marker file, :data:`MARKER`, so that ``--overwrite`` can tell a folder the tool
wrote from anything else: it replaces only a folder with the marker of its kind, never the
current folder, one of its parents, a project root or a folder holding other marked folders.
A replaced folder is swapped for its new version at the end (:func:`replace_folder`), so a run
that fails leaves the previous one in place.

Pure Python; no dependency beyond the standard library.
"""

from __future__ import annotations

import json
import os
import secrets
import shutil
import time
from collections.abc import Iterable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

__all__ = [
    "MARKER",
    "OutputFolderError",
    "atomic_path",
    "atomic_write_bytes",
    "atomic_write_text",
    "check_output_folder",
    "check_writable",
    "make_temp_folder",
    "read_marker",
    "replace_folder",
    "write_marker",
]

MARKER = ".maglev_run"
MARKER_FORMAT = 1


class OutputFolderError(ValueError):
    """An output folder that must not be written to or replaced."""


def _temp_name(path: Path, tag: str = "tmp") -> Path:
    # Hidden, unique, in the same folder (same file system, so os.replace is atomic) and with
    # the same suffix: numpy, matplotlib and Stable-Baselines3 pick the format from it or append
    # their own when it is missing.
    return path.parent / f".{path.stem}.{secrets.token_hex(4)}.{tag}{path.suffix}"


def _fsync_file(path: Path) -> None:
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def _fsync_dir(folder: Path) -> None:
    # Makes the rename durable; not possible on every platform (Windows), hence best effort.
    try:
        fd = os.open(folder, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


@contextmanager
def atomic_path(path: str | os.PathLike[str]) -> Iterator[Path]:
    """A temporary path beside ``path`` to write to; moved over ``path`` on success.

    On any exception (KeyboardInterrupt included) the temporary file is removed and ``path``
    is left as it was. The temporary name keeps the suffix of ``path``.

    >>> with atomic_path("result.npz") as tmp:  # doctest: +SKIP
    ...     np.savez(tmp, x=x)
    """
    path = Path(path)
    tmp = _temp_name(path)
    try:
        yield tmp
        if not tmp.is_file():
            raise FileNotFoundError(f"nothing was written to the temporary file for {path}")
        _fsync_file(tmp)
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    _fsync_dir(path.parent)


def atomic_write_bytes(path: str | os.PathLike[str], data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically; returns ``path``."""
    path = Path(path)
    with atomic_path(path) as tmp, open(tmp, "xb") as fh:
        fh.write(data)
    return path


def atomic_write_text(path: str | os.PathLike[str], text: str, encoding: str = "utf-8") -> Path:
    """Write ``text`` to ``path`` atomically; returns ``path``."""
    return atomic_write_bytes(path, text.encode(encoding))


def check_writable(folder: str | os.PathLike[str]) -> Path:
    """Check that files can be created in ``folder`` (by creating and removing one).

    Raises FileNotFoundError, NotADirectoryError or PermissionError with a one-line message.
    A real attempt rather than :func:`os.access`, which says yes to root on a read-only mount.
    """
    folder = Path(folder)
    if not folder.exists():
        raise FileNotFoundError(f"folder {folder} does not exist")
    if not folder.is_dir():
        raise NotADirectoryError(f"{folder} is not a folder")
    probe = _temp_name(folder / "write-check", tag="probe")
    try:
        fd = os.open(probe, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
    except OSError as exc:
        raise PermissionError(f"folder {folder} is not writable ({exc.strerror or exc})") from None
    os.close(fd)
    probe.unlink(missing_ok=True)
    return folder


def write_marker(folder: str | os.PathLike[str], kind: str, **info: Any) -> Path:
    """Mark ``folder`` as an output folder of ``kind`` (e.g. "run", "published")."""
    data = {
        "kind": kind,
        "format": MARKER_FORMAT,
        "created": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
        **info,
    }
    return atomic_write_text(Path(folder) / MARKER, json.dumps(data, indent=2) + "\n")


def read_marker(folder: str | os.PathLike[str]) -> dict[str, Any] | None:
    """The marker of ``folder``, or None when it has none (or an unreadable one)."""
    try:
        data = json.loads((Path(folder) / MARKER).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    return data if isinstance(data, dict) and isinstance(data.get("kind"), str) else None


def _protected(path: Path, extra: Iterable[Path]) -> str | None:
    """Why ``path`` (resolved) may never be replaced, or None."""
    cwd = Path.cwd().resolve()
    if path == cwd:
        return "is the current folder"
    if path in cwd.parents:
        return "is a parent of the current folder"
    if path == Path.home().resolve():
        return "is the home folder"
    if path == Path(path.anchor):
        return "is the root of the file system"
    for other in extra:
        other = other.resolve()
        if path == other or path in other.parents:
            return f"is or contains {other}"
    for name in (".git", "pyproject.toml", "setup.py"):
        if (path / name).exists():
            return f"is a project folder (it holds {name})"
    return None


def _nested_marker(folder: Path, allowed: Iterable[str] = ()) -> Path | None:
    allowed = set(allowed)
    for dirpath, _, filenames in os.walk(folder):
        if Path(dirpath) != folder and MARKER in filenames:
            marker = read_marker(dirpath)
            if marker is None or marker["kind"] not in allowed:
                return Path(dirpath)
    return None


def _known_layout(folder: Path, names: Iterable[str]) -> bool:
    allowed = {*names, MARKER}
    return all(entry.name in allowed for entry in folder.iterdir())


def check_output_folder(
    path: str | os.PathLike[str],
    kind: str,
    overwrite: bool,
    option: str = "--out",
    protected: Iterable[Path] = (),
    known_layout: Iterable[str] | None = None,
    nested_kinds: Iterable[str] = (),
) -> bool:
    """Check that ``path`` may be written as a new output folder of ``kind``; touches nothing.

    Returns True when ``path`` exists and is not empty (it will be replaced: ``overwrite`` was
    given and it is a folder of ``kind``), False when it is new or an empty folder.

    Raises FileExistsError (a non-empty folder without ``overwrite``), or OutputFolderError: a
    path that is a file or a symbolic link; the current folder, one of its parents, the home
    folder, a project root or a path in ``protected``; a folder without the marker of ``kind``
    (unless it has no marker at all and every entry's name is in ``known_layout``: folders
    written before the marker existed); a folder that holds other marked folders (but those of
    ``nested_kinds``: the run folders of a scheduled run).
    """
    path = Path(path)
    if path.is_symlink():
        raise OutputFolderError(f"{option} {path} is a symbolic link; name the folder itself")
    if path.exists() and not path.is_dir():
        raise OutputFolderError(f"{option} {path} is a file, not a folder")
    why = _protected(path.resolve(), protected)
    if why is not None:
        raise OutputFolderError(f"{option} {path} {why}; name a new folder for the output")
    if not path.exists() or not any(path.iterdir()):
        return False
    if not overwrite:
        raise FileExistsError(
            f"{option} {path} exists and is not empty; pass --overwrite to replace it"
        )
    nested = _nested_marker(path, nested_kinds)
    if nested is not None:
        raise OutputFolderError(
            f"{option} {path} holds other output folders ({nested}); --overwrite replaces "
            "one output folder, not a folder of them"
        )
    marker = read_marker(path)
    legacy = marker is None and known_layout is not None and _known_layout(path, known_layout)
    if not legacy and (marker is None or marker["kind"] != kind):
        found = "no marker" if marker is None else f"a {marker['kind']!r} marker"
        raise OutputFolderError(
            f"{option} {path} is not a {kind} folder written by this tool ({found} file "
            f"{MARKER}); --overwrite replaces only those: remove it yourself or choose "
            f"another {option}"
        )
    return True


def make_temp_folder(dest: str | os.PathLike[str], kind: str, **info: Any) -> Path:
    """A new, marked, hidden folder beside ``dest`` to write the output in before the swap."""
    dest = Path(dest)
    dest.parent.mkdir(parents=True, exist_ok=True)
    tmp = dest.parent / f".{dest.name}.partial-{secrets.token_hex(4)}"
    tmp.mkdir()
    write_marker(tmp, kind, **info)
    return tmp


def replace_folder(new: str | os.PathLike[str], dest: str | os.PathLike[str]) -> Path:
    """Move the folder ``new`` to ``dest``, replacing what is there; returns ``dest``.

    ``dest`` is first moved aside, then ``new`` renamed to it, then the old one removed: at no
    point is neither on disk, and a failed rename puts the old one back.
    """
    new, dest = Path(new), Path(dest)
    if not dest.exists() or (dest.is_dir() and not any(dest.iterdir())):
        os.replace(new, dest)  # rename(2) replaces an empty folder
        return dest
    old = dest.parent / f".{dest.name}.old-{secrets.token_hex(4)}"
    os.replace(dest, old)
    try:
        os.replace(new, dest)
    except BaseException:
        os.replace(old, dest)
        raise
    shutil.rmtree(old, ignore_errors=True)
    _fsync_dir(dest.parent)
    return dest
