"""benchmarks/convergence_2h.py: its order estimate on an exact sequence, and the resumable sweep's contract
(a cell already in the rows file is not rerun; a model label keeps the overrides it was run with)."""

from __future__ import annotations

import math

import pytest

from benchmarks import convergence_2h as conv


def test_observed_order_and_limit_of_an_exact_power_law():
    """f(Δ) = L + C Δ^p on Δ = 0.5, 0.25, 0.125: the estimate returns p and L exactly (to round-off)."""
    limit, c, p = 0.75, -0.4, 1.5
    f = [limit + c * d ** p for d in (0.5, 0.25, 0.125)]
    p_hat, limit_hat = conv.observed_order(*f)
    assert p_hat == pytest.approx(p, rel=1e-12)
    assert limit_hat == pytest.approx(limit, rel=1e-12)
    # changes of opposite sign or growing: no order, no limit
    assert math.isnan(conv.observed_order(1.0, 2.0, 1.5)[0])
    assert math.isnan(conv.observed_order(1.0, 1.1, 1.4)[1])


def _one_cell(path, model="rule", overrides="relocation_drive=0"):
    rows = [{"model": model, "overrides": overrides, "n": 200, "grid": 0.5, "seed": 0, "time_min": t,
             **{k: 1.0 for k in conv.FIELDS[6:]}} for t in (0, 120)]
    conv.append_rows(rows, path)


def test_a_cell_already_in_the_rows_file_is_not_rerun(tmp_path, monkeypatch, capsys):
    path = tmp_path / "rows.csv"
    _one_cell(path)
    before = path.read_text()

    def no_run(spec):
        raise AssertionError(f"reran {spec}")
    monkeypatch.setattr(conv, "run_child", no_run)
    conv.main(["--model", "rule", "--set", "relocation_drive=0", "--penguins", "200", "--grids", "0.5",
               "--seeds", "0", "--csv", str(path)])
    assert path.read_text() == before
    assert "## model `rule` (`relocation_drive=0`)" in capsys.readouterr().out


@pytest.mark.parametrize("argv, word", [
    (["--model", "rule"], "relocation_drive=0"),                              # the label's overrides differ
    (["--model", "rule", "--set", "relocation_drive=0.05"], "relocation_drive=0.05"),
    (["--set", "relocation_drive=0.05"], "--model"),                           # overrides need a label
])
def test_a_model_label_keeps_its_overrides(argv, word, tmp_path, monkeypatch, capsys):
    path = tmp_path / "rows.csv"
    _one_cell(path)
    monkeypatch.setattr(conv, "run_child", lambda spec: pytest.fail(f"ran {spec}"))
    with pytest.raises(SystemExit) as exc:
        conv.main(argv + ["--grids", "0.5", "--seeds", "0", "--csv", str(path)])
    assert exc.value.code == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and word in err


def test_targets_table_compares_the_fast_grid_with_the_finest():
    """One seed per grid, known values: the table gives the last halving and the 0.5 m grid against the
    finest, each marked against its target."""
    values = {1.0: (0.0, 1.0, 0.0), 0.5: (0.80, 3.0, 3.0), 0.25: (0.79, 2.9, 3.2), 0.125: (0.785, 2.8, 3.9)}
    rows = [{"model": "m", "overrides": "", "n": 200.0, "grid": g, "seed": 0.0, "time_min": 120.0,
             **{k: 1.0 for k in conv.OUTCOMES}, "tnz_fraction": tnz, "largest_density_per_m2": dens,
             "interior_t_exp": interior} for g, (tnz, dens, interior) in values.items()]
    lines = [x for x in conv.report(rows).splitlines() if x.startswith("| `m` | 200 |")]
    head = "| `m` | 200 | 0.5 (1) / 0.25 (1) / 0.125 (1) | -0.5, met | +0.70, not met"
    assert lines == [head + " | 0.5 m | +1.5, met | +7.1, not met | -0.90, met |",
                     head + " | 0.25 m | +0.5, met | +3.6, met | -0.70, met |"]
