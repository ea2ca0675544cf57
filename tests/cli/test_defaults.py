"""The command line passes the pipeline's own defaults (issue 19): for every sub-command the
keyword arguments built from a minimal command line equal the defaults of the pipeline
function it calls, so a script calling that function with no options gets the command."""

from __future__ import annotations

import dataclasses
import inspect

import pytest

from checker_cad.cli import build_parser


def _defaults(fn) -> dict:
    return {k: p.default for k, p in inspect.signature(fn).parameters.items()
            if p.default is not inspect.Parameter.empty}


def _parsed(argv):
    return build_parser().parse_args(argv)


def test_optimize_defaults():
    from checker_cad.cli.optimize import options_from_args
    from checker_cad.pipeline.optimize_mesh import MeshOptions

    kw = options_from_args(_parsed(["optimize", "m.obj", "--out", "o"]))
    fields = {f.name: f.default for f in dataclasses.fields(MeshOptions)}
    assert kw == fields


def test_panelize_defaults():
    from checker_cad.cli.panelize import options_from_args
    from checker_cad.pipeline import checkerboard, panelize

    kw = options_from_args(_parsed(["panelize", "x.step", "--out", "o"]))
    library = {**_defaults(checkerboard), **_defaults(panelize)}
    assert set(kw) <= set(library)
    assert kw == {k: library[k] for k in kw}
    assert "orient" not in kw and "min_diagonal" not in kw  # the optimizer's own defaults


def test_panelize_guards_are_passed_and_checked():
    from checker_cad.cli.panelize import options_from_args
    from checker_cad.errors import SolverError

    kw = options_from_args(_parsed(["panelize", "x.step", "--out", "o", "--min-diagonal", "0.2"]))
    assert kw["min_diagonal"] == 0.2
    with pytest.raises(SolverError, match="min-diagonal"):
        options_from_args(_parsed(["panelize", "x.step", "--out", "o", "--min-diagonal", "1"]))


def test_demo_defaults():
    from checker_cad.cli.demo import options_from_args
    from checker_cad.pipeline.demo import run_demo

    kw = options_from_args(_parsed(["demo", "--out", "o"]))
    lib = _defaults(run_demo)
    assert kw == {k: lib[k] for k in kw}


def test_tile_defaults():
    from checker_cad.cli.tile import options_from_args
    from checker_cad.pipeline.tile import tile_to_folder

    kw = options_from_args(_parsed(["tile", "--shape", "hexagon:2", "--out", "o"]))
    lib = _defaults(tile_to_folder)
    assert kw.pop("shape") == "hexagon:2"
    assert kw.pop("holes") == [] and tuple(lib["holes"]) == ()
    assert kw == {k: lib[k] for k in kw}
