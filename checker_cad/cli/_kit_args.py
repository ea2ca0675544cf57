"""The panel kit's command-line options, one definition for ``kit``, ``panelize`` and
``demo`` (their defaults are filled in by :func:`checker_cad.pipeline.kit.kit_options`)."""

from __future__ import annotations

import argparse

from checker_cad.cli._args import joint_gap, positive_float

__all__ = ["KIT_FLAGS", "add_kit_options", "kit_args"]


#: the fabrication options of :func:`add_kit_options` that go to the kit as ``options``
#: (``checker_cad.pipeline.kit.KIT_OPTION_DEFAULTS`` fills in the defaults)
KIT_FLAGS = ("joint", "offset", "sheet", "stl_per", "mirror", "congruence_tol")


def add_kit_options(parser: argparse.ArgumentParser) -> None:
    """The panel kit's options, the same for ``kit``, ``panelize`` and ``demo``: ``--gap``,
    ``--density``, ``--joint``, ``--offset``, ``--sheet``, ``--stl-per``, ``--mirror`` and
    ``--congruence-tol``. Unset options are None: the pipeline fills in the defaults
    (:func:`checker_cad.pipeline.kit.kit_options`)."""
    parser.add_argument("--gap", type=joint_gap, default=None, metavar="G",
                        help="joint gap between panels, > 0 so that kit.stl stays watertight "
                        "(default 0.2%% of the mean pattern edge, raised where tilted panels "
                        "need it)")
    parser.add_argument("--density", type=positive_float, default=None, metavar="RHO",
                        help="mass per cubed unit, for the mass column of manifest.csv")
    parser.add_argument("--joint", choices=("gap", "mitre"), default=None,
                        help="gap: panels inset by the joint gap (default); mitre: side faces "
                        "on the bisector planes of neighbouring panels, meeting without a gap")
    parser.add_argument("--offset", choices=("outside", "inside", "centred"), default=None,
                        help="where the pattern surface lies in the panels' thickness "
                        "(default outside: panels grow along the normals)")
    parser.add_argument("--sheet", type=positive_float, nargs=2, default=None,
                        metavar=("W", "H"), help="stock sheet size for cutsheets.dxf "
                        "(default 2500 x 1250 mm when the outlines fit)")
    parser.add_argument("--stl-per", choices=("class", "panel"), default=None,
                        help="panels/: one STL per congruence class (default) or per panel")
    parser.add_argument("--mirror", action="store_true", default=None,
                        help="congruence classes also group mirror images")
    parser.add_argument("--congruence-tol", type=positive_float, default=None, metavar="TOL",
                        help="largest corner deviation within a congruence class, model units")


def kit_args(args: argparse.Namespace) -> dict[str, object]:
    """``gap``, ``density`` and ``kit_options`` of :func:`add_kit_options`, for the pipeline's
    kit functions: ``kit_options`` holds the :data:`KIT_FLAGS` given (None when none is, the
    pipeline functions' own default)."""
    options = {name: getattr(args, name) for name in KIT_FLAGS
               if getattr(args, name) is not None}
    if "sheet" in options:
        options["sheet"] = tuple(options["sheet"])
    return {"gap": args.gap, "density": args.density, "kit_options": options or None}


def sheets_text(n_sheets: object, outlines: object, skipped: object, n_panels: object) -> str:
    """``33 (1380 of 1380 panels)`` or ``33 (1172 of 1380 panels; 208 skipped, not flat: see
    manifest.json cutsheets.skipped)``: the cut sheets and how many panels are on them."""
    if n_sheets is None:
        return "not written"
    if outlines is None:
        return str(n_sheets)
    total = n_panels if n_panels is not None else int(outlines) + int(skipped or 0)
    text = f"{n_sheets} ({outlines} of {total} panels"
    if skipped:
        text += f"; {skipped} skipped, not flat: see manifest.json cutsheets.skipped"
    return text + ")"
