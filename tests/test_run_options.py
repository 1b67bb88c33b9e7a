"""RunOptions, the options the experiments share: one set of checks, each experiment's defaults, and the committed
run folders still claimed by the runs the CLI builds from their recorded commands (so they resume unchanged)."""

from __future__ import annotations

import json
import shlex
import shutil
from pathlib import Path
from typing import Any

import pandas as pd
import pytest

from toolkit import cli
from toolkit.errors import ToolkitError
from toolkit.experiments import adversarial_highway, adversarial_parking, highway, parking
from toolkit.experiments.options import EVAL_BASE_SEED, AgentOptions, RunOptions
from toolkit.experiments.rundir import claim, differences
from toolkit.training import PPOConfig

REPO = Path(__file__).resolve().parents[1]
RUNNERS = ((highway, "run_highway"), (parking, "run_parking"),
           (adversarial_highway, "run_adversarial_highway"), (adversarial_parking, "run_adversarial_parking"))
# Committed folders of each experiment and recipe (run.json with recorded settings: the adversarial ones; older,
# legacy run.json without them: compared on the fields they have, as claim does), all of whose models are committed.
FOLDERS = (
    "results/highway/standard-maneuver",  # from scratch
    "results/highway/aggressive-maneuver-curriculum",  # --from-model, five seeds
    "results/highway/rightmost_assist/standard-maneuver",  # --config
    "results/highway/standard-low-level",  # --actions low-level
    "results/parking/table_4_13/route-seed1",  # from scratch, --config, --seed 1
    "results/parking/table_4_13/headline-seed2",  # the RAFT victim's fine-tune: --config, --ppo, --from-model, --resume
    "results/parking/table_4_13/headline-seed1-stochastic-eval",  # --model --stochastic
    "results/adversarial/table_5_1",  # --config --reattack, three seeds
    "results/adversarial/table_5_1_default_executor",
)


def cli_run(argv: list[str], monkeypatch: pytest.MonkeyPatch) -> Any:
    """The run dataclass ``toolkit <argv>`` builds, without running it."""
    built: list[Any] = []
    for module, name in RUNNERS:
        monkeypatch.setattr(module, name, lambda run: built.append(run) or pd.DataFrame())
    monkeypatch.setattr(cli, "_print_run", lambda tables: None)
    assert cli.main(argv) == 0
    (run,) = built
    return run


@pytest.mark.parametrize("folder", FOLDERS, ids=lambda f: f.removeprefix("results/")[:60])
def test_committed_run_folders_are_claimed_by_their_recorded_command(folder, monkeypatch, tmp_path):
    monkeypatch.chdir(REPO)  # the commands name the committed configs and models repository-relative
    recorded = json.loads((REPO / folder / "run.json").read_text())
    argv = shlex.split(recorded["command"])[1:]  # after `toolkit`
    run = cli_run(argv, monkeypatch)
    assert isinstance(run, RunOptions)
    settings = run.settings()
    assert differences(recorded, settings) == []
    legacy = "settings" not in recorded
    compared = set(recorded).intersection(settings) if legacy else set(recorded["settings"])
    assert {"experiment", "recipe" if legacy else "n_envs"} <= compared  # the comparison is not vacuous
    out = tmp_path / "run"  # claim itself on a copy: the folder is reused, not refused
    out.mkdir()
    shutil.copy(REPO / folder / "run.json", out / "run.json")
    claim(out, settings)
    changed = {**settings, "experiment": "other"}
    with pytest.raises(ToolkitError, match="holds another experiment"):
        claim(out, changed)


def victim() -> dict[str, Any]:
    return {"victim": adversarial_parking.COMMITTED_VICTIM}


EXPERIMENTS = (
    (highway.HighwayRun, dict),
    (parking.ParkingRun, dict),
    (adversarial_highway.AdversarialHighwayRun, victim),
    (adversarial_parking.AdversarialParkingRun, victim),
)


@pytest.mark.parametrize(("bad", "message"), [
    ({"keep_checkpoints": 0}, "--keep-checkpoints must be at least 1, got 0"),
    ({"eval_seed": -1}, "--eval-seed must be >= 0, got -1"),
    ({"n_envs": 0}, "--n-envs must be at least 1, got 0"),
    ({"eval_episodes": -1}, "--eval-episodes must be >= 0, got -1"),
    ({"seeds": (1, 1)}, r"--seed needs distinct non-negative integers, got \[1, 1\]"),
    ({"seeds": ()}, r"--seed needs distinct non-negative integers, got \[\]"),
    ({"seeds": (-1,)}, r"--seed needs distinct non-negative integers, got \[-1\]"),
])
@pytest.mark.parametrize(("experiment", "required"), EXPERIMENTS, ids=lambda x: getattr(x, "__name__", ""))
def test_every_experiment_refuses_bad_shared_options_alike(experiment, required, bad, message):
    with pytest.raises(ToolkitError, match=message):
        experiment(**required(), **bad)


@pytest.mark.parametrize(("experiment", "required", "field"), [
    (highway.HighwayRun, dict, "timesteps"), (parking.ParkingRun, dict, "timesteps"),
    (adversarial_highway.AdversarialHighwayRun, victim, "adversary_timesteps"),  # phase 1's budget: --timesteps
    (adversarial_parking.AdversarialParkingRun, victim, "adversary_timesteps"),
])
def test_the_training_budget_is_checked_as_timesteps(experiment, required, field):
    with pytest.raises(ToolkitError, match="--timesteps must be positive, got 0"):
        experiment(**required(), **{field: 0})


@pytest.mark.parametrize("experiment", [highway.HighwayRun, parking.ParkingRun])
def test_a_loaded_model_with_no_evaluation_episodes_is_refused(experiment):
    """--eval-episodes 0 trains without evaluating; with --model nothing is trained either."""
    with pytest.raises(ToolkitError, match="--eval-episodes 0 with --model would neither train nor evaluate"):
        experiment(model=Path("a.zip"), eval_episodes=0)
    experiment(eval_episodes=0)  # a training only: still taken


@pytest.mark.parametrize("experiment", [adversarial_highway.AdversarialHighwayRun,
                                        adversarial_parking.AdversarialParkingRun])
@pytest.mark.parametrize("cycles", [0, -1])
def test_both_adversarial_experiments_refuse_less_than_one_cycle(experiment, cycles):
    with pytest.raises(ToolkitError, match=f"--cycles must be at least 1, got {cycles}"):
        experiment(**victim(), cycles=cycles)


def test_an_adversarial_parking_run_with_nothing_to_train_or_evaluate_is_refused():
    nothing = {"adversary": Path("a.zip"), "victim_timesteps": 0, "eval_episodes": 0, "static_episodes": 0}
    with pytest.raises(ToolkitError, match="nothing to train or evaluate"):
        adversarial_parking.AdversarialParkingRun(**victim(), **nothing)
    adversarial_parking.AdversarialParkingRun(**victim(), **{**nothing, "adversary": None})  # trains A: taken


@pytest.mark.parametrize("experiment", [highway.HighwayRun, parking.ParkingRun])
def test_model_and_from_model_exclude_each_other(experiment):
    assert issubclass(experiment, AgentOptions)
    with pytest.raises(ToolkitError, match="--model .* and --from-model .* exclude each other"):
        experiment(model=Path("a.zip"), from_model=Path("b.zip"))


def test_checks_keep_their_order_when_several_options_are_bad():
    """The checks keep the order they had before RunOptions: the first bad option names the error."""
    with pytest.raises(ToolkitError, match="--keep-checkpoints"):
        highway.HighwayRun(keep_checkpoints=0, timesteps=0, n_envs=0)
    with pytest.raises(ToolkitError, match="--timesteps"):
        highway.HighwayRun(timesteps=0, n_envs=0, seeds=(1, 1))
    with pytest.raises(ToolkitError, match="unknown layout"):  # parking: its layout and env before the options
        parking.ParkingRun(layout="carpark", n_envs=0)


def test_each_experiment_keeps_its_defaults():
    runs = [experiment(**required()) for experiment, required in EXPERIMENTS]
    assert [(r.n_envs, r.eval_episodes) for r in runs] == [(4, 1000), (8, 1000), (2, 1000), (8, 2000)]
    for run in runs:
        assert (run.seeds, run.eval_seed, run.out, run.keep_checkpoints) == ((0,), EVAL_BASE_SEED, None, 2)
        assert (run.resume, run.force, run.progress, run.ray) == (False, False, True, False)
    assert runs[0].ppo == PPOConfig() and runs[1].ppo == parking.THESIS_PPO and runs[2].ppo == PPOConfig()
    assert (runs[0].timesteps, runs[0].deterministic, runs[0].env_overrides) == (None, True, {})
    with pytest.raises(TypeError):
        highway.HighwayRun("standard")  # keyword-only: every field is a CLI option named by keyword


def test_a_setting_added_after_a_folder_was_written_differs_only_when_on():
    recorded = {"settings": {"experiment": "adversarial-parking", "n_envs": 8}}
    assert differences(recorded, {"experiment": "adversarial-parking", "n_envs": 8, "reattack": False}) == []
    assert differences(recorded, {"experiment": "adversarial-parking", "n_envs": 8, "reattack": True}) == [
        "reattack: unset -> true"]
    assert differences(recorded, {"experiment": "adversarial-parking", "n_envs": 4}) == ["n_envs: 8 -> 4"]


# --model takes the settings the model's own run recorded (its <out>/run.json beside <out>/seed<k>/model.zip); the
# committed runs are the record-holding models, read only.
AGGRESSIVE = REPO / "results/highway/aggressive-maneuver/seed{seed}/model.zip"  # legacy run.json: style aggressive
ASSISTED = REPO / "results/highway/rightmost_assist/comfort-maneuver/seed0/model.zip"  # comfort, env overrides
LOW_LEVEL = REPO / "results/highway/standard-low-level/seed0/model.zip"
ROUTE = REPO / "results/parking/table_4_13/route-seed1/seed1/model.zip"  # ego_frame observation, route overrides


def recorded_field(model: Path, name: str) -> Any:
    return json.loads((model.parents[1] / "run.json").read_text())[name]


def refused_line(argv: list[str], monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]) -> str:
    """The one error line ``toolkit <argv>`` is refused with (runners stubbed: nothing runs if it is not)."""
    for module, name in RUNNERS:
        monkeypatch.setattr(module, name, lambda run: pytest.fail(f"ran {run}"))
    capsys.readouterr()
    assert cli.main(argv) == 2
    err = capsys.readouterr().err
    assert err.startswith("toolkit: error: ") and err.count("\n") == 1, err
    return err


def test_a_model_is_evaluated_with_the_style_actions_and_overrides_its_run_recorded(monkeypatch):
    run = cli_run(["highway", "--model", str(AGGRESSIVE), "--seed", "0", "1"], monkeypatch)
    assert (run.style, run.actions, run.env_overrides) == ("aggressive", "maneuver", {})
    assert run.settings()["env"]["style"] == "aggressive" and run.out_dir.name == "aggressive-maneuver-loaded"
    run = cli_run(["highway", "--model", str(ASSISTED)], monkeypatch)
    assert (run.style, run.env_overrides) == ("comfort", {"ego": {"lane_change_assist": "rightmost"}})
    assert cli_run(["highway", "--model", str(LOW_LEVEL)], monkeypatch).actions == "low-level"
    # --set on top of the recorded overrides; a --config replaces them, as it replaces any command's default
    run = cli_run(["highway", "--model", str(ASSISTED), "--set", "traffic.npv_count=[12, 14]"], monkeypatch)
    assert run.env_overrides == {"ego": {"lane_change_assist": "rightmost"}, "traffic": {"npv_count": [12, 14]}}
    run = cli_run(["highway", "--model", str(ASSISTED), "--config", '{"traffic": {"npv_count": [12, 14]}}'],
                  monkeypatch)
    assert (run.style, run.env_overrides) == ("comfort", {"traffic": {"npv_count": [12, 14]}})
    run = cli_run(["highway", "--model", str(AGGRESSIVE), "--style", "aggressive"], monkeypatch)  # as recorded
    assert run.style == "aggressive"


def test_a_parking_model_is_evaluated_with_the_observation_and_overrides_its_run_recorded(monkeypatch):
    run = cli_run(["parking", "--model", str(ROUTE), "--eval-layouts", "skewed"], monkeypatch)
    assert (run.layout, run.observation_mode, run.eval_layouts) == ("perpendicular", "ego_frame", ("skewed",))
    assert run.env_overrides == recorded_field(ROUTE, "env_overrides") and run.env_overrides
    assert run.env_config().lidar.range_m == 10.0


@pytest.mark.parametrize("argv, message", [
    (["highway", "--model", str(AGGRESSIVE), "--style", "standard"],
     "--style standard contradicts the model's run record"),
    (["highway", "--model", str(LOW_LEVEL), "--actions", "maneuver"], "trained with actions 'low-level'"),
    (["parking", "--model", str(ROUTE), "--observation", "thesis"], "trained with observation 'ego_frame'"),
    (["parking", "--model", str(ROUTE), "--layout", "skewed"], "--layout skewed contradicts the model's run record"),
])
def test_a_setting_given_against_the_models_run_record_is_refused(argv, message, monkeypatch, capsys):
    err = refused_line(argv, monkeypatch, capsys)
    assert message in err and "drop --" in err


def test_a_model_without_a_run_record_keeps_the_defaults(monkeypatch, tmp_path):
    model = tmp_path / "seed0" / "model.zip"  # a seed folder whose parent holds no run.json
    model.parent.mkdir()
    shutil.copy(str(AGGRESSIVE).format(seed=0), model)
    shutil.copy(model, tmp_path / "model.zip")  # no seed folder at all
    for path in (model, tmp_path / "model.zip"):
        run = cli_run(["highway", "--model", str(path)], monkeypatch)
        assert (run.style, run.actions, run.env_overrides) == ("standard", "maneuver", {})
    assert cli_run(["parking", "--model", str(model)], monkeypatch).observation_mode == "thesis"


def test_the_evaluation_of_a_model_files_its_rows_under_its_recorded_style(tmp_path):
    out = tmp_path / "eval"
    assert cli.main(["highway", "--model", str(AGGRESSIVE).format(seed=0), "--eval-episodes", "2", "--n-envs", "1",
                     "--out", str(out), "--no-progress"]) == 0
    rows = pd.read_csv(out / "seed0" / "eval" / "chunk000" / "episodes.csv")
    assert len(rows) == 2 and set(rows["style"]) == {"aggressive"}
    assert "Aggressive" in (out / "table.md").read_text()
    record = json.loads((out / "run.json").read_text())
    assert record["style"] == "aggressive" and record["executor"]["overtake_sides"] == "both"  # its own executor
