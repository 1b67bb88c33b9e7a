"""`toolkit report plan`: the claims of Tables 4.4 and 4.6 about Hybrid A*'s cell size, tested over the committed
planner runs' episodes (one run per cell size: its episodes are the sample)."""

from pathlib import Path

import pandas as pd
import pytest

from toolkit.errors import ToolkitError
from toolkit.experiments.plan_report import build_plan_report
from toolkit.report.sources import PLANNER_CLAIM_RUNS


def _planner_run(root: Path, name: str, successes: int, plan_s: float, n: int = 50) -> None:
    chunk = root / name / "eval" / "garage" / "chunk000"
    chunk.mkdir(parents=True)
    pd.DataFrame({"layout_eval": "garage", "seed": range(n), "success": [i < successes for i in range(n)],
                  "first_plan_time_s": [plan_s + 0.001 * (i % 5) for i in range(n)]}).to_csv(
        chunk / "episodes.csv", index=False)
    (root / name / "aggregated.csv").write_text("layout_eval\n")


def _verdicts(path: Path) -> dict[str, str]:
    return {cells[1]: cells[7] for cells in (line.split(" | ") for line in path.read_text().splitlines())
            if len(cells) > 7 and " > " in cells[1]}


def test_the_cell_size_claims_are_tested_over_each_runs_episodes(tmp_path: Path) -> None:
    fine, coarse = PLANNER_CLAIM_RUNS["4.4"]
    _planner_run(tmp_path, fine, successes=45, plan_s=0.050)
    _planner_run(tmp_path, coarse, successes=45, plan_s=0.020)  # faster, but not less successful
    assert build_plan_report(tmp_path, tmp_path / "report") == [tmp_path / "report" / "table_4_4_claims.md"]
    found = _verdicts(tmp_path / "report" / "table_4_4_claims.md")
    assert found == {"25 cm > 1.2 m cells, time for the first plan": "holds",
                     "25 cm > 1.2 m cells, success": "tie"}
    assert not (tmp_path / "report" / "table_4_6_claims.md").exists()  # its runs are not there
    with pytest.raises(ToolkitError, match="no planner runs under"):
        build_plan_report(tmp_path / "report", tmp_path / "again")  # no planner run there: nothing written
    assert not (tmp_path / "again").exists()


def test_toolkit_report_plan_writes_the_claims_or_refuses_with_one_line(tmp_path: Path, capsys) -> None:
    from toolkit.cli import main

    for name in PLANNER_CLAIM_RUNS["4.6"]:
        _planner_run(tmp_path, name, successes=50, plan_s=0.040)
    assert main(["report", "plan", "--results", str(tmp_path)]) == 0  # default --out: <results>/report
    assert capsys.readouterr().out.split() == [str(tmp_path / "report" / "table_4_6_claims.md")]
    assert main(["report", "plan", "--results", str(tmp_path / "report")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("toolkit: error: no planner runs under") and len(err.strip().splitlines()) == 1
