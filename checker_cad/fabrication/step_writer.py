"""A direct STEP AP214 writer for faceted planar B-rep solids (no OCP in the loop).

OCP's translator costs about 4 ms per solid; every panel of a kit is a polyhedron with planar
faces, whose exact B-rep is a short list of entities.  :func:`write_step_direct` writes them
as text, in blocks of ``chunk`` panels, numbering and formatting each entity type for a whole
block at once:

* per vertex ``CARTESIAN_POINT`` + ``VERTEX_POINT``; per edge ``DIRECTION``, ``VECTOR``,
  ``LINE`` and ``EDGE_CURVE`` (shared by its two faces, each with an ``ORIENTED_EDGE``);
* per face ``EDGE_LOOP``, ``FACE_OUTER_BOUND``, a ``PLANE`` on an ``AXIS2_PLACEMENT_3D``
  (outward Newell normal, first edge as reference direction) and an ``ADVANCED_FACE``;
* per panel ``CLOSED_SHELL``, ``MANIFOLD_SOLID_BREP``, an ``ADVANCED_BREP_SHAPE_REPRESENTATION``
  and its ``PRODUCT`` (named ``<kind>_<id>``; its description holds the class name when
  given), and a ``STYLED_ITEM`` that gives the solid its colour.

The parts are the components of one root assembly ``checker_cad_kit`` (each placed once,
in place: ``NEXT_ASSEMBLY_USAGE_OCCURRENCE`` + ``CONTEXT_DEPENDENT_SHAPE_REPRESENTATION``
with an identity ``ITEM_DEFINED_TRANSFORMATION``), as OCP's XCAF writer lays them out; in
the panels' length unit (an SI unit; millimetres otherwise), with the header time from
:func:`~checker_cad.io.reproducible.iso_timestamp`: the same panels give the same bytes.
"""

from __future__ import annotations

import os
from typing import Any, Sequence, TextIO

import numpy as np
from numpy.typing import NDArray

from checker_cad.errors import ExportError

__all__ = ["write_step_direct", "DARK", "LIGHT"]

#: RGB colours of black and white panels (as OCP's writer uses)
DARK = (0.10, 0.11, 0.13)
LIGHT = (0.95, 0.93, 0.88)
_F = "%.12E"
#: entities written per panel after its faces
_PER_PANEL = 14
#: ids of the root assembly's entities (see :func:`_header`)
_ORIGIN, _ROOT_PD, _ROOT_REP = 13, 16, 18
#: first free id after the header's entities
_FIRST = 20


#: STEP ``LENGTH_UNIT`` entities of the kit's units (the input's own unit; mm otherwise)
STEP_LENGTH_UNITS = {
    "mm": "(LENGTH_UNIT()NAMED_UNIT(*)SI_UNIT(.MILLI.,.METRE.))",
    "cm": "(LENGTH_UNIT()NAMED_UNIT(*)SI_UNIT(.CENTI.,.METRE.))",
    "dm": "(LENGTH_UNIT()NAMED_UNIT(*)SI_UNIT(.DECI.,.METRE.))",
    "m": "(LENGTH_UNIT()NAMED_UNIT(*)SI_UNIT($,.METRE.))",
    "km": "(LENGTH_UNIT()NAMED_UNIT(*)SI_UNIT(.KILO.,.METRE.))",
    "um": "(LENGTH_UNIT()NAMED_UNIT(*)SI_UNIT(.MICRO.,.METRE.))",
}


def _header(name: str, timestamp: str, units: str = "mm") -> str:
    unit = STEP_LENGTH_UNITS.get(str(units).lower(), STEP_LENGTH_UNITS["mm"])
    return (
        "ISO-10303-21;\nHEADER;\n"
        "FILE_DESCRIPTION(('checker_cad panel kit'),'2;1');\n"
        f"FILE_NAME('{name}','{timestamp}',(''),(''),'checker_cad','checker_cad direct STEP','');\n"
        "FILE_SCHEMA(('AUTOMOTIVE_DESIGN { 1 0 10303 214 1 1 1 1 }'));\nENDSEC;\nDATA;\n"
        "#1=APPLICATION_CONTEXT('automotive_design');\n"
        "#2=APPLICATION_PROTOCOL_DEFINITION('international standard','automotive_design',2000,#1);\n"
        "#3=PRODUCT_CONTEXT('',#1,'mechanical');\n"
        "#4=PRODUCT_DEFINITION_CONTEXT('part definition',#1,'design');\n"
        f"#5={unit};\n"
        "#6=(NAMED_UNIT(*)PLANE_ANGLE_UNIT()SI_UNIT($,.RADIAN.));\n"
        "#7=(NAMED_UNIT(*)SI_UNIT($,.STERADIAN.)SOLID_ANGLE_UNIT());\n"
        "#8=UNCERTAINTY_MEASURE_WITH_UNIT(LENGTH_MEASURE(1.E-07),#5,'distance_accuracy_value',"
        "'confusion accuracy');\n"
        "#9=(GEOMETRIC_REPRESENTATION_CONTEXT(3)GLOBAL_UNCERTAINTY_ASSIGNED_CONTEXT((#8))"
        "GLOBAL_UNIT_ASSIGNED_CONTEXT((#5,#6,#7))REPRESENTATION_CONTEXT('Context #1',"
        "'3D Context with UNIT and UNCERTAINTY'));\n"
        "#10=CARTESIAN_POINT('',(0.,0.,0.));\n#11=DIRECTION('',(0.,0.,1.));\n"
        "#12=DIRECTION('',(1.,0.,0.));\n#13=AXIS2_PLACEMENT_3D('',#10,#11,#12);\n"
        "#14=PRODUCT('checker_cad_kit','checker_cad_kit','',(#3));\n"
        "#15=PRODUCT_DEFINITION_FORMATION('','',#14);\n"
        "#16=PRODUCT_DEFINITION('design','',#15,#4);\n"
        "#17=PRODUCT_DEFINITION_SHAPE('','',#16);\n"
        "#18=SHAPE_REPRESENTATION('checker_cad_kit',(#13),#9);\n"
        "#19=SHAPE_DEFINITION_REPRESENTATION(#17,#18);\n"
    )


def _styles(out: TextIO, colours: Sequence[tuple[float, float, float]], start: int) -> list[int]:
    """Write one presentation style per colour from id ``start``; their style ids."""
    ids = []
    for j, (r, g, b) in enumerate(colours):
        i = start + 7 * j
        out.write(f"#{i}=COLOUR_RGB('',{r:.6f},{g:.6f},{b:.6f});\n"
                  f"#{i + 1}=FILL_AREA_STYLE_COLOUR('',#{i});\n"
                  f"#{i + 2}=FILL_AREA_STYLE('',(#{i + 1}));\n"
                  f"#{i + 3}=SURFACE_STYLE_FILL_AREA(#{i + 2});\n"
                  f"#{i + 4}=SURFACE_SIDE_STYLE('',(#{i + 3}));\n"
                  f"#{i + 5}=SURFACE_STYLE_USAGE(.BOTH.,#{i + 4});\n"
                  f"#{i + 6}=PRESENTATION_STYLE_ASSIGNMENT((#{i + 5}));\n")
        ids.append(i + 6)
    return ids


def _topology(panels: Sequence[Any]) -> dict[str, NDArray]:
    """Flattened B-rep of a block of panels.

    Returns arrays: ``P (v, 3)`` points; ``vert_owner (v,)``; ``slot_v (s,)`` face corner
    vertex ids (global), ``slot_face (s,)``, ``face_start (f,)``, ``face_owner (f,)``;
    ``edge (e, 2)`` unique edges (start < end), ``slot_edge (s,)`` and ``slot_forward (s,)``.
    """
    nv = np.array([len(p.V) for p in panels], dtype=np.int64)
    voff = np.concatenate([[0], np.cumsum(nv)[:-1]])
    P = np.concatenate([np.asarray(p.V, dtype=np.float64) for p in panels])
    faces = [np.asarray(f, dtype=np.int64) + o for p, o in zip(panels, voff.tolist()) for f in p.faces]
    face_owner = np.repeat(np.arange(len(panels)), [len(p.faces) for p in panels])
    sizes = np.array([len(f) for f in faces], dtype=np.int64)
    slot_v = np.concatenate(faces)
    face_start = np.concatenate([[0], np.cumsum(sizes)[:-1]])
    slot_face = np.repeat(np.arange(len(faces)), sizes)
    pos = np.arange(len(slot_v)) - face_start[slot_face]
    nxt = face_start[slot_face] + (pos + 1) % sizes[slot_face]
    a, b = slot_v, slot_v[nxt]
    lo, hi = np.minimum(a, b), np.maximum(a, b)
    keys = lo * len(P) + hi
    uniq, slot_edge = np.unique(keys, return_inverse=True)
    edge = np.stack([uniq // len(P), uniq % len(P)], axis=1)
    return {"P": P, "vert_owner": np.repeat(np.arange(len(panels)), nv), "slot_v": slot_v,
            "slot_next": slot_v[nxt], "slot_face": slot_face, "face_start": face_start,
            "face_sizes": sizes, "face_owner": face_owner, "edge": edge,
            "slot_edge": slot_edge.ravel(), "slot_forward": a < b}


def _fmt3(X: NDArray[np.float64]) -> list[str]:
    return [f"{_F % x},{_F % y},{_F % z}" for x, y, z in X.tolist()]


def _block(out: TextIO, panels: Sequence[Any], start: int, names: list[str], descr: list[str],
           style_of: list[int]) -> tuple[int, list[int]]:
    """Write the entities of a block of panels from id ``start``; (next id, styled item ids)."""
    t = _topology(panels)
    P, edge = t["P"], t["edge"]
    nv, ne, ns, nf, npn = len(P), len(edge), len(t["slot_v"]), len(t["face_start"]), len(panels)
    # id ranges, one per entity type
    cp = start
    vp = cp + nv
    dr = vp + nv
    vc = dr + ne
    ln = vc + ne
    ec = ln + ne
    oe = ec + ne
    el = oe + ns
    fb = el + nf
    fn = fb + nf
    fx = fn + nf
    ax = fx + nf
    pl = ax + nf
    af = pl + nf
    per = af + nf
    nxt_id = per + _PER_PANEL * npn
    w = out.write
    w("".join(f"#{cp + i}=CARTESIAN_POINT('',({s}));\n" for i, s in enumerate(_fmt3(P))))
    w("".join(f"#{vp + i}=VERTEX_POINT('',#{cp + i});\n" for i in range(nv)))
    d = P[edge[:, 1]] - P[edge[:, 0]]
    length = np.linalg.norm(d, axis=1)
    if np.any(length <= 0):
        raise ExportError("a panel has a zero-length edge; it cannot be written as STEP")
    w("".join(f"#{dr + i}=DIRECTION('',({s}));\n" for i, s in enumerate(_fmt3(d / length[:, None]))))
    w("".join(f"#{vc + i}=VECTOR('',#{dr + i},{_F % L});\n" for i, L in enumerate(length.tolist())))
    e0 = edge[:, 0].tolist()
    e1 = edge[:, 1].tolist()
    w("".join(f"#{ln + i}=LINE('',#{cp + e0[i]},#{vc + i});\n" for i in range(ne)))
    w("".join(f"#{ec + i}=EDGE_CURVE('',#{vp + e0[i]},#{vp + e1[i]},#{ln + i},.T.);\n"
              for i in range(ne)))
    se = t["slot_edge"].tolist()
    fw = t["slot_forward"].tolist()
    w("".join(f"#{oe + i}=ORIENTED_EDGE('',*,*,#{ec + se[i]},{'.T.' if fw[i] else '.F.'});\n"
              for i in range(ns)))
    fs, fz = t["face_start"].tolist(), t["face_sizes"].tolist()
    w("".join("#%d=EDGE_LOOP('',(%s));\n" % (el + f, ",".join(
        f"#{oe + s}" for s in range(fs[f], fs[f] + fz[f]))) for f in range(nf)))
    w("".join(f"#{fb + f}=FACE_OUTER_BOUND('',#{el + f},.T.);\n" for f in range(nf)))
    normal, ref = _face_frames(P, t)
    w("".join(f"#{fn + f}=DIRECTION('',({s}));\n" for f, s in enumerate(_fmt3(normal))))
    w("".join(f"#{fx + f}=DIRECTION('',({s}));\n" for f, s in enumerate(_fmt3(ref))))
    first = t["slot_v"][t["face_start"]].tolist()
    w("".join(f"#{ax + f}=AXIS2_PLACEMENT_3D('',#{cp + first[f]},#{fn + f},#{fx + f});\n"
              for f in range(nf)))
    w("".join(f"#{pl + f}=PLANE('',#{ax + f});\n" for f in range(nf)))
    w("".join(f"#{af + f}=ADVANCED_FACE('',(#{fb + f}),#{pl + f},.T.);\n" for f in range(nf)))
    fo = np.concatenate([[0], np.cumsum(np.bincount(t["face_owner"], minlength=npn))])
    styled = []
    for k in range(npn):
        i = per + _PER_PANEL * k
        shell = ",".join(f"#{af + f}" for f in range(int(fo[k]), int(fo[k + 1])))
        nm = names[k]
        w(f"#{i}=CLOSED_SHELL('',({shell}));\n#{i + 1}=MANIFOLD_SOLID_BREP('{nm}',#{i});\n"
          f"#{i + 2}=ADVANCED_BREP_SHAPE_REPRESENTATION('{nm}',(#{i + 1},#{_ORIGIN}),#9);\n"
          f"#{i + 3}=PRODUCT('{nm}','{nm}','{descr[k]}',(#3));\n"
          f"#{i + 4}=PRODUCT_DEFINITION_FORMATION('','',#{i + 3});\n"
          f"#{i + 5}=PRODUCT_DEFINITION('design','',#{i + 4},#4);\n"
          f"#{i + 6}=PRODUCT_DEFINITION_SHAPE('','',#{i + 5});\n"
          f"#{i + 7}=SHAPE_DEFINITION_REPRESENTATION(#{i + 6},#{i + 2});\n"
          f"#{i + 8}=STYLED_ITEM('color',(#{style_of[k]}),#{i + 1});\n"
          # the part's occurrence in the root assembly, in place (identity transformation)
          f"#{i + 9}=NEXT_ASSEMBLY_USAGE_OCCURRENCE('{nm}','{nm}','',#{_ROOT_PD},#{i + 5},$);\n"
          f"#{i + 10}=PRODUCT_DEFINITION_SHAPE('','',#{i + 9});\n"
          f"#{i + 11}=ITEM_DEFINED_TRANSFORMATION('','',#{_ORIGIN},#{_ORIGIN});\n"
          f"#{i + 12}=(REPRESENTATION_RELATIONSHIP('','',#{i + 2},#{_ROOT_REP})"
          f"REPRESENTATION_RELATIONSHIP_WITH_TRANSFORMATION(#{i + 11})"
          f"SHAPE_REPRESENTATION_RELATIONSHIP());\n"
          f"#{i + 13}=CONTEXT_DEPENDENT_SHAPE_REPRESENTATION(#{i + 12},#{i + 10});\n")
        styled.append(i + 8)
    return nxt_id, styled


def _face_frames(P: NDArray[np.float64], t: dict) -> tuple[NDArray, NDArray]:
    """Unit outward (Newell) normal and in-plane reference direction of every face ``(f, 3)``."""
    a, b = P[t["slot_v"]], P[t["slot_next"]]
    terms = np.stack([(a[:, 1] - b[:, 1]) * (a[:, 2] + b[:, 2]),
                      (a[:, 2] - b[:, 2]) * (a[:, 0] + b[:, 0]),
                      (a[:, 0] - b[:, 0]) * (a[:, 1] + b[:, 1])], axis=1)
    n = np.add.reduceat(terms, t["face_start"], axis=0)
    norm = np.linalg.norm(n, axis=1)
    if np.any(norm <= 0):
        raise ExportError("a panel has a degenerate (zero-area) face; it cannot be written as STEP")
    n /= norm[:, None]
    e = b[t["face_start"]] - a[t["face_start"]]
    e -= np.einsum("fi,fi->f", e, n)[:, None] * n
    e /= np.maximum(np.linalg.norm(e, axis=1, keepdims=True), 1e-300)
    return n, e


def write_step_direct(
    path: str | os.PathLike[str],
    panels: Sequence[Any],
    *,
    classes: Any = None,
    chunk: int = 2000,
    progress: Any = None,
    units: str = "mm",
) -> dict[str, Any]:
    """Write every panel as a named, coloured solid of one STEP AP214 file, atomically.

    Parameters
    ----------
    path : path-like
    panels : sequence of Panel
        ``V`` and ``faces`` (outward oriented planar polygons), ``kind``, ``id``, ``volume``.
    classes : CongruenceResult, optional
        Puts each panel's class name into its product description.
    chunk : int
        Panels formatted per block (bounds memory).
    progress : callable, optional
        ``progress(n_done, n_total)``.
    units : str
        The length unit of the panels' coordinates (a key of :data:`STEP_LENGTH_UNITS`; any
        other unit is labelled millimetres).

    Returns
    -------
    dict
        ``{"n_solids", "volume" (sum of the panels' volumes), "named": True, "writer": "direct"}``.
    """
    from checker_cad.io.atomic import atomic_path
    from checker_cad.io.reproducible import iso_timestamp

    names = [f"{p.kind}_{p.id}" for p in panels]
    descr = classes.names() if classes is not None else [""] * len(panels)
    try:
        with atomic_path(path) as tmp, open(tmp, "w", encoding="ascii", newline="\n") as out:
            out.write(_header(os.path.basename(os.fspath(path)), iso_timestamp(), units))
            style = _styles(out, [DARK, LIGHT], _FIRST)
            style_of = [style[0] if p.kind == "black" else style[1] for p in panels]
            nid, styled = _FIRST + 7 * 2, []
            for lo in range(0, len(panels), chunk):
                hi = min(lo + chunk, len(panels))
                nid, s = _block(out, panels[lo:hi], nid, names[lo:hi], descr[lo:hi],
                                style_of[lo:hi])
                styled += s
                if progress is not None:
                    progress(hi, len(panels))
            out.write(f"#{nid}=MECHANICAL_DESIGN_GEOMETRIC_PRESENTATION_REPRESENTATION('',("
                      + ",".join(f"#{i}" for i in styled) + "),#9);\n")
            out.write("ENDSEC;\nEND-ISO-10303-21;\n")
    except OSError as err:
        raise ExportError(f"cannot write STEP file {path}: {err}") from err
    return {"n_solids": len(panels), "volume": float(sum(p.volume for p in panels)),
            "named": True, "writer": "direct"}
