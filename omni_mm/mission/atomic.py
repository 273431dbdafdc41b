# Copyright 2026 The omni_mm authors. Licensed under the Apache License, Version 2.0.
"""
Write a file atomically: the previous file or the complete new one, never half of one.

The data goes to a hidden temporary file in the same folder (``.<name>.<random>.tmp``), which is
flushed and ``fsync``-ed and then renamed over the target with :func:`os.replace` (atomic on
POSIX within one file system); the folder is ``fsync``-ed too, so that the rename survives a power
cut. A writer that raises, or is killed, leaves the target as it was; the temporary file is
removed when the writer raises (a killed runner's is removed by its watcher,
:mod:`omni_mm.mission.watcher`). The new file gets the permissions of the file it replaces, or
of a new file under the current umask.
"""

import contextlib
import os
from pathlib import Path
import tempfile
from typing import BinaryIO, Iterator, Optional


def _umask() -> int:
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


class AtomicFile:
    """
    A binary file that replaces ``path`` only when :meth:`commit` is called.

    :param path: the target
    :raises OSError: when the temporary file cannot be created
    """

    def __init__(self, path: Path) -> None:
        self.path = Path(path)
        folder = self.path.parent if str(self.path.parent) else Path('.')
        fd, tmp = tempfile.mkstemp(dir=folder, prefix=f'.{self.path.name}.', suffix='.tmp')
        self.tmp_path = Path(tmp)
        try:
            mode = self.path.stat().st_mode & 0o7777
        except OSError:
            mode = 0o666 & ~_umask()
        os.fchmod(fd, mode)
        self.stream: Optional[BinaryIO] = os.fdopen(fd, 'wb')

    def commit(self) -> Path:
        """Flush, ``fsync`` and rename the temporary file over the target; return the target."""
        if self.stream is None:
            raise ValueError(f'{self.path}: already committed or discarded')
        stream, self.stream = self.stream, None
        try:
            stream.flush()
            os.fsync(stream.fileno())
        except BaseException:
            stream.close()
            self._remove()
            raise
        stream.close()
        try:
            os.replace(self.tmp_path, self.path)
        except BaseException:
            self._remove()
            raise
        _fsync_folder(self.path.parent)
        return self.path

    def discard(self) -> None:
        """Close and remove the temporary file; the target is left as it was."""
        if self.stream is not None:
            stream, self.stream = self.stream, None
            try:
                stream.close()
            except OSError:
                pass
        self._remove()

    def _remove(self) -> None:
        try:
            self.tmp_path.unlink()
        except FileNotFoundError:
            pass


def _fsync_folder(folder: Path) -> None:
    try:
        fd = os.open(folder if str(folder) else '.', os.O_RDONLY | os.O_DIRECTORY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass   # some file systems cannot sync a folder; the rename itself is still atomic
    finally:
        os.close(fd)


@contextlib.contextmanager
def atomic_write(path: Path) -> Iterator[BinaryIO]:
    """
    Yield a binary stream whose content replaces ``path`` when the block ends without error.

    Example::

        with atomic_write(Path('run.json')) as stream:
            stream.write(text.encode('utf-8'))
    """
    handle = AtomicFile(path)
    try:
        yield handle.stream
    except BaseException:
        handle.discard()
        raise
    handle.commit()


def write_bytes(path: Path, data: bytes) -> Path:
    """Replace ``path`` atomically with ``data``; return the path."""
    with atomic_write(path) as stream:
        stream.write(data)
    return Path(path)
