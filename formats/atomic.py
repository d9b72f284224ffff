"""Atomic file writes: write a temporary file beside the target, then rename it over.

Missing parent folders of an output are created; when the write fails, the folders this
write created are removed again, so a failed run leaves neither a file nor a folder.
Every step (resolving a symlink, creating folders, creating the temporary file, writing,
renaming) reports failure as one :class:`~formats.errors.OutputError` naming the path.
"""

from __future__ import annotations

import contextlib
import os
import tempfile
from collections.abc import Callable, Iterator
from pathlib import Path

from formats.errors import OutputError

__all__ = ["atomic_write", "output_folder"]


def _mode_for(path: Path) -> int:
    """Keep an existing file's permissions; new files get the usual ``0o666 & ~umask``."""
    try:
        return path.stat().st_mode & 0o7777
    except FileNotFoundError:
        umask = os.umask(0)
        os.umask(umask)
        return 0o666 & ~umask


def _reason(err: BaseException) -> str:
    if isinstance(err, OSError) and err.strerror:
        return err.strerror
    return str(err) or type(err).__name__


def _make_folders(folder: Path, what: Path) -> list[Path]:
    """Create ``folder`` and its missing parents; the created ones, deepest first.

    Raises:
        OutputError: A folder cannot be created, or a path component is not a folder (a
            file, a dangling link or a symlink loop); nothing created is left behind.
    """
    missing: list[Path] = []
    current = folder
    try:
        while not current.is_dir():
            if current.is_symlink() or current.exists():
                raise OutputError(f"{what}: {current} is not a folder")
            missing.append(current)
            if current.parent == current:
                break
            current = current.parent
        created: list[Path] = []
        try:
            for item in reversed(missing):
                try:
                    item.mkdir()
                except FileExistsError:
                    if item.is_dir():  # another process made it meanwhile: not ours
                        continue
                    raise
                created.insert(0, item)
        except OSError:
            _remove_folders(created)
            raise
    except OutputError:
        raise
    except (OSError, RuntimeError) as err:
        raise OutputError(f"{what}: cannot create folder {folder} ({_reason(err)})") from err
    return created


def _remove_folders(created: list[Path]) -> None:
    """Remove folders this module created (deepest first) if they are still empty."""
    for item in created:
        with contextlib.suppress(OSError):
            item.rmdir()


@contextlib.contextmanager
def output_folder(folder: Path, what: Path | None = None) -> Iterator[Path]:
    """Make sure ``folder`` exists for the block; remove what it created if the block fails.

    For outputs that are not one file (a folder of PNGs, a ROS 2 bag folder beside its
    robot file). Folders are removed only when empty again.

    Args:
        folder: Folder the block writes into.
        what: Path to name in error messages (default: ``folder``).

    Raises:
        OutputError: ``folder`` cannot be created or is not a folder.
    """
    created = _make_folders(folder, what or folder)
    try:
        yield folder
    except BaseException:
        _remove_folders(created)
        raise


def _target(path: Path) -> Path:
    """The file to replace: a symlink's final target, so that the link itself is kept."""
    try:
        if not path.is_symlink():
            return path
        resolved = path.resolve()
        if resolved.is_symlink():  # Python >= 3.13 returns a looping link unresolved
            raise OutputError(f"{path}: symbolic link loop")
    except OutputError:
        raise
    except (OSError, RuntimeError) as err:  # RuntimeError: symlink loop (Python < 3.13)
        raise OutputError(f"{path}: cannot resolve the link ({_reason(err)})") from err
    return resolved


def atomic_write(path: Path, write: Callable[[Path], object]) -> None:
    """Create or replace ``path`` atomically; missing parent folders are created.

    Args:
        path: Target file. A symlink is followed: its target is replaced, the link kept.
        write: Called with a temporary path in the same folder; must write the whole file.

    Raises:
        OutputError: Any step failed (link loop, folder not creatable, temporary file not
            creatable, write or rename failed); no file and no folder created by this call
            is left behind and an existing target is untouched.
    """
    target = _target(path)
    folder = target.parent if str(target.parent) else Path()
    if target.is_dir() and not target.is_symlink():
        raise OutputError(f"{path}: is a folder")
    with output_folder(folder, path):
        tmp: Path | None = None
        try:
            fd, name = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp", dir=folder)
            tmp = Path(name)
            os.close(fd)
            write(tmp)
            tmp.chmod(_mode_for(target))
            tmp.replace(target)
            tmp = None
        except (OSError, RuntimeError) as err:
            raise OutputError(f"{path}: cannot write ({_reason(err)})") from err
        finally:
            if tmp is not None:
                with contextlib.suppress(OSError):
                    tmp.unlink()
