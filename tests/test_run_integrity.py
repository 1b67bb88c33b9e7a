"""Runs that cannot lie: a run folder is one experiment, one writer at a time, one evaluation per folder, logs
true across a resume, checkpoints pruned, a model of another env refused, honest progress and CLI output."""

import json
import shutil
import subprocess
import sys
from pathlib import Path

import pandas as pd
import pytest

import toolkit.experiments.common as common
import toolkit.experiments.highway as highway_experiment
from toolkit.cli import main
from toolkit.experiments.rundir import locked
from toolkit.training import PPOConfig, train
from toolkit.training.callbacks import PrunedCheckpoints

TRAIN = ["--timesteps", "4096", "--n-envs", "2", "--no-progress"]


@pytest.fixture(scope="module")
def trained(tmp_path_factory) -> Path:
    """One tiny trained highway run folder (one rollout, no evaluation), copied by the tests that change it."""
    out = tmp_path_factory.mktemp("trained") / "standard"
    assert main(["highway", *TRAIN, "--eval-episodes", "0", "--out", str(out)]) == 0
    return out


def refused(capsys, *args: str) -> str:
    capsys.readouterr()
    assert main(list(args)) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("toolkit: error: ") and len(err.splitlines()) == 1, err
    return err


def test_a_command_that_differs_from_the_folder_is_refused_naming_the_setting(trained, tmp_path, capsys):
    out = tmp_path / "run"
    shutil.copytree(trained, out)
    model = (out / "seed0" / "model.zip").read_bytes()
    err = refused(capsys, "highway", "--style", "aggressive", *TRAIN, "--eval-episodes", "0", "--out", str(out))
    assert 'style: "standard" -> "aggressive"' in err and "--force" in err
    err = refused(capsys, "highway", "--timesteps", "8192", "--n-envs", "2", "--eval-episodes", "0", "--out", str(out))
    assert "timesteps_per_seed: 4096 -> 8192" in err
    err = refused(capsys, "highway", *TRAIN, "--ppo", '{"ent_coef": 0.01}', "--eval-episodes", "0", "--out", str(out))
    assert "ppo.ent_coef: 0.1 -> 0.01" in err
    assert (out / "seed0" / "model.zip").read_bytes() == model  # nothing was retrained or overwritten
    assert json.loads((out / "run.json").read_text())["settings"]["style"] == "standard"

    # the same command is welcome (nothing to train), and --force starts the other experiment afresh
    assert main(["highway", *TRAIN, "--eval-episodes", "0", "--out", str(out)]) == 0
    assert (out / "seed0" / "model.zip").read_bytes() == model
    # a --model evaluation may gain seeds (each seed's model sha256 is its own setting); another model is refused
    loaded = tmp_path / "loaded"
    template = str(tmp_path / "m{seed}.zip")
    for seed in (0, 1):
        shutil.copy(out / "seed0" / "model.zip", template.format(seed=seed))
    assert main(["highway", "--model", template, "--eval-episodes", "1", "--out", str(loaded)]) == 0
    assert main(["highway", "--model", template, "--seed", "1", "--eval-episodes", "1", "--out", str(loaded)]) == 0
    # the folder's record keeps seed 0's model beside seed 1's
    assert set(json.loads((loaded / "run.json").read_text())["settings"]["model_sha256"]) == {"0", "1"}
    shutil.copy(trained / "seed0" / "model.zip", tmp_path / "m1.zip")
    with (tmp_path / "m1.zip").open("ab") as f:
        f.write(b"\0")  # another file as seed 1's model: still a loadable zip, other bytes
    err = refused(capsys, "highway", "--model", template, "--seed", "1", "--eval-episodes", "1", "--out", str(loaded))
    assert "model_sha256.1" in err
    assert main(["highway", "--style", "aggressive", *TRAIN, "--eval-episodes", "0", "--out", str(out),
                 "--force"]) == 0
    assert json.loads((out / "run.json").read_text())["settings"]["style"] == "aggressive"
    assert (out / "seed0" / "model.zip").read_bytes() != model


def test_a_folder_written_before_settings_were_recorded_is_compared_on_its_run_json(trained, tmp_path, capsys):
    out = tmp_path / "legacy"
    shutil.copytree(trained, out)
    (out / "run.json").write_text(json.dumps({"style": "aggressive", "actions": "maneuver", "recipe": "scratch"}))
    err = refused(capsys, "highway", *TRAIN, "--eval-episodes", "0", "--out", str(out))
    assert 'style: "aggressive" -> "standard"' in err


def test_resume_into_an_empty_or_compacted_folder_is_refused(tmp_path, capsys):
    err = refused(capsys, "highway", *TRAIN, "--out", str(tmp_path / "empty"), "--resume")
    assert "holds no run to resume" in err
    compacted = tmp_path / "compacted"
    compacted.mkdir()
    (compacted / "episodes.parquet").write_bytes(b"")
    assert "compacted run folder" in refused(capsys, "highway", *TRAIN, "--out", str(compacted))


def test_a_second_writer_of_one_run_folder_is_refused(tmp_path, capsys):
    out = tmp_path / "busy"
    with locked(out):  # as another toolkit process would hold it for its whole run
        err = refused(capsys, "highway", *TRAIN, "--out", str(out))
        assert "in use by another toolkit process" in err
        result = subprocess.run([sys.executable, "-m", "toolkit.cli", "highway", *TRAIN, "--out", str(out)],
                                capture_output=True, text=True)
        assert result.returncode == 2 and "in use by another toolkit process" in result.stderr
    assert not any(out.glob("seed*"))  # the refused commands wrote nothing


def test_evaluations_with_other_settings_get_their_own_folder_and_episodes_are_numbered_globally(
    trained, tmp_path, monkeypatch
):
    monkeypatch.setattr(common, "EVAL_CHUNK", 2)  # 2 chunks of 2 episodes: numbering across chunks
    monkeypatch.setattr(highway_experiment, "EVAL_CHUNK", 2)
    out = tmp_path / "evaluated"
    model = str(trained / "seed0" / "model.zip")
    assert main(["highway", "--model", model, "--eval-episodes", "4", "--n-envs", "1", "--out", str(out),
                 "--no-progress"]) == 0
    assert main(["highway", "--model", model, "--eval-episodes", "3", "--n-envs", "1", "--out", str(out),
                 "--stochastic", "--no-progress"]) == 0
    standard = pd.concat(pd.read_csv(p) for p in sorted(out.glob("seed0/eval/chunk*/episodes.csv")))
    assert standard["episode"].tolist() == [0, 1, 2, 3] and standard["deterministic"].all()
    assert (standard["seed"] - standard["episode"] == 1_000_000).all()
    sampled = pd.concat(pd.read_csv(p) for p in sorted(out.glob("seed0/eval-stochastic/chunk*/episodes.csv")))
    assert sampled["episode"].tolist() == [0, 1, 2] and not sampled["deterministic"].any()
    assert "4 episodes per seed × 1 seed" in (out / "table.md").read_text()
    assert "3 episodes per seed × 1 seed" in (out / "eval-stochastic" / "table.md").read_text()


def test_a_model_of_the_other_env_is_refused_before_any_work(tmp_path, capsys):
    parking = tmp_path / "parking"
    assert main(["parking", "--timesteps", "1024", "--net", "16,16", "--n-envs", "2", "--eval-episodes", "0",
                 "--out", str(parking), "--no-progress"]) == 0
    out = tmp_path / "highway"
    err = refused(capsys, "highway", "--model", str(parking / "seed0" / "model.zip"), "--out", str(out))
    assert "does not fit this environment" in err
    assert not out.exists() or not any(out.rglob("chunk*"))


@pytest.mark.parametrize("env_id, kwargs, in_process", [
    ("toolkit/Highway-v0", {}, False),
    ("parking/Perpendicular-v0", {"observation_mode": "ego_frame"}, True),
])
def test_a_resumed_training_log_holds_no_row_of_the_discarded_segment(env_id, kwargs, in_process, tmp_path):
    ppo = PPOConfig(rollout_steps=512, batch_size=128, n_epochs=1, net_arch=(16, 16))
    out = tmp_path / "seed0"
    settings = {"seed": 0, "n_envs": 2, "ppo": ppo, "checkpoint_every": 1024, "keep_checkpoints": 5,
                "progress_bar": False, "in_process": in_process}
    train(env_id, kwargs, out, 2048, **settings)
    first = pd.read_csv(out / "training_episodes.csv")
    assert first["timesteps"].max() > 1024  # the segment a kill would discard holds rows
    for name in ("ppo_2048_steps.zip",):  # killed after the 1024-step checkpoint: the later one never written
        (out / "checkpoints" / name).unlink()
    (out / "model.zip").unlink()
    result = train(env_id, kwargs, out, 2048, resume=True, **settings)
    assert result.resumed_from == 1024
    log = pd.read_csv(out / "training_episodes.csv")
    assert log["timesteps"].is_monotonic_increasing  # timesteps never go backwards
    kept = log[log["timesteps"] <= 1024]
    pd.testing.assert_frame_equal(kept, first[first["timesteps"] <= 1024])  # the rows before the checkpoint stay


def test_checkpoints_are_pruned_to_the_last_k_and_the_best(tmp_path):
    ppo = PPOConfig(rollout_steps=256, batch_size=64, n_epochs=1, net_arch=(8, 8))
    out = tmp_path / "seed0"
    train("parking/Perpendicular-v0", {"observation_mode": "ego_frame"}, out, 4096, n_envs=2, ppo=ppo,
          checkpoint_every=256, keep_checkpoints=2, progress_bar=False, in_process=True)
    kept = sorted(p.name for p in (out / "checkpoints").glob("ppo_*_steps.zip"))
    scores = json.loads((out / "checkpoints" / PrunedCheckpoints.SCORES).read_text())
    assert {"ppo_3840_steps.zip", "ppo_4096_steps.zip"} <= set(kept) and len(kept) <= 3
    assert set(scores) == set(kept)
    scored = {name: score for name, score in scores.items() if score is not None}
    if scored:  # the best scored checkpoint is among those kept
        assert max(scored, key=scored.get) in kept


def test_progress_lines_in_a_log_and_timesteps_rounded_to_whole_rollouts(tmp_path, capsys):
    assert main(["highway", "--timesteps", "4000", "--n-envs", "2", "--eval-episodes", "0", "--out",
                 str(tmp_path / "r")]) == 0  # capsys: stderr is not a terminal, as in a log
    err = capsys.readouterr().err
    assert "4000 timesteps is not a whole number of rollouts of 4096 steps: training 4096" in err
    line = next(line for line in err.splitlines() if "steps/s" in line)
    for part in ("4096/4096 steps (100%)", "episodes", "mean return", "collided", "ETA"):
        assert part in line


def test_cli_version_help_defaults_inline_json_and_a_closed_pipe(capsys):
    result = subprocess.run([sys.executable, "-m", "toolkit.cli", "--version"], capture_output=True, text=True)
    assert result.returncode == 0 and result.stdout.startswith("toolkit ")
    help_text = subprocess.run([sys.executable, "-m", "toolkit.cli", "parking", "--help"], capture_output=True,
                               text=True).stdout
    assert "(default: 2)" in help_text and "(default: 10000000" in help_text and "inline" in help_text
    assert "unknown config key 'lanez'" in refused(capsys, "highway", "--config", '{"lanez": 3}')
    assert "unknown PPO setting(s) ent" in refused(capsys, "highway", "--ppo", '{"ent": 1}')
    assert "inline JSON is not valid JSON" in refused(capsys, "highway", "--ppo", '{"ent": ')
    runs = sorted(str(p) for p in Path("results/highway/rightmost_assist").glob("*-maneuver"))
    command = f"set -o pipefail; {sys.executable} -m toolkit.cli table {' '.join(runs)} | true"  # reads nothing
    piped = subprocess.run(command, shell=True, capture_output=True, text=True, executable="/bin/bash")
    assert piped.returncode == 0 and piped.stderr == ""


def test_a_resumed_curriculum_drops_the_phase_switches_past_its_checkpoint(tmp_path):
    from parking.curriculum import Curriculum
    from toolkit.experiments.parking import resume_curriculum

    (tmp_path / "checkpoints").mkdir()
    (tmp_path / "checkpoints" / "ppo_3000_steps.zip").write_bytes(b"")  # found by its name, not loaded
    state = tmp_path / "curriculum.json"
    switches = [{"from_phase": 1, "to_phase": 2, "episodes_in_phase": 100, "success_rate": 0.96, "timesteps": 1000},
                {"from_phase": 2, "to_phase": 3, "episodes_in_phase": 300, "success_rate": 0.95, "timesteps": 5000}]
    state.write_text(json.dumps({"phase": 3, "switches": switches}))
    curriculum = Curriculum(phase=1)
    resume_curriculum(curriculum, state, tmp_path)
    assert curriculum.phase == 2 and [s.timesteps for s in curriculum.history] == [1000]
