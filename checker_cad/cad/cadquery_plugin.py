"""Checkerboard panels for cadquery: a function and a ``Workplane`` plugin giving a ``cq.Assembly``.

>>> import cadquery as cq                                                  # doctest: +SKIP
>>> from checker_cad.cad.cadquery_plugin import register
>>> register()                       # adds Workplane.checkerboard
>>> assy = (cq.Workplane().sphere(1000).faces().checkerboard(edge_length=200, thickness=20))
>>> show_object(assy)                # CQ-editor shows black and white panels

The assembly has two sub-assemblies, ``black`` and ``white``; every panel is a child named
``black-<id>`` / ``white-<id>`` (the manifest's panel ids) with its colour. The pipeline's
:class:`~checker_cad.pipeline.CheckerboardResult` is attached as ``assy.checker_result``.

cadquery is imported lazily.
"""

from __future__ import annotations

from typing import Any, Sequence

from checker_cad.cad.build123d_objects import BLACK, WHITE

__all__ = ["checkerboard_assembly", "assembly_from_result", "register", "workplane_checkerboard"]


def assembly_from_result(
    result: Any,
    *,
    name: str = "checkerboard",
    black_color: Sequence[float] = BLACK,
    white_color: Sequence[float] = WHITE,
) -> Any:
    """A ``cq.Assembly`` of the panels (solids) or pattern faces of a pipeline result."""
    import cadquery as cq

    from checker_cad.cad.build123d_objects import pattern_faces
    from checker_cad.fabrication.step import panel_solid

    assy = cq.Assembly(name=name)
    black = cq.Assembly(name="black", color=cq.Color(*black_color))
    white = cq.Assembly(name="white", color=cq.Color(*white_color))
    if result.panels is not None:
        for p in result.panels:
            target, col = (black, black_color) if p.kind == "black" else (white, white_color)
            target.add(cq.Solid(panel_solid(p)), name=f"{p.kind}-{p.id}", color=cq.Color(*col))
    else:
        bf, wf = pattern_faces(result.pattern)
        for i, f in enumerate(bf):
            black.add(cq.Shape.cast(f.wrapped), name=f"black-{i}", color=cq.Color(*black_color))
        for j, f in enumerate(wf):
            white.add(cq.Shape.cast(f.wrapped), name=f"white-{len(bf) + j}", color=cq.Color(*white_color))
    assy.add(black)
    assy.add(white)
    assy.checker_result = result  # type: ignore[attr-defined]
    return assy


def checkerboard_assembly(
    shape: Any,
    *,
    edge_length: float | None = None,
    thickness: float | None = None,
    planar: bool = False,
    ratio: Any = None,
    lam: float = 0.5,
    n_faces: int | None = None,
    name: str = "checkerboard",
    **kwargs: Any,
) -> Any:
    """Run the pipeline on a cadquery ``Workplane``/``Shape`` (or anything it accepts).

    Parameters
    ----------
    shape : cadquery Workplane or Shape, build123d/OCP shape, or file path
    edge_length, thickness, planar, ratio, lam, n_faces, **kwargs
        See :func:`checker_cad.pipeline.checkerboard`.
    name : str
        Name of the assembly.

    Returns
    -------
    cadquery.Assembly
    """
    from checker_cad.pipeline import checkerboard

    result = checkerboard(
        shape, edge_length=edge_length, n_faces=n_faces, planar=planar, thickness=thickness,
        ratio=ratio, lam=lam, **kwargs,
    )
    return assembly_from_result(result, name=name)


def workplane_checkerboard(self: Any, **kwargs: Any) -> Any:
    """``Workplane.checkerboard(**kwargs)``: panels on the faces on the stack (a cq.Assembly).

    With a solid on the stack its faces are used; see :func:`checkerboard_assembly`.
    """
    return checkerboard_assembly(self, **kwargs)


def register() -> None:
    """Add ``checkerboard`` to ``cadquery.Workplane`` (idempotent)."""
    import cadquery as cq

    cq.Workplane.checkerboard = workplane_checkerboard  # type: ignore[attr-defined]
