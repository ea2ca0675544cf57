"""The output folder of a file-writing pipeline function, checked before any work."""

from __future__ import annotations

from pathlib import Path
from typing import Iterable

__all__ = ["make_folder"]


def make_folder(out: Path, error: type[Exception], names: Iterable[str] = ()) -> None:
    """Check, before any work, that ``out`` can receive the files ``names``.

    The folder itself is made by the writers, so that a run refused later (bad input found
    while reading) leaves no empty folder behind.

    Raises
    ------
    error
        ``out`` is a file.
    OutputPathError
        A folder in ``out`` has the name of one of the output files ``names``, or ``out`` lies
        under a file or cannot be created or written
        (:func:`~checker_cad.io.atomic.check_output_folder`).
    """
    from checker_cad.io.atomic import check_output_folder

    if out.exists() and not out.is_dir():
        raise error(f"--out {out} exists and is not a folder: give a folder path")
    check_output_folder(out, names)
