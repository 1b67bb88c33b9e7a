"""Train (or fine-tune, or resume) an SB3 PPO agent on a registered env, one subprocess per env."""

from __future__ import annotations

import importlib
import math
import re
import sys
import time
import zipfile
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import gymnasium as gym
import torch
from stable_baselines3 import PPO
from stable_baselines3.common.callbacks import BaseCallback, CallbackList
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv, VecEnv

from toolkit.errors import ToolkitError
from toolkit.progress import on_terminal
from toolkit.training.callbacks import EpisodeStatsCallback, LogStdCap, ProgressLog, PrunedCheckpoints
from toolkit.training.camera import policy_for
from toolkit.training.config import PPOConfig
from toolkit.training.guard import SimulatorErrorGuard
from toolkit.training.vec_env import WorkerGroupVecEnv, close_workers
from toolkit.training.widen import load_widened
from toolkit.workers import start_forkserver

MODEL_FILE = "model.zip"
CHECKPOINT_DIR = "checkpoints"
ENV_PACKAGES = {"toolkit": "toolkit.highway", "parking": "parking"}  # env id namespace -> registering module
_CHECKPOINT = re.compile(r"ppo_(\d+)_steps\.zip$")
# Steps between training checkpoints, rounded up to whole rollouts (highway's 4096: 20,480): a kill loses at most
# this much training, about 16 s of highway training (1,253 steps/s, results/benchmarks/training.json).
CHECKPOINT_EVERY = 20_000


@dataclass(frozen=True)
class TrainingResult:
    model_path: Path
    timesteps: int
    wall_time_s: float
    rollout_time_s: float  # time spent collecting experience (env steps + policy inference)
    update_time_s: float  # time spent in PPO's gradient updates
    resumed_from: int = 0  # timesteps already done by the checkpoint this run resumed from


class _PhaseTimer(BaseCallback):
    """Splits wall time into rollout and update phases (the issue asks which one sets the pace)."""

    def __init__(self) -> None:
        super().__init__()
        self.rollout = 0.0
        self._t0 = 0.0

    def _on_rollout_start(self) -> None:
        self._t0 = time.perf_counter()

    def _on_rollout_end(self) -> None:
        self.rollout += time.perf_counter() - self._t0

    def _on_step(self) -> bool:
        return True


def import_env_package(env_id: str) -> None:
    """Import the package that registers ``env_id`` (a fresh worker process has not)."""
    importlib.import_module(ENV_PACKAGES.get(env_id.split("/")[0], "toolkit.highway"))


def make_vec_env(
    env_id: str, env_kwargs: dict[str, Any], n_envs: int, seed: int, in_process: bool = False,
    env_workers: int = 0,
) -> VecEnv:
    """``n_envs`` copies of the env, each in its own process (libsumo allows one simulation per process).

    ``in_process`` keeps them in this process (DummyVecEnv): for light simulators (pymunk parking, ~0.1 ms a
    step) the pipe round-trips of subprocesses cost more than the step itself. ``env_workers`` > 0 splits them
    into that many worker processes instead (``toolkit.training.vec_env``): the same episodes, on more cores.
    """
    if n_envs < 1:
        raise ToolkitError(f"n_envs must be at least 1, got {n_envs}")
    if not 0 <= env_workers <= n_envs:
        raise ToolkitError(f"env workers must be between 0 (in process) and the number of envs ({n_envs}), "
                           f"got {env_workers}")

    def build() -> gym.Env:
        import_env_package(env_id)
        return Monitor(SimulatorErrorGuard(gym.make(env_id, **env_kwargs)))

    if env_workers or not in_process:
        start_forkserver()  # the env workers it forks leave Ctrl-C to this process (toolkit.workers)
    if env_workers:
        venv: VecEnv = WorkerGroupVecEnv([build] * n_envs, env_workers)
    else:
        venv = DummyVecEnv([build] * n_envs) if in_process else SubprocVecEnv([build] * n_envs)
    venv.seed(seed)
    return venv


def load_model(path: str | Path, env: VecEnv | None = None, **settings: Any) -> PPO:
    """Load an SB3 PPO zip, turning a missing or corrupt file into one clear error.

    ``settings`` (SB3 PPO arguments) replace the saved ones, e.g. a fine-tuning run's own hyperparameters.
    """
    path = Path(path)
    if not path.is_file():
        raise ToolkitError(f"model file not found: {path}")
    if not zipfile.is_zipfile(path):
        raise ToolkitError(f"model file is corrupt (not an SB3 zip archive): {path}")
    try:
        return PPO.load(path, env=env, device="cpu", **settings)
    except ValueError as exc:  # SB3 refuses an env whose spaces differ from the model's
        raise ToolkitError(f"model {path} does not fit this environment: {exc}") from None
    except Exception as exc:
        raise ToolkitError(f"model file is corrupt: {path} ({type(exc).__name__}: {exc})") from None


def check_model_fits(model: PPO, env: gym.Env, path: Path, appended_inputs: int = 0) -> None:
    """Refuse, before any work, a model whose spaces are not the env's (e.g. a parking model on the highway).

    ``appended_inputs``: the env's observation may have that many values more (``toolkit.training.widen``).
    """
    obs, env_obs = model.observation_space, env.observation_space
    widened = (appended_inputs and len(obs.shape) == len(env_obs.shape) == 1
               and obs.shape[0] + appended_inputs == env_obs.shape[0])
    if type(obs) is not type(env_obs) or (obs.shape != env_obs.shape and not widened):
        raise ToolkitError(f"model {path} does not fit this environment: it observes {obs}, the env gives {env_obs}")
    if model.action_space != env.action_space:
        raise ToolkitError(f"model {path} does not fit this environment: it acts in {model.action_space}, the env "
                           f"takes {env.action_space}")


def close_vec_env(venv: VecEnv) -> None:
    """Close ``venv`` and reap its worker processes, also when Ctrl-C cut a step short (SB3's
    ``SubprocVecEnv.close`` would wait forever there: ``toolkit.training.vec_env.close_workers``)."""
    if not isinstance(venv, SubprocVecEnv):
        venv.close()
        return
    if not venv.closed:
        close_workers(venv.remotes, venv.processes)
        venv.waiting, venv.closed = False, True


def whole_rollouts(timesteps: int, rollout_steps: int) -> int:
    """PPO trains whole rollouts: the steps a request of ``timesteps`` really trains."""
    return math.ceil(timesteps / rollout_steps) * rollout_steps


def latest_checkpoint(out_dir: Path) -> Path | None:
    """The newest checkpoint; else the final model of a run folder copied without checkpoints (results/)."""
    found = [
        (p, int(m.group(1))) for p in (out_dir / CHECKPOINT_DIR).glob("ppo_*_steps.zip")
        if (m := _CHECKPOINT.search(p.name))
    ]
    if found:
        return max(found, key=lambda x: x[1])[0]
    model = out_dir / MODEL_FILE
    return model if model.is_file() else None


def checkpoint_timesteps(path: Path) -> int:
    """The step a checkpoint was saved at: from its name, else (a final ``model.zip``) from the model."""
    match = _CHECKPOINT.search(path.name)
    return int(match.group(1)) if match else load_model(path).num_timesteps


def train(
    env_id: str,
    env_kwargs: dict[str, Any],
    out_dir: Path,
    timesteps: int,
    *,
    seed: int = 0,
    n_envs: int = 2,
    ppo: PPOConfig | None = None,
    from_model: Path | None = None,
    resume: bool = False,
    checkpoint_every: int = CHECKPOINT_EVERY,
    keep_checkpoints: int = 2,
    progress_bar: bool = True,
    warn_rounding: bool = True,
    reward_components: Sequence[str] = (),
    extra_callbacks: Sequence[BaseCallback] = (),
    in_process: bool = False,
    env_workers: int = 0,
    episode_log: EpisodeStatsCallback | None = None,
    appended_inputs: int = 0,
    warm_start: Callable[[PPO], None] | None = None,
) -> TrainingResult:
    """Train PPO for ``timesteps`` env steps into ``out_dir`` (model.zip, checkpoints/, tb/, CSV log).

    ``from_model`` initialises the network from a trained model (the thesis's curriculum, §3.2.2);
    ``resume`` continues from the newest checkpoint in ``out_dir`` up to ``timesteps`` in total.
    ``episode_log`` replaces the default per-episode CSV/TensorBoard logger (highway info keys).
    ``appended_inputs``: the env's last that many observation values may be new to ``from_model``, which
    then starts with zero weights on them (``toolkit.training.widen``). ``warm_start`` is called with a model built
    from scratch before its first rollout (behaviour cloning: ``toolkit.training.imitation.DemoCloning``); a
    resumed or fine-tuned model has been trained already and skips it.
    ``timesteps`` is rounded up to whole rollouts, said on stderr when it is not one unless ``warn_rounding`` is
    off (a caller's own default is no news to its user). Checkpoints: between rollouts, every ``checkpoint_every``
    steps rounded up to whole rollouts, so a resumed run trains exactly to the uninterrupted one's step count; the
    last ``keep_checkpoints`` and the best kept. ``progress_bar`` shows a bar on a terminal; otherwise (a log) a
    line per rollout says how training goes.
    """
    if timesteps <= 0:
        raise ToolkitError(f"timesteps must be positive, got {timesteps}")
    if checkpoint_every <= 0:
        raise ToolkitError(f"checkpoint_every must be positive, got {checkpoint_every}")
    ppo = ppo or PPOConfig()
    target = whole_rollouts(timesteps, ppo.rollout_steps)
    if target != timesteps and warn_rounding:
        print(f"toolkit: {timesteps} timesteps is not a whole number of rollouts of {ppo.rollout_steps} steps: "
              f"training {target}", file=sys.stderr)
    out_dir.mkdir(parents=True, exist_ok=True)
    torch.set_num_threads(1)  # small MLPs: threads only contend with the env processes on few cores
    torch.distributions.Distribution.set_default_validate_args(False)  # -130 µs per policy call (measured)
    resumed_from = 0
    venv = make_vec_env(env_id, env_kwargs, n_envs, seed, in_process=in_process, env_workers=env_workers)
    try:
        checkpoint = latest_checkpoint(out_dir) if resume else None
        if checkpoint is not None:
            model = load_model(checkpoint, env=venv)
            resumed_from = model.num_timesteps
        elif from_model is not None:
            # this run's PPO settings, not the ones saved with the initial model (the network stays its own)
            settings = {k: v for k, v in ppo.sb3_kwargs(n_envs).items() if k != "policy_kwargs"}
            original = load_model(from_model) if appended_inputs else None
            if original is not None and original.observation_space != venv.observation_space:
                model = load_widened(original, from_model, venv, appended_inputs, **settings)
            else:
                model = load_model(from_model, env=venv, **settings)
            model.set_random_seed(seed)
        else:
            kwargs = ppo.sb3_kwargs(n_envs)
            policy, kwargs["policy_kwargs"] = policy_for(venv.observation_space, kwargs["policy_kwargs"])
            model = PPO(policy, venv, seed=seed, device="cpu", verbose=0, **kwargs)
            if warm_start is not None:
                warm_start(model)
        model.tensorboard_log = str(out_dir / "tb")
        remaining = target - resumed_from
        timer = _PhaseTimer()
        episode_log = episode_log or EpisodeStatsCallback(out_dir / "training_episodes.csv", reward_components)
        every = whole_rollouts(checkpoint_every, ppo.rollout_steps)
        checkpoints = PrunedCheckpoints(out_dir / CHECKPOINT_DIR, every, keep_checkpoints)
        bar = progress_bar and on_terminal()
        label = f"{out_dir.parent.name}/{out_dir.name}"
        callbacks = CallbackList([
            timer,
            episode_log,
            *([] if bar else [ProgressLog(label, target, episode_log.flags)]),
            *([] if ppo.log_std_max is None else [LogStdCap(ppo.log_std_max)]),
            checkpoints,  # after the cap: a checkpoint holds the policy the next rollout acts with
            *extra_callbacks,
        ])
        t0 = time.perf_counter()
        if remaining > 0:
            model.learn(
                remaining, callback=callbacks, progress_bar=bar, reset_num_timesteps=checkpoint is None,
                tb_log_name="ppo",
            )
        wall = time.perf_counter() - t0
        model_path = out_dir / MODEL_FILE
        model.save(model_path)
        checkpoints.save(model)  # a longer --resume goes on from here
        return TrainingResult(
            model_path=model_path, timesteps=int(model.num_timesteps), wall_time_s=wall,
            rollout_time_s=timer.rollout, update_time_s=wall - timer.rollout, resumed_from=resumed_from,
        )
    finally:
        close_vec_env(venv)
