"""huddle_env.tools.sweep on a local Ray node (2 CPUs): rows, resume, retried failures, a killed worker."""

from __future__ import annotations

import csv
import math
import os
import signal
import threading
import time

import pytest

pytest.importorskip("ray")

from huddle_env.tools import sweep  # noqa: E402

from . import _cells as cellfns  # noqa: E402

#: a tiny training scene (tests/conftest.py TINY_SCENE), 12 simulated s per cell
TINY = dict(n_penguins=4, length_x=10.0, length_y=6.0, placement_region=(2.0, 7.0, 1.0, 5.0), wind_spinup_time=2.0,
            drive_slope=0.02)
OUTCOME_IGNORED = ("wall_s", "worker")


def _cells(temps, winds, seeds, state_dir=None):
    grid = {"air_temperature": list(temps), "wind_speed": list(winds)}
    cells = sweep.make_cells(grid, list(seeds), scene="training", minutes=0.2, record_every=6.0)
    for c in cells:
        c["fields"].update(TINY)
        if state_dir is not None:
            c["state_dir"] = str(state_dir)
    return cells


def _rows(path):
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


def _keys(rows):
    return sorted((float(r["air_temperature"]), float(r["wind_speed"]), int(r["seed"])) for r in rows)


def _attempts(folder):
    return {p.name: len(p.read_text().split()) for p in folder.glob("*.attempts")}


def test_rows_match_a_local_run_and_resume_skips_finished_cells(ray_local, tmp_path):
    out = tmp_path / "sweep.csv"
    first = _cells([-40.0, 0.0], [5.0], [0])
    res = sweep.run_sweep(first, out, workers=2, progress=False)
    assert (res["ran"], res["skipped"], res["failed"]) == (2, 0, [])
    rows = _rows(out)
    assert _keys(rows) == [(-40.0, 5.0, 0), (0.0, 5.0, 0)]
    # a Ray task computes what this process computes (same seed: the same trajectory)
    local = sweep.rule_cell(first[0])
    remote = next(r for r in rows if float(r["air_temperature"]) == first[0]["fields"]["air_temperature"])
    for k, v in local.items():
        if k in OUTCOME_IGNORED:
            continue
        assert (math.isnan(v) and remote[k] == "nan") or float(remote[k]) == pytest.approx(v, rel=0, abs=0), k
    # the grid grows by a seed: only the new cells run, the table holds each cell once
    bigger = _cells([-40.0, 0.0], [5.0], [0, 1])
    res = sweep.run_sweep(bigger, out, workers=2, progress=False)
    assert (res["ran"], res["skipped"]) == (2, 2)
    assert _keys(_rows(out)) == [(-40.0, 5.0, 0), (-40.0, 5.0, 1), (0.0, 5.0, 0), (0.0, 5.0, 1)]
    res = sweep.run_sweep(bigger, out, workers=2, progress=False)
    assert (res["ran"], res["skipped"]) == (0, 4)


def test_a_torn_last_line_is_run_again(ray_local, tmp_path):
    """A sweep killed while writing leaves a partial line: that cell counts as not done."""
    out = tmp_path / "sweep.csv"
    cells = _cells([-40.0, 0.0], [5.0], [0])
    sweep.run_sweep(cells, out, workers=2, progress=False)
    text = out.read_text().splitlines()
    out.write_text("\n".join(text[:-1] + [text[-1][: len(text[-1]) // 3]]) + "\n")
    assert len(sweep.read_done(out, ["air_temperature", "wind_speed"] + list(TINY))) == 1


def test_a_failing_cell_is_retried(ray_local, tmp_path):
    out = tmp_path / "sweep.csv"
    cells = _cells([-40.0, 0.0], [5.0], [0], state_dir=tmp_path)
    res = sweep.run_sweep(cells, out, workers=2, retries=1, cell_fn=cellfns.flaky_cell, progress=False)
    assert (res["ran"], res["failed"]) == (2, [])
    assert sorted(_attempts(tmp_path).values()) == [2, 2]  # each failed once, then ran
    assert len(_rows(out)) == 2


def test_a_cell_that_keeps_failing_is_reported_not_lost(ray_local, tmp_path):
    out = tmp_path / "sweep.csv"
    cells = _cells([-40.0, 0.0], [5.0], [0], state_dir=tmp_path)
    res = sweep.run_sweep(cells, out, workers=2, retries=2, cell_fn=cellfns.failing_cell, progress=False)
    assert res["ran"] == 1
    assert len(res["failed"]) == 1
    cell, msg = res["failed"][0]
    assert cell["fields"]["air_temperature"] == 0.0 and "bad cell: air at 0 C" in msg
    attempts = _attempts(tmp_path)
    assert sorted(attempts.values()) == [1, 3]  # 1 + 2 retries for the bad one
    failed = _rows(out.with_name("sweep.failed.csv"))
    assert [(float(r["air_temperature"]), int(r["seed"])) for r in failed] == [(0.0, 0)]
    assert "bad cell" in failed[0]["error"]
    assert _keys(_rows(out)) == [(-40.0, 5.0, 0)]
    # a sweep of other cells keeps the record of the failed one
    other = _cells([-20.0], [5.0], [0])
    assert sweep.run_sweep(other, out, workers=2, progress=False)["failed"] == []
    assert len(_rows(out.with_name("sweep.failed.csv"))) == 1
    # fixed and resumed: only the failed cell runs, and the failure record goes
    res = sweep.run_sweep(cells, out, workers=2, cell_fn=sweep.rule_cell, progress=False)
    assert (res["ran"], res["skipped"], res["failed"]) == (1, 1, [])
    assert not out.with_name("sweep.failed.csv").exists()
    assert _keys(_rows(out)) == [(-40.0, 5.0, 0), (-20.0, 5.0, 0), (0.0, 5.0, 0)]


def test_a_worker_killed_mid_sweep_is_retried(ray_local, tmp_path):
    out = tmp_path / "sweep.csv"
    cells = _cells([-40.0, 0.0], [0.0, 5.0], [0], state_dir=tmp_path)
    box = {}
    t = threading.Thread(target=lambda: box.update(res=sweep.run_sweep(
        cells, out, workers=2, retries=1, cell_fn=cellfns.killable_cell, progress=False)))
    t.start()
    pid_file = tmp_path / "victim.pid"
    deadline = time.monotonic() + 120
    while not pid_file.exists() and time.monotonic() < deadline:
        time.sleep(0.1)
    assert pid_file.exists(), "the victim cell never started"
    victim = int(pid_file.read_text())
    os.kill(victim, signal.SIGKILL)
    t.join(timeout=300)
    assert not t.is_alive()
    res = box["res"]
    assert (res["ran"], res["failed"]) == (4, [])
    assert _keys(_rows(out)) == [(-40.0, 0.0, 0), (-40.0, 5.0, 0), (0.0, 0.0, 0), (0.0, 5.0, 0)]
    pids = (tmp_path / "air_temperature0.0_wind_speed0.0_n_penguins4_length_x10.0_length_y6.0_placement_region"
            "(2.0, 7.0, 1.0, 5.0)_wind_spinup_time2.0_drive_slope0.02_s0.attempts").read_text().split()
    assert len(pids) == 2 and int(pids[0]) == victim and int(pids[1]) != victim  # a fresh worker ran it again


def test_bad_grid_is_a_value_error():
    with pytest.raises(ValueError, match="no_such_field"):
        sweep.make_cells({"no_such_field": [1]}, [0], scene="training")
    with pytest.raises(ValueError, match="seeds"):
        sweep.make_cells({"air_temperature": [0]}, [-1], scene="training")
