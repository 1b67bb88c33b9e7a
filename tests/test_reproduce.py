"""``toolkit reproduce``: every experiment's commands parse with the CLI's own parser, their presets resolve, and
pointed at ``results/`` they describe the committed run folders (the same settings those folders record)."""

from __future__ import annotations

import json
import shlex
from pathlib import Path
from typing import Any

import pytest

from toolkit import presets, reproduce
from toolkit.cli import build_parser, main
from toolkit.experiments.rundir import differences

REPO = Path(__file__).resolve().parents[1]
NAMES = list(reproduce.experiments())
# Not committed yet: their folders appear once the RAFT grid has run (results/adversarial/raft/).
NOT_COMMITTED: tuple[str, ...] = ()


def _dry_run_lines(capsys: pytest.CaptureFixture[str], *argv: str) -> list[str]:
    """The printed lines: one ``toolkit ...`` per command (its expected wall time a shell comment), then a total."""
    assert main(["reproduce", *argv, "--dry-run"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert len(lines) > 1 and all(line.startswith("toolkit ") for line in lines[:-1])
    assert lines[-1].startswith("# expected in all: ")
    return lines[:-1]


def _dry_run(capsys: pytest.CaptureFixture[str], *argv: str) -> list[list[str]]:
    return [shlex.split(line, comments=True)[1:] for line in _dry_run_lines(capsys, *argv)]


def _recorded(folder: str) -> dict[str, Any]:
    return json.loads((REPO / folder / "run.json").read_text())


def test_dry_run_gives_each_command_the_wall_time_its_committed_run_recorded(
        capsys: pytest.CaptureFixture[str]) -> None:
    comfort = _recorded("results/highway/comfort-maneuver")  # five seeds trained over more than one command
    trained = sum(seed["wall_time_s"] for seed in comfort["training"].values())
    expected = (comfort["eval_wall_time_s"] + trained) / 60
    assert trained > comfort["total_wall_time_s"] - comfort["eval_wall_time_s"]  # the last command's time is short
    lines = _dry_run_lines(capsys, "table-3.4")
    assert lines[0].endswith(f"  # expected {expected:.0f} min (results/highway/comfort-maneuver/run.json)")
    one_seed = _dry_run_lines(capsys, "table-3.4", "--seeds", "0")[0]
    assert one_seed.endswith(f"  # expected {expected / 5:.0f} min (results/highway/comfort-maneuver/run.json, "
                             "scaled from its 5 seeds to 1)")
    raft = _dry_run_lines(capsys, "tables-5.2-5.5")
    assert raft[-1].endswith("  # expected: no record (results/adversarial/raft/report/run.json)")  # a report
    baseline = _recorded("results/adversarial/raft/baseline")  # its last command only evaluated: trained earlier
    phases = sum(p["wall_time_s"] for seed in baseline["phases"].values() for p in seed)
    assert baseline["training_wall_time_s"] == 0
    hours = (baseline["total_wall_time_s"] + phases) / 3600
    assert raft[0].endswith(f"  # expected {hours:.1f} h (results/adversarial/raft/baseline/run.json)")
    assert main(["reproduce", "table-3.1", "--dry-run"]) == 0
    assert capsys.readouterr().out.splitlines()[-1].startswith("# expected in all: ")


def test_the_training_docs_list_every_experiment() -> None:
    """docs/training.md names each experiment with its table and why, as `toolkit reproduce --list` prints them."""
    text = (REPO / "docs" / "training.md").read_text()
    section = text[text.index("## Reproducing a table"):].split("\n## ")[0]
    listed: list[str] = []
    for line in section.splitlines():
        if line.startswith("- `"):
            listed.append(line)
        elif listed and line.startswith("  ") and line.strip():  # a wrapped item goes on
            listed[-1] += " " + line.strip()
        elif listed:
            break
    expected = [f"- `{e.name}` ({e.table}): {e.why}" for e in reproduce.experiments().values()]
    assert listed == expected, "\n".join(expected)


@pytest.mark.parametrize("name", NAMES)
def test_dry_run_prints_commands_the_parser_accepts(name: str, capsys: pytest.CaptureFixture[str]) -> None:
    for seeds in ((), ("--seeds", "7")):
        for argv in _dry_run(capsys, name, *seeds):
            args = build_parser().parse_args(argv)  # SystemExit (exit 2) on anything the parser refuses
            if args.command == "report":  # a table pooled from the runs before it, into their folder
                assert args.experiment == "raft" and args.out.parent == args.results
                continue
            assert args.command in ("highway", "parking", "adversarial", "plan") and args.out is not None
            if args.command == "plan" or getattr(args, "scene", None) == "dynamic":  # no presets, no training seed
                continue
            command = args.command if args.command != "adversarial" else f"adversarial {args.scene}"
            presets.resolve_command(command, args.config, args.ppo, args.set)  # every preset name is known
            if seeds:
                assert "7" in (argv[argv.index("--seed") + 1:] if "--seed" in argv else argv[-1])


def test_list_and_unknown_name(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["reproduce", "--list"]) == 0
    listed = [line.split(":")[0] for line in capsys.readouterr().out.splitlines()]
    assert listed == NAMES
    for expected in ("table-3.1", "table-3.4", "table-3.4-rightmost-assist", "table-3.5", "table-4.13",
                     "table-5.1", "tables-5.2-5.5"):
        assert expected in NAMES
    assert main(["reproduce", "table-9.9"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("toolkit: error: unknown experiment 'table-9.9'")


@pytest.mark.parametrize("seeds", [["-1"], ["0", "0"]])
def test_seeds_the_commands_would_refuse_are_refused_before_any_command(seeds: list[str],
                                                                        capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["reproduce", "table-3.4", "--dry-run", "--seeds", *seeds]) == 2
    captured = capsys.readouterr()
    assert captured.out == ""
    assert captured.err == f"toolkit: error: --seeds needs distinct non-negative integers, got [{', '.join(seeds)}]\n"


def test_runs_in_order_through_the_dispatch_and_stops_at_a_failure(monkeypatch: pytest.MonkeyPatch,
                                                                    capsys: pytest.CaptureFixture[str]) -> None:
    ran: list[list[str]] = []
    monkeypatch.setattr(reproduce, "_run_in_new_process", lambda argv: ran.append(argv) or 0)
    assert main(["reproduce", "table-3.5"]) == 0
    assert ran == reproduce.get("table-3.5").commands()
    ran.clear()
    monkeypatch.setattr(reproduce, "_run_in_new_process", lambda argv: ran.append(argv) or 2)
    assert main(["reproduce", "table-3.5"]) == 2 and len(ran) == 1
    assert "stopped" in capsys.readouterr().err


def test_committed_victim_is_the_experiments_module() -> None:
    from toolkit.experiments.adversarial_parking import COMMITTED_VICTIM

    assert reproduce.COMMITTED_VICTIM == COMMITTED_VICTIM


class _Captured:
    """The run objects the CLI builds, the experiment functions replaced (nothing trains or evaluates)."""

    def __init__(self, monkeypatch: pytest.MonkeyPatch) -> None:
        import toolkit.experiments.adversarial_dynamic as ad
        import toolkit.experiments.adversarial_highway as ah
        import toolkit.experiments.adversarial_parking as ap
        import toolkit.experiments.highway as hw
        import toolkit.experiments.parking as pk
        import toolkit.experiments.plan as pl

        self.runs: list[Any] = []
        for module, name in ((hw, "run_highway"), (pk, "run_parking"), (ah, "run_adversarial_highway"),
                             (ap, "run_adversarial_parking"), (pl, "run_plan"), (ad, "run_dynamic_test")):
            monkeypatch.setattr(module, name, self.runs.append)


@pytest.mark.parametrize("name", [n for n in NAMES if n not in NOT_COMMITTED])
def test_pointed_at_results_the_commands_are_the_committed_runs(name: str, monkeypatch: pytest.MonkeyPatch,
                                                                 capsys: pytest.CaptureFixture[str]) -> None:
    monkeypatch.chdir(REPO)
    captured = _Captured(monkeypatch)
    for argv in reproduce.get(name).commands(Path("results")):
        if argv[0] == "report":  # it would rewrite the committed report; test_report_html checks reports
            assert (Path(argv[argv.index("--out") + 1]) / "run.json").is_file(), argv
            continue
        assert main(argv) == 0, argv
        run = captured.runs.pop()
        out = Path(argv[argv.index("--out") + 1])
        recorded = json.loads((out / "run.json").read_text())
        assert differences(recorded, run.settings()) == [], argv
    capsys.readouterr()


def test_a_command_runs_in_a_spawned_process_with_the_clis_exit_code() -> None:
    assert reproduce._run_in_new_process(["highway", "--config", "no-such-preset"]) == 2


def test_every_row_the_report_cites_is_rerun_by_a_reproduce_experiment() -> None:
    from toolkit.report.index import reproduce_names
    from toolkit.report.sources import SECTIONS

    names = reproduce_names()
    cited = {ours.run for section in SECTIONS for ours in section.ours}
    assert cited and sorted(cited - set(names)) == []
