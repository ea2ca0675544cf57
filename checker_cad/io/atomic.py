"""Atomic file writes: write to a temporary name in the same folder, then rename.

An interrupted run therefore never leaves a half-written output file behind: the
target either keeps its old content or gets the complete new one.
"""

from __future__ import annotations

import contextlib
import json
import os
import tempfile
from collections.abc import Iterable, Iterator
from pathlib import Path
from typing import Any

__all__ = [
    "atomic_path",
    "atomic_write_bytes",
    "atomic_write_json",
    "atomic_write_text",
    "check_output_folder",
    "write_error",
]


def _os_error(err: BaseException) -> OSError | None:
    """The OSError behind ``err`` (itself, or its cause / context chain), if any.

    matplotlib's PNG writer, for one, answers a full disk with an ``AttributeError`` raised
    while it handles the ``OSError``."""
    seen: set[int] = set()
    e: BaseException | None = err
    while e is not None and id(e) not in seen:
        if isinstance(e, OSError):
            return e
        seen.add(id(e))
        e = e.__cause__ or e.__context__
    return None


def _convertible(err: BaseException) -> bool:
    """An Exception (not an interrupt) caused by an OSError, not already a checker_cad error."""
    from checker_cad.errors import CheckerCadError

    return (isinstance(err, Exception) and not isinstance(err, CheckerCadError)
            and _os_error(err) is not None)


def write_error(err: BaseException, target: str | os.PathLike[str]) -> Exception:
    """``err`` (an OSError, or an error caused by one) as a :class:`~checker_cad.errors.WriteError`
    naming the file and the reason (``ENOSPC``: the disk is full); other errors unchanged."""
    import errno as _errno

    from checker_cad.errors import WriteError

    if not _convertible(err):
        return err if isinstance(err, Exception) else RuntimeError(str(err))
    os_err = _os_error(err)
    assert os_err is not None
    reason = os_err.strerror or str(os_err)
    if os_err.errno in (_errno.ENOSPC, _errno.EDQUOT):
        reason = "no space left on the device (free some space or write elsewhere)"
    elif isinstance(os_err, IsADirectoryError):
        reason = "a folder has the name of this output file (move it away)"
    new = WriteError(f"cannot write {os.fspath(target)}: {reason}; nothing partial was left",
                     path=os.fspath(target), errno=os_err.errno)
    new.__cause__ = err
    return new


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike[str]) -> Iterator[Path]:
    """Yield a temporary path next to ``path``; rename it onto ``path`` on success.

    Use it for writers that insist on a file name (OCP's STEP writer, trimesh, matplotlib).
    The temporary file keeps the target's suffix so that format detection by extension works.
    On an exception the temporary file is removed and ``path`` is left untouched.

    Examples
    --------
    >>> with atomic_path("out/kit.stl") as tmp:  # doctest: +SKIP
    ...     mesh.export(tmp)
    """
    target = Path(path)
    try:
        if target.is_dir():
            raise IsADirectoryError(21, "Is a directory", str(target))
        target.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp_name = tempfile.mkstemp(
            prefix=f".{target.stem}.", suffix=f".tmp{target.suffix}", dir=target.parent
        )
    except OSError as err:
        raise write_error(err, target) from err
    os.close(fd)
    tmp = Path(tmp_name)
    # mkstemp creates 0600 files: give the result the permissions a plain open() would
    umask = os.umask(0)
    os.umask(umask)
    os.chmod(tmp, 0o666 & ~umask)
    try:
        yield tmp
        if not tmp.exists():
            # a writer that silently wrote nothing must not replace a good file
            raise OSError(f"writer produced no file for {target}")
        os.replace(tmp, target)
    except BaseException as err:
        with contextlib.suppress(OSError):
            tmp.unlink()
        if _convertible(err):
            raise write_error(err, target) from err
        raise


def atomic_write_bytes(path: str | os.PathLike[str], data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically and return the path."""
    with atomic_path(path) as tmp, open(tmp, "wb") as fh:
        fh.write(data)
        fh.flush()
        os.fsync(fh.fileno())
    return Path(path)


def atomic_write_text(path: str | os.PathLike[str], text: str) -> Path:
    """Write ``text`` (UTF-8) to ``path`` atomically and return the path."""
    return atomic_write_bytes(path, text.encode("utf-8"))


def atomic_write_json(path: str | os.PathLike[str], obj: Any, *, indent: int | None = 1) -> Path:
    """Serialise ``obj`` as JSON (NaN and infinity are refused) and write it atomically."""
    text = json.dumps(obj, indent=indent, allow_nan=False)
    return atomic_write_text(path, text + "\n")


def check_output_folder(out: str | os.PathLike[str], names: Iterable[str] = ()) -> Path:
    """Refuse, before any work, an output folder that cannot receive ``names``.

    Nothing is left on disk: a probe folder is made (and removed) in ``out`` or in its nearest
    existing parent, which catches read-only file systems and pseudo file systems (``/proc``).

    Parameters
    ----------
    out : path-like
        The output folder (created later by the writer if missing).
    names : iterable of str
        The file names the command writes there.

    Returns
    -------
    Path

    Raises
    ------
    OutputPathError
        ``out`` is a file or lies under one, cannot be created or written, or a folder there has
        the name of an output file.
    """
    from checker_cad.errors import OutputPathError

    out = Path(out)
    if out.exists() and not out.is_dir():
        raise OutputPathError(f"--out {out} exists and is not a folder; give a folder (it is "
                              "created if missing)", path=str(out))
    base = out
    while not base.exists():
        if base.parent == base:
            break
        base = base.parent
    if base.exists() and not base.is_dir():
        raise OutputPathError(f"--out {out}: {base} is a file, so no folder can be made under it",
                              path=str(out))
    for name in names:
        # names without a suffix are output folders (the kit's ``panels``): a folder is theirs
        if Path(name).suffix and (out / name).is_dir():
            raise OutputPathError(f"--out {out}: a folder named {name!r} is in the way of the "
                                  "output file of that name; move it away", path=str(out / name))
    try:
        probe = tempfile.mkdtemp(prefix=".checker-cad-probe-", dir=base)
        os.rmdir(probe)
    except OSError as err:
        raise OutputPathError(f"--out {out} cannot be written ({err.strerror or err} in {base})",
                              path=str(out), errno=err.errno) from err
    return out
