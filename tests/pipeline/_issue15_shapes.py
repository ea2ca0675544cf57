"""The CAD shapes of issue 15, built with build123d (shared by the region tests)."""

from __future__ import annotations

import math


def fillet_box():
    """A 200 x 160 x 120 box with every edge filleted (radius 10): 26 faces, one smooth
    region (the fillets are tangent to the sides)."""
    import build123d as bd

    return bd.fillet(bd.Box(200, 160, 120).edges(), radius=10)


def narrow_strip():
    """A block with a 6 wide step face (200 x 6) and a 20 high riser, between sharp edges."""
    import build123d as bd

    a = bd.Box(200, 120, 100, align=(bd.Align.MIN,) * 3)
    b = bd.Box(200, 114, 20, align=(bd.Align.MIN,) * 3).moved(bd.Location((0, 0, 100)))
    return a + b


def nurbs_torus():
    """A closed torus (R 300, r 100) converted to a B-spline surface."""
    import build123d as bd
    from OCP.BRepBuilderAPI import BRepBuilderAPI_NurbsConvert

    return bd.Solid(BRepBuilderAPI_NurbsConvert(bd.Torus(300, 100).wrapped, True).Shape())


def patch_shell(nx: int = 10, ny: int = 5, size: float = 100.0, amp: float = 30.0):
    """``nx * ny`` ruled patches over a bumpy grid, sewn into one shell (50 faces by
    default); neighbouring patches meet at small kinks (up to about 11 degrees)."""
    import build123d as bd
    from OCP.BRepBuilderAPI import BRepBuilderAPI_Sewing

    def z(i: int, j: int) -> float:
        return amp * math.sin(i * 0.7) * math.cos(j * 0.9)

    sew = BRepBuilderAPI_Sewing(1e-4)
    for i in range(nx):
        for j in range(ny):
            pts = [(i, j), (i + 1, j), (i + 1, j + 1), (i, j + 1)]
            wire = bd.Wire.make_polygon([bd.Vector(a * size, b * size, z(a, b)) for a, b in pts],
                                        close=True)
            sew.Add(bd.Face.make_surface(wire).wrapped)
    sew.Perform()
    return bd.Shell(sew.SewedShape())


def kinked_strip(angle_deg: float = 2.0, width: float = 8.0):
    """A 200 x 100 plate with an 8 wide strip along one side, tilted by ``angle_deg``: two
    faces meeting at a nearly tangent edge that CAD rates C0."""
    import build123d as bd
    from OCP.BRepBuilderAPI import BRepBuilderAPI_Sewing

    t = math.radians(angle_deg)
    plate = bd.Face(bd.Wire.make_polygon([bd.Vector(0, 0, 0), bd.Vector(200, 0, 0),
                                           bd.Vector(200, 100, 0), bd.Vector(0, 100, 0)],
                                          close=True))
    y1, z1 = 100 + width * math.cos(t), width * math.sin(t)
    strip = bd.Face(bd.Wire.make_polygon([bd.Vector(0, 100, 0), bd.Vector(200, 100, 0),
                                           bd.Vector(200, y1, z1), bd.Vector(0, y1, z1)],
                                          close=True))
    sew = BRepBuilderAPI_Sewing(1e-4)
    sew.Add(plate.wrapped)
    sew.Add(strip.wrapped)
    sew.Perform()
    return bd.Shell(sew.SewedShape())


def split_bspline_shell(nu: int = 10, nv: int = 5, size: float = 1000.0, amp: float = 120.0):
    """One smooth B-spline surface (``size`` x ``size / 2``, a bump of ``amp``) cut into
    ``nu * nv`` four-sided faces (50 by default), sewn into a shell: exactly tangent edges,
    one smooth region of many faces."""
    import build123d as bd
    from OCP.BRep import BRep_Tool
    from OCP.BRepBuilderAPI import BRepBuilderAPI_MakeFace, BRepBuilderAPI_Sewing

    k = 7
    pts = [[bd.Vector(size * i / (k - 1), 0.5 * size * j / (k - 1),
                      amp * math.sin(math.pi * i / (k - 1)) * math.sin(math.pi * j / (k - 1)))
            for j in range(k)] for i in range(k)]
    base = bd.Face.make_surface_from_array_of_points(pts)
    surf = BRep_Tool.Surface_s(base.wrapped)
    u0, u1, v0, v1 = surf.Bounds()
    sew = BRepBuilderAPI_Sewing(1e-6)
    for i in range(nu):
        for j in range(nv):
            ua, ub = u0 + (u1 - u0) * i / nu, u0 + (u1 - u0) * (i + 1) / nu
            va, vb = v0 + (v1 - v0) * j / nv, v0 + (v1 - v0) * (j + 1) / nv
            sew.Add(BRepBuilderAPI_MakeFace(surf, ua, ub, va, vb, 1e-7).Face())
    sew.Perform()
    return bd.Shell(sew.SewedShape())


def rounded_box(length: float = 1200.0, width: float = 800.0, height: float = 300.0,
                radius: float = 60.0):
    """A box with its four vertical edges rounded (radius 60 by default): 10 faces, its top
    and bottom trimmed planes (rounded rectangles)."""
    import build123d as bd

    box = bd.Box(length, width, height)
    return bd.fillet(box.edges().filter_by(bd.Axis.Z), radius=radius)


def rounded_top(**kwargs):
    """The top face of :func:`rounded_box`: a plane trimmed to a rounded rectangle."""
    import build123d as bd

    return rounded_box(**kwargs).faces().sort_by(bd.Axis.Z)[-1]
