"""Planner demonstrations (``toolkit demos``) and behaviour cloning before PPO (``toolkit parking --from-demos``)."""

from __future__ import annotations

import json

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from toolkit.cli import main

NOISE = 0.1
EPISODES = 6
ROUTE = ["--observation", "ego_frame", "--config", "perpendicular-route"]  # the route recipe's car and observation
# PPO kept to one short update, so the CLI test spends its seconds on cloning and evaluation
TINY_PPO = '{"rollout_steps": 512, "batch_size": 128, "n_epochs": 1}'


@pytest.fixture(scope="module")
def demos_file(tmp_path_factory):
    """Six noisy planner episodes in the perpendicular lot's test phase, the route recipe's env."""
    path = tmp_path_factory.mktemp("demos") / "demos.parquet"
    assert main(["demos", "--layout", "perpendicular", *ROUTE, "--episodes", str(EPISODES), "--noise", str(NOISE),
                 "--out", str(path), "--no-progress"]) == 0
    return path


def route_run(**fields):
    """The ``toolkit demos`` run of ``ROUTE`` (its env: the one the fixture recorded in)."""
    from toolkit.experiments.demos import DemoRun
    from toolkit.presets import resolve_command

    env = resolve_command("parking", ["perpendicular-route"], None, None).env
    return DemoRun(layout="perpendicular", observation_mode="ego_frame", env_overrides=env, **fields)


def test_demonstrations_replay_the_planners_episodes_bit_for_bit(demos_file) -> None:
    from toolkit.experiments.demos import DEMO_BASE_SEED
    from toolkit.training.demos import read_demos

    demos = read_demos(demos_file)
    assert demos.settings["noise"] == NOISE and demos.settings["phase"] == 3  # the test phase by default
    assert "toolkit demos --layout perpendicular" in demos.settings["command"]
    assert sorted(set(demos.episode)) == list(range(EPISODES))
    env = route_run(episodes=EPISODES).make_env()
    low, high = env.action_space.low, env.action_space.high
    try:
        for e in range(EPISODES):
            rows = np.flatnonzero(demos.episode == e)
            seed = int(demos.seed[rows[0]])
            assert seed == DEMO_BASE_SEED + e and (demos.step[rows] == np.arange(len(rows))).all()
            # DART: the clean label is recorded, the label plus seeded Gaussian noise (clipped) is executed
            rng = np.random.default_rng(seed)
            noisy = [np.clip(demos.action[r].astype(np.float64) + rng.normal(0.0, NOISE, len(low)), low, high)
                     for r in rows]
            assert np.array_equal(demos.executed[rows], np.asarray(noisy, dtype=np.float32))
            assert not np.array_equal(demos.executed[rows], demos.action[rows])
            obs, _ = env.reset(seed=seed)
            for r in rows:
                assert obs.dtype == demos.obs.dtype and np.array_equal(obs, demos.obs[r])
                obs, reward, terminated, truncated, info = env.step(demos.executed[r])
                assert (reward, terminated, truncated) == (demos.reward[r], demos.terminated[r], demos.truncated[r])
            assert terminated or truncated
            assert info["is_success"] == demos.is_success[rows].all() == demos.is_success[rows].any()
            assert (demos.termination_reason[rows] == info["termination_reason"]).all()
    finally:
        env.close()
    assert demos.is_success.any()  # the planner parks through the noise


def test_behaviour_cloning_lowers_the_held_out_action_error(demos_file) -> None:
    import torch
    from stable_baselines3 import PPO

    from toolkit.training.demos import read_demos
    from toolkit.training.imitation import SIGMA_FLOOR, clone
    from toolkit.training.inference import greedy_action

    demos = read_demos(demos_file)
    env = route_run(episodes=EPISODES).make_env()
    model = PPO("MlpPolicy", env, seed=0, device="cpu", policy_kwargs={"net_arch": [64, 64]})
    threads = torch.get_num_threads()
    torch.set_num_threads(1)  # as training runs it (toolkit.training.trainer): 70x faster beside a busy core
    try:
        result = clone(model, demos, epochs=30, gamma=0.99, batch_size=64, seed=0)
    finally:
        torch.set_num_threads(threads)
        env.close()
    assert result.pairs == len(demos.obs) and result.held_out_episodes == 1  # 5% of 6 episodes, at least one
    assert result.action_error_after < 0.75 * result.action_error_before
    assert result.value_loss_after < result.value_loss_before
    # the reported error is what the cloned policy's greedy (clipped) actions do on the held-out episode
    held = np.isin(demos.episode, result.held_out)
    model.policy.set_training_mode(False)
    actions = greedy_action(model, demos.obs[held])
    assert np.mean((actions - demos.action[held]) ** 2) == pytest.approx(result.action_error_after, rel=1e-5)
    # PPO then samples round the clone at the clone's own error on the rows it learnt, not at sigma = 1
    learnt = ~held
    rms = np.sqrt(np.mean((greedy_action(model, demos.obs[learnt]) - demos.action[learnt]) ** 2, axis=0))
    sigma = model.policy.log_std.exp().detach().numpy()
    np.testing.assert_allclose(sigma, np.maximum(rms, SIGMA_FLOOR), rtol=1e-4)
    assert (sigma < 1.0).all()


def test_demos_then_parking_from_demos_trains_and_evaluates_from_the_cli(demos_file, tmp_path) -> None:
    demos, out = demos_file, tmp_path / "run"  # recorded by `toolkit demos` (the fixture)
    pairs = pq.read_metadata(demos).num_rows
    assert main(["parking", "--layout", "perpendicular", *ROUTE, "--from-demos", str(demos), "--bc-epochs", "3",
                 "--timesteps", "512", "--n-envs", "2", "--eval-episodes", "2", "--net", "64,64", "--ppo", TINY_PPO,
                 "--out", str(out), "--no-progress"]) == 0
    assert "| perpendicular |" in (out / "table.md").read_text()
    cloned = json.loads((out / "seed0" / "train.json").read_text())["imitation"]
    assert cloned["demos"] == str(demos) and cloned["pairs"] == pairs and cloned["bc_epochs"] == 3
    assert cloned["held_out_action_error_after"] < cloned["held_out_action_error_before"]
    assert {"value_loss_before", "value_loss_after", "held_out_episodes"} <= set(cloned)
    run = json.loads((out / "run.json").read_text())
    assert run["training"]["0"]["imitation"] == cloned
    assert run["settings"]["bc_epochs"] == 3 and len(run["settings"]["from_demos_sha256"]) == 64


@pytest.mark.parametrize("args,message", [
    (["--observation", "thesis", "--config", "perpendicular-route"], "recorded for another env: obs.mode 'ego_frame' "
     "there, 'thesis' here"),
    ([*ROUTE, "--set", "lidar.range_m=12"], "recorded for another env: lidar.range_m 10.0 there, 12 here"),
    ([*ROUTE, "--layout", "skewed"], "recorded for another env: layout 'perpendicular' there, 'skewed' here"),
    (["--observation", "ego_frame"], "recorded for another env: vehicle.max_speed_mps"),
])
def test_demos_recorded_for_another_observation_or_config_are_refused(demos_file, tmp_path, capsys, args,
                                                                      message) -> None:
    out = tmp_path / "run"
    assert main(["parking", *args, "--from-demos", str(demos_file), "--timesteps", "512", "--n-envs", "2",
                 "--out", str(out), "--no-progress"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("toolkit: error: ") and message in err and "\n" not in err
    assert not (out / "seed0").exists()  # refused before any training


@pytest.mark.parametrize("args,message", [
    (["demos", "--layout", "roundabout"], "unknown layout 'roundabout'"),
    (["demos", "--noise", "-0.1"], "--noise must be a finite number >= 0, got -0.1"),
    (["demos", "--noise", "nan"], "--noise must be a finite number >= 0"),
    (["demos", "--episodes", "0"], "--episodes must be at least 1, got 0"),
    (["demos", "--seed", "-1"], "--seed must be >= 0"),
    (["demos", "--phase", "4"], "--phase must be one of 1, 2, 3"),
    (["demos", "--layout", "garage", "--observation", "camera"], "vector observations"),
    (["demos", "--set", "lidar.rnage_m=10"], "unknown config key"),
    (["demos", "--set", "ppo.ent_coef=0.1"], "--set ppo.* (ent_coef) is a PPO setting of toolkit parking"),
    (["parking", "--bc-epochs", "5"], "--bc-epochs sets the behaviour cloning of --from-demos"),
    (["parking", "--from-demos", "nowhere.parquet"], "demonstrations file not found: nowhere.parquet"),
    (["parking", "--from-demos", "DEMOS", "--bc-epochs", "0"], "--bc-epochs must be at least 1, got 0"),
    (["parking", "--from-demos", "DEMOS", "--model", "m.zip"], "--from-demos clones the planner into a new policy"),
    (["parking", "--from-demos", "DEMOS", "--from-model", "m.zip"], "--from-demos clones the planner into a new"),
    (["parking", "--from-demos", "NOT_DEMOS"], "is not a demonstrations file of toolkit demos"),
])
def test_bad_input_is_one_line_and_exit_2(demos_file, tmp_path, capsys, args, message) -> None:
    other = tmp_path / "other.parquet"
    pq.write_table(pa.table({"x": [1.0]}), other)
    args = [{"DEMOS": str(demos_file), "NOT_DEMOS": str(other)}.get(a, a) for a in args]
    out = ["--out", str(tmp_path / ("d.parquet" if args[0] == "demos" else "run"))]
    assert main([*args, *out, "--no-progress"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("toolkit: error: ") and message in err and "\n" not in err


def test_an_existing_demos_file_is_not_replaced_without_force(tmp_path, capsys) -> None:
    path = tmp_path / "demos.parquet"
    path.write_bytes(b"earlier recording")
    args = ["demos", "--episodes", "1", "--out", str(path), "--no-progress"]
    assert main(args) == 2
    assert "exists" in capsys.readouterr().err and path.read_bytes() == b"earlier recording"
    assert main([*args, "--force"]) == 0
    assert pq.read_metadata(path).num_rows > 0


def test_an_interrupted_recording_keeps_its_whole_episodes(tmp_path, monkeypatch) -> None:
    from toolkit.experiments import demos as recording
    from toolkit.training.demos import read_demos

    play, played = recording.play_episode, []

    def interrupted(*args, **kwargs):
        if len(played) == 2:
            raise KeyboardInterrupt
        played.append(1)
        return play(*args, **kwargs)

    monkeypatch.setattr(recording, "play_episode", interrupted)
    path = tmp_path / "demos.parquet"
    assert main(["demos", "--episodes", "5", "--out", str(path), "--no-progress"]) == 130
    demos = read_demos(path)  # a whole parquet file: the two episodes played before Ctrl-C, nothing of a third
    assert sorted(set(demos.episode)) == [0, 1] and demos.settings["episodes_requested"] == 5


def test_phase_records_in_another_curriculum_phase(tmp_path) -> None:
    from toolkit.experiments.demos import DemoRun
    from toolkit.training.demos import read_demos

    path = tmp_path / "demos.parquet"
    assert main(["demos", "--episodes", "1", "--phase", "1", "--out", str(path), "--no-progress"]) == 0
    demos = read_demos(path)
    assert demos.settings["phase"] == 1
    env = DemoRun(episodes=1, phase=1).make_env()
    try:
        assert env.unwrapped.get_phase() == 1 and env.reset(seed=int(demos.seed[0]))[1]["n_npvs"] == 0  # no NPVs
    finally:
        env.close()
