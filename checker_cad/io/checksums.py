"""sha256 checksums of a folder's files, and their check (``checker-cad verify``)."""

from __future__ import annotations

import hashlib
import os
from pathlib import Path
from typing import Iterable, Mapping

__all__ = ["sha256_file", "folder_checksums", "check_checksums"]

_CHUNK = 1 << 20


def sha256_file(path: str | os.PathLike[str]) -> str:
    """The hex sha256 of a file's bytes."""
    digest = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(_CHUNK), b""):
            digest.update(block)
    return digest.hexdigest()


def _expand(folder: Path, names: Iterable[str]) -> list[str]:
    """Relative file names: a name ending in ``/`` (or naming a folder) stands for its files."""
    out: set[str] = set()
    for name in names:
        p = folder / name
        if p.is_dir():
            out.update(q.relative_to(folder).as_posix() for q in p.rglob("*") if q.is_file())
        else:
            out.add(Path(name).as_posix())
    return sorted(out)


def folder_checksums(folder: str | os.PathLike[str], names: Iterable[str]) -> dict[str, str]:
    """``{relative name: sha256}`` of ``names`` in ``folder``, sorted by name (folders
    expanded to their files).

    Raises
    ------
    FileNotFoundError
        A named file is missing.
    """
    root = Path(folder)
    return {name: sha256_file(root / name) for name in _expand(root, names)}


def check_checksums(folder: str | os.PathLike[str],
                    expected: Mapping[str, str]) -> dict[str, str]:
    """Compare ``folder``'s files with ``expected`` (``{name: sha256}``).

    Returns
    -------
    dict of str to str
        ``{name: "missing" | "changed"}`` for every file that does not match (empty: all
        match).
    """
    root = Path(folder)
    bad: dict[str, str] = {}
    for name, digest in sorted(expected.items()):
        p = root / name
        if not p.is_file():
            bad[name] = "missing"
        elif sha256_file(p) != digest:
            bad[name] = "changed"
    return bad
