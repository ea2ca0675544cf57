"""Show a result in whatever viewer is there: CQ-editor, ocp_vscode, or neither.

:func:`show` takes any checker_cad result (a :class:`~checker_cad.pipeline.CheckerboardResult`,
a region-by-region result, a lifted pattern, a 2D tiling, a bare pattern, or a list of panels)
and hands the viewer what it accepts:

* **CQ-editor** (its ``show_object`` is injected into the script's globals): cadquery shapes,
  one object per panel kind, with ``options={"color": ..., "alpha": ...}``. CQ-editor's
  ``to_compound`` refuses build123d objects, and a single compound would be one colour;
* **ocp_vscode** with a viewer listening: build123d compounds with their names, colours and
  alphas, through ``ocp_vscode.show``;
* **neither** (or an ocp_vscode with no viewer running): one line on stdout saying where the
  files are, and no traceback.

Everything CAD is imported lazily; the viewer is looked for, never started.
"""

from __future__ import annotations

import contextlib
import io
import os
import socket
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Sequence

import numpy as np

__all__ = ["ShowLayer", "show", "show_layers", "find_show_object", "ocp_viewer_port",
           "example_out_dir"]

#: RGB colours (0-255) of the two panel kinds and of the design surface
BLACK_RGB = (20, 20, 26)
WHITE_RGB = (237, 235, 224)
SURFACE_RGB = (120, 150, 190)
#: the ocp_vscode viewer's default port
OCP_DEFAULT_PORT = 3939


@dataclass(frozen=True)
class ShowLayer:
    """One object to show: a name, an OCP shape, a colour and an opacity.

    Attributes
    ----------
    name : str
    shape : OCP.TopoDS.TopoDS_Shape
        A compound of the layer's panels (or the design surface).
    rgb : (int, int, int)
        Colour, 0-255 per channel.
    alpha : float
        Transparency as CQ-editor takes it: 0 opaque, 1 invisible.
    """

    name: str
    shape: Any
    rgb: tuple[int, int, int]
    alpha: float = 0.0


def _compound(shapes: Sequence[Any]) -> Any:
    """An OCP compound of OCP shapes."""
    from OCP.BRep import BRep_Builder
    from OCP.TopoDS import TopoDS_Compound

    comp = TopoDS_Compound()
    builder = BRep_Builder()
    builder.MakeCompound(comp)
    for s in shapes:
        builder.Add(comp, s)
    return comp


def _as_topods(obj: Any) -> Any:
    """The OCP shape of a build123d / cadquery shape (or the shape itself)."""
    return getattr(obj, "wrapped", obj)


def _pattern_of(obj: Any) -> Any:
    """The checkerboard pattern a result carries (a method on tiling results)."""
    if isinstance(obj, dict):  # an example's summary that carries its pattern
        obj = obj.get("pattern", obj)
    pattern = getattr(obj, "pattern", None)
    if callable(pattern):  # TilingResult.pattern(lam)
        return pattern()
    return pattern if pattern is not None else obj


def _as_3d(pattern: Any) -> Any:
    """A pattern whose vertices are (p, 3) (2D tilings get z = 0)."""
    from dataclasses import replace

    P = np.asarray(pattern.vertices, dtype=np.float64)
    if P.ndim == 2 and P.shape[1] == 2:
        P = np.column_stack([P, np.zeros(len(P))])
        try:
            return replace(pattern, vertices=P)
        except TypeError:  # not a dataclass: a light stand-in with the three fields
            return _PatternView(P, pattern.black, pattern.white)
    return pattern


@dataclass(frozen=True)
class _PatternView:
    vertices: np.ndarray
    black: Any
    white: Any


def _panel_shapes(obj: Any) -> tuple[list[Any], list[Any]] | None:
    """OCP solids of thickened panels, (black, white), or None when there are none."""
    panels = obj if isinstance(obj, (list, tuple)) else getattr(obj, "panels", None)
    if not panels or not hasattr(panels[0], "kind"):
        return None
    from checker_cad.fabrication.step import panel_solid

    black = [panel_solid(p) for p in panels if p.kind == "black"]
    white = [panel_solid(p) for p in panels if p.kind != "black"]
    return black, white


def _face_shapes(obj: Any) -> tuple[list[Any], list[Any]]:
    """OCP faces (or shells) of a pattern's black and white faces."""
    from checker_cad.cad.build123d_objects import pattern_faces

    black, white = pattern_faces(_as_3d(_pattern_of(obj)))
    return [_as_topods(f) for f in black], [_as_topods(f) for f in white]


def _surface_of(obj: Any) -> Any:
    """The design surface of a pipeline result as an OCP shape, or None."""
    control = getattr(obj, "control", None)
    source = getattr(control, "source", None)
    try:
        from OCP.TopoDS import TopoDS_Shape
    except ImportError:  # pragma: no cover - OCP is a dependency
        return None
    source = _as_topods(source)
    return source if isinstance(source, TopoDS_Shape) else None


def _moved(shape: Any, offset: Sequence[float] | None) -> Any:
    """The shape translated by ``offset`` (3,), or itself."""
    if offset is None or not np.any(np.asarray(offset, dtype=float)):
        return shape
    from OCP.gp import gp_Trsf, gp_Vec
    from OCP.TopLoc import TopLoc_Location

    trsf = gp_Trsf()
    trsf.SetTranslation(gp_Vec(*map(float, offset)))
    return shape.Moved(TopLoc_Location(trsf))


def show_layers(obj: Any, *, name: str = "checkerboard", surface: Any = None,
                offset: Sequence[float] | None = None) -> list[ShowLayer]:
    """The objects :func:`show` hands a viewer: black panels, white panels, the surface.

    Parameters
    ----------
    obj : result, Pattern, or list of Panel
        Thickened panels are shown as solids; otherwise the pattern's faces.
    name : str
        Prefix of the layer names.
    surface : shape, optional
        The design surface (build123d, cadquery or OCP); by default the result's own.
    offset : (3,) float, optional
        Translation of every layer (to lay several designs side by side).

    Returns
    -------
    list of ShowLayer
        ``"<name> black"`` and ``"<name> white"`` (each omitted when empty), then the
        surface, half transparent, when there is one.
    """
    shapes = _panel_shapes(obj) or _face_shapes(obj)
    layers = [ShowLayer(f"{name} {kind}", _moved(_compound(s), offset), rgb)
              for kind, s, rgb in (("black", shapes[0], BLACK_RGB), ("white", shapes[1], WHITE_RGB))
              if s]
    surf = _as_topods(surface) if surface is not None else _surface_of(obj)
    if surf is not None:
        layers.append(ShowLayer(f"{name} surface", _moved(surf, offset), SURFACE_RGB, alpha=0.6))
    return layers


def find_show_object(depth: int = 8) -> Callable[..., Any] | None:
    """CQ-editor's ``show_object`` from the calling script's globals, if it is there.

    CQ-editor injects ``show_object`` into the globals of the script it runs (module
    ``__cq_main__``). ocp_vscode's own ``show_object`` is not CQ-editor's and is skipped.
    """
    frame = sys._getframe(1)
    for _ in range(depth):
        if frame is None:
            break
        fn = frame.f_globals.get("show_object")
        if callable(fn) and not str(getattr(fn, "__module__", "")).startswith("ocp_vscode"):
            return fn
        frame = frame.f_back
    return None


def _listening(port: int, host: str = "127.0.0.1", timeout: float = 0.2) -> bool:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.settimeout(timeout)
        return s.connect_ex((host, port)) == 0


def ocp_viewer_port() -> int | None:
    """The port of a listening ocp_vscode viewer, or None (quietly: nothing is printed).

    Looks where ocp_vscode looks: ``OCP_PORT``, the viewers' state file, then port 3939.
    """
    ports: list[int] = []
    env = os.environ.get("OCP_PORT", "")
    if env.isdigit():
        ports.append(int(env))
    try:
        from ocp_viewer_core.state import get_ports

        with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):
            ports.extend(int(p) for p in get_ports())
    except Exception:  # no state file, or another ocp_viewer_core: fall back to the default
        pass
    ports.append(OCP_DEFAULT_PORT)
    return next((p for p in dict.fromkeys(ports) if _listening(p)), None)


def _show_cq_editor(show_object: Callable[..., Any], layers: list[ShowLayer]) -> None:
    import cadquery as cq

    for layer in layers:
        options = {"color": layer.rgb, "alpha": layer.alpha}
        show_object(cq.Shape.cast(layer.shape), name=layer.name, options=options)


def _show_ocp_vscode(layers: list[ShowLayer], port: int) -> str | None:
    """Send the layers to the viewer; an error message (one line) or None."""
    try:
        import ocp_vscode
        from build123d import Shape

        buf = io.StringIO()
        with contextlib.redirect_stdout(buf), contextlib.redirect_stderr(buf):
            ocp_vscode.set_port(port)
            ocp_vscode.show(*[Shape.cast(layer.shape) for layer in layers],
                            names=[layer.name for layer in layers],
                            colors=[tuple(c / 255.0 for c in layer.rgb) for layer in layers],
                            alphas=[1.0 - layer.alpha for layer in layers])
    except Exception as err:  # the viewer went away, or refused the data
        return f"{type(err).__name__}: {str(err).splitlines()[0] if str(err) else ''}"
    return None


def show(obj: Any, *, name: str = "checkerboard", surface: Any = None,
         out_dir: str | os.PathLike[str] | None = None,
         show_object: Callable[..., Any] | None = None,
         offset: Sequence[float] | None = None) -> str:
    """Show a result's panels in CQ-editor or ocp_vscode, black and white; else say where.

    Parameters
    ----------
    obj : result, Pattern, or list of Panel
    name : str
        Prefix of the shown objects' names.
    surface : shape, optional
        The design surface to show half transparent (default: the result's own).
    out_dir : path, optional
        Where the files were written, for the one-line message when no viewer is there.
    show_object : callable, optional
        CQ-editor's ``show_object``; by default it is looked up in the calling script.
    offset : (3,) float, optional
        Translation of the shown objects (to lay several designs side by side).

    Returns
    -------
    str
        ``"cq-editor"``, ``"ocp_vscode"`` or ``"none"``: where the objects went.
    """
    show_object = show_object or find_show_object()
    where = f"; files written to {Path(out_dir)}" if out_dir is not None else ""
    if show_object is not None:
        _show_cq_editor(show_object, show_layers(obj, name=name, surface=surface, offset=offset))
        return "cq-editor"
    try:
        import ocp_vscode  # noqa: F401
    except ImportError:
        print(f"no viewer (CQ-editor or ocp_vscode){where}")
        return "none"
    port = ocp_viewer_port()
    if port is None:
        print(f"no ocp_vscode viewer{where}")
        return "none"
    error = _show_ocp_vscode(show_layers(obj, name=name, surface=surface, offset=offset), port)
    if error is not None:
        print(f"ocp_vscode viewer on port {port} did not take the objects ({error}){where}")
        return "none"
    return "ocp_vscode"


def example_out_dir(name: str, script: str | os.PathLike[str] | None = None) -> Path:
    """Where an example writes: ``$CHECKER_CAD_OUT/<name>``, else ``out/<name>`` beside the script.

    ``examples/out/`` is in ``.gitignore``, so a run from the repository root leaves nothing
    untracked. A script with no file (an unsaved CQ-editor buffer) writes under the temporary
    folder.

    Parameters
    ----------
    name : str
        The example's folder name.
    script : path, optional
        The example's ``__file__``.
    """
    env = os.environ.get("CHECKER_CAD_OUT")
    if env:
        return Path(env) / name
    if script:
        return Path(script).resolve().parent / "out" / name
    return Path(tempfile.gettempdir()) / "checker_cad_examples" / name
