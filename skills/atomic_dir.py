"""Replace a directory by a new one so that a reader sees the old one or the new one, never none.

The new contents are written into a hidden temporary directory beside the target
(``.NAME.tmp-<id>``), then swapped in. On Linux the swap is one ``renameat2(RENAME_EXCHANGE)``
call: the target exists at every instant and the old contents end up in the temporary name,
which is then removed. Elsewhere (or on a file system without the call) the swap takes two
renames through ``.NAME.old-<id>``, and any exception between them — a signal included — puts
the old directory back. A process killed outright (SIGKILL, power loss) can still leave the
hidden directories behind: :func:`recover` restores an old directory whose target is missing
and removes stale temporaries; :func:`replace_dir` calls it before every swap.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import errno
import logging
import os
import shutil
import time
import uuid
from collections.abc import Callable
from pathlib import Path

log = logging.getLogger(__name__)

#: A temporary directory older than this is a crashed write, not one in progress [s].
STALE_TMP_S = 3600.0
_AT_FDCWD = -100
_RENAME_EXCHANGE = 2


def _libc_renameat2() -> Callable[..., int] | None:
    name = ctypes.util.find_library("c")
    if name is None:
        return None
    try:
        fn = ctypes.CDLL(name, use_errno=True).renameat2
    except (OSError, AttributeError):
        return None
    fn.argtypes = [ctypes.c_int, ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p, ctypes.c_uint]
    fn.restype = ctypes.c_int
    return fn


_RENAMEAT2 = _libc_renameat2()


def _exchange(a: Path, b: Path) -> bool:
    """Swap two existing paths atomically; False where the system cannot."""
    if _RENAMEAT2 is None:
        return False
    rc = _RENAMEAT2(_AT_FDCWD, os.fsencode(a), _AT_FDCWD, os.fsencode(b), _RENAME_EXCHANGE)
    if rc == 0:
        return True
    err = ctypes.get_errno()
    if err in (errno.ENOSYS, errno.EINVAL, errno.EPERM):  # no such call, or not on this FS
        return False
    raise OSError(err, os.strerror(err), str(b))


def fsync_dir(path: Path) -> None:
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def hidden(target: Path, kind: str) -> list[Path]:
    """The hidden ``.NAME.<kind>-*`` directories beside ``target`` (``tmp`` or ``old``)."""
    parent = target.parent
    if not parent.is_dir():
        return []
    prefix = f".{target.name}.{kind}-"
    return sorted(p for p in parent.iterdir() if p.name.startswith(prefix) and p.is_dir())


def recover(target: Path, is_complete: Callable[[Path], bool]) -> Path | None:
    """Undo what a killed swap left: restore the newest complete old directory when ``target``
    is missing; remove old directories when it exists, and temporaries older than
    :data:`STALE_TMP_S`. Returns the restored path, if any."""
    restored = None
    olds = sorted(hidden(target, "old"), key=lambda p: p.stat().st_mtime, reverse=True)
    if not target.exists():
        for old in olds:
            if is_complete(old):
                os.rename(old, target)
                log.warning("restored %s from %s, left by an interrupted save", target, old.name)
                restored = old
                break
    for old in olds:
        if old != restored and old.exists() and target.exists():
            shutil.rmtree(old, ignore_errors=True)
    now = time.time()
    for tmp in hidden(target, "tmp"):
        try:
            if now - tmp.stat().st_mtime > STALE_TMP_S:
                shutil.rmtree(tmp, ignore_errors=True)
        except FileNotFoundError:
            pass
    return target if restored is not None else None


def new_temporary(target: Path) -> Path:
    """Create and return a fresh hidden temporary directory beside ``target``."""
    target.parent.mkdir(parents=True, exist_ok=True)
    tmp = target.parent / f".{target.name}.tmp-{uuid.uuid4().hex[:12]}"
    tmp.mkdir()
    return tmp


def replace_dir(tmp: Path, target: Path, is_complete: Callable[[Path], bool]) -> None:
    """Move the complete directory ``tmp`` to ``target``, replacing what is there.

    Raises:
        OSError: the swap failed; ``target`` then holds what it held before (and ``tmp`` is
            removed).
    """
    recover(target, is_complete)
    try:
        if target.exists():
            if _exchange(tmp, target):
                shutil.rmtree(tmp, ignore_errors=True)  # now the old contents
            else:
                _two_step(tmp, target)
        else:
            os.rename(tmp, target)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    fsync_dir(target.parent)


def _two_step(tmp: Path, target: Path) -> None:
    old = target.parent / f".{target.name}.old-{uuid.uuid4().hex[:12]}"
    os.rename(target, old)
    try:
        os.rename(tmp, target)
    except BaseException:  # a signal between the two renames included: put the old one back
        if not target.exists():
            os.rename(old, target)
        raise
    shutil.rmtree(old, ignore_errors=True)
