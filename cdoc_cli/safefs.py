"""File-system primitives that never follow a link out of a folder, never block on a FIFO
or a device, and never read more than they were asked to.

Inside a root folder (a results folder, a cache, a baseline) every path is taken one
component at a time with `lstat`: a symbolic link anywhere below the root is refused
(`UnsafePath`), so nothing is read or written through it. The root itself may be a link:
the user named it. Files are opened with O_NOFOLLOW and O_NONBLOCK and must be regular.
"""

from __future__ import annotations

import os
import stat
from pathlib import Path

MAX_WALK_DEPTH = 64  # folder levels a walk descends (a results tree has 3 or 4)
MAX_WALK_ENTRIES = 200_000  # entries a walk looks at before it gives up


class UnsafePath(Exception):
    """A path that leaves its root through a link, or is not what it must be."""


def _relative_parts(root: Path, path: Path) -> tuple[str, ...]:
    try:
        parts = Path(path).relative_to(root).parts
    except ValueError:
        raise UnsafePath(f"{path} is not inside {root}") from None
    if any(part in ("..", "") for part in parts):
        raise UnsafePath(f"{path} leaves {root}")
    return parts


def check_inside(root: Path, path: Path, final_may_be_missing: bool = True) -> None:
    """Refuse `path` when a component of it below `root` is a symbolic link (or, but for
    the last, not a folder)."""
    current = Path(root)
    parts = _relative_parts(root, path)
    for index, part in enumerate(parts):
        current = current / part
        try:
            info = os.lstat(current)
        except (FileNotFoundError, NotADirectoryError):
            if final_may_be_missing:
                return
            raise UnsafePath(f"{current} does not exist") from None
        if stat.S_ISLNK(info.st_mode):
            raise UnsafePath(f"{current} is a symbolic link")
        if index < len(parts) - 1 and not stat.S_ISDIR(info.st_mode):
            raise UnsafePath(f"{current} is not a folder")


def make_folders(root: Path, folder: Path) -> None:
    """Create `folder` and its parents below `root`, none of them through a link."""
    current = Path(root)
    for part in _relative_parts(root, folder):
        current = current / part
        try:
            info = os.lstat(current)
        except FileNotFoundError:
            try:
                os.mkdir(current, 0o755)
            except FileExistsError:  # made by a parallel writer between lstat and mkdir
                pass
            info = os.lstat(current)
        if stat.S_ISLNK(info.st_mode):
            raise UnsafePath(f"{current} is a symbolic link")
        if not stat.S_ISDIR(info.st_mode):
            raise UnsafePath(f"{current} is not a folder")


def kind(path: Path) -> str:
    """What `path` is, without following it: file, folder, link, missing or other."""
    try:
        mode = os.lstat(path).st_mode
    except (FileNotFoundError, NotADirectoryError):
        return "missing"
    if stat.S_ISLNK(mode):
        return "link"
    if stat.S_ISREG(mode):
        return "file"
    if stat.S_ISDIR(mode):
        return "folder"
    return "other"


# open for reading: never through a link, never blocking (a FIFO, a device), not inherited
READ_FLAGS = os.O_RDONLY | getattr(os, "O_NOFOLLOW", 0) | getattr(os, "O_NONBLOCK", 0) | \
    getattr(os, "O_CLOEXEC", 0)


def _open_regular(path: Path) -> tuple[int, os.stat_result]:
    """(a descriptor, its stat) of the regular file `path`; UnsafePath for a link or
    anything but a regular file, OSError when it cannot be opened."""
    try:
        descriptor = os.open(path, READ_FLAGS)
    except OSError as error:
        if error.errno == getattr(os, "ELOOP", -1) or os.path.islink(path):
            raise UnsafePath(f"{path} is a symbolic link") from None
        raise
    info = os.fstat(descriptor)
    if not stat.S_ISREG(info.st_mode):
        os.close(descriptor)
        what = "a folder" if stat.S_ISDIR(info.st_mode) else "not a regular file"
        raise UnsafePath(f"{path} is {what}")
    return descriptor, info


def read_regular(path: Path, limit: int, root: Path | None = None,
                 owner: int | None = None) -> bytes:
    """The bytes of the regular file `path` (at most `limit`), opened without following a
    link and without blocking, and owned by the user id `owner` where one is given;
    UnsafePath for anything else, OSError when unreadable."""
    if root is not None:
        check_inside(root, path, final_may_be_missing=False)
    descriptor, info = _open_regular(path)
    try:
        if owner is not None and info.st_uid != owner:
            raise UnsafePath(f"{path} belongs to another user")
        if info.st_size > limit:
            raise UnsafePath(f"{path} is {info.st_size:,} bytes, more than {limit:,}")
        chunks, size = [], 0
        while size <= limit:
            chunk = os.read(descriptor, min(1 << 20, limit + 1 - size))
            if not chunk:
                break
            chunks.append(chunk)
            size += len(chunk)
        if size > limit:
            raise UnsafePath(f"{path} grew past {limit:,} bytes while it was read")
        return b"".join(chunks)
    finally:
        os.close(descriptor)


def walk_files(root: Path, skip=lambda relative: False) -> tuple[list[Path], list[Path]]:
    """(every regular file below `root`, every other entry that is not a folder: links,
    FIFOs, devices), each sorted; iterative, never through a link and never deeper than
    MAX_WALK_DEPTH; `skip(relative folder)` leaves a folder out. UnsafePath past the depth
    or entry budget."""
    root = Path(root)
    found: list[Path] = []
    others: list[Path] = []
    pending = [(root, 0)]
    seen = 0
    while pending:
        folder, depth = pending.pop()
        if depth > MAX_WALK_DEPTH:
            raise UnsafePath(f"{folder} is more than {MAX_WALK_DEPTH} folders deep")
        with os.scandir(folder) as entries:
            for entry in entries:
                seen += 1
                if seen > MAX_WALK_ENTRIES:
                    raise UnsafePath(f"{root} holds more than {MAX_WALK_ENTRIES:,} entries")
                path = Path(entry.path)
                if entry.is_dir(follow_symlinks=False):
                    if not skip(path.relative_to(root)):
                        pending.append((path, depth + 1))
                elif entry.is_file(follow_symlinks=False):
                    found.append(path)
                else:
                    others.append(path)
    return sorted(found), sorted(others)


def file_digest(path: Path) -> str | None:
    """The sha256 of the regular file `path` (streamed, not through a link), or None when
    it is not a regular file or cannot be read."""
    import hashlib

    try:
        descriptor, _ = _open_regular(path)
    except (UnsafePath, OSError):
        return None
    try:
        digest = hashlib.sha256()
        while chunk := os.read(descriptor, 1 << 20):
            digest.update(chunk)
        return digest.hexdigest()
    except OSError:
        return None
    finally:
        os.close(descriptor)
