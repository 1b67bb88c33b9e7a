"""Recorder on a real gymnasium env (CartPole with highway-like info): resume, env errors, policies."""

import logging
import math
import signal
import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pandas as pd
import pytest

from toolkit.errors import ToolkitError
from toolkit.evaluation import (
    EPISODES_FILE,
    HighwayEpisodeMetrics,
    constant_policy,
    random_policy,
    read_episodes,
    record_episodes,
    sb3_policy,
    scripted_policy,
)


class HighwayInfo(gym.Wrapper):
    """CartPole whose info looks like the highway env's; can fail or be interrupted on chosen seeds."""

    def __init__(self, env, fail_step=None, fail_reset=(), interrupt_reset=(), interrupt_step=None):
        super().__init__(env)
        self.fail_step = fail_step or {}  # seed -> step at which env.step raises RuntimeError
        self.fail_reset = set(fail_reset)  # seeds whose reset raises
        self.interrupt_reset = set(interrupt_reset)  # seeds whose reset raises KeyboardInterrupt
        self.interrupt_step = interrupt_step  # (seed, step): KeyboardInterrupt mid-episode
        self.closed = False

    def reset(self, *, seed=None, options=None):
        if seed in self.interrupt_reset:
            raise KeyboardInterrupt
        if seed in self.fail_reset:
            raise ConnectionError(f"TraCI lost connection (seed {seed})")
        self.seed_, self.t = seed, 0
        self.previous_action = None
        return self.env.reset(seed=seed, options=options)

    def step(self, action):
        if self.fail_step.get(self.seed_) == self.t + 1:
            raise RuntimeError("SUMO crashed:\nvehicle 'ego' teleported")
        if self.interrupt_step == (self.seed_, self.t + 1):
            raise KeyboardInterrupt
        obs, reward, terminated, truncated, info = self.env.step(action)
        self.t += 1
        speed = 20 + float(obs[1])
        changed = self.previous_action is not None and action != self.previous_action
        self.previous_action = action
        info = {
            "time": float(self.t),
            "speed": speed,
            "speeds": (speed,) * 5,
            "accelerations": (float(obs[3]),) * 5,
            "lane_index": int(action),
            "lane_changes_left": int(changed and action == 1),
            "lane_changes_right": int(changed and action == 0),
            "maneuver": int(action),
            "maneuver_name": "left" if action else "right",
            "distance": speed,
            "collision": bool(terminated),
            "reward_components": {"collision": -float(terminated), "right_lane": 0.1 * (action == 0)},
        }
        return obs, reward, terminated, truncated, info

    def close(self):
        self.closed = True
        super().close()


def make_env(**kwargs):
    return HighwayInfo(gym.make("CartPole-v1"), **kwargs)


METRICS = HighwayEpisodeMetrics(reward_components=("collision", "right_lane"))


def record(run_dir, env, n=12, policy=None, **kwargs):
    env_ = env
    policy = policy or random_policy(gym.spaces.Discrete(2), seed=3)
    return list(record_episodes(env_, policy, METRICS, n, run_dir=run_dir, **kwargs))


def test_rows_have_documented_columns_and_seeds(tmp_path):
    constants = {"style": "standard", "training_seed": 1}
    rows = record(tmp_path, make_env(), n=3, base_seed=100, constants=constants)
    assert [r["seed"] for r in rows] == [100, 101, 102]
    assert [r["episode"] for r in rows] == [0, 1, 2]
    assert list(rows[0]) == ["style", "training_seed", "episode", "seed", "steps", *METRICS.columns, "error"]
    assert all(r["error"] == "" and r["style"] == "standard" for r in rows)
    on_disk = read_episodes(tmp_path)
    assert list(on_disk.columns) == list(rows[0])
    assert on_disk["steps"].tolist() == [r["steps"] for r in rows]
    assert on_disk["episode_length_s"].tolist() == [float(r["steps"]) for r in rows]


def test_resume_after_interruption_records_each_seed_once(tmp_path):
    reference = tmp_path / "reference"
    record(reference, make_env())

    run = tmp_path / "run"
    with pytest.raises(KeyboardInterrupt):
        record(run, make_env(interrupt_reset={7}))
    assert read_episodes(run)["seed"].tolist() == list(range(7))

    with pytest.raises(KeyboardInterrupt):  # this time killed in the middle of seed 9
        record(run, make_env(interrupt_step=(9, 5)))
    assert read_episodes(run)["seed"].tolist() == list(range(9))

    resumed = record(run, make_env())
    assert [r["seed"] for r in resumed] == [9, 10, 11]  # only the missing ones
    assert record(run, make_env()) == []  # nothing left to do

    got, want = read_episodes(run), read_episodes(reference)
    assert got["seed"].is_unique and len(got) == 12
    # per-episode reseeding of the random policy makes the resumed run identical to the uninterrupted one
    pd.testing.assert_frame_equal(got, want)


KILLED_RUN = """
import os, signal, sys
import gymnasium as gym
sys.path.insert(0, {tests!r})
from test_evaluation_recorder import METRICS, make_env
from toolkit.evaluation import random_policy, record_episodes

class Kill(gym.Wrapper):
    def reset(self, *, seed=None, options=None):
        if seed == 20:
            os.kill(os.getpid(), signal.SIGKILL)  # no cleanup, no buffer flush at exit
        return self.env.reset(seed=seed, options=options)

policy = random_policy(gym.spaces.Discrete(2), seed=3)
for _ in record_episodes(Kill(make_env()), policy, METRICS, 30, run_dir={run!r}):
    pass
"""


def test_resume_after_sigkill_keeps_every_row_once(tmp_path):
    script = KILLED_RUN.format(tests=str(Path(__file__).parent), run=str(tmp_path))
    root = Path(__file__).resolve().parents[1]
    done = subprocess.run([sys.executable, "-c", script], cwd=root, capture_output=True, timeout=120)
    assert done.returncode == -signal.SIGKILL, done.stderr.decode()
    assert read_episodes(tmp_path)["seed"].tolist() == list(range(20))
    assert [r["seed"] for r in record(tmp_path, make_env(), n=30)] == list(range(20, 30))
    record(tmp_path / "reference", make_env(), n=30)
    pd.testing.assert_frame_equal(read_episodes(tmp_path), read_episodes(tmp_path / "reference"))


def test_resume_ignores_a_cut_off_last_line(tmp_path, caplog):
    record(tmp_path, make_env(), n=3)
    with open(tmp_path / EPISODES_FILE, "a") as f:
        f.write("3,3,17,17.0,Tr")  # killed mid-write
    with caplog.at_level(logging.WARNING):
        rows = record(tmp_path, make_env(), n=5)
    assert [r["seed"] for r in rows] == [3, 4]
    assert "incomplete last line" in caplog.text
    assert read_episodes(tmp_path)["seed"].tolist() == [0, 1, 2, 3, 4]


def test_reading_a_killed_log_skips_its_cut_off_last_line(tmp_path):
    record(tmp_path, make_env(), n=2)
    with open(tmp_path / EPISODES_FILE, "a") as f:
        f.write("2,2,9,9.0")
    table = read_episodes(tmp_path)
    assert table["seed"].tolist() == [0, 1] and table["steps"].dtype == "int64"


def test_runs_differing_in_constants_share_a_folder(tmp_path):
    record(tmp_path, make_env(), n=3, constants={"style": "comfort"})
    rows = record(tmp_path, make_env(), n=4, constants={"style": "aggressive"})
    assert len(rows) == 4
    rows = record(tmp_path, make_env(), n=4, constants={"style": "comfort"})
    assert [r["seed"] for r in rows] == [3]
    table = read_episodes(tmp_path)
    assert table.groupby("style").size().to_dict() == {"aggressive": 4, "comfort": 4}


def test_constants_outside_the_resume_key_do_not_make_episodes_new(tmp_path):
    record(tmp_path, make_env(), n=3, constants={"style": "comfort", "model_id": "runs/a.zip"})
    rows = record(tmp_path, make_env(), n=4, constants={"style": "comfort", "model_id": "results/a.zip"},
                  resume_key=["style"])
    assert [(r["seed"], r["model_id"]) for r in rows] == [(3, "results/a.zip")]
    assert read_episodes(tmp_path)["seed"].tolist() == [0, 1, 2, 3]
    with pytest.raises(ToolkitError, match=r"resume_key \['model'\] are not constant columns"):
        record(tmp_path, make_env(), n=4, constants={"style": "comfort"}, resume_key=["model"])


def test_env_error_is_reported_and_run_goes_on(tmp_path, caplog):
    built = []

    def factory():
        built.append(make_env(fail_step={4: 3}, fail_reset={6}))
        return built[-1]

    with caplog.at_level(logging.ERROR, logger="toolkit.evaluation.recorder"):
        rows = record(tmp_path, factory, n=8)
    assert [r["seed"] for r in rows] == list(range(8))
    failed = {r["seed"]: r for r in rows if r["error"]}
    assert set(failed) == {4, 6}
    assert failed[4]["error"] == "RuntimeError: SUMO crashed: vehicle 'ego' teleported"
    assert failed[4]["steps"] == 2
    assert failed[6]["error"].startswith("ConnectionError: TraCI lost connection")
    assert failed[4]["avg_speed_mps"] is None and failed[4]["collided"] is None
    assert "seed 4" in caplog.text and "seed 6" in caplog.text
    # the factory's env is rebuilt after each error and every env it built is closed at the end
    assert len(built) == 3 and all(env.closed for env in built)

    table = read_episodes(tmp_path)
    assert table.loc[table["seed"] == 4, "error"].item().startswith("RuntimeError")
    assert math.isnan(table.loc[table["seed"] == 4, "avg_speed_mps"].item())
    assert table["collided"].dtype == "boolean" and table["collided"].isna().sum() == 2
    assert (table["error"] == "").sum() == 6
    # failed seeds count as recorded: a resume does not add them again
    assert record(tmp_path, factory, n=8) == []


def test_env_passed_in_is_reused_after_an_error_and_not_closed(tmp_path):
    env = make_env(fail_step={1: 1})
    rows = record(None, env, n=3)
    assert [bool(r["error"]) for r in rows] == [False, True, False]
    assert not env.closed


def test_policy_bug_stops_the_run(tmp_path):
    def broken(obs):
        raise ValueError("bug in policy")

    with pytest.raises(ValueError, match="bug in policy"):
        record(tmp_path, make_env(), n=2, policy=broken)


def test_toolkit_error_from_the_env_stops_the_run(tmp_path):
    class BadConfig(gym.Wrapper):
        def reset(self, **kwargs):
            raise ToolkitError("unknown layout 'ring9'")

    with pytest.raises(ToolkitError, match="ring9"):
        record(tmp_path, BadConfig(make_env()), n=3)
    assert read_episodes(tmp_path).empty  # nothing recorded, so a fixed rerun records every seed


def test_scripted_and_constant_policies_restart_each_episode():
    rows = record(None, make_env(), n=2, policy=scripted_policy([0, 0, 1], cycle=True))
    # maneuvers 0,0,1,0,0,1,...: two changes per cycle of three after the first
    for r in rows:
        assert r["decision_changes"] == sum(1 for t in range(1, r["steps"]) if (t % 3 == 2) or (t % 3 == 0))
    rows = record(None, make_env(), n=2, policy=constant_policy(1))
    assert all(r["decision_changes"] == 0 and r["rightmost_lane_share"] == 0.0 for r in rows)


def test_random_policy_depends_only_on_episode_seed():
    policy = random_policy(gym.spaces.Discrete(5), seed=0)
    policy.reset(42)
    first = [policy(None) for _ in range(20)]
    policy.reset(7)
    [policy(None) for _ in range(3)]
    policy.reset(42)
    assert [policy(None) for _ in range(20)] == first


def test_sb3_policy_adapter_with_a_real_model():
    from stable_baselines3 import PPO

    env = make_env()
    model = PPO("MlpPolicy", env, n_steps=64, batch_size=32, seed=0, device="cpu")
    rows = record(None, env, n=2, policy=sb3_policy(model))
    assert all(r["error"] == "" and r["steps"] > 0 for r in rows)
    action = sb3_policy(model)(env.reset(seed=0)[0])
    assert np.asarray(action).shape == ()


def test_sampled_sb3_actions_depend_only_on_episode_seed():
    import torch
    from stable_baselines3 import PPO

    env = make_env()
    model = PPO("MlpPolicy", env, n_steps=64, batch_size=32, seed=0, device="cpu")
    policy = sb3_policy(model, deterministic=False)
    obs = env.reset(seed=0)[0]

    def episode(seed):
        policy.reset(seed)
        return [int(policy(obs)) for _ in range(30)]

    first = episode(42)
    torch.rand(100)  # another chunk in the same worker process draws from the generator in between
    assert episode(42) == first
    assert episode(43) != first
    greedy = sb3_policy(model)
    greedy.reset(42)
    assert len({int(greedy(obs)) for _ in range(10)}) == 1


def test_sample_after_samples_only_the_decision_after_a_flagged_step():
    from stable_baselines3 import PPO

    env = make_env()
    model = PPO("MlpPolicy", env, n_steps=64, batch_size=32, seed=0, device="cpu")
    obs = env.reset(seed=0)[0]
    greedy = int(sb3_policy(model)(obs))
    policy = sb3_policy(model, sample_after="held")

    def decisions(seed, flags):
        policy.reset(seed)
        actions = []
        for flag in flags:
            actions.append(int(policy(obs)))
            policy.observe({"held": flag})
        return actions

    assert decisions(1, [False] * 20) == [greedy] * 20  # never flagged: the most likely action throughout
    after_held = decisions(1, [True] * 40)[1:]  # the first decision follows no step
    assert len(set(after_held)) == 2  # sampled: both actions of CartPole occur
    assert decisions(1, [True] * 40)[1:] == after_held  # seeded by the episode seed
    policy.reset(2)
    assert int(policy(obs)) == greedy  # reset forgets the last episode's flag
    with pytest.raises(ValueError, match="every decision is sampled already"):
        sb3_policy(model, deterministic=False, sample_after="held")


def test_std_scale_widens_a_gaussian_policys_samples_and_needs_one():
    import torch
    from stable_baselines3 import PPO

    env = gym.make("Pendulum-v1")
    model = PPO("MlpPolicy", env, n_steps=64, batch_size=32, seed=0, device="cpu")
    obs = env.reset(seed=0)[0]
    log_std = model.policy.log_std.detach().clone()
    policy = sb3_policy(model, deterministic=False, std_scale=0.25)
    assert torch.allclose(model.policy.log_std, log_std + math.log(0.25))
    policy.reset(7)
    narrow = [float(policy(obs)[0]) for _ in range(200)]
    mean = float(sb3_policy(model)(obs)[0])
    assert all(abs(a - mean) < 4 * 0.25 for a in narrow)  # the untrained std is 1; clipping to [-2, 2] aside
    assert np.std(narrow) == pytest.approx(0.25, rel=0.3)
    with pytest.raises(ValueError, match="diagonal Gaussian"):
        sb3_policy(PPO("MlpPolicy", make_env(), n_steps=64, batch_size=32, device="cpu"), False, std_scale=2.0)


def test_the_recorder_shows_the_policy_each_steps_info():
    seen = []

    class Observing:
        def __call__(self, obs):
            return 1

        def observe(self, info):
            seen.append(info["step"])

    class CountSteps(gym.Wrapper):
        def reset(self, **kwargs):
            self.n = 0
            return self.env.reset(**kwargs)

        def step(self, action):
            obs, reward, terminated, truncated, info = self.env.step(action)
            self.n += 1
            return obs, reward, terminated, truncated, {**info, "step": self.n}

    rows = record(None, CountSteps(make_env()), n=1, policy=Observing())
    assert seen == list(range(1, rows[0]["steps"] + 1))


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"n": -1}, "n_episodes must be an integer >= 0"),
        ({"base_seed": -5}, "base_seed must be an integer >= 0"),
        ({"max_steps": 0}, "max_steps must be an integer >= 1"),
        ({"constants": {"seed": 3}}, "clash"),
        ({"constants": {"style": ["a"]}}, "must be a str/int/float/bool"),
    ],
)
def test_bad_arguments_raise_toolkit_error_at_once(tmp_path, kwargs, message):
    n = kwargs.pop("n", 2)
    with pytest.raises(ToolkitError, match=message):
        record_episodes(make_env(), constant_policy(0), METRICS, n, run_dir=tmp_path, **kwargs)


def test_resume_with_other_columns_is_refused(tmp_path):
    record(tmp_path, make_env(), n=1, constants={"style": "comfort"})
    with pytest.raises(ToolkitError, match="has columns"):  # raised at the call, before anything runs
        record_episodes(make_env(), constant_policy(0), METRICS, 1, run_dir=tmp_path, constants={"seed_": 0})
    (tmp_path / "file").write_text("x")
    with pytest.raises(ToolkitError, match="is a file, not a folder"):
        record_episodes(make_env(), constant_policy(0), METRICS, 1, run_dir=tmp_path / "file")
    with pytest.raises(ToolkitError, match="cannot create run folder"):
        list(record_episodes(make_env(), constant_policy(0), METRICS, 1, run_dir=tmp_path / "file" / "run"))


def test_a_finished_log_with_older_columns_is_left_as_it_is(tmp_path):
    """A rerun of a finished evaluation whose metrics gained a column since: nothing to record, no error."""
    record(tmp_path, make_env(), n=3)
    before = (tmp_path / EPISODES_FILE).read_bytes()
    wider = HighwayEpisodeMetrics(reward_components=("collision", "right_lane", "high_speed"))
    assert list(record_episodes(make_env(), constant_policy(0), wider, 3, run_dir=tmp_path)) == []
    assert (tmp_path / EPISODES_FILE).read_bytes() == before
    with pytest.raises(ToolkitError, match="has columns"):  # a fourth episode would mix the two headers
        record_episodes(make_env(), constant_policy(0), wider, 4, run_dir=tmp_path)


def test_max_steps_caps_an_episode():
    rows = record(None, make_env(), n=2, policy=scripted_policy([0, 1], cycle=True), max_steps=4)
    assert [r["steps"] for r in rows] == [4, 4]
