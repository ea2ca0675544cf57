"""The output folder of a file-writing pipeline function: checked before any work, and one
:class:`~checker_cad.io.runfolder.RunFolder` per run (lock, staging, swap), with a run id made
from the inputs and options (:func:`run_id`)."""

from __future__ import annotations

import hashlib
import json
from pathlib import Path
from typing import Any

__all__ = ["make_folder", "run_folder", "run_id", "finish_run", "MANIFEST_SHA_KEY"]

#: the key of report.json holding the sha256 of manifest.json (the chain verify checks)
MANIFEST_SHA_KEY = "manifest_sha256"


def make_folder(out: Path, error: type[Exception]) -> None:
    """Create ``out`` (and its parents); ``error`` when it is a file or cannot be made."""
    if out.exists() and not out.is_dir():
        raise error(f"--out {out} exists and is not a folder: give a folder path")
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise error(f"cannot create the output folder {out}: {err.strerror}") from err


def run_id(command: str, inputs: Any = (), **options: Any) -> str:
    """16 hex digits: the hash of the command, the inputs' bytes (paths of existing files) and
    the options. The same input and options give the same id, so a run's manifest is
    byte-reproducible; a different input or option gives another id."""
    from checker_cad.io.checksums import sha256_file

    digest = hashlib.sha256(command.encode())
    for item in ([inputs] if isinstance(inputs, (str, Path)) else list(inputs)):
        p = Path(str(item))
        digest.update(sha256_file(p).encode() if p.is_file() else str(item).encode())
    digest.update(json.dumps(options, sort_keys=True, default=str).encode())
    return digest.hexdigest()[:16]


def run_folder(out: Any, rid: str) -> Any:
    """A :class:`~checker_cad.io.runfolder.RunFolder` for ``out`` owning every registry file
    name (``out`` itself when it is one already)."""
    from checker_cad.fabrication.kit import KIT_OWNED
    from checker_cad.io.runfolder import RunFolder

    if isinstance(out, RunFolder):
        return out
    return RunFolder(out, owned=KIT_OWNED, run_id=rid)


def finish_run(run: Any, report: Any, *, manifest: bool = True,
               files: dict[str, str] | None = None, rid: str = "") -> Path:
    """Seal and swap in a run: write a run manifest of ``files`` into the staging folder when
    the run wrote none, set ``report.seal`` to ``{"run_id", "manifest_sha256"}``, write
    ``report.to_json()`` as ``report.json``, then swap the folder in. Returns the output
    folder."""
    from checker_cad.fabrication.manifest import write_run_manifest
    from checker_cad.io import atomic_write_json
    from checker_cad.io.checksums import sha256_file

    stage = run.staging
    if manifest and not (stage / "manifest.json").exists():
        write_run_manifest(stage, dict(files or {}), run_id=rid)
    seal: dict[str, Any] = {"run_id": rid}
    if (stage / "manifest.json").exists():
        seal[MANIFEST_SHA_KEY] = sha256_file(stage / "manifest.json")
    report.seal = seal
    atomic_write_json(stage / "report.json", report.to_json())
    return run.commit()
