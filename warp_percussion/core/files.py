"""Writing files whole: a file appears under its final name only once it is completely written.

Every writer of the package goes through here: the data goes to a temporary sibling (same folder,
same suffix, so format-sniffing writers still work), which is renamed over the final name at the
end; an error or an interrupt leaves the final name untouched and no temporary behind.
"""

from __future__ import annotations

import os
import secrets
from pathlib import Path

import numpy as np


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
        return tmp


def atomic_write_path(path, write) -> Path:
    """Call ``write(tmp_path)`` to write the file, then move it to ``path``."""
    path = Path(path)
    tmp = temporary_sibling(path)
    try:
        write(str(tmp))
        os.replace(tmp, path)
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


def json_default(value):
    """``json.dumps(default=...)`` for numpy scalars and arrays."""
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    raise TypeError(f"not JSON serialisable: {type(value).__name__}")
