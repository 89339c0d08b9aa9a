"""README and docs quote measured numbers only from committed results files, through benchmarks/readme.py."""

from __future__ import annotations

import re
from pathlib import Path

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
    text = re.sub(r"(?m)^(?: {4,}|\t).*$", "", text)  # indented code
    text = re.sub(r"\bdoi[: ]\s*\S+", "", text)
    text = re.sub(r"<!-- results: .*?<!-- /results -->", "", text, flags=re.S)
    text = re.sub(r"<!-- [a-z-]+:begin.*?<!-- [a-z-]+:end -->", "", text, flags=re.S)
    text = re.sub(r"<!--.*?-->", "", text, flags=re.S)
    text = re.sub(r"`[^`]*`", "", text)
    return re.sub(r"\]\([^)]*\)", "]", text)  # link targets


#: measured-looking tokens: decimals, numbers with an exponent, percentages, ratios like "12×"
MEASURED = re.compile(r"(?<![\w.])(\d+(?:\.\d+)?e[-+]?\d+|\d+\.\d+)(?![\w.])|(?<![\w.])(\d+(?:\.\d+)?) ?(%|×)")
NUMBER = re.compile(r"-?\d+(?:\.\d+)?(?:e[-+]?\d+)?")
RESULTS = readme.ROOT / "benchmarks" / "results"


def _citable() -> dict[str, Path]:
    """Committed files a section may cite, by file name: results, reference data and the package's modules."""
    names = {p.name: p for p in RESULTS.iterdir() if p.is_file() and p.suffix in (".md", ".csv", ".json", ".jsonl")}
    names.update({p.name: p for p in (readme.ROOT / "tests" / "data").glob("*") if p.is_file()})
    names.update({p.name: p for p in sorted((readme.ROOT / "huddle_env").rglob("*.py"))})  # any sub-package
    return names


def _cited_numbers(section: str) -> list[float]:
    """Every number in the files a section names (by path or by file name): a value quoted from the code
    (an equation's constant) or from a results file (a measurement)."""
    names = _citable()
    cited = {names[n] for n in re.findall(r"[\w.-]+\.(?:md|csv|jsonl?|py)", section) if n in names}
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


@pytest.mark.parametrize("path", readme.documents(), ids=lambda p: str(p.relative_to(readme.ROOT)))
def test_tables_generated_from_the_code_equal_the_code(path):
    """The scene's parameter table and the env's observation table, wherever a document carries their markers."""
    text = path.read_text()
    for name, (begin, end, make) in readme._generated().items():
        for chunk in text.split(begin)[1:]:
            assert end in chunk, f"{name}: {begin!r} without {end!r}"
            assert chunk.split(end, 1)[0].strip() == make().strip(), f"{name}: run `python benchmarks/readme.py`"


def test_the_parameter_and_observation_tables_have_a_home():
    assert "scene-parameters:begin" in (readme.ROOT / "docs" / "parameters.md").read_text()
    assert "observation-table:begin" in (readme.ROOT / "README.md").read_text()


def test_readme_stays_a_front_page():
    """The README opens with its two set-up commands and stays short: the rest lives in docs/."""
    text = (readme.ROOT / "README.md").read_text()
    first = re.search(r"```bash\n(.*?)```", text, re.S)
    assert first and text.index(first.group(0)) < text.index("\n## ")
    commands = [ln for ln in first.group(1).splitlines() if ln.strip()]
    assert len(commands) == 2 and commands[0].endswith("huddle-rollout") and "pytest" in commands[1]
    assert len(text.splitlines()) <= 250


def _benchmark_index_rows() -> list[str]:
    """The script named in the first cell of every row of benchmarks/README.md's index tables."""
    text = (readme.ROOT / "benchmarks" / "README.md").read_text()
    return re.findall(r"(?m)^\| \[?`([\w]+\.py)`", text)


def test_every_benchmark_script_has_a_row_in_the_index():
    scripts = {p.name for p in (readme.ROOT / "benchmarks").glob("*.py") if not p.name.startswith("_")}
    rows = _benchmark_index_rows()
    assert not scripts - set(rows), f"benchmarks/README.md: no row for {sorted(scripts - set(rows))}"
    assert not set(rows) - scripts, f"benchmarks/README.md: rows for missing scripts {sorted(set(rows) - scripts)}"
    assert len(rows) == len(set(rows)), "benchmarks/README.md: a script with two rows"


def test_local_links_of_the_documents_resolve():
    """Every relative link and image of README.md and docs/*.md names a committed file (and its anchor a heading)."""
    bad = []
    for path in readme.documents() + [readme.ROOT / "benchmarks" / "README.md"]:
        text = re.sub(r"```.*?```", "", path.read_text(), flags=re.S)
        for target in re.findall(r"\]\(([^)\s]+)\)", text):
            if re.match(r"[a-z]+:", target):
                continue
            file, _, anchor = target.partition("#")
            dest = (path.parent / file).resolve() if file else path
            if not dest.exists():
                bad.append(f"{path.name}: {target}")
            elif anchor and dest.suffix == ".md" and anchor not in _anchors(dest.read_text()):
                bad.append(f"{path.name}: {target} (no such heading)")
    assert not bad, bad


def _anchors(text: str) -> set[str]:
    """GitHub's heading anchors of a Markdown text."""
    text = re.sub(r"```.*?```", "", text, flags=re.S)
    out = set()
    for h in re.findall(r"(?m)^#+ (.+)$", text):
        a = re.sub(r"[^\w\- ]", "", h.strip().lower()).replace(" ", "-")
        out.add(a)
    return out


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
