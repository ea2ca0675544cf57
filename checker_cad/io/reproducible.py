"""Byte-reproducible files: one fixed time stamp and fixed zip members.

Every time stamp checker_cad writes into a file (the STEP header, zip members of 3MF, DXF
header dates) is :func:`source_date_epoch`: the ``SOURCE_DATE_EPOCH`` environment variable
when set (the reproducible-builds convention), else :data:`FIXED_EPOCH`. The same input and
options therefore give the same bytes.
"""

from __future__ import annotations

import os
import time
import zipfile
from typing import Any

__all__ = ["FIXED_EPOCH", "source_date_epoch", "iso_timestamp", "zip_member", "new_dxf", "save_dxf"]

#: 2026-01-01T00:00:00Z, the time stamp of every file when SOURCE_DATE_EPOCH is not set
FIXED_EPOCH = 1767225600


def source_date_epoch() -> int:
    """``SOURCE_DATE_EPOCH`` (seconds since 1970, UTC) when set and valid, else
    :data:`FIXED_EPOCH`."""
    value = os.environ.get("SOURCE_DATE_EPOCH", "").strip()
    try:
        return max(int(value), 0) if value else FIXED_EPOCH
    except ValueError:
        return FIXED_EPOCH


def iso_timestamp() -> str:
    """:func:`source_date_epoch` as ``YYYY-MM-DDTHH:MM:SS`` (UTC)."""
    return time.strftime("%Y-%m-%dT%H:%M:%S", time.gmtime(source_date_epoch()))


def zip_member(name: str, compress: int = zipfile.ZIP_DEFLATED) -> zipfile.ZipInfo:
    """A zip member dated :func:`source_date_epoch` (not before 1980, zip's epoch), with fixed
    permissions."""
    t = time.gmtime(max(source_date_epoch(), 315532800))
    info = zipfile.ZipInfo(name, date_time=t[:6])
    info.compress_type = compress
    info.external_attr = 0o644 << 16
    info.create_system = 3
    return info


def save_dxf(doc: Any, path: str | os.PathLike[str]) -> None:
    """``doc.saveas(path)`` with ezdxf's fixed metadata: no creation/update times, fixed
    ``$FINGERPRINTGUID`` / ``$VERSIONGUID`` and marker, so the same drawing gives the same
    bytes (ezdxf dates such files 2000-01-01)."""
    import ezdxf

    previous = ezdxf.options.write_fixed_meta_data_for_testing
    ezdxf.options.write_fixed_meta_data_for_testing = True
    try:
        doc.saveas(path)
    finally:
        ezdxf.options.write_fixed_meta_data_for_testing = previous


def new_dxf(version: str = "R2010") -> Any:
    """``ezdxf.new(version)`` with ezdxf's fixed metadata (ezdxf stamps the creation time into
    the document's metadata when it is made); save it with :func:`save_dxf`."""
    import ezdxf

    previous = ezdxf.options.write_fixed_meta_data_for_testing
    ezdxf.options.write_fixed_meta_data_for_testing = True
    try:
        return ezdxf.new(version)
    finally:
        ezdxf.options.write_fixed_meta_data_for_testing = previous
