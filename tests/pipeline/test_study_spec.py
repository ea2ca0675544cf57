"""Study specs: keys and values checked by the commands' own parsers, sampling, variant keys
(no cluster: these only read specs)."""

from __future__ import annotations

import pytest

from checker_cad.cli.study import load_spec
from checker_cad.pipeline.study_spec import StudyError

BASE = {"base": {"tile": "hexagon:2"}}


def _spec(**tables):
    return load_spec({**BASE, **tables})


def test_grid_is_every_combination_and_none_leaves_the_option_out():
    spec = _spec(grid={"lam": [0.3, 0.7], "symmetry": ["none", "rot2", "mirror-x"]},
                 options={"time_limit": 5})
    assert spec.command == "tile" and len(spec.variants) == 6
    assert {(v.params["lam"], v.params["symmetry"]) for v in spec.variants} == {
        (a, b) for a in (0.3, 0.7) for b in ("none", "rot2", "mirror-x")}
    none = [v for v in spec.variants if v.params["symmetry"] == "none"]
    assert all("--symmetry" not in v.argv and v.kwargs["symmetry"] is None for v in none)
    rot2 = next(v for v in spec.variants if v.params["symmetry"] == "rot2")
    # the tile command's own options_from_args: its keywords, its defaults elsewhere
    assert rot2.kwargs["symmetry"] == "rot2" and rot2.kwargs["time_limit"] == 5.0
    assert rot2.kwargs["shape"] == "hexagon:2" and rot2.kwargs["seed"] == 0
    assert len({v.key for v in spec.variants}) == 6


def test_keys_depend_on_the_command_line_and_the_input(tmp_path):
    a = _spec(grid={"lam": [0.3, 0.5]})
    b = load_spec({**BASE, "grid": {"lam": [0.5]}, "options": {}})
    assert a.variants[1].key == b.variants[0].key  # the same variant in another spec
    c = load_spec({"base": {"tile": "hexagon:3"}, "grid": {"lam": [0.5]}})
    assert c.variants[0].key != b.variants[0].key
    mesh = tmp_path / "m.obj"
    mesh.write_text("v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nf 1 2 3 4\n")
    k1 = load_spec({"base": {"mesh": str(mesh)}, "grid": {"planar": [True, False]}})
    mesh.write_text("v 0 0 0\nv 2 0 0\nv 2 1 0\nv 0 1 0\nf 1 2 3 4\n")
    k2 = load_spec({"base": {"mesh": str(mesh)}, "grid": {"planar": [True, False]}})
    assert k1.command == "optimize" and k1.input_sha256 != k2.input_sha256
    assert {v.key for v in k1.variants}.isdisjoint(v.key for v in k2.variants)
    assert k1.variants[0].kwargs["planar"] is True and k1.variants[1].kwargs["planar"] is False


def test_latin_hypercube_covers_every_stratum_and_is_seeded():
    s = {"n": 8, "method": "latin-hypercube", "seed": 3, "lam": [0.2, 0.8],
         "time_limit": [1, 8], "style": {"choices": ["smooth", "fractured"]}}
    spec = _spec(sample=s)
    lams = sorted(v.params["lam"] for v in spec.variants)
    # one draw in each of the 8 strata of [0.2, 0.8)
    assert [int((x - 0.2) / 0.075) for x in lams] == list(range(8))
    assert sorted(v.params["time_limit"] for v in spec.variants) == list(range(1, 9))
    assert {v.params["style"] for v in spec.variants} == {"smooth", "fractured"}
    again = _spec(sample=s)
    assert [v.key for v in again.variants] == [v.key for v in spec.variants]
    other = _spec(sample={**s, "seed": 4})
    assert [v.params["lam"] for v in other.variants] != [v.params["lam"] for v in spec.variants]


def test_random_sample_times_grid():
    spec = _spec(grid={"symmetry": ["none", "rot2"]},
                 sample={"n": 3, "seed": 0, "lam": [0.3, 0.6]})
    assert len(spec.variants) == 6
    assert all(0.3 <= v.params["lam"] < 0.6 for v in spec.variants)


def test_surface_demo_and_panelize_bases(tmp_path):
    demo = load_spec({"base": {"surface": "demo"}, "grid": {"edge_length": [800, 1200]}})
    assert demo.command == "demo" and demo.variants[0].kwargs["edge_length"] == 800.0
    step = tmp_path / "s.step"
    step.write_text("not read here")
    pan = load_spec({"base": {"surface": "s.step"}, "grid": {"remesher": ["uv-grid", "gmsh"]},
                     "options": {"planar": True, "tolerance": 0.001}}, base_dir=tmp_path)
    assert pan.command == "panelize"
    assert [v.kwargs["method"] for v in pan.variants] == ["uv-grid", "gmsh"]
    assert pan.variants[0].kwargs["planar"] is True and pan.variants[0].kwargs["tolerance"] == 0.001


@pytest.mark.parametrize("tables, words", [
    ({"grid": {"lamda": [0.3]}}, ["'lamda'", "[grid]", "checker-cad tile", "lam", "time_limit"]),
    ({"options": {"edge_length": 3}}, ["'edge_length'", "valid keys"]),
    ({"grid": {"lam": 0.3}}, ["non-empty list"]),
    ({"options": {"time_limit": -1}}, ["time_limit", "positive"]),
    ({"options": {"time_limit": "soon"}}, ["time_limit", "expected a number"]),
    ({"options": {"style": "wavy"}}, ["style", "smooth", "fractured"]),
    ({"options": {"triangles": 1}}, ["switch", "true or false"]),
    ({"options": {"seed": 1.5}}, ["seed", "1.5"]),
    ({"grid": {"lam": [0.3]}, "options": {"lam": 0.5}}, ["both [grid] and [options]"]),
    ({"sample": {"n": 0, "lam": [0.1, 0.2]}}, ["n must be a positive integer"]),
    ({"sample": {"n": 2, "method": "sobol", "lam": [0.1, 0.2]}}, ["random", "latin-hypercube"]),
    ({"sample": {"n": 2, "lam": [0.5, 0.1]}}, ["low < high"]),
    ({"sample": {"n": 2}}, ["no ranges"]),
    ({"report": {"sort_by": "beauty"}}, ["sort_by", "classes", "max_distance_rel"]),
    ({"grids": {}}, ["unknown table 'grids'", "base, grid, sample, options, kit, report"]),
])
def test_bad_specs_name_the_problem(tables, words):
    with pytest.raises(StudyError) as err:
        _spec(**tables)
    for w in words:
        assert w in str(err.value), (w, str(err.value))


def test_bad_bases(tmp_path):
    with pytest.raises(StudyError, match="exactly one of tile, outline, boundary, surface, mesh"):
        load_spec({"base": {"tile": "hexagon:2", "mesh": "m.obj"}})
    with pytest.raises(StudyError, match="exactly one"):
        load_spec({"grid": {"lam": [0.5]}})
    with pytest.raises(StudyError, match="no such file"):
        load_spec({"base": {"mesh": "missing.obj"}}, base_dir=tmp_path)
    with pytest.raises(StudyError, match="unknown key 'shape'"):
        load_spec({"base": {"shape": "hexagon:2"}})


def test_a_variant_the_parser_refuses_is_named(tmp_path):
    # --edge-length and --n-faces are mutually exclusive in `checker-cad panelize`
    (tmp_path / "demo.step").write_text("x")
    with pytest.raises(StudyError, match=r"variant 1 \(n_faces=50\).*not allowed with"):
        load_spec({"base": {"surface": "demo.step"}, "grid": {"n_faces": [50]},
                   "options": {"edge_length": 3.0}}, base_dir=tmp_path)


def test_toml_file(tmp_path):
    p = tmp_path / "s.toml"
    p.write_text('[base]\ntile = "12gon:2"\n[grid]\nlam = [0.4, 0.6]\n[options]\ntime_limit = 3\n')
    spec = load_spec(p)
    assert spec.source == str(p) and len(spec.variants) == 2
    p.write_text("[base\n")
    with pytest.raises(StudyError, match="not valid TOML"):
        load_spec(p)



def test_kit_table_uses_the_kit_commands_options():
    spec = _spec(grid={"lam": [0.4, 0.6]}, kit={"thickness": 0.05, "density": 2.5})
    assert {k: spec.kit[k] for k in ("thickness", "gap", "density", "units")} == {
        "thickness": 0.05, "gap": None, "density": 2.5, "units": None}
    assert "joint" not in spec.kit["options"]  # unset: the pipeline fills in the default
    from checker_cad.pipeline.kit import kit_options

    assert kit_options(spec.kit["options"])["joint"] == "gap"
    plain = _spec(grid={"lam": [0.4, 0.6]})
    assert plain.kit is None
    assert {v.key for v in spec.variants}.isdisjoint(v.key for v in plain.variants)
    with pytest.raises(StudyError, match=r"\[kit\].*required: --thickness"):
        _spec(kit={"density": 2.5})
    with pytest.raises(StudyError, match="unknown option 'thick' in \\[kit\\].*thickness"):
        _spec(kit={"thick": 1})
    with pytest.raises(StudyError, match="gap"):
        _spec(kit={"thickness": 1, "gap": 0})
    with pytest.raises(StudyError, match="writes its own kit"):
        load_spec({"base": {"surface": "demo"}, "kit": {"thickness": 1}})


def test_kit_options_vary_in_grid_and_sample():
    """Issue 20: `checker-cad kit`'s options (joint, sheet, offset, density...) vary like any
    other key; for a tile base each variant gets its own kit keywords and its own key."""
    spec = _spec(grid={"joint": ["gap", "mitre"]}, kit={"thickness": 0.05},
                 sample={"n": 2, "seed": 3, "density": [1.0, 3.0]})
    assert len(spec.variants) == 4 and spec.varied == ["joint", "density"]
    joints = sorted(v.kit["options"]["joint"] for v in spec.variants)
    assert joints == ["gap", "gap", "mitre", "mitre"]
    for v in spec.variants:
        assert "--joint" not in v.argv  # not tile's option: the kit's
        assert v.kit["thickness"] == 0.05 and v.kit["density"] == v.params["density"]
    assert len({v.key for v in spec.variants}) == 4
    sheets = _spec(grid={"sheet": [[2500, 1250], [1200, 600]]}, kit={"thickness": 0.05})
    assert [v.kit["options"]["sheet"] for v in sheets.variants] == [(2500.0, 1250.0),
                                                                   (1200.0, 600.0)]
    with pytest.raises(StudyError, match=r"\[grid\] joint is an option of `checker-cad kit`"):
        _spec(grid={"joint": ["gap", "mitre"]})
    with pytest.raises(StudyError, match=r"'joint' is in both \[kit\] and \[grid\]"):
        _spec(grid={"joint": ["gap", "mitre"]}, kit={"thickness": 1, "joint": "gap"})
    with pytest.raises(StudyError, match="choose from gap, mitre"):
        _spec(grid={"joint": ["gap", "butt"]}, kit={"thickness": 1})
    with pytest.raises(StudyError, match="expected a list of 2 values"):
        _spec(grid={"sheet": [2500]}, kit={"thickness": 1})


def test_panelize_and_demo_bases_take_the_kit_options_as_their_own():
    spec = load_spec({"base": {"surface": "demo"}, "grid": {"joint": ["gap", "mitre"]},
                      "options": {"offset": "centred", "sheet": [1200, 600], "max_iter": 5}})
    assert [v.kwargs["kit_options"]["joint"] for v in spec.variants] == ["gap", "mitre"]
    assert all(v.kwargs["kit_options"]["offset"] == "centred" and v.kit is None
               and v.kwargs["kit_options"]["sheet"] == (1200.0, 600.0) for v in spec.variants)
    assert all("--joint" in v.argv for v in spec.variants)
