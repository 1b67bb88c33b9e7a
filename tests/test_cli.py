"""The toolkit command line: a smoke training run end to end, resume, and bad inputs (exit code 2)."""

import argparse
import json
import shutil
import subprocess
import sys
import zipfile

import pandas as pd
import pytest

from toolkit import cli
from toolkit.cli import build_parser, main
from toolkit.training.trainer import load_model


def toolkit(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "toolkit.cli", *args], capture_output=True, text=True, cwd=cwd)


HIGHWAY_SMOKE = ["--n-envs", "2", "--eval-episodes", "4", "--no-progress"]


@pytest.fixture(scope="module")
def highway_run(tmp_path_factory):
    """One 4096-step highway training and its 4-episode evaluation, shared by the smoke tests below; each test
    that changes the folder works on a copy."""
    out = tmp_path_factory.mktemp("smoke") / "run"
    assert main(["highway", "--timesteps", "4096", *HIGHWAY_SMOKE, "--out", str(out)]) == 0
    return out


def _copy(run, tmp_path):
    shutil.copytree(run, tmp_path / "run")
    return tmp_path / "run"


def _episodes(out):
    return pd.concat([pd.read_csv(p) for p in out.glob("seed0/eval/chunk*/episodes.csv")])


def test_smoke_training_gives_a_loadable_model_and_tables(highway_run):
    model = load_model(highway_run / "seed0" / "model.zip")
    assert model.num_timesteps == 4096  # one rollout of the thesis's 4096 steps
    episodes = _episodes(highway_run)
    assert sorted(episodes["seed"]) == [1_000_000, 1_000_001, 1_000_002, 1_000_003]
    assert episodes["deterministic"].all()
    aggregated = pd.read_csv(highway_run / "aggregated.csv")
    assert {"avg_speed_mps", "collided_pct", "km_travelled"} <= set(aggregated["metric"])
    assert "Standard" in (highway_run / "table.md").read_text()
    meta = json.loads((highway_run / "run.json").read_text())
    assert meta["timesteps_per_seed"] == 4096 and meta["training_seeds"] == [0] and meta["git_commit"]


def test_resume_continues_from_the_newest_checkpoint_and_evaluates_afresh(highway_run, tmp_path):
    out = _copy(highway_run, tmp_path)
    assert main(["highway", "--timesteps", "8192", *HIGHWAY_SMOKE, "--out", str(out), "--resume"]) == 0
    train = json.loads((out / "seed0" / "train.json").read_text())
    assert train["resumed_from"] == 4096 and train["timesteps"] == 8192
    assert train["git_commit"] == json.loads((out / "run.json").read_text())["git_commit"]  # recorded per seed
    assert len(_episodes(out)) == 4  # the longer-trained model is evaluated afresh, its predecessor's rows dropped


def test_a_copy_without_checkpoints_resumes_from_its_final_model(highway_run, tmp_path):
    out = _copy(highway_run, tmp_path)
    shutil.rmtree(out / "seed0" / "checkpoints")  # as results/ keeps a run
    assert main(["highway", "--timesteps", "8192", *HIGHWAY_SMOKE, "--out", str(out), "--resume"]) == 0
    assert json.loads((out / "seed0" / "train.json").read_text())["resumed_from"] == 4096


def test_rerunning_a_finished_command_trains_nothing_and_keeps_the_episodes(highway_run, tmp_path):
    out = _copy(highway_run, tmp_path)
    mtime = (out / "seed0" / "model.zip").stat().st_mtime
    assert main(["highway", "--timesteps", "4096", *HIGHWAY_SMOKE, "--out", str(out)]) == 0
    assert (out / "seed0" / "model.zip").stat().st_mtime == mtime
    assert len(_episodes(out)) == 4


def test_export_writes_the_episodes_as_parquet(highway_run, tmp_path):
    export = toolkit("export", str(highway_run), "--format", "parquet", "--out", str(tmp_path / "e.parquet"))
    assert export.returncode == 0, export.stderr
    assert len(pd.read_parquet(export.stdout.strip())) == 4


def test_stochastic_evaluation_gets_its_own_folder_and_says_so(highway_run, tmp_path):
    sampled = tmp_path / "sampled"
    assert main(["highway", "--model", str(highway_run / "seed0" / "model.zip"), "--stochastic", "--eval-episodes",
                 "2", "--n-envs", "2", "--out", str(sampled), "--no-progress"]) == 0
    rows = pd.concat([pd.read_csv(p) for p in sampled.glob("seed0/eval-stochastic/chunk*/episodes.csv")])
    assert len(rows) == 2 and not rows["deterministic"].any()
    assert json.loads((sampled / "eval-stochastic" / "run.json").read_text())["deterministic_evaluation"] is False
    assert "sampled from the policy" in (sampled / "eval-stochastic" / "table.md").read_text()


def test_a_moved_run_folder_resumes_and_a_chunk_of_another_model_is_refused(tmp_path, monkeypatch, capsys):
    args = ["parking", "--timesteps", "1024", "--net", "16,16", "--n-envs", "2", "--no-progress"]
    monkeypatch.chdir(tmp_path)
    assert main([*args, "--eval-episodes", "2", "--out", "runs/p"]) == 0
    trained = (tmp_path / "runs" / "p" / "seed0" / "train.json").read_text()
    shutil.move("runs/p", "moved")  # as runs trained in runs/ are moved under results/
    assert main([*args, "--eval-episodes", "3", "--out", "moved"]) == 0
    log = pd.read_csv(tmp_path / "moved" / "seed0" / "eval" / "perpendicular" / "chunk000" / "episodes.csv")
    assert log["seed"].is_unique and len(log) == 3  # resumed: two old episodes, one new, none twice
    assert log["model_id"].tolist() == ["runs/p/seed0/model.zip"] * 2 + ["moved/seed0/model.zip"]
    assert (tmp_path / "moved" / "seed0" / "train.json").read_text() == trained  # not trained again
    assert main([*args, "--eval-episodes", "3", "--out", "moved", "--resume"]) == 0  # as reproduce.sh reruns
    assert (tmp_path / "moved" / "seed0" / "train.json").read_text() == trained  # its wall time kept
    assert len(pd.read_csv(tmp_path / "moved" / "seed0" / "eval" / "perpendicular" / "chunk000" / "episodes.csv")) == 3
    other = tmp_path / "other.zip"
    assert main([*args, "--seed", "1", "--eval-episodes", "0", "--out", "b"]) == 0
    shutil.copy(tmp_path / "b" / "seed1" / "model.zip", other)
    capsys.readouterr()
    assert main(["parking", "--model", str(other), "--eval-episodes", "4", "--out", "moved", "--no-progress"]) == 2
    err = capsys.readouterr().err.strip()
    assert "holds another experiment" in err and "recipe" in err and len(err.splitlines()) == 1


@pytest.mark.parametrize(
    "args, message",
    [
        (["highway", "--style", "reckless"], "unknown style 'reckless'"),
        (["highway", "--model", "does/not/exist.zip"], "model file not found"),
        (["highway", "--timesteps", "0"], "--timesteps must be positive"),
        (["highway", "--timesteps", "-5"], "--timesteps must be positive"),
        (["highway", "--n-envs", "0"], "--n-envs must be at least 1"),
        (["highway", "--model", "m.zip", "--eval-episodes", "0"], "--eval-episodes 0 with --model would neither"),
        (["parking", "--model", "m.zip", "--eval-episodes", "0"], "--eval-episodes 0 with --model would neither"),
        (["adversarial", "highway", "--victim", "v.zip", "--cycles", "0"], "--cycles must be at least 1, got 0"),
        (["export", "nowhere", "--format", "xlsx"], "unknown export format"),
        (["table", "nowhere"], "no aggregated table"),
    ],
)
def test_bad_input_is_one_clear_line_and_exit_code_2(args, message, capsys):
    assert main(args) == 2
    err = capsys.readouterr().err
    assert message in err
    assert err.startswith("toolkit: error: ") and len(err.strip().splitlines()) == 1


def test_bad_input_exits_2_without_traceback_from_the_shell():
    result = toolkit("highway", "--style", "reckless")
    assert result.returncode == 2
    assert result.stderr.strip() == (
        "toolkit: error: unknown style 'reckless'; choose one of comfort, standard, aggressive"
    )


def test_corrupt_model_and_unwritable_output_are_refused(tmp_path, capsys):
    def refused(*args):
        assert main(list(args)) == 2
        return capsys.readouterr().err

    corrupt = tmp_path / "model.zip"
    corrupt.write_bytes(b"not a zip at all")
    assert "corrupt" in refused("highway", "--model", str(corrupt), "--out", str(tmp_path / "r"))
    truncated = tmp_path / "truncated.zip"
    with zipfile.ZipFile(truncated, "w") as z:
        z.writestr("data", "{}")
    assert "corrupt" in refused("highway", "--model", str(truncated), "--out", str(tmp_path / "r"))

    blocker = tmp_path / "file"
    blocker.write_text("")
    assert "not writable" in refused("highway", "--out", str(blocker / "run"))

    bad_json = tmp_path / "cfg.json"
    bad_json.write_text("{lanes: 3")
    assert "not valid JSON" in refused("highway", "--config", str(bad_json), "--out", str(tmp_path / "r2"))

    unknown_key = tmp_path / "cfg2.json"
    unknown_key.write_text('{"lanez": 3}')
    assert "unknown config key 'lanez'" in refused("highway", "--config", str(unknown_key))


def test_parking_smoke_run_ppo_settings_finetune_curriculum_state_and_table(tmp_path):
    out = tmp_path / "parking"
    ppo = tmp_path / "ppo.json"
    ppo.write_text('{"learning_rate": 1e-4, "target_kl": 0.02}')
    code = main(["parking", "--timesteps", "8192", "--net", "32,32", "--n-envs", "4", "--eval-episodes", "2",
                 "--eval-layouts", "all", "--ppo", str(ppo), "--out", str(out), "--no-progress"])
    assert code == 0
    model = load_model(out / "seed0" / "model.zip")
    assert model.num_timesteps == 8192
    assert (model.learning_rate, model.target_kl, model.n_epochs) == (1e-4, 0.02, 10)  # the rest: THESIS_PPO
    assert json.loads((out / "run.json").read_text())["ppo"]["target_kl"] == 0.02
    # fine-tuning trains with its own --ppo settings, not those saved with the model it starts from
    ppo.write_text('{"learning_rate": 5e-5, "learning_rate_end": 0, "n_epochs": 3}')
    tuned = tmp_path / "tuned"
    assert main(["parking", "--layout", "skewed", "--from-model", str(out / "seed0" / "model.zip"), "--timesteps",
                 "4096", "--net", "32,32", "--n-envs", "4", "--eval-episodes", "1", "--ppo", str(ppo), "--out",
                 str(tuned), "--no-progress"]) == 0
    model = load_model(tuned / "seed0" / "model.zip")
    assert (model.n_epochs, model.target_kl) == (3, None)
    assert model.lr_schedule(1.0) == 5e-5 and model.lr_schedule(0.5) == 2.5e-5  # annealed over the fine-tune
    assert model.policy.optimizer.param_groups[0]["lr"] == 0.0  # its one update came after all 4096 steps
    assert json.loads((out / "seed0" / "curriculum.json").read_text())["phase"] == 1  # starts in phase 1
    log = pd.read_csv(out / "seed0" / "training_episodes.csv")
    assert {"success", "collided", "reward_goal"} <= set(log.columns) and len(log) > 0
    table = (out / "table.md").read_text()
    for layout in ("perpendicular", "skewed", "parallel"):
        assert f"| {layout} |" in table
    # the same model, evaluated with the brake assist and sampled decisions after a held one
    assist = tmp_path / "assist.json"
    assist.write_text('{"assist.enabled": true}')
    held = tmp_path / "held"
    assert main(["parking", "--model", str(out / "seed0" / "model.zip"), "--config", str(assist),
                 "--stochastic-when-held", "--std-scale", "0.5", "--eval-episodes", "2", "--eval-seed", "2000000",
                 "--out", str(held), "--no-progress"]) == 0
    evaluation = held / "eval-seed2000000-sampled-after-assist_brake-std0.5"
    rows = pd.read_csv(held / "seed0" / evaluation.name / "perpendicular" / "chunk000" / "episodes.csv")
    assert len(rows) == 2 and rows["deterministic"].all() and (rows["sampled_after"] == "assist_brake").all()
    assert sorted(rows["seed"]) == [2_000_000, 2_000_001] and (rows["std_scale"] == 0.5).all()
    metadata = json.loads((evaluation / "run.json").read_text())
    assert metadata["sampled_when_held"] is True and metadata["eval_seeds"] == [2_000_000, 2_000_001]
    assert "(--stochastic-when-held). The samples' standard deviation: the policy's times 0.5" in (
        evaluation / "table.md").read_text()


@pytest.mark.parametrize(
    "args, message",
    [
        (["parking", "--layout", "carpark"], "unknown layout 'carpark'"),
        (["parking", "--eval-layouts", "roof"], "unknown layout 'roof'"),
        (["parking", "--net", "512,x"], "--net takes comma-separated"),
        (["parking", "--timesteps", "0"], "--timesteps must be positive"),
        (["parking", "--config", "CONFIG"], "unknown config key reward.'goal'"),
        (["parking", "--ppo", "CONFIG"], "unknown PPO setting(s) reward.goal; valid: batch_size"),
        (["highway", "--ppo", "BAD_PPO"], "learning_rate must be positive, got -0.001"),
        (["parking", "--ppo", "BAD_END"], "learning_rate_end must be in [0, learning_rate = 0.0003], got 0.001"),
        (["parking", "--stochastic-when-held"], "--stochastic-when-held reacts to the brake assist: it needs"),
        (["parking", "--stochastic-when-held", "--stochastic", "--config", "ASSIST"], "choose one"),
        (["parking", "--std-scale", "2"], "--std-scale scales sampled actions: it needs --stochastic"),
        (["parking", "--stochastic", "--std-scale", "0"], "--std-scale must be positive, got 0.0"),
        (["highway", "--eval-seed", "-1"], "--eval-seed must be >= 0, got -1"),
    ],
)
def test_parking_and_ppo_bad_input_is_refused(args, message, capsys, tmp_path):
    config = tmp_path / "config.json"
    config.write_text('{"reward.goal": 20}')
    bad_ppo = tmp_path / "ppo.json"
    bad_ppo.write_text('{"learning_rate": -1e-3}')
    bad_end = tmp_path / "end.json"
    bad_end.write_text('{"learning_rate_end": 1e-3}')
    assist = tmp_path / "assist.json"
    assist.write_text('{"assist.enabled": true}')
    paths = {"CONFIG": str(config), "BAD_PPO": str(bad_ppo), "BAD_END": str(bad_end), "ASSIST": str(assist)}
    assert main([paths.get(a, a) for a in args]) == 2
    assert message in capsys.readouterr().err


def _parsers(parser, prog="toolkit"):
    """Every (sub)command parser of the CLI, by its command line (``toolkit adversarial highway``)."""
    yield prog, parser
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                yield from _parsers(sub, f"{prog} {name}")


def test_no_parser_takes_an_abbreviated_option():
    parsers = dict(_parsers(build_parser()))
    assert {"toolkit plan", "toolkit reproduce", "toolkit adversarial dynamic"} <= set(parsers)  # not vacuous
    assert [prog for prog, p in parsers.items() if p.allow_abbrev] == []


@pytest.mark.parametrize("args, usage, unknown", [
    (["highway", "--timestep", "100"], "toolkit highway", "--timestep 100"),  # no longer taken for --timesteps
    (["plan", "--episode", "5"], "toolkit plan", "--episode 5"),
    (["reproduce", "table-3.4", "--dry"], "toolkit reproduce", "--dry"),
    (["parking", "--bogus"], "toolkit parking", "--bogus"),
    (["adversarial", "highway", "--victim", "v.zip", "--bogus"], "toolkit adversarial highway", "--bogus"),
])
def test_an_unknown_option_is_refused_with_its_subcommands_usage(args, usage, unknown, capsys, monkeypatch):
    monkeypatch.setattr(cli, "_dispatch", lambda parsed: pytest.fail(f"the command ran: {parsed}"))
    with pytest.raises(SystemExit) as exit_:
        main(args)
    assert exit_.value.code == 2
    err = capsys.readouterr().err
    assert err.startswith(f"usage: {usage} ") and "usage: toolkit [-h]" not in err, err
    assert err.strip().splitlines()[-1] == f"{usage}: error: unrecognized arguments: {unknown}"
