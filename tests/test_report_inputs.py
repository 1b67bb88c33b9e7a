"""`toolkit report` with a results folder that is not there or holds nothing to report: one error line naming the
folder and what is missing, exit 2, and nothing written (no report folder, no empty REPORT.md)."""

import pytest

from toolkit.cli import main

EXPERIMENTS = [[], ["highway"], ["parking"], ["adversarial"], ["raft"], ["plan"]]
# What each experiment says an empty results folder lacks.
EMPTY_MESSAGES = {
    "": "nothing to report under",
    "highway": "no finished highway runs under",
    "parking": "no finished parking runs under",
    "adversarial": "no run.json in",
    "raft": "no run folder of `toolkit adversarial parking`",
    "plan": "no planner runs under",
}


def _files(root):
    return sorted(p.relative_to(root).as_posix() for p in root.rglob("*"))


def _one_error_line(capsys, folder, message):
    captured = capsys.readouterr()
    err = captured.err
    assert err.startswith("toolkit: error: ") and len(err.strip().splitlines()) == 1, err
    assert str(folder) in err and message in err, err
    assert "Traceback" not in err and captured.out == ""


@pytest.mark.parametrize("out", [None, "out"], ids=["default-out", "given-out"])
@pytest.mark.parametrize("experiment", EXPERIMENTS, ids=lambda e: e[0] if e else "all")
def test_a_missing_results_folder_is_refused_and_nothing_written(tmp_path, capsys, experiment, out):
    missing = tmp_path / "missing"
    args = ["report", *experiment, "--results", str(missing)] + (["--out", str(tmp_path / out)] if out else [])
    assert main(args) == 2
    _one_error_line(capsys, missing, "does not exist")
    assert _files(tmp_path) == []


@pytest.mark.parametrize("out", [None, "out"], ids=["default-out", "given-out"])
@pytest.mark.parametrize("experiment", EXPERIMENTS, ids=lambda e: e[0] if e else "all")
def test_an_empty_results_folder_is_refused_and_nothing_written(tmp_path, capsys, experiment, out):
    empty = tmp_path / "empty"
    empty.mkdir()
    args = ["report", *experiment, "--results", str(empty)] + (["--out", str(tmp_path / out)] if out else [])
    assert main(args) == 2
    _one_error_line(capsys, empty, EMPTY_MESSAGES[experiment[0] if experiment else ""])
    assert _files(tmp_path) == ["empty"]
