"""Writing files and folders safely: a file is complete or absent (:func:`write_atomic`), and a folder has one
writer at a time (:func:`lock_folder`).

On the bottom floor because every floor writes folders: the benchmark its evaluations, training its runs, tuning
its studies, and the command line takes the lock before the library writes anything.
"""

from __future__ import annotations

import atexit
import errno
import fcntl
import os
from collections.abc import Callable
from pathlib import Path

LOCK_FILE = ".g1fall.lock"


def write_atomic(path: Path, write: Callable[[Path], None]) -> None:
    """``write`` to a temporary file beside ``path``, then rename it: ``path`` is complete or absent, never
    truncated (what a kill during a write would otherwise leave). The temporary name holds the process id, so
    that several processes may rewrite one file (a study's workers)."""
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        write(tmp)
        os.replace(tmp, path)
    except BaseException:
        try:
            tmp.unlink()
        except OSError:
            pass
        raise


class FolderInUse(RuntimeError):
    """Another process holds the folder's lock; the message is one line naming the folder."""


class FolderLock:
    """An exclusive ``flock`` on ``LOCK_FILE`` inside a folder, held by this process until :meth:`release` (or its
    end: the kernel drops an flock with the last descriptor, so a ``kill -9`` frees the folder too). Taken again in
    the same process it is counted, not taken twice (two descriptors of one process would lock each other out)."""

    def __init__(self, folder: Path, fd: int, created: list[Path]):
        self.folder, self.fd, self.created, self.depth, self.pid = folder, fd, created, 1, os.getpid()

    def release(self) -> None:
        self.depth -= 1
        if self.depth > 0 or self.fd < 0 or self.pid != os.getpid():  # a forked child's copy is not its own
            return
        _held.pop(_key(self.folder), None)
        try:
            (self.folder / LOCK_FILE).unlink()  # before the unlock: a waiter that opened it retries (inode check)
        except OSError:
            pass
        os.close(self.fd)
        self.fd = -1
        for made in self.created:  # folders made only to hold the lock are not left behind empty (deepest first)
            try:
                made.rmdir()
            except OSError:
                break

    def __enter__(self) -> FolderLock:
        return self

    def __exit__(self, *exc: object) -> None:
        self.release()


_held: dict[str, FolderLock] = {}


def _key(folder: Path) -> str:
    return os.path.realpath(folder)


def _holder(path: Path) -> str:
    try:
        pid = path.read_text().strip()
    except OSError:
        return ""
    return f" (pid {pid})" if pid.isdigit() else ""


def lock_folder(folder: Path) -> FolderLock:
    """Lock ``folder`` (made if missing, and removed again on release if left empty) for this process's writes;
    :class:`FolderInUse` when another process holds it, OSError when the folder cannot be made. Take it before the
    first write into the folder, so that a refused command has written nothing."""
    folder = Path(folder)
    held = _held.get(_key(folder))
    if held is not None:
        held.depth += 1
        return held
    created = [p for p in (folder, *folder.parents) if not p.exists()]
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / LOCK_FILE
    while True:
        try:
            fd = os.open(path, os.O_RDWR | os.O_CREAT | os.O_CLOEXEC, 0o644)
        except OSError:
            for made in created:
                try:
                    made.rmdir()
                except OSError:
                    break
            raise
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError as exc:
            os.close(fd)
            if exc.errno not in (errno.EWOULDBLOCK, errno.EAGAIN):
                raise FolderInUse(f"cannot lock '{folder}': {exc.strerror or exc}") from None
            raise FolderInUse(f"'{folder}' is in use by another g1fall process{_holder(path)}: two writers would "
                              "mix their files; accepted: wait for it to end, or another folder") from None
        try:  # the holder before us may have removed the file between our open and our lock: lock the live one
            same = os.fstat(fd).st_ino == os.stat(path).st_ino
        except FileNotFoundError:
            same = False
        if same:
            break
        os.close(fd)
    os.ftruncate(fd, 0)
    os.write(fd, f"{os.getpid()}\n".encode())
    lock = _held[_key(folder)] = FolderLock(folder, fd, created)
    return lock


@atexit.register
def release_all() -> None:
    """Release every lock this process holds (at its exit, and where a command ends inside a longer-lived
    process: a test's CLI runner)."""
    for lock in list(_held.values()):
        lock.depth = 1
        lock.release()
