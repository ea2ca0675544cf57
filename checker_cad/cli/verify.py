"""``checker-cad verify DIR``: re-check the sha256 of every file of a run's folder.

Exit 0 when every file matches ``manifest.json`` (and ``manifest.json`` matches
``report.json``), 1 naming the files that are missing or changed, 2 when there is no manifest.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

__all__ = ["register", "run"]


def register(subparsers: Any) -> argparse.ArgumentParser:
    """Add the ``verify`` sub-command (light imports only)."""
    parser = subparsers.add_parser(
        "verify", help="check a kit folder's files against the sha256 in its manifest",
        description="Re-hash every file listed in DIR/manifest.json (and manifest.json "
        "against report.json). Exit 0: all match; 1: files missing or changed (named).")
    parser.add_argument("folder", type=Path, metavar="DIR", help="an output folder")
    return parser


def run(args: argparse.Namespace) -> int:
    """Verify; 0 when everything matches, 1 otherwise."""
    import sys

    from checker_cad.pipeline.verify import verify_folder

    report = verify_folder(args.folder)
    if report.success:
        print(f"checker-cad verify: ok, {report.message} in {args.folder}")
        return 0
    print(f"checker-cad verify: {report.message} in {args.folder}", file=sys.stderr)
    for name, why in report.bad.items():
        print(f"  {why:8} {name}", file=sys.stderr)
    return 1
