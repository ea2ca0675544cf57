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

import os
import re
from typing import Any, Callable

__all__ = ["canonical_step", "faceted_solid_volumes", "faceted_solid_volumes_file",
           "crossed_loops"]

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


def faceted_solid_volumes(text: str) -> tuple[list[str], list[float], int, list[int]]:
    """Re-read the faceted solids of a STEP file from its text: each
    ``MANIFOLD_SOLID_BREP``'s name and the signed volume its planar faces enclose, as written.

    Every face's polygon is the chain of its bound's oriented edges (reversed by a ``.F.``
    bound or face sense); the volume (``1/3 sum p_f . A_f`` over the faces, ``A_f`` the
    polygon's vector area) is positive when the faces wind outwards. Also counts the faces
    whose ``PLANE`` normal (with the face's sense) points against their winding, and lists the
    solids with a face whose bound crosses itself in its plane (a bow-tie: its signed volume
    can be positive while OCP's reader splits the loop and reads the solid inside out,
    issue 15; :func:`crossed_loops`). For files
    with one record per line, ``#id=TYPE(...)``, as the direct writer
    (:func:`~checker_cad.fabrication.step_writer.write_step_direct`) writes them.

    Returns
    -------
    names : list of str
    volumes : list of float
    n_against : int
        Faces whose plane normal disagrees with their winding (0 in a good file).
    crossed : list of int
        Positions of the solids with a self-crossing face (empty in a good file).
    """
    return _segment_volumes(text)


def faceted_solid_volumes_file(path: str | os.PathLike[str], *, chunk_bytes: int = 1 << 24
                               ) -> tuple[list[str], list[float], int, list[int]]:
    """:func:`faceted_solid_volumes` of a file, read block by block in bounded memory, by a
    second, independent parser (numpy on the bytes; the text one is regular expressions).

    The file is read ``chunk_bytes`` at a time and cut where a ``CARTESIAN_POINT`` record
    follows the solids of a block (the direct writer writes each block of panels' points,
    then their topology, then the solids); each piece is parsed alone. A solid referring to
    a record outside its piece is an error (``ValueError``), never a silently wrong volume.
    """
    names: list[str] = []
    volumes: list[float] = []
    against = 0
    crossed: list[int] = []
    rest = b""
    with open(path, "rb") as fh:
        while True:
            chunk = fh.read(chunk_bytes)
            buf = rest + chunk
            cut = len(buf) if not chunk else _block_end(buf)
            if cut > 0:
                n, v, a, c = _segment_volumes_bytes(buf[:cut])
                crossed += [len(names) + i for i in c]
                names += n
                volumes += v
                against += a
            rest = buf[cut:]
            if not chunk:
                break
    return names, volumes, against, crossed


def _block_end(buf: bytes) -> int:
    """Where the last complete block of ``buf`` ends: the start of the first
    ``CARTESIAN_POINT`` line after its last ``MANIFOLD_SOLID_BREP`` (0: none yet)."""
    last = buf.rfind(b"=MANIFOLD_SOLID_BREP(")
    if last < 0:
        return 0
    nxt = buf.find(b"=CARTESIAN_POINT(", last)
    if nxt < 0:
        return 0
    return buf.rfind(b"\n", 0, nxt) + 1


def _segment_volumes(text: str) -> tuple[list[str], list[float], int, list[int]]:
    """:func:`faceted_solid_volumes` of the records in ``text`` (ids shifted to start at 0;
    every reference of a solid must be among them), vectorised per record type."""
    import numpy as np

    by: dict[str, tuple[list[int], list[str]]] = {}
    for i, kind, args in _LINE.findall(text):
        entry = by.get(kind)
        if entry is None:
            entry = by[kind] = ([], [])
        entry[0].append(int(i))
        entry[1].append(args)
    if not by:
        return [], [], 0
    base = min(min(i) for i, _ in by.values())
    top = max(max(i) for i, _ in by.values()) - base + 1
    XYZ = np.zeros((top, 3))
    for kind in ("CARTESIAN_POINT", "DIRECTION"):
        rid, args_k = by.get(kind, ([], []))
        if rid:
            nums = np.array(re.findall(r"[-+0-9.Ee]+", ",".join(
                a[a.index("(") + 1:] for a in args_k)), float)
            XYZ[np.asarray(rid) - base] = nums.reshape(len(rid), 3)
    ref = np.zeros((top, 3), dtype=np.int64)  # the first three #refs of every record
    flag = np.zeros(top, dtype=bool)  # its last .T./.F.
    lstart = np.zeros(top, dtype=np.int64)  # EDGE_LOOP / CLOSED_SHELL: their lists
    lcount = np.zeros(top, dtype=np.int64)
    flat_lists = []
    n_flat = 0
    for kind in ("VERTEX_POINT", "EDGE_CURVE", "ORIENTED_EDGE", "FACE_OUTER_BOUND",
                 "AXIS2_PLACEMENT_3D", "PLANE", "ADVANCED_FACE", "EDGE_LOOP", "CLOSED_SHELL",
                 "MANIFOLD_SOLID_BREP"):
        rid_k, args = by.get(kind, ([], []))
        if not rid_k:
            continue
        rid = np.asarray(rid_k, dtype=np.int64) - base
        flat = np.array(list(map(int, _REF.findall(",".join(args)))), dtype=np.int64) - base
        count = np.array([a.count("#") for a in args], dtype=np.int64)
        off = np.cumsum(count) - count
        outside = (flat < 0) | (flat >= top)
        if outside.any():
            bad = int(rid[np.searchsorted(off, np.argmax(outside), side="right") - 1])
            raise ValueError(f"STEP record #{bad + base} ({kind}) refers to a record outside "
                             f"its block (#{base}..#{base + top - 1})")
        if kind in ("EDGE_LOOP", "CLOSED_SHELL"):
            lstart[rid], lcount[rid] = off + n_flat, count
            flat_lists.append(flat)
            n_flat += len(flat)
            continue
        for j in range(3):
            has = count > j
            ref[rid[has], j] = flat[off[has] + j]
        flag[rid] = [a.endswith(".T.") for a in args]
    lists = np.concatenate(flat_lists) if flat_lists else np.zeros(0, np.int64)
    solid_ids, solid_args = by.get("MANIFOLD_SOLID_BREP", ([], []))
    names = [a.split("'")[1] for a in solid_args]
    FA, face_solid = _gather(lists, lstart, lcount,
                             ref[np.asarray(solid_ids, dtype=np.int64) - base, 0])
    S, SF = _gather(lists, lstart, lcount, ref[ref[FA, 0], 0])
    return _volumes(XYZ, ref, flag, S, SF, FA, face_solid, len(names), names)


_KINDS = ("CARTESIAN_POINT", "DIRECTION", "VERTEX_POINT", "EDGE_CURVE", "ORIENTED_EDGE",
          "FACE_OUTER_BOUND", "AXIS2_PLACEMENT_3D", "PLANE", "ADVANCED_FACE", "EDGE_LOOP",
          "CLOSED_SHELL", "MANIFOLD_SOLID_BREP")


def _ref_numbers(a: Any, h: Any) -> Any:
    """The decimal number after every ``#`` at positions ``h`` of the bytes ``a`` ``(h,)``."""
    import numpy as np

    val = np.zeros(len(h), dtype=np.int64)
    active = np.ones(len(h), dtype=bool)
    for j in range(1, 20):
        pos = h + j
        inside = pos < len(a)
        d = a[np.minimum(pos, len(a) - 1)].astype(np.int64) - 48
        active &= inside & (d >= 0) & (d <= 9)
        if not active.any():
            break
        val = np.where(active, val * 10 + d, val)
    return val


def _segment_volumes_bytes(buf: bytes) -> tuple[list[str], list[float], int, list[int]]:
    """:func:`_segment_volumes` of the records in ``buf``, parsed with numpy on the bytes:
    lines, the record type after each ``=``, every ``#`` number, the trailing ``.T.``."""
    import numpy as np

    a = np.frombuffer(buf, dtype=np.uint8)
    nl = np.flatnonzero(a == 10)
    starts, ends = np.r_[0, nl[:-1] + 1], nl
    rec = (ends > starts) & (a[np.minimum(starts, max(len(a) - 1, 0))] == ord("#"))
    starts, ends = starts[rec], ends[rec]
    if not len(starts):
        return [], [], 0
    eqs = np.flatnonzero(a == ord("="))
    e = eqs[np.minimum(np.searchsorted(eqs, starts), len(eqs) - 1)]
    ok = (e > starts) & (e < ends)
    starts, ends, e = starts[ok], ends[ok], e[ok]
    W = a[np.minimum(e[:, None] + 1 + np.arange(21), len(a) - 1)]  # the type's first bytes
    kind = np.full(len(starts), -1)
    for k, name in enumerate(_KINDS):
        word = np.frombuffer((name + "(").encode(), dtype=np.uint8)
        kind[np.all(W[:, : len(word)] == word, axis=1)] = k
    h = np.flatnonzero(a == ord("#"))
    line = np.searchsorted(starts, h, side="right") - 1
    keep = (line >= 0) & (h < ends[np.maximum(line, 0)])
    h, line = h[keep], line[keep]
    num = _ref_numbers(a, h)
    first = np.searchsorted(line, np.arange(len(starts)))
    ids = num[np.minimum(first, len(num) - 1)]
    base = int(ids.min())
    ids, top = ids - base, int(ids.max()) - base + 1
    is_ref = h != starts[line]  # every # but the record's own id
    rline, rnum = line[is_ref], num[is_ref] - base
    rank = np.arange(len(rline)) - np.searchsorted(rline, rline)
    parsed = kind[rline] >= 2
    outside = parsed & ((rnum < 0) | (rnum >= top))
    if outside.any():
        bad = int(ids[rline[np.argmax(outside)]]) + base
        raise ValueError(f"STEP record #{bad} ({_KINDS[kind[rline[np.argmax(outside)]]]}) "
                         f"refers to a record outside its block (#{base}..#{base + top - 1})")
    XYZ = np.zeros((top, 3))
    for k in (0, 1):
        sel = np.flatnonzero(kind == k)
        if len(sel):
            lo = e[sel] + len(_KINDS[k]) + 6  # after =TYPE('',(
            text = b",".join(buf[i:j] for i, j in zip(lo.tolist(), (ends[sel] - 3).tolist()))
            XYZ[ids[sel]] = np.array(text.split(b","), dtype=np.float64).reshape(len(sel), 3)
    ref = np.zeros((top, 3), dtype=np.int64)
    fixed = parsed & ~np.isin(kind[rline], (9, 10)) & (rank < 3)
    ref[ids[rline[fixed]], rank[fixed]] = rnum[fixed]
    flag = np.zeros(top, dtype=bool)
    has_flag = (kind >= 2) & ~np.isin(kind, (9, 10))
    T = (a[ends - 5] == ord(".")) & (a[ends - 4] == ord("T")) & (a[ends - 3] == ord("."))
    flag[ids[has_flag]] = T[has_flag]
    in_list = np.isin(kind[rline], (9, 10))
    lists = rnum[in_list]
    lline = rline[in_list]
    lstart = np.zeros(top, dtype=np.int64)
    lcount = np.zeros(top, dtype=np.int64)
    owners, first_at, counts = np.unique(lline, return_index=True, return_counts=True)
    lstart[ids[owners]], lcount[ids[owners]] = first_at, counts
    solids = np.flatnonzero(kind == 11)
    names = [buf[i:j].decode("ascii").split("'")[1]
             for i, j in zip(starts[solids].tolist(), ends[solids].tolist())]
    FA, face_solid = _gather(lists, lstart, lcount, ref[ids[solids], 0])
    S, SF = _gather(lists, lstart, lcount, ref[ref[FA, 0], 0])
    return _volumes(XYZ, ref, flag, S, SF, FA, face_solid, len(names), names)


def _gather(lists: Any, lstart: Any, lcount: Any, owners: Any) -> tuple[Any, Any]:
    """The list members ``(m,)`` of records ``owners (k,)`` (CSR ``lists``, ``lstart``,
    ``lcount`` by record id) concatenated, and each member's owner position ``(m,)``."""
    import numpy as np

    counts = lcount[owners]
    total = int(counts.sum())
    first = np.repeat(lstart[owners] - (np.cumsum(counts) - counts), counts)
    return lists[first + np.arange(total)], np.repeat(np.arange(len(owners)), counts)


def _volumes(XYZ: Any, ref: Any, flag: Any, S: Any, SF: Any, FA: Any, face_solid: Any,
             n_solids: int, names: list[str]) -> tuple[list[str], list[float], int, list[int]]:
    """Signed volumes of the solids from their faces' oriented-edge slots ``S (s,)`` (face of
    each ``SF (s,)``; faces ``FA (f,)``, solid of each ``face_solid (f,)``), see
    :func:`faceted_solid_volumes`."""
    import numpy as np

    if not len(S):
        return names, [0.0] * n_solids, 0, []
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
                          minlength=n_solids)
    n = XYZ[ref[ref[ref[FA, 1], 0], 1]] * np.where(flag[FA], 1.0, -1.0)[:, None]
    against = int(np.count_nonzero(np.einsum("fi,fi->f", n, A) <= 0))
    sizes = np.diff(np.r_[start, len(S)])
    bad = np.asarray(face_solid, dtype=np.int64)[crossed_loops(Q, start, sizes, n)]
    return names, [float(v) for v in volumes], against, sorted(set(bad.tolist()))


#: relative size (of the loop's squared extent) below which an orientation counts as zero:
#: loops that only touch themselves are not reported, only proper crossings
CROSS_TOL = 1e-12


def crossed_loops(Q: Any, start: Any, sizes: Any, normal: Any) -> Any:
    """Which planar polygons cross themselves (two non-adjacent edges properly crossing).

    Parameters
    ----------
    Q : (s, 3) float64
        The corners of all polygons, polygon after polygon, each in its loop order.
    start : (f,) int64
        First corner of every polygon in ``Q``; ``sizes (f,)`` int64 its number of corners.
    normal : (f, 3) float64
        A normal of every polygon's plane (its length does not matter; zero: flagged).

    Returns
    -------
    (f,) bool
        True where a polygon is not simple (a bow-tie quad, a figure eight).
    """
    import numpy as np

    start, sizes = np.asarray(start, dtype=np.int64), np.asarray(sizes, dtype=np.int64)
    n = np.asarray(normal, dtype=np.float64)
    n = n / np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-300)
    out = np.zeros(len(start), dtype=bool)
    # an in-plane frame per polygon: u along the axis least aligned with the normal
    axis = np.eye(3)[np.argmin(np.abs(n), axis=1)]
    u = np.cross(n, axis)
    u /= np.maximum(np.linalg.norm(u, axis=1, keepdims=True), 1e-300)
    v = np.cross(n, u)
    for k in np.unique(sizes[sizes >= 4]).tolist():  # triangles are always simple
        fk = np.flatnonzero(sizes == k)
        X = np.asarray(Q, dtype=np.float64)[start[fk, None] + np.arange(k)]  # (g, k, 3)
        X = X - X.mean(axis=1, keepdims=True)
        x = np.stack([np.einsum("gki,gi->gk", X, u[fk]), np.einsum("gki,gi->gk", X, v[fk])],
                     axis=2)  # (g, k, 2)
        i, j = np.triu_indices(k, 2)
        keep = ~((i == 0) & (j == k - 1))  # the last and first edges are adjacent
        i, j = i[keep], j[keep]
        a, b = x[:, i], x[:, (i + 1) % k]
        c, d = x[:, j], x[:, (j + 1) % k]
        tol = CROSS_TOL * np.einsum("gki,gki->g", x, x)[:, None]

        def orient(p: Any, q: Any, r: Any) -> Any:
            return ((q[..., 0] - p[..., 0]) * (r[..., 1] - p[..., 1])
                    - (q[..., 1] - p[..., 1]) * (r[..., 0] - p[..., 0]))

        d1, d2, d3, d4 = orient(c, d, a), orient(c, d, b), orient(a, b, c), orient(a, b, d)
        cross = (((d1 > tol) & (d2 < -tol)) | ((d1 < -tol) & (d2 > tol))) & (
            ((d3 > tol) & (d4 < -tol)) | ((d3 < -tol) & (d4 > tol)))
        out[fk] = cross.any(axis=1)
    out |= ~np.isfinite(n).all(axis=1) | (np.abs(n).sum(axis=1) == 0)
    return out
