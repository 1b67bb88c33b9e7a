"""Thesis numbers (checked against the thesis text) and the side-by-side markdown rendering."""

import math
import re
from pathlib import Path

import pandas as pd
import pytest

from toolkit.errors import ToolkitError
from toolkit.evaluation import TABLE_3_1, TABLE_3_4, TABLE_3_5, render_comparison
from toolkit.evaluation.thesis import OBSTACLE_TABLES, TABLE_4_3, TABLE_4_4, TABLE_4_6, TABLE_5_1

# the thesis beside the repository (../shared/thesis/), where the project keeps it
THESIS_TEXT = Path(__file__).resolve().parents[2] / "shared" / "thesis" / "000_bc7cb98a9fa4dddc.txt"
NO_THESIS = f"thesis text not found at {THESIS_TEXT}: the thesis numbers are not checked against it"


def _thesis_rows(text, caption_start, n_rows):
    lines = text[text.index(caption_start) :].splitlines()
    rows = [line.split("\t") for line in lines[1:] if "\t" in line][1 : n_rows + 1]  # skip the header
    return {cells[0].strip(): [float(c.strip().rstrip("%")) for c in cells[1:]] for cells in rows}


@pytest.mark.skipif(not THESIS_TEXT.exists(), reason=NO_THESIS)
@pytest.mark.parametrize("table", [TABLE_3_4, TABLE_3_5, TABLE_3_1], ids=lambda t: t.number)
def test_thesis_numbers_match_the_thesis_text(table):
    text = THESIS_TEXT.read_text(encoding="utf-8")
    published = _thesis_rows(text, f"Table {table.number} Performance", len(table.rows))
    assert list(published) == list(table.rows)
    for row, values in published.items():
        assert [table.rows[row][m] for m in table.metrics] == values, row


@pytest.mark.skipif(not THESIS_TEXT.exists(), reason=NO_THESIS)
@pytest.mark.parametrize("table", [TABLE_4_4, TABLE_4_6], ids=lambda t: t.number)
def test_planner_tables_match_the_thesis_text(table):
    """Tables 4.4 and 4.6 print "94%", "0.857s" and "-" (the DRL agent plans no path): no value there."""
    lines = THESIS_TEXT.read_text(encoding="utf-8").splitlines()
    start = next(i for i, line in enumerate(lines) if line.startswith(f"Table {table.number} Comparison"))
    rows = [line.split("\t") for line in lines[start + 1:] if "\t" in line][1:3]  # the header, then two rows
    for cells in rows:
        values = [c.strip().rstrip("%s ").strip() for c in cells[1:]]
        expected = {m: float(v) for m, v in zip(table.metrics, values, strict=True) if v != "-"}
        assert table.rows[cells[0].strip()] == expected, cells[0]


@pytest.mark.skipif(not THESIS_TEXT.exists(), reason=NO_THESIS)
def test_garage_and_obstacle_tables_match_the_thesis_text():
    """Table 4.3 prints "No. / sensor / lots / 50%"; Tables 4.7-4.10 "3 obstacles / 99.3% / 0.7% / 0%"."""
    lines = THESIS_TEXT.read_text(encoding="utf-8").splitlines()

    def rows(number: str, count: int) -> list[list[str]]:
        start = next(i for i, line in enumerate(lines) if line.startswith(f"Table {number} Testing results"))
        return [line.split("\t") for line in lines[start + 1:] if "\t" in line][1 : count + 1]  # after the header

    garage = {f"{no}: {sensor.lower()}, {lots} lot{'s' if lots != '1' else ''}": {"success_pct": float(rate[:-1])}
              for no, sensor, lots, rate in rows("4.3", 3)}
    assert garage == TABLE_4_3.rows
    for n, table in OBSTACLE_TABLES.items():
        published = {cells[0]: dict(zip(table.metrics, (float(c.rstrip("%")) for c in cells[1:]), strict=True))
                     for cells in rows(table.number, 4)}
        assert published == table.rows, f"Table {table.number} ({n} obstacles in training)"


@pytest.mark.skipif(not THESIS_TEXT.exists(), reason=NO_THESIS)
def test_table_5_1_matches_the_thesis_text_in_our_units():
    lines = THESIS_TEXT.read_text(encoding="utf-8").splitlines()
    start = lines.index("Considered metrics\tBaseline\tBaseline vs. A\tRe-trained vs. A\tRe-trained")
    rows = [line.split("\t") for line in lines[start + 1 : start + 9]]
    published = {cells[0]: [float(c) for c in cells[1:]] for cells in rows}
    ours = {  # the thesis's row -> our metric and the conversion TABLE_5_1 states
        "Mean episode duration (s)": ("episode_length_s", 1), "Number of collisions": ("collided_pct", 0.1),
        "Average travelled kilometers": ("km_travelled", 1), "Average speed (km/h)": ("avg_speed_mps", 1 / 3.6),
        "Average deceleration (m/s^2)": ("avg_decel_mps2", 1), "Average acceleration (m/s^2)": ("avg_accel_mps2", 1),
        "Average left lane changes": ("left_lane_changes", 1), "Average right lane changes": ("right_lane_changes", 1),
    }
    assert set(published) == set(ours)
    for row, values in published.items():
        metric, scale = ours[row]
        got = [TABLE_5_1.rows[column][metric] for column in TABLE_5_1.rows]
        assert got == pytest.approx([v * scale for v in values], abs=0.05), row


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


def test_the_readme_says_how_many_tests_skip_without_the_thesis_text():
    """A clone has no ../shared/thesis/: the README's test command says how many of these checks then skip."""
    cases = 0
    for name, test in globals().items():
        marks = getattr(test, "pytestmark", [])
        if name.startswith("test_") and any(m.name == "skipif" and m.kwargs.get("reason") == NO_THESIS for m in marks):
            cases += math.prod(len(m.args[1]) for m in marks if m.name == "parametrize")
    readme = " ".join((Path(__file__).resolve().parents[1] / "README.md").read_text(encoding="utf-8").split())
    assert cases and f"skips the {cases} tests that check the thesis's numbers" in readme
