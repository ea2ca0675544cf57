"""Make a STEP file written by OCCT byte-reproducible (pure text, no CAD import).

OCCT's STEP writer puts the writing time into the header's ``FILE_NAME``, numbers the
``NEXT_ASSEMBLY_USAGE_OCCURRENCE`` ids with a counter that runs on over a process's files, and
writes the colour section (from the first
``MECHANICAL_DESIGN_GEOMETRIC_PRESENTATION_REPRESENTATION`` on) in a hash-map order that
changes from run to run. :func:`canonical_step` fixes all three: the time stamp becomes
:func:`~checker_cad.io.reproducible.iso_timestamp`, the occurrence ids count 1, 2, ... in file
order, and the colour section is renumbered in a canonical order (its presentation records
sorted by their content, each followed by the records it refers to, depth first). The
geometry before the colour section is left byte for byte.
"""

from __future__ import annotations

import re
from typing import Callable

__all__ = ["canonical_step", "faceted_solid_volumes"]

_RECORD = re.compile(r"#(\d+) = (.*?);\n(?=#\d+ = |ENDSEC;)", re.DOTALL)
_REF = re.compile(r"#(\d+)")
_ROOT = "MECHANICAL_DESIGN_GEOMETRIC_PRESENTATION_REPRESENTATION"
_NAUO = re.compile(r"NEXT_ASSEMBLY_USAGE_OCCURRENCE\('\d+'")
_FILE_NAME = re.compile(r"(FILE_NAME\('(?:[^']|'')*',)'[^']*'")


def _renumber_occurrences(text: str) -> str:
    counter = iter(range(1, 1 << 62))
    return _NAUO.sub(lambda m: f"NEXT_ASSEMBLY_USAGE_OCCURRENCE('{next(counter)}'", text)


def canonical_step(text: str, timestamp: str) -> str:
    """The canonical form of an OCCT STEP file's text (see the module docstring).

    Parameters
    ----------
    text : str
        The whole file (``ISO-10303-21;`` ... ``END-ISO-10303-21;``).
    timestamp : str
        The header's time stamp, ``YYYY-MM-DDTHH:MM:SS``.
    """
    text = _FILE_NAME.sub(lambda m: f"{m.group(1)}'{timestamp}'", text, count=1)
    text = _renumber_occurrences(text)
    start = text.find(f" = {_ROOT}(")
    if start < 0:
        return text
    start = text.rfind("\n", 0, start) + 1  # the line of the first presentation record
    end = text.find("ENDSEC;", start)
    section = text[start:end] + "ENDSEC;"  # the lookahead of the last record
    # OCCT wraps long records, so where a line breaks depends on the ids: join the lines
    records = {int(m.group(1)): re.sub(r"\n\s*", "", m.group(2))
               for m in _RECORD.finditer(section)}
    if not records:
        return text
    return text[:start] + _canonical_section(records) + text[end:]


def _canonical_section(records: dict[int, str]) -> str:
    """Renumber and reorder the colour section's records (``{id: body}``)."""
    deep: dict[int, str] = {}

    def key(i: int) -> str:  # the record's content with its in-section references expanded
        if i not in deep:
            deep[i] = ""  # guards a (malformed) cycle
            deep[i] = _REF.sub(lambda m: "{" + key(int(m.group(1))) + "}"
                               if int(m.group(1)) in records else m.group(0), records[i])
        return deep[i]

    def sorted_refs(body: str) -> str:  # the root's list of styled items, in content order
        def fix(m: re.Match[str]) -> str:
            refs = _REF.findall(m.group(0))
            if len(refs) < 2 or not all(int(r) in records for r in refs):
                return m.group(0)
            return "(" + ",".join("#" + r for r in sorted(refs, key=lambda r: key(int(r)))) + ")"
        return re.sub(r"\((?:\s*#\d+\s*,?)+\)", fix, body)

    roots = [i for i, body in records.items() if body.startswith(_ROOT)]
    for i in roots:
        records[i] = sorted_refs(records[i])
        deep.pop(i, None)
    order: list[int] = []
    seen: set[int] = set()

    def visit(i: int) -> None:
        stack = [i]
        while stack:
            j = stack.pop()
            if j in seen:
                continue
            seen.add(j)
            order.append(j)
            kids = [int(r) for r in _REF.findall(records[j]) if int(r) in records]
            stack.extend(reversed(kids))

    for i in sorted(roots, key=key) + sorted(records, key=key):
        visit(i)
    first = min(records)
    new = {old: first + k for k, old in enumerate(order)}
    sub: Callable[[re.Match[str]], str] = (
        lambda m: f"#{new[int(m.group(1))]}" if int(m.group(1)) in new else m.group(0))
    return "".join(f"#{new[i]} = {_REF.sub(sub, records[i])};\n" for i in order)



_LINE = re.compile(r"^#(\d+)=([A-Z_0-9]+)\((.*)\);$", re.MULTILINE)


def faceted_solid_volumes(text: str) -> tuple[list[str], list[float], int]:
    """Re-read the faceted solids of a STEP file from its text: each
    ``MANIFOLD_SOLID_BREP``'s name and the signed volume its planar faces enclose, as written.

    Every face's polygon is the chain of its bound's oriented edges (reversed by a ``.F.``
    bound or face sense); the volume (``1/3 sum p_f . A_f`` over the faces, ``A_f`` the
    polygon's vector area) is positive when the faces wind outwards. Also counts the faces
    whose ``PLANE`` normal (with the face's sense) points against their winding. For files
    with one record per line, ``#id=TYPE(...)``, as the direct writer
    (:func:`~checker_cad.fabrication.step_writer.write_step_direct`) writes them.

    Returns
    -------
    names : list of str
    volumes : list of float
    n_against : int
        Faces whose plane normal disagrees with their winding (0 in a good file).
    """
    import numpy as np

    by: dict[str, list[tuple[int, str]]] = {}
    for i, kind, args in _LINE.findall(text):
        by.setdefault(kind, []).append((int(i), args))
    top = 1 + max((i for rows in by.values() for i, _ in rows), default=0)
    XYZ = np.zeros((top, 3))
    for kind in ("CARTESIAN_POINT", "DIRECTION"):
        rows = by.get(kind, [])
        if rows:
            nums = np.array(re.findall(r"[-+0-9.Ee]+", ",".join(a[a.index("(") + 1:]
                                                                for _, a in rows)), float)
            XYZ[[i for i, _ in rows]] = nums.reshape(len(rows), 3)
    ref = np.zeros((top, 3), dtype=np.int64)  # the first three #refs of every record
    flag = np.zeros(top, dtype=bool)  # its last .T./.F.
    lists: dict[int, list[int]] = {}
    for kind in ("VERTEX_POINT", "EDGE_CURVE", "ORIENTED_EDGE", "FACE_OUTER_BOUND",
                 "AXIS2_PLACEMENT_3D", "PLANE", "ADVANCED_FACE", "EDGE_LOOP", "CLOSED_SHELL",
                 "MANIFOLD_SOLID_BREP"):
        for i, a in by.get(kind, []):
            r = [int(x) for x in _REF.findall(a)]
            if kind in ("EDGE_LOOP", "CLOSED_SHELL"):
                lists[i] = r
            else:
                ref[i, :min(3, len(r))] = r[:3]
                flag[i] = a.endswith(".T.")
    names, slots, slot_face, face_solid, faces = [], [], [], [], []
    for i, a in by.get("MANIFOLD_SOLID_BREP", []):
        names.append(a.split("'")[1])
        for f in lists[int(ref[i, 0])]:
            loop = lists[int(ref[ref[f, 0], 0])]
            slots += loop
            slot_face += [len(faces)] * len(loop)
            faces.append(f)
            face_solid.append(len(names) - 1)
    S, SF, FA = (np.asarray(x, dtype=np.int64) for x in (slots, slot_face, faces))
    edge = ref[S, 0]
    Q = XYZ[ref[np.where(flag[S], ref[edge, 0], ref[edge, 1]), 0]]  # each slot's start point
    start = np.flatnonzero(np.r_[True, SF[1:] != SF[:-1]])
    nxt = np.arange(len(S)) + 1
    nxt[np.r_[start[1:] - 1, len(S) - 1]] = start
    A = 0.5 * np.add.reduceat(np.cross(Q, Q[nxt]), start, axis=0)  # (f, 3) vector areas
    # the outward area vector by the winding (a .F. bound runs the other way), and the
    # outward normal by the plane (a .F. face sense turns it)
    A *= np.where(flag[ref[FA, 0]], 1.0, -1.0)[:, None]
    vol = np.einsum("fi,fi->f", Q[start], A) / 3.0
    volumes = np.bincount(np.asarray(face_solid, dtype=np.int64), weights=vol,
                          minlength=len(names))
    n = XYZ[ref[ref[ref[FA, 1], 0], 1]] * np.where(flag[FA], 1.0, -1.0)[:, None]
    against = int(np.count_nonzero(np.einsum("fi,fi->f", n, A) <= 0))
    return names, [float(v) for v in volumes], against
