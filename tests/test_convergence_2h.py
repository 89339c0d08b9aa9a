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
