"""README and docs quote measured numbers only from committed results files, through benchmarks/readme.py."""

from __future__ import annotations

import re

import numpy as np
import pytest

from benchmarks import readme


@pytest.mark.parametrize("path", readme.documents(), ids=lambda p: str(p.relative_to(readme.ROOT)))
def test_every_results_block_equals_its_source(path):
    text = path.read_text()
    for spec, body in readme.blocks(text):
        assert body == readme.render(spec).strip(), f"{spec}: run `python benchmarks/readme.py`"


def _strip(text: str) -> str:
    """The text outside fenced code, inline code, HTML comments and generated blocks."""
    text = re.sub(r"```.*?```", "", text, flags=re.S)
    text = re.sub(r"<!-- results: .*?<!-- /results -->", "", text, flags=re.S)
    text = re.sub(r"<!-- [a-z-]+:begin.*?<!-- [a-z-]+:end -->", "", text, flags=re.S)
    text = re.sub(r"<!--.*?-->", "", text, flags=re.S)
    text = re.sub(r"`[^`]*`", "", text)
    return re.sub(r"\]\([^)]*\)", "]", text)  # link targets


#: measured-looking tokens: decimals, numbers with an exponent, percentages, ratios like "12×"
MEASURED = re.compile(r"(?<![\w.])(\d+(?:\.\d+)?e[-+]?\d+|\d+\.\d+)(?![\w.])|(?<![\w.])(\d+(?:\.\d+)?) ?(%|×)")
NUMBER = re.compile(r"-?\d+(?:\.\d+)?(?:e[-+]?\d+)?")
RESULTS = readme.ROOT / "benchmarks" / "results"


def _cited_numbers(section: str) -> list[float]:
    """Every number in the results files a section names (by path or by file name)."""
    names = {p.name: p for p in RESULTS.iterdir() if p.is_file() and p.suffix in (".md", ".csv", ".json", ".jsonl")}
    cited = {names[n] for n in re.findall(r"[\w.-]+\.(?:md|csv|jsonl?)", section) if n in names}
    values: list[float] = []
    for path in cited:
        values += [float(v) for v in NUMBER.findall(path.read_text().replace("\u2212", "-"))]
    return values


def _decimals(token: str) -> int:
    mantissa = token.split("e")[0]
    return len(mantissa.split(".")[1]) if "." in mantissa else 0


def _matches(token: str, unit: str, values: list[float]) -> bool:
    x = float(token)
    d = _decimals(token)
    if "e" in token:  # an order of magnitude: same within rounding of the mantissa
        tol = 0.5 * 10 ** (np.floor(np.log10(abs(x))) - d) if x else 0.0
        return any(abs(abs(v) - abs(x)) <= tol * 1.0001 for v in values)
    tol = 0.5 * 10 ** (-d) * 1.0001
    if any(abs(abs(v) - x) <= tol for v in values):
        return True
    if unit == "%":  # a percentage quoted from a fraction
        return any(abs(100 * abs(v) - x) <= tol for v in values)
    return False


def _sections(text: str) -> list[str]:
    return re.split(r"(?m)^#+ ", text)


@pytest.mark.parametrize("path", readme.documents(), ids=lambda p: str(p.relative_to(readme.ROOT)))
def test_prose_quotes_only_numbers_its_cited_results_files_hold(path):
    """A measured number written by hand (a decimal, an exponent, a percentage, a ratio) outside a generated
    block must be a model input (a value of the generated scene parameter table) or appear, to its rounding,
    in a committed results file that its section names."""
    from huddle_env.scene import parameter_table

    inputs = [float(v) for v in re.findall(r"\d+\.\d+(?:e[-+]?\d+)?", parameter_table())]
    stray = []
    for section in _sections(path.read_text()):
        values = inputs + _cited_numbers(section)
        for m in MEASURED.finditer(_strip(section)):
            token, unit = (m.group(1), "") if m.group(1) else (m.group(2), m.group(3))
            if not _matches(token, unit, values):
                stray.append(token + unit)
    assert not stray, f"{path.name}: numbers that no cited results file holds: {stray[:25]}"


def test_renderer_errors_name_the_problem(tmp_path):
    with pytest.raises(ValueError, match="not a committed file"):
        readme.render("benchmarks/results/no_such_file.md")
    with pytest.raises(ValueError, match="render="):
        readme.render("README.md render=nope")
    with pytest.raises(ValueError, match="table=99"):
        readme.render("README.md table=99")


def test_table_selects_rows_and_columns(tmp_path, monkeypatch):
    md = tmp_path / "t.md"
    md.write_text("intro\n\n| a | b | c |\n|---|---|---|\n| x | 1 | 2 |\n| y | 3 | 4 |\n\ntail\n")
    monkeypatch.setattr(readme, "ROOT", tmp_path)
    assert readme.table(md, 1, rows="^y$", cols="0,2") == "| a | c |\n|---|---|\n| y | 4 |"
    with pytest.raises(ValueError, match="matches no row"):
        readme.table(md, 1, rows="^z$")


def test_quick_start_prints_what_the_readme_shows():
    """The README's quick-start block, run as it stands, prints the output shown under it."""
    import contextlib
    import io

    text = (readme.ROOT / "README.md").read_text()
    section = text.split("## Quick start", 1)[1].split("\n## ", 1)[0]
    code = re.search(r"```python\n(.*?)```", section, re.S).group(1)
    shown = re.search(r"```text\n(.*?)```", section, re.S).group(1).strip()
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        exec(compile(code, "README quick start", "exec"), {"__name__": "readme_quick_start"})
    assert out.getvalue().strip() == shown
