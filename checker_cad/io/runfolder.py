"""One output folder per run, all or nothing: a locked staging folder swapped in by renames.

:class:`RunFolder` gives a run a staging folder beside its output folder ``OUT``
(``.OUT.staging-<run id>-<pid>``); the run writes every file there, and :meth:`RunFolder.commit`
swaps it in: files of ``OUT`` the run does not own are hard-linked into the staging folder,
then the two folders are exchanged in one ``renameat2(RENAME_EXCHANGE)`` (Linux), or, where
that is missing, by two renames (``OUT -> .OUT.old-<pid>``, staging -> ``OUT``) that the next
run completes or undoes. After any interruption ``OUT`` therefore holds the previous complete
run or the new complete one.

A lock file ``.OUT.lock`` (holding the pid) refuses a second live run into the same folder
(:class:`~checker_cad.errors.OutputLockedError`); the lock of a dead process is removed. The
next run removes what dead runs left: staging folders, half-swapped folders and the hidden
temporary files of :func:`~checker_cad.io.atomic.atomic_path` (``.kit.x1y2z3a4.tmp.step``).
"""

from __future__ import annotations

import contextlib
import ctypes
import errno
import json
import os
import re
import shutil
from pathlib import Path
from typing import Any, Iterable

from checker_cad.errors import ExportError, OutputLockedError

__all__ = ["RunFolder", "TEMP_FILE", "lock_path"]

#: the hidden temporary files of atomic_path (``.<stem>.<8 random>.tmp<suffix>``)
TEMP_FILE = re.compile(r"^\..+\.[a-z0-9_]{8}\.tmp(\.[A-Za-z0-9]+)?$")

_RENAME_EXCHANGE = 2
_AT_FDCWD = -100


def lock_path(out: str | os.PathLike[str]) -> Path:
    """The lock file of output folder ``out``: ``.OUT.lock`` beside it."""
    out = Path(out).absolute()
    return out.parent / f".{out.name}.lock"


def _alive(pid: int) -> bool:
    if pid <= 0:
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # someone else's live process
        return True
    return True


def _exchange(a: Path, b: Path) -> bool:
    """Swap two folders atomically (Linux ``renameat2``); False where unsupported."""
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        fn = libc.renameat2
    except (OSError, AttributeError):
        return False
    if fn(_AT_FDCWD, os.fsencode(a), _AT_FDCWD, os.fsencode(b), _RENAME_EXCHANGE) == 0:
        return True
    err = ctypes.get_errno()
    if err in (errno.EINVAL, errno.ENOSYS, errno.EOPNOTSUPP):
        return False
    raise OSError(err, os.strerror(err), str(b))


def _link_or_copy(src: str, dst: str) -> None:
    try:
        os.link(src, dst)
    except OSError:
        shutil.copy2(src, dst)


def _carry(src: Path, dst: Path) -> None:
    """Put ``src`` (a foreign file or folder) at ``dst`` without copying bytes if possible."""
    if src.is_symlink():
        os.symlink(os.readlink(src), dst)
    elif src.is_dir():
        shutil.copytree(src, dst, symlinks=True, copy_function=_link_or_copy)
    else:
        _link_or_copy(str(src), str(dst))


def _rmtree(path: Path) -> None:
    shutil.rmtree(path, ignore_errors=True)
    with contextlib.suppress(FileNotFoundError, NotADirectoryError, IsADirectoryError):
        path.unlink()


class RunFolder:
    """The staging folder of one run into ``out`` (a context manager).

    Parameters
    ----------
    out : path-like
        The output folder (its parent is created if missing).
    owned : iterable of str
        File (or folder) names this kind of run owns in ``out``: they are replaced by the new
        run's (or removed when the new run does not write them). So are the files listed in
        the previous ``manifest.json`` (``files`` and ``sha256``). Every other entry of
        ``out`` is kept.
    run_id : str
        Part of the staging folder's name.

    Examples
    --------
    >>> with RunFolder("out", owned=["kit.stl"]) as run:   # doctest: +SKIP
    ...     write_stl(run.staging / "kit.stl", panels)
    ...     run.commit()
    """

    def __init__(self, out: str | os.PathLike[str], *, owned: Iterable[str] = (),
                 run_id: str = "run") -> None:
        self.out = Path(out).absolute()
        self.owned = set(owned)
        self.run_id = re.sub(r"[^A-Za-z0-9_-]", "", run_id)[:32] or "run"
        self.parent = self.out.parent
        self.staging = self.parent / f".{self.out.name}.staging-{self.run_id}-{os.getpid()}"
        self.lock = lock_path(self.out)
        self.committed = False
        self._locked = False

    @property
    def active(self) -> bool:
        """True between ``__enter__`` and ``__exit__`` (the lock is held)."""
        return self._locked

    # ------------------------------------------------------------------ lock
    def _acquire(self) -> None:
        for _ in range(3):
            try:
                fd = os.open(self.lock, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o644)
            except FileExistsError:
                pid = self._lock_pid()
                if _alive(pid) and pid != os.getpid():
                    raise OutputLockedError(
                        f"another checker-cad run (pid {pid}) is writing into {self.out}; "
                        f"wait for it or choose another --out (remove {self.lock} if that "
                        "process is not checker-cad)", pid=pid) from None
                # a dead run's lock (or our own from an earlier call): remove it, try again
                with contextlib.suppress(FileNotFoundError):
                    self.lock.unlink()
                continue
            with os.fdopen(fd, "w") as fh:
                fh.write(f"{os.getpid()}\n")
            self._locked = True
            return
        raise OutputLockedError(f"cannot take the lock {self.lock}")

    def _lock_pid(self) -> int:
        try:
            return int(self.lock.read_text().split()[0])
        except (OSError, ValueError, IndexError):
            return 0

    def _release(self) -> None:
        if self._locked:
            with contextlib.suppress(FileNotFoundError):
                self.lock.unlink()
            self._locked = False

    # ------------------------------------------------------------------ clean-up
    def _recover(self) -> None:
        """Remove dead runs' staging and temporary files; finish or undo a half swap."""
        prefix = f".{self.out.name}."
        olds = []
        for entry in self.parent.iterdir():
            if not entry.name.startswith(prefix) or entry == self.staging:
                continue
            rest = entry.name[len(prefix):]
            if rest.startswith("staging-"):
                _rmtree(entry)
            elif rest.startswith("old-"):
                olds.append(entry)
        for old in sorted(olds, key=lambda p: p.stat().st_mtime):
            if self.out.exists():
                _rmtree(old)  # the swap had finished: the old kit is garbage
            else:
                os.rename(old, self.out)  # interrupted between the renames: undo
        if self.out.is_dir():
            for entry in self.out.iterdir():
                if TEMP_FILE.match(entry.name) and entry.is_file():
                    with contextlib.suppress(FileNotFoundError):
                        entry.unlink()

    # ------------------------------------------------------------------ context
    def __enter__(self) -> RunFolder:
        if self.out.exists() and not self.out.is_dir():
            raise ExportError(f"--out {self.out} exists and is not a folder: give a folder path")
        cwd = Path.cwd().absolute()
        if cwd == self.out or self.out in cwd.parents:
            raise ExportError(f"--out {self.out} is the working folder (or holds it): a run "
                              "replaces its output folder as a whole; give a subfolder")
        try:
            self.parent.mkdir(parents=True, exist_ok=True)
            self._acquire()
        except OutputLockedError:
            raise
        except OSError as err:
            raise ExportError(f"cannot write into {self.parent}: {err.strerror or err}") from err
        try:
            self._recover()
            self.staging.mkdir()
        except BaseException:
            self._release()
            raise
        return self

    def __exit__(self, *exc: Any) -> None:
        try:
            if not self.committed:
                _rmtree(self.staging)
        finally:
            self._release()

    def previous_owned(self) -> set[str]:
        """Top-level names listed in ``out/manifest.json`` (``files`` values, ``sha256`` keys)."""
        try:
            data = json.loads((self.out / "manifest.json").read_text())
        except (OSError, ValueError):
            return set()
        names = list((data.get("files") or {}).values()) + list(data.get("sha256") or {})
        return {str(n).split("/")[0] for n in names if isinstance(n, str) and n}

    def commit(self) -> Path:
        """Swap the staging folder in as ``out``; returns ``out``."""
        if self.out.is_dir():
            owned = self.owned | self.previous_owned() | {"manifest.json"}
            for entry in self.out.iterdir():
                name = entry.name
                if name in owned or TEMP_FILE.match(name) or (self.staging / name).exists():
                    continue
                _carry(entry, self.staging / name)
            os.chmod(self.staging, self.out.stat().st_mode & 0o7777)
            if _exchange(self.staging, self.out):
                self.committed = True
                _rmtree(self.staging)  # now the previous run's folder
                return self.out
            old = self.parent / f".{self.out.name}.old-{os.getpid()}"
            os.rename(self.out, old)
            try:
                os.rename(self.staging, self.out)
            except BaseException:
                os.rename(old, self.out)  # put the previous run back
                raise
            self.committed = True
            _rmtree(old)
            return self.out
        os.chmod(self.staging, 0o777 & ~_umask())
        os.rename(self.staging, self.out)
        self.committed = True
        return self.out


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask
