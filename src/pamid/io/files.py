"""What kind of file a path names, before pamid opens it."""

from __future__ import annotations

import os
import stat
from pathlib import Path

__all__ = ["special_kind"]


def special_kind(path: str | os.PathLike[str]) -> str | None:
    """``None`` for a regular file (or a path that cannot be examined: the caller's open reports
    it), else what it is: ``"directory"``, ``"named pipe (FIFO)"``, ``"character device"``,
    ``"block device"``, ``"socket"``. Reading a FIFO or a device can wait forever or never end."""
    try:
        mode = Path(path).stat().st_mode
    except (OSError, ValueError):
        return None
    if stat.S_ISREG(mode):
        return None
    if stat.S_ISDIR(mode):
        return "directory"
    if stat.S_ISFIFO(mode):
        return "named pipe (FIFO)"
    if stat.S_ISCHR(mode):
        return "character device"
    if stat.S_ISBLK(mode):
        return "block device"
    if stat.S_ISSOCK(mode):
        return "socket"
    return "special file"
