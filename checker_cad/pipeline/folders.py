"""The output folder of a file-writing pipeline function, checked and made before any work."""

from __future__ import annotations

from pathlib import Path
from typing import Iterable

__all__ = ["make_folder"]


def make_folder(out: Path, error: type[Exception], names: Iterable[str] = ()) -> None:
    """Create ``out`` (and its parents); ``error`` when it is a file or cannot be made.

    Raises
    ------
    error
        ``out`` is a file, or cannot be created.
    OutputPathError
        A folder in ``out`` has the name of one of the output files ``names``, or ``out`` lies
        under a file or on a file system that cannot be written (:func:`check_output_folder`).
    """
    from checker_cad.io.atomic import check_output_folder

    if out.exists() and not out.is_dir():
        raise error(f"--out {out} exists and is not a folder: give a folder path")
    check_output_folder(out, names)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise error(f"cannot create the output folder {out}: {err.strerror}") from err
