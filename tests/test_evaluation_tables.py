"""Thesis numbers (checked against the thesis text) and the side-by-side markdown rendering."""

import math
import re
from pathlib import Path

import pandas as pd
import pytest

from toolkit.errors import ToolkitError
from toolkit.evaluation import TABLE_3_1, TABLE_3_4, TABLE_3_5, render_comparison

THESIS_TEXT = Path("/work/shared/thesis/000_bc7cb98a9fa4dddc.txt")


def _thesis_rows(text, caption_start, n_rows):
    lines = text[text.index(caption_start) :].splitlines()
    rows = [line.split("\t") for line in lines[1:] if "\t" in line][1 : n_rows + 1]  # skip the header
    return {cells[0].strip(): [float(c.strip().rstrip("%")) for c in cells[1:]] for cells in rows}


@pytest.mark.skipif(not THESIS_TEXT.exists(), reason="thesis text not available")
@pytest.mark.parametrize("table", [TABLE_3_4, TABLE_3_5, TABLE_3_1], ids=lambda t: t.number)
def test_thesis_numbers_match_the_thesis_text(table):
    text = THESIS_TEXT.read_text(encoding="utf-8")
    published = _thesis_rows(text, f"Table {table.number} Performance", len(table.rows))
    assert list(published) == list(table.rows)
    for row, values in published.items():
        assert [table.rows[row][m] for m in table.metrics] == values, row


def test_thesis_table_as_frame():
    frame = TABLE_3_4.to_frame()
    assert list(frame.index) == ["Comfort", "Standard", "Aggressive"]
    assert frame.loc["Aggressive", "collided_pct"] == 29.2
    assert TABLE_3_5.row("aggressive")["collided_pct"] == 11.9
    assert TABLE_3_5.row("AGGRESSIVE") is TABLE_3_5.rows["Aggressive"]
    assert TABLE_3_5.row("sporty") is None


def _aggregated():
    rows = [
        ("Standard", "avg_speed_mps", "episodes", 30.62, 30.31, 30.93),
        ("Standard", "collided_pct", "episodes", 1.2, 0.69, 2.09),  # Wilson: asymmetric
        ("Standard", "avg_speed_mps", "seeds", 30.0, 29.0, 31.0),
        ("Comfort", "episode_length_s", "episodes", 59.97, math.nan, math.nan),
        ("highway-env", "avg_speed_mps", "episodes", 25.0, 24.5, 25.5),
    ]
    return pd.DataFrame(rows, columns=["style", "metric", "level", "mean", "ci_low", "ci_high"])


def test_render_comparison_side_by_side():
    text = render_comparison(_aggregated(), TABLE_3_4, level="episodes")
    lines = text.splitlines()
    assert lines[0].startswith("Table 3.4 (thesis): Performance over 1000 episodes")
    assert lines[2].startswith("| Style | Avg. ep. length [s] | Collision rate [%] |")
    body = [line for line in lines if line.startswith("| ") and not line.startswith("| Style")]
    labels = [line.split(" | ")[0] for line in body]
    assert labels == ["| Comfort", "| Standard", "| Aggressive", "| highway-env"]
    standard = body[1]
    assert "30.6 ± 0.3 (thesis 30.6)" in standard
    assert "1.2 [0.7, 2.1] (thesis 1.2)" in standard
    assert "— (thesis 59)" in standard  # no value of ours for that metric
    assert "60.0 (thesis 60)" in body[0]  # no CI: just the mean
    assert "— (thesis" not in body[3] and "25.0 ± 0.5" in body[3]


def test_render_prefers_seed_level():
    text = render_comparison(_aggregated(), TABLE_3_4)
    assert "level = seeds" in text and "30.0 ± 1.0 (thesis 30.6)" in text


def test_render_bad_inputs():
    with pytest.raises(ToolkitError, match="no column 'style'"):
        render_comparison(_aggregated().rename(columns={"style": "model"}))
    with pytest.raises(ToolkitError, match="level 'runs'"):
        render_comparison(_aggregated(), level="runs")
    doubled = pd.concat([_aggregated(), _aggregated()])
    with pytest.raises(ToolkitError, match="filter to one table"):
        render_comparison(doubled, level="episodes")


def test_render_table_3_1_totals():
    aggregated = pd.DataFrame(
        [("High-level DM agent", "collided_total", "episodes", 0.0, math.nan, math.nan)],
        columns=["model", "metric", "level", "mean", "ci_low", "ci_high"],
    )
    text = render_comparison(aggregated, TABLE_3_1, row_column="model")
    assert re.search(r"\| High-level DM agent \| 0 \(thesis 0\) \| — \(thesis 99\) \|", text)
    assert "| Low-level agent [16] | — (thesis 2) |" in text
