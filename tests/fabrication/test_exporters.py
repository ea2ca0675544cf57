"""The exporters registry: one table from which every file list of the package is built."""

import pytest

from checker_cad.fabrication.exporters import (
    EXPORTERS,
    KIT_KEYS,
    PANEL_FORMATS,
    exporter,
    file_names,
)


def test_every_writer_resolves_and_names_are_unique():
    names = [e.filename for e in EXPORTERS.values()]
    assert len(set(names)) == len(names)
    for key, e in EXPORTERS.items():
        assert e.key == key
        assert callable(e.load()), key
        if e.source == "kit":  # a KitExporter class, made with no arguments
            from checker_cad.fabrication.exporters import KitExporter

            assert isinstance(e.kit_writer(), KitExporter), key


def test_file_lists_come_from_the_registry():
    from checker_cad.cli import demo as cli_demo
    from checker_cad.cli import panelize as cli_panelize
    from checker_cad.fabrication.kit import KIT_FILES
    from checker_cad.pipeline.demo import DEMO_FILES
    from checker_cad.pipeline.optimize_mesh import OUTPUT_FILES
    from checker_cad.pipeline.saving import PANELIZE_FILES
    from checker_cad.pipeline.tile import SOLUTION_FILES

    # the CLI's lists (kept light for --help) are the pipeline's
    assert cli_demo.DEMO_FILES == DEMO_FILES
    assert cli_panelize.PANELIZE_FILES == PANELIZE_FILES

    assert PANEL_FORMATS == ("step", "stl", "3mf")
    assert KIT_FILES == {"step": "kit.step", "stl": "kit.stl", "3mf": "kit.3mf",
                         "bom": "manifest.csv", "preview": "preview.png",
                         "cutsheets": "cutsheets.dxf", "panel_stls": "panels",
                         "kit_preview": "kit_preview.png", "manifest": "manifest.json"}
    assert KIT_KEYS[-1] == "manifest"  # written last: it checksums the others
    assert PANELIZE_FILES == file_names("control", "pattern", "report", *KIT_KEYS)
    assert DEMO_FILES == ("control.obj", "pattern.json", "kit.step", "kit.stl", "kit.3mf",
                          "manifest.csv", "preview.png", "cutsheets.dxf", "panels",
                          "kit_preview.png", "manifest.json")
    assert OUTPUT_FILES == ("control.obj", "pattern.json", "report.json", "manifest.json")
    assert SOLUTION_FILES == ("tiling.json", "control.obj", "pattern.json", "pattern.svg",
                              "pattern.png", "pattern.dxf")
    every = {e.filename for e in EXPORTERS.values()}
    assert set(PANELIZE_FILES + DEMO_FILES + OUTPUT_FILES + SOLUTION_FILES) <= every


def test_unknown_key_names_the_known_ones():
    with pytest.raises(KeyError, match="known: control"):
        exporter("obj2")
