"""The kit exporter hook: :class:`KitContext` (what a kit file's writer gets) and
:class:`KitExporter` (the base class of those writers). See
:mod:`checker_cad.fabrication.exporters` for how :func:`write_kit` runs them."""

from __future__ import annotations

import abc
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Mapping

__all__ = ["KitContext", "KitExporter"]


@dataclass
class KitContext:
    """Everything a kit exporter may read, and the manifest it may extend.

    Attributes
    ----------
    folder : Path
        The staging folder every kit file is written into (swapped in by the caller).
    pattern : checker_cad.mesh.Pattern
    normals : (p, 3) float64
        Unit normal at every pattern vertex.
    panels : list of Panel
        The thickened panels, blacks first; ``id`` is the pattern face's panel id (black
        ``0 .. m - 1``, then white), with gaps where a degenerate face was left out.
    units : str
        Length unit of every coordinate (recorded in the manifest).
    thickness, gap : float
    options : dict
        The kit's options by name (``preview``, ``control``, ``title``, ``density``,
        ``step_names``, and any an exporter defines, e.g. ``sheet``); read with :meth:`option`.
    manifest : dict
        The manifest being built (``panels``: one dict per panel, in id order). ``prepare``
        adds fields (``manifest["classes"] = ...``, ``manifest["panels"][i]["class"] = ...``);
        it is written last, as ``manifest.json``.
    infos : dict
        What each exporter's ``write`` returned, by key (also stored in the manifest).
    files : dict of str to str
        The kit's files so far, key -> name relative to ``folder`` (a folder name ends in
        ``/``); exporters writing more than their one file add them here.
    progress : callable, optional
        ``progress(stage, done, total)``.
    shared : dict
        Results shared between exporters (:meth:`cached`).
    """

    folder: Path
    pattern: Any
    normals: Any
    panels: list
    units: str
    thickness: float
    gap: float
    options: dict[str, Any] = field(default_factory=dict)
    manifest: dict[str, Any] = field(default_factory=dict)
    infos: dict[str, Any] = field(default_factory=dict)
    files: dict[str, str] = field(default_factory=dict)
    progress: Callable[[str, int, int], None] | None = None
    shared: dict[str, Any] = field(default_factory=dict)

    def option(self, name: str, default: Any = None) -> Any:
        """``options[name]``, ``default`` when missing or None."""
        value = self.options.get(name)
        return default if value is None else value

    def cached(self, name: str, compute: Callable[[], Any]) -> Any:
        """``compute()`` once per kit (e.g. congruence classes used by several exporters)."""
        if name not in self.shared:
            self.shared[name] = compute()
        return self.shared[name]

    def stage(self, name: str) -> Callable[[int, int], None] | None:
        """A ``progress(done, total)`` callback for stage ``name`` (None without progress)."""
        report = self.progress
        if report is None:
            return None
        return lambda done, total: report(name, done, total)


class KitExporter(abc.ABC):
    """Base class of the kit files' writers (registry rows with ``source == "kit"``).

    Subclass it, override :meth:`write` (and :meth:`enabled` / :meth:`prepare` when needed),
    and add one row to ``_KIT``. Instances are made with no arguments, once per kit.

    ``side_lane = True`` marks a writer that reads the context only and may run in a forked
    child process while the others run (:mod:`~checker_cad.fabrication.kit_lanes`): its
    ``write`` must not change ``ctx`` and must return a JSON-able info.
    """

    side_lane: bool = False

    def enabled(self, ctx: KitContext) -> bool:
        """Whether this kit writes the file (default: always)."""
        return True

    def prepare(self, ctx: KitContext) -> None:
        """Runs for every enabled exporter, in registry order, before any ``write``: add
        manifest fields (per panel: ``ctx.manifest["panels"][i]``) here."""

    @abc.abstractmethod
    def write(self, path: Path, ctx: KitContext) -> Mapping[str, Any] | None:
        """Write the file at ``path`` (inside ``ctx.folder``; the caller renames the folder,
        so writing in place is fine) and return an info dict for the manifest, or None."""
