"""The ``.part`` file a recording is written to, and its rename once finished (no ROS imports).

A recording goes to ``FILE.mcap.part`` first; only a clean finish fsyncs it
and renames it to ``FILE.mcap`` (and fsyncs the folder, so that the rename
survives a crash).  A killed or failed writer leaves the ``.part``, which
``gear-sim recover`` turns into a valid file, so a truncated file never passes
for a complete one.  Missing folders of the output are made, as ``ros2 bag
record`` makes its output folder.
"""
from __future__ import annotations

import errno
import os
from pathlib import Path
from typing import BinaryIO

PART_SUFFIX = ".part"


class RecordingError(RuntimeError):
    """A recording file could not be created or written (message names the file and the cause)."""


class OutputExistsError(RecordingError):
    """The output (or its ``.part``) exists and overwriting was not asked for: bad input, not a failure."""


def part_path_for(path: str | os.PathLike) -> Path:
    """``FILE.mcap`` -> ``FILE.mcap.part``."""
    p = Path(path)
    return p.with_name(p.name + PART_SUFFIX)


def describe(exc: OSError) -> str:
    """An OS error as text with its errno name, e.g. ``No space left on device (ENOSPC)``."""
    name = errno.errorcode.get(exc.errno, "") if exc.errno else ""
    text = exc.strerror or str(exc)
    return f"{text} ({name})" if name else text


def create_part(path: Path, *, overwrite: bool) -> BinaryIO:
    """Open ``path``'s ``.part`` for writing, making missing folders.

    Raises
    ------
    OutputExistsError : ``path`` or its ``.part`` exists and ``overwrite`` is False.
    RecordingError : the folder cannot be made or the file cannot be created (the cause named).
    """
    part = part_path_for(path)
    for p in (path, part):
        if p.exists() and not overwrite:
            hint = (" (a partial recording: turn it into a valid file with 'gear-sim recover')"
                    if p == part else "")
            raise OutputExistsError(f"{p} already exists{hint}; choose another name or overwrite it")
    folder = path.parent
    if not folder.is_dir():
        try:
            folder.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise RecordingError(f"cannot create {part}: cannot make its folder {folder}: {describe(exc)}") from None
    try:
        return open(part, "wb")
    except OSError as exc:
        raise RecordingError(f"cannot create {part}: {describe(exc)}") from None


def commit_part(stream: BinaryIO, path: Path) -> None:
    """Close the finished (flushed, fsynced) ``.part`` in ``stream`` and rename it to ``path``, durably.

    Raises
    ------
    RecordingError : the close or the rename fails (the ``.part`` is then left as it is).
    """
    part = part_path_for(path)
    try:
        stream.close()
        os.replace(part, path)
    except OSError as exc:
        raise RecordingError(f"cannot rename {part} to {path.name}: {describe(exc)}") from None
    try:  # make the rename durable
        fd = os.open(path.parent, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)
    except OSError:
        pass
