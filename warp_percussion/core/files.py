"""Writing files and folders whole, reading text safely, and locking a folder.

Every writer of the package goes through here: the data goes to a temporary sibling (same folder,
same suffix, so format-sniffing writers still work), which is renamed over the final name at the
end; an error or an interrupt leaves the final name untouched and no temporary behind. A folder of
several files (a run folder, an audio or report folder) is written the same way as one unit
(:func:`atomic_folder`), and a folder that several processes could write (a dataset) is held by
one of them at a time (:func:`exclusive_lock`).
"""

from __future__ import annotations

import contextlib
import ctypes
import errno
import fcntl
import glob
import json
import os
import secrets
import shutil
import socket
import time
from pathlib import Path

import numpy as np

from .errors import UserError

__all__ = [
    "LOCK_NAME",
    "atomic_folder",
    "atomic_write",
    "atomic_write_path",
    "check_output_folder",
    "exclusive_lock",
    "json_default",
    "read_text",
    "temporary_sibling",
    "write_text",
]

LOCK_NAME = ".lock"
"""The lock file :func:`exclusive_lock` keeps inside a folder while it is held."""


def temporary_sibling(path) -> Path:
    """A new empty file next to ``path`` with its suffix and the usual permissions (0o666 less the
    umask, unlike mkstemp's owner-only ones); the caller renames it over ``path`` or deletes it."""
    path = Path(path)
    while True:
        tmp = path.with_name(f".{path.stem}.{secrets.token_hex(6)}{path.suffix}")
        try:
            os.close(os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666))
        except FileExistsError:
            continue
        except OSError as exc:
            raise UserError(f"{path}: cannot write here: {os.strerror(exc.errno)}") from None
        return tmp


def atomic_write_path(path, write) -> Path:
    """Call ``write(tmp_path)`` to write the file, then move it to ``path``. An error of the file
    system (a full disk, a read-only one) is a :class:`UserError` naming ``path``."""
    path = Path(path)
    if path.is_dir():
        raise UserError(f"{path}: expected a file name, found a folder")
    tmp = temporary_sibling(path)
    try:
        write(str(tmp))
        os.replace(tmp, path)
    except OSError as exc:
        tmp.unlink(missing_ok=True)
        if exc.errno is None:
            raise
        raise UserError(f"{path}: cannot write it: {os.strerror(exc.errno)}") from None
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    return path


def atomic_write(path, write) -> Path:
    """Call ``write(f)`` with a binary file object, then move the file to ``path``."""

    def to_file(tmp: str) -> None:
        with open(tmp, "wb") as f:
            write(f)

    return atomic_write_path(path, to_file)


def write_text(path, text: str) -> Path:
    """Write ``text`` (UTF-8) to ``path`` whole."""
    data = text.encode()
    return atomic_write(path, lambda f: f.write(data))


def read_text(path, *, what: str = "text file") -> str:
    """The UTF-8 text of ``path``; a binary or non-UTF-8 file is a :class:`UserError` naming it
    and the first bad byte."""
    path = Path(path)
    if path.is_dir():
        raise UserError(f"{path}: expected a {what}, found a folder")
    data = path.read_bytes()
    if b"\0" in data[:4096]:
        raise UserError(f"{path}: expected a {what} in UTF-8, found binary data")
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        line = data[: exc.start].count(b"\n") + 1
        raise UserError(f"{path}:{line}: expected a {what} in UTF-8, found byte 0x{data[exc.start]:02x}") from None


def check_output_folder(path, marker: str, what: str) -> Path:
    """``path`` can become (or replace) a ``what`` folder: it is new, empty, or an earlier one
    (holding ``marker``); a plain file or a folder of other files is refused."""
    path = Path(path)
    if path.exists() and not path.is_dir():
        raise UserError(f"--out {str(path)!r}: expected a folder, found a file")
    if path.is_dir() and any(path.iterdir()) and not (path / marker).exists():
        raise UserError(f"--out {str(path)!r}: a folder of other files (no {marker}); a {what} replaces only an "
                        f"earlier {what} folder: choose a new or empty folder")
    return path


@contextlib.contextmanager
def atomic_folder(path, *, marker: str, what: str):
    """Yield a new temporary folder next to ``path``; when the block ends without error it
    replaces ``path`` in one step (an earlier folder there is swapped out whole and deleted), so a
    reader sees the old files or the new ones, never a mix; an error deletes the temporary.

    ``path`` is checked (:func:`check_output_folder`) and the temporary created when the block is
    entered, so a bad ``--out`` is refused before any work. The temporary is ``flock``-ed while it
    lives, so the temporaries of writers that were killed (unlocked) are deleted on entry and those
    of live ones kept.
    """
    shown, path = str(path), Path(os.path.abspath(path))
    if path == Path.cwd() or path in Path.cwd().parents:
        raise UserError(f"--out {shown!r}: the current folder (or one above it) cannot be replaced as a whole; "
                        "name a folder inside it")
    check_output_folder(shown, marker, what)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        _remove_abandoned(path)
        tmp = path.with_name(f".{path.name}.{secrets.token_hex(6)}.tmp")
        tmp.mkdir()
        held = os.open(tmp, os.O_RDONLY)
    except OSError as exc:
        raise UserError(f"--out {shown!r}: cannot create a folder there: {os.strerror(exc.errno)}") from None
    try:
        fcntl.flock(held, fcntl.LOCK_EX)
        yield tmp
        try:
            if path.is_dir() and _exchange(tmp, path):
                shutil.rmtree(tmp)  # now the earlier folder
            else:
                if path.is_dir():
                    shutil.rmtree(path)
                os.rename(tmp, path)
        except OSError as exc:
            raise UserError(f"--out {shown!r}: cannot write it: {os.strerror(exc.errno)}") from None
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
        os.close(held)


def _remove_abandoned(path: Path) -> None:
    """Delete the temporary folders of :func:`atomic_folder` next to ``path`` that no live writer holds."""
    for stale in path.parent.glob(f".{glob.escape(path.name)}.*.tmp"):
        try:
            fd = os.open(stale, os.O_RDONLY)
        except OSError:
            continue
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            shutil.rmtree(stale, ignore_errors=True)
        except BlockingIOError:
            pass  # a live writer's
        finally:
            os.close(fd)


def _exchange(a: Path, b: Path) -> bool:
    """Swap two paths atomically (Linux ``renameat2(RENAME_EXCHANGE)``); False where unsupported."""
    rename = getattr(ctypes.CDLL(None, use_errno=True), "renameat2", None)
    if rename is None:
        return False
    at_cwd, exchange = -100, 2
    if rename(at_cwd, os.fsencode(a), at_cwd, os.fsencode(b), exchange) == 0:
        return True
    code = ctypes.get_errno()
    if code in (errno.ENOSYS, errno.EINVAL, errno.EOPNOTSUPP):
        return False
    raise OSError(code, os.strerror(code), str(b))


@contextlib.contextmanager
def exclusive_lock(folder, what: str):
    """Hold ``folder``'s lock file (``flock``) for the block, or refuse with a :class:`UserError`
    naming the holder (pid, host, start time) when another process holds it. The lock file is
    removed on release."""
    folder = Path(folder)
    path = folder / LOCK_NAME
    while True:
        try:
            fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o666)
        except OSError as exc:
            raise UserError(f"{folder}: cannot lock it: {os.strerror(exc.errno)}") from None
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = os.pread(fd, 4096, 0).decode(errors="replace").strip()
            os.close(fd)
            raise UserError(f"{folder}: in use by another {what} ({_describe_holder(holder)}); wait for it to end "
                            "or choose another folder") from None
        try:
            same = os.fstat(fd).st_ino == os.stat(path).st_ino
        except FileNotFoundError:
            same = False
        if same:
            break
        os.close(fd)  # the holder removed the file we opened as it finished: lock the new one
    try:
        holder = json.dumps({"pid": os.getpid(), "host": socket.gethostname(),
                             "started": time.strftime("%Y-%m-%dT%H:%M:%S%z")})
        os.ftruncate(fd, 0)
        os.pwrite(fd, holder.encode(), 0)
        yield path
    finally:
        with contextlib.suppress(OSError):
            os.unlink(path)
        os.close(fd)


def _describe_holder(text: str) -> str:
    try:
        info = json.loads(text)
        return f"pid {info['pid']} on {info['host']}, started {info['started']}"
    except (ValueError, KeyError, TypeError):
        return "a process that is starting"


def json_default(value):
    """``json.dumps(default=...)`` for numpy scalars and arrays."""
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    raise TypeError(f"not JSON serialisable: {type(value).__name__}")
