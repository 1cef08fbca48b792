"""Every file the package writes goes through here: atomic, umask-honest, lock-guarded.

* `atomic_path` / `atomic_write_bytes` / `atomic_write_text`: a temp file in
  the target's folder, fsync, then `os.replace`. A reader never sees a
  half-written file; a failed or interrupted write leaves the old file as it
  was and removes its temp file; a temp file left by a killed process (its
  name carries the writer's pid) is removed by the next write to the same
  target. A full disk is reported as `DiskFullError`, naming the file.
* `FolderLock`: one writer per output folder (``fcntl.flock`` on
  ``FOLDER/.haptic-click.lock``); a second writer fails at once.
* `check_writable`, `output_folder`: fail before any work when an output folder is
  not writable; lock it; leave no empty folder behind when the work fails.
* `sha256_file`: the digests that run manifests record.
"""

from __future__ import annotations

import contextlib
import errno
import hashlib
import os
import secrets
from collections.abc import Iterator
from pathlib import Path

LOCK_NAME = ".haptic-click.lock"


class DiskFullError(OSError):
    """No space left on the device while writing a file."""


class FolderBusyError(OSError):
    """Another process holds the lock of an output folder."""


def _umask() -> int:
    """The process's file-mode creation mask (read without changing it for long)."""
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # alive, someone else's
        return True
    return True


def sweep_temps(path: str | os.PathLike) -> list[Path]:
    """Remove temp files of `path` left by writers that no longer run; returns those removed."""
    path = Path(path)
    removed = []
    prefix = f".{path.name}."
    for tmp in path.parent.iterdir() if path.parent.is_dir() else ():
        if not (tmp.name.startswith(prefix) and tmp.name.endswith(".tmp")):
            continue
        parts = tmp.name[len(prefix) :].split(".")
        if len(parts) == 3 and parts[0].isdigit() and not _pid_alive(int(parts[0])):
            tmp.unlink(missing_ok=True)
            removed.append(tmp)
    return removed


def _disk_full(path: Path) -> DiskFullError:
    return DiskFullError(
        errno.ENOSPC, f"{path}: no space left on device (nothing was replaced; free some space or write elsewhere)"
    )


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike, overwrite: bool = True) -> Iterator[Path]:
    """Yield a temp path to write; on success it replaces `path` (mode as `open` would give).

    Args:
        path: the destination (its folder is created if missing).
        overwrite: allow replacing an existing file.

    Raises:
        FileExistsError: `path` exists (or appeared while writing) and `overwrite` is False.
        DiskFullError: the device filled up; `path` is untouched and no temp file is left.
    """
    path = Path(path)
    if path.exists() and not overwrite:
        raise FileExistsError(f"{path} exists; pass --force / overwrite=True to replace it")
    path.parent.mkdir(parents=True, exist_ok=True)
    sweep_temps(path)
    tmp = path.parent / f".{path.name}.{os.getpid()}.{secrets.token_hex(4)}.tmp"
    os.close(os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600))
    try:
        yield tmp
        with open(tmp, "rb+") as fh:
            os.fsync(fh.fileno())
        os.chmod(tmp, 0o666 & ~_umask())  # the mode a plain open() would give
        if path.exists() and not overwrite:
            raise FileExistsError(f"{path}: appeared while writing; pass --force / overwrite=True")
        os.replace(tmp, path)
    except OSError as err:
        if err.errno in (errno.ENOSPC, errno.EDQUOT):
            raise _disk_full(path) from None
        raise
    finally:
        tmp.unlink(missing_ok=True)


def atomic_write_bytes(path: str | os.PathLike, data: bytes, overwrite: bool = True) -> Path:
    """Write `data` to `path` atomically; returns the path."""
    with atomic_path(path, overwrite) as tmp:
        tmp.write_bytes(data)
    return Path(path)


def atomic_write_text(path: str | os.PathLike, text: str, overwrite: bool = True) -> Path:
    """Write `text` to `path` atomically; returns the path."""
    return atomic_write_bytes(path, text.encode("utf-8"), overwrite)


def sha256_file(path: str | os.PathLike) -> str:
    """Hex SHA-256 of a file's bytes."""
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def check_writable(folder: str | os.PathLike) -> Path:
    """Create `folder` if needed and prove a file can be written in it (then removed).

    Raises:
        OSError: one line naming the folder (not a folder, permission, read-only, disk full).
    """
    folder = Path(folder)
    if folder.exists() and not folder.is_dir():
        raise NotADirectoryError(errno.ENOTDIR, f"{folder} exists and is not a folder")
    try:
        folder.mkdir(parents=True, exist_ok=True)
        probe = folder / f".write-probe.{os.getpid()}.{secrets.token_hex(4)}"
        with open(probe, "wb") as fh:
            fh.write(b"probe")
            fh.flush()
            os.fsync(fh.fileno())
        probe.unlink()
    except OSError as err:
        if err.errno in (errno.ENOSPC, errno.EDQUOT):
            raise _disk_full(folder) from None
        raise type(err)(err.errno, f"{folder} is not writable ({os.strerror(err.errno or 0)})") from None
    return folder


class FolderLock:
    """An exclusive, non-blocking lock on an output folder, held for a ``with`` block.

    The lock is advisory (``fcntl.flock`` on ``FOLDER/.haptic-click.lock``) and is
    released by the kernel when its process dies, so a killed run never leaves a
    folder locked. The lock file holds the owner's pid for the error message.

    Raises:
        FolderBusyError: another process holds the lock.
    """

    def __init__(self, folder: str | os.PathLike) -> None:
        self.folder = Path(folder)
        self._fd: int | None = None

    def __enter__(self) -> "FolderLock":
        import fcntl

        check_writable(self.folder)
        fd = os.open(self.folder / LOCK_NAME, os.O_RDWR | os.O_CREAT, 0o666)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            owner = os.read(fd, 32).decode(errors="replace").strip() or "?"
            os.close(fd)
            raise FolderBusyError(
                errno.EBUSY,
                f"{self.folder} is being written by another haptic-click "
                f"process (pid {owner}); wait for it or choose another --out",
            ) from None
        os.ftruncate(fd, 0)
        os.write(fd, str(os.getpid()).encode())
        self._fd = fd
        return self

    def __exit__(self, *exc) -> None:
        import fcntl

        if self._fd is not None:
            fcntl.flock(self._fd, fcntl.LOCK_UN)
            os.close(self._fd)
            self._fd = None


@contextlib.contextmanager
def output_folder(folder: str | os.PathLike) -> Iterator[Path]:
    """Create (if needed), check and lock an output folder for a ``with`` block.

    A folder this call created is removed again when the block fails and left
    it empty, so a failed command leaves no empty run folder behind.

    Raises:
        OSError: not writable (`check_writable`), or `FolderBusyError`.
    """
    folder = Path(folder)
    existed = folder.exists()
    with FolderLock(folder):
        try:
            yield folder
        except BaseException:
            if not existed and {p.name for p in folder.iterdir()} <= {LOCK_NAME}:
                (folder / LOCK_NAME).unlink(missing_ok=True)
                folder.rmdir()
            raise
