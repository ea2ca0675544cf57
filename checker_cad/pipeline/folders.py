"""The output folder of a file-writing pipeline function, checked and made before any work."""

from __future__ import annotations

from pathlib import Path

__all__ = ["make_folder"]


def make_folder(out: Path, error: type[Exception]) -> None:
    """Create ``out`` (and its parents); ``error`` when it is a file or cannot be made."""
    if out.exists() and not out.is_dir():
        raise error(f"--out {out} exists and is not a folder: give a folder path")
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise error(f"cannot create the output folder {out}: {err.strerror}") from err
