"""The committed report's tables: every interval inside what its quantity can take, no table with two columns of
the same header, and a tested verdict for every claim it lists."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from toolkit.evaluation.metrics import METRIC_BOUNDS, episode_bounds
from toolkit.evaluation.thesis import TABLE_3_4, TABLE_3_5, TABLE_5_1
from toolkit.report import build_report, collect
from toolkit.report.collect import UNTESTED
from toolkit.report.render import ROW_HEADER
from toolkit.report.sources import SECTIONS

RESULTS = Path(__file__).resolve().parents[1] / "results"
HIGHWAY_EPISODE_S = 60.0  # §3.2: the highway episodes of Tables 3.4, 3.5 and 5.1 last at most 60 s
HIGHWAY_TABLES = {TABLE_3_4.number, TABLE_3_5.number, TABLE_5_1.number}


@pytest.fixture(scope="module")
def collected():
    return collect(RESULTS, SECTIONS)


@pytest.fixture(scope="module")
def built(tmp_path_factory: pytest.TempPathFactory) -> list[Path]:
    """REPORT.md, report.html and INDEX.md of the committed results, written into a temporary folder."""
    return build_report(RESULTS, tmp_path_factory.mktemp("report"))


def _limits(table: str, metric: str) -> tuple[float, float] | None:
    if metric.endswith("_pct"):
        return 0.0, 100.0
    if table in HIGHWAY_TABLES:
        return {**METRIC_BOUNDS, **episode_bounds(HIGHWAY_EPISODE_S)}.get(metric)
    return METRIC_BOUNDS.get(metric)


def test_no_interval_of_the_committed_report_leaves_its_quantitys_range(collected):
    checked, outside = 0, []
    for result in collected:
        for row in result.rows:
            for cell in row.cells:
                limits = _limits(result.section.table.number, cell.column.metric)
                if limits is None or cell.low is None or cell.high is None:
                    continue
                checked += 1
                if not limits[0] <= cell.low <= cell.high <= limits[1]:
                    outside.append((result.section.table.number, row.thesis_row, row.label, cell.column.header,
                                    cell.low, cell.high, cell.over))
    assert checked > 300  # every reproduced table's rates, lengths and counts
    assert not outside, outside


def test_table_5_1_says_which_interval_each_row_uses(collected):
    (result,) = [r for r in collected if r.section.table is TABLE_5_1]
    cells = {(row.thesis_row or row.label, cell.column.metric): cell for row in result.rows for cell in row.cells}
    assert cells["Baseline vs A", "collided_pct"].over.endswith("seeds (wilson, seed-clustered)")
    # over the 3 seeds, the baseline victim's episodes (59.4 s) give a t interval past the 60 s cap; the re-attack's
    # (42.5 s) one inside it
    assert cells["Baseline", "episode_length_s"].over == "3 seeds (t, clipped to [0, 60])"
    assert cells["Re-trained vs re-attack", "episode_length_s"].over == "3 seeds (t)"


def _markdown_headers(text: str) -> list[list[str]]:
    """The header cells of every pipe table: the line above each ``|---|`` separator."""
    lines = text.splitlines()
    return [[c.strip() for c in lines[i - 1].strip().strip("|").split("|")]
            for i, line in enumerate(lines) if i and re.fullmatch(r"\|(---\|)+", line.strip())]


def test_no_table_has_two_columns_of_the_same_header(built):
    assert len(set(ROW_HEADER)) == len(ROW_HEADER), ROW_HEADER
    md, page, index = built
    for path, tables in ((md, 20), (index, 1)):  # REPORT.md: a table per section and claims; INDEX.md: one
        headers = _markdown_headers(path.read_text(encoding="utf-8"))
        assert len(headers) >= tables
        for header in headers:
            assert len(header) == len(set(header)), f"{path.name}: duplicate headers {header}"
    heads = re.findall(r"<thead><tr>(.*?)</tr></thead>", page.read_text(encoding="utf-8"))
    assert len(heads) > 20
    for head in heads:
        cells = re.findall(r"<th>(.*?)</th>", head)
        assert len(cells) == len(set(cells)), f"report.html: duplicate headers {cells}"


def test_every_claim_the_report_lists_has_a_tested_verdict(collected):
    untested = [(r.section.table.number, c.claim) for r in collected for c in r.claims if c.mark == UNTESTED]
    assert not untested, untested
    for result in collected:
        for claim in result.claims:
            assert claim.verdict and claim.tested, (result.section.table.number, claim)
