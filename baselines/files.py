"""Writing result files safely: to a temporary name first, then renamed over the target.

A reader (or a crash, or a full disk) never sees a half-written file: either the old file or the
new one is there; :func:`atomic_dir` does the same for a folder of files that belong together.
:func:`check_writable` is for long jobs: it fails before the work, not after.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import tempfile
from collections.abc import Iterator
from pathlib import Path


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike[str]) -> Iterator[Path]:
    """A temporary path beside ``path``; renamed to ``path`` if the block succeeds.

    The temporary file is removed if the block raises; the target is then left as it was.
    """
    target = Path(path)
    target.parent.mkdir(parents=True, exist_ok=True)
    handle, name = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp", dir=target.parent)
    os.close(handle)
    temporary = Path(name)
    try:
        yield temporary
        # mkstemp makes the file private (0600): give it the mode a plain open() would.
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(temporary, 0o666 & ~umask)
        os.replace(temporary, target)
    finally:
        temporary.unlink(missing_ok=True)


@contextlib.contextmanager
def atomic_dir(path: str | os.PathLike[str]) -> Iterator[Path]:
    """A temporary folder beside ``path``; put in place of ``path`` if the block succeeds.

    The files written into it appear together: a reader sees the old folder ``path`` (replaced
    whole, never merged) or the new one, never part of it; for an instant between two renames,
    neither. The temporary folder is removed if the block raises; ``path`` is then left as it
    was.
    """
    target = Path(path)
    target.parent.mkdir(parents=True, exist_ok=True)
    temporary = Path(tempfile.mkdtemp(prefix=f".{target.name}.", suffix=".tmp", dir=target.parent))
    try:
        yield temporary
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(temporary, 0o777 & ~umask)  # mkdtemp makes it private (0700)
        if target.exists():
            # rename(2) moves a folder only onto an empty one: set the old one aside first.
            aside = Path(
                tempfile.mkdtemp(prefix=f".{target.name}.", suffix=".old", dir=target.parent)
            )
            os.replace(target, aside)
            os.replace(temporary, target)
            shutil.rmtree(aside)
        else:
            os.replace(temporary, target)
    finally:
        if temporary.exists():
            shutil.rmtree(temporary)


def write_text(path: str | os.PathLike[str], text: str) -> None:
    """Write ``text`` (UTF-8) to ``path`` atomically."""
    with atomic_path(path) as temporary:
        temporary.write_text(text, encoding="utf-8")


def check_writable(directory: str | os.PathLike[str]) -> Path:
    """Create ``directory`` if needed and check that files can be written into it.

    Returns:
        The directory.

    Raises:
        ValueError: it cannot be created or written to (the message names it and why).
    """
    folder = Path(directory)
    try:
        folder.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryFile(dir=folder):
            pass
    except OSError as error:
        raise ValueError(f"output directory {str(folder)!r} is not writable: {error}") from None
    return folder


def marked_block(path: str | os.PathLike[str], begin: str, end: str) -> tuple[list[str], int, int]:
    """The lines of ``path`` and the indices of its marker lines ``begin`` and ``end``.

    Raises:
        ValueError: the file is missing, lacks either marker line, or has them out of order.
    """
    target = Path(path)
    if not target.is_file():
        raise ValueError(f"{str(target)!r}: no such file")
    text = target.read_text(encoding="utf-8").split("\n")
    try:
        first, last = text.index(begin), text.index(end)
    except ValueError:
        raise ValueError(
            f"{target} needs the lines {begin!r} and {end!r} around the block to rewrite"
        ) from None
    if last < first:
        raise ValueError(f"{target}: {end!r} comes before {begin!r}")
    return text, first, last


def replace_block(
    path: str | os.PathLike[str], begin: str, end: str, lines: list[str] | tuple[str, ...]
) -> None:
    """Replace the lines between the marker lines ``begin`` and ``end`` of ``path`` atomically.

    Raises:
        ValueError: as :func:`marked_block`.
    """
    text, first, last = marked_block(path, begin, end)
    text[first : last + 1] = [begin, *lines, end]
    write_text(path, "\n".join(text))
