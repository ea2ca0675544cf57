"""Check an output folder against its manifest (what ``checker-cad verify`` does).

``manifest.json`` lists the sha256 of every file of the run but itself and ``report.json``;
``report.json`` (the one file with timings, so not byte-reproducible) holds the sha256 of
``manifest.json``. :func:`verify_folder` re-hashes them all.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

__all__ = ["VerifyReport", "verify_folder"]


@dataclass
class VerifyReport:
    """The outcome of :func:`verify_folder`.

    Attributes
    ----------
    folder : Path
    run_id : str or None
    checked : list of str
        Files whose sha256 was compared.
    bad : dict of str to str
        ``{name: "missing" | "changed"}``.
    unlisted : list of str
        Files in the folder the manifest does not list (kept foreign files; not an error).
    """

    folder: Path
    run_id: str | None
    checked: list[str] = field(default_factory=list)
    bad: dict[str, str] = field(default_factory=dict)
    unlisted: list[str] = field(default_factory=list)

    @property
    def success(self) -> bool:
        return not self.bad

    @property
    def message(self) -> str:
        if self.success:
            return f"{len(self.checked)} files match the manifest (run {self.run_id})"
        return "mismatch: " + ", ".join(f"{n} {why}" for n, why in self.bad.items())

    def to_json(self) -> dict[str, Any]:
        return {"folder": str(self.folder), "run_id": self.run_id, "success": self.success,
                "message": self.message, "checked": self.checked, "bad": self.bad,
                "unlisted": self.unlisted}


def verify_folder(folder: str | Path) -> VerifyReport:
    """Re-hash every file listed in ``folder/manifest.json`` (and ``manifest.json`` itself
    against ``report.json``'s ``manifest_sha256`` when there is a report).

    Raises
    ------
    MeshFormatError
        No folder, or no readable ``manifest.json`` with ``sha256`` in it.
    """
    from checker_cad.errors import MeshFormatError
    from checker_cad.io.checksums import check_checksums, sha256_file
    from checker_cad.pipeline.folders import MANIFEST_SHA_KEY

    root = Path(folder)
    if not root.is_dir():
        raise MeshFormatError(f"{root} is not a folder")
    try:
        manifest = json.loads((root / "manifest.json").read_text())
        expected = dict(manifest["sha256"])
    except (OSError, ValueError, KeyError, TypeError) as err:
        raise MeshFormatError(f"{root}: no manifest.json with checksums ({err}); only folders "
                              "written by checker-cad since its manifests carry sha256 can be "
                              "verified") from err
    report = VerifyReport(root, manifest.get("run_id"), sorted(expected))
    report.bad.update(check_checksums(root, expected))
    report.checked.append("manifest.json")
    try:
        sealed = json.loads((root / "report.json").read_text()).get(MANIFEST_SHA_KEY)
    except (OSError, ValueError, AttributeError):
        sealed = None
    if sealed is not None:
        if sha256_file(root / "manifest.json") != sealed:
            report.bad["manifest.json"] = "changed"
        report.checked.append("report.json")
    listed = set(expected) | {"manifest.json", "report.json"}
    report.unlisted = sorted(p.relative_to(root).as_posix() for p in root.rglob("*")
                             if p.is_file() and p.relative_to(root).as_posix() not in listed)
    return report
