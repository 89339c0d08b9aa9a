"""huddle_env.tools.sweep without Ray: the grid, the cells, the CLI's bad input; the module imports without ray."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from huddle_env.tools import sweep

ROOT = Path(__file__).resolve().parents[1]


def test_parse_grid_values():
    g = sweep.parse_grid(["air_temperature=-50,-30.5,0", "placement=uniform,clump", "placement_region=[2,7,1,5]"])
    assert g == {"air_temperature": [-50, -30.5, 0], "placement": ["uniform", "clump"],
                 "placement_region": [(2, 7, 1, 5)]}


@pytest.mark.parametrize("item", ["air_temperature", "seed=1,2"])
def test_parse_grid_rejects(item):
    with pytest.raises(ValueError, match="--grid"):
        sweep.parse_grid([item])


def test_cells_are_the_product_times_seeds():
    cells = sweep.make_cells({"air_temperature": [-40, 0], "wind_speed": [0, 5, 10]}, [0, 1], scene="training")
    assert len(cells) == 2 * 3 * 2
    keys = {sweep.cell_key(c["fields"], c["seed"]) for c in cells}
    assert len(keys) == len(cells)
    # a key read back from the CSV's text equals the cell's own
    assert sweep.cell_key({"air_temperature": "-40", "wind_speed": "5.0"}, "1") == \
        sweep.cell_key({"air_temperature": -40.0, "wind_speed": 5}, 1)


def test_base_fields_reach_every_cell_but_not_its_key():
    cells = sweep.make_cells({"wind_speed": [0, 5]}, [0], scene="training", minutes=1.0,
                             base={"relocation_drive": 0.0})
    assert all(c["base"] == {"relocation_drive": 0.0} for c in cells)
    assert sweep.cell_key(cells[0]["fields"], 0) == sweep.cell_key({"wind_speed": 0}, 0)
    with pytest.raises(ValueError, match="relocation_drive"):
        sweep.make_cells({"wind_speed": [0]}, [0], scene="training", base={"relocation_drive": -1.0})
    row = sweep.rule_cell({**cells[0], "minutes": 0.5, "record_every": 30.0})
    assert row["simulated_s"] == pytest.approx(30.0)


def test_cli_bad_field_is_one_line_exit_2(capsys, tmp_path):
    assert sweep.main(["--grid", "no_such_field=1", "--out", str(tmp_path / "s.csv")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("sweep: ") and "no_such_field" in err and len(err.splitlines()) == 1
    assert not (tmp_path / "s.csv").exists()


def test_package_and_sweep_import_without_ray():
    code = "import sys, huddle_env, huddle_env.tools.sweep, huddle_env.envs.parallel; print('ray' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT, check=True)
    assert out.stdout.strip() == "False"
