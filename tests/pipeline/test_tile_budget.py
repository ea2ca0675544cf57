"""The tiler's one time limit: the writes' reserve grows with the tiling, and a caller's
start is taken (the CLI passes its process's start)."""

from __future__ import annotations

import time

import pytest

from checker_cad.pipeline.tile import WRITE_S_PER_TILE, tile_to_folder, write_reserve


def test_reserve_grows_with_the_tiles_and_is_capped():
    small = write_reserve(30.0, 10)
    big = write_reserve(30.0, 1235)
    assert small == pytest.approx(0.05 * 30.0)
    assert big == pytest.approx(WRITE_S_PER_TILE * 1235)
    assert big > small
    # three solutions are three writes
    assert write_reserve(60.0, 1000, 3) == pytest.approx(3 * WRITE_S_PER_TILE * 1000)
    # never more than a quarter of the limit, else never under 0.3 s
    assert write_reserve(4.0, 100_000) == pytest.approx(1.0)
    assert write_reserve(2.0, 0) == pytest.approx(0.3)
    assert write_reserve(1.0, 0) == pytest.approx(0.25)


def test_a_caller_start_is_taken(tmp_path):
    # a caller that started earlier (the CLI passes its process's start): the run still
    # tiles and writes, with the limit counted from there
    started = time.perf_counter() - 10.0
    report = tile_to_folder(tmp_path / "t", shape="12gon:2", time_limit=60.0, started=started)
    tiling = report.results[0]
    assert tiling.stats.triangles == 0 and len(tiling.tiles) == 60
    assert (tmp_path / "t" / "tiling.json").is_file()
