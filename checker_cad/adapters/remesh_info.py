"""The record every remesher returns beside its control mesh: its target edge length, its
own figures as dataclass fields, and one ``to_dict`` for report.json."""

from __future__ import annotations

from dataclasses import dataclass, fields
from typing import Any

__all__ = ["RemeshInfo"]


@dataclass(frozen=True)
class RemeshInfo:
    """Base of the remeshers' info records (:class:`~checker_cad.adapters.uvgrid.UVGridInfo`,
    :class:`~checker_cad.adapters.principal_remesh.PrincipalRemeshInfo`).

    Attributes
    ----------
    edge_length : float
        The target edge length (model units).
    """

    edge_length: float

    def derived(self) -> dict[str, Any]:
        """Figures computed from the fields, and JSON forms of the array fields (override)."""
        return {}

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready figures: every field shown in ``repr`` (arrays are ``repr=False``), then
        :meth:`derived`."""
        return {**{f.name: getattr(self, f.name) for f in fields(self) if f.repr},
                **self.derived()}
