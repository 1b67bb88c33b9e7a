"""Pieces every experiment shares: the run folder, evaluation chunks (the options: ``toolkit.experiments.options``)."""

from __future__ import annotations

import hashlib
import json
import shutil
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import pandas as pd

from toolkit.errors import ToolkitError
from toolkit.evaluation import EpisodeMetrics, read_episodes, record_episodes, sb3_policy
from toolkit.evaluation.episode_log import EPISODES_FILE, concat_episodes
from toolkit.experiments.options import EVAL_BASE_SEED, EVAL_CHUNK
from toolkit.runinfo import utc_now

MODEL_STAMP = "model.sha256"  # in each chunk folder: the content hash of the model its episodes are of
SAMPLED_ACTIONS = "Evaluated with actions sampled from the policy (--stochastic)."  # a run's tables say so
SAMPLED_WHEN_HELD = ("Evaluated with the policy's most likely action, sampled instead on each decision after one "
                     "the brake assist held (--stochastic-when-held).")


def actions_note(deterministic: bool, sampled_when_held: bool = False, std_scale: float = 1.0) -> str:
    """The line a run's tables carry when its evaluation sampled some or all of its actions, else ''."""
    if sampled_when_held:
        note = SAMPLED_WHEN_HELD
    elif not deterministic:
        note = SAMPLED_ACTIONS
    else:
        return ""
    if std_scale != 1.0:
        note += f" The samples' standard deviation: the policy's times {std_scale:g} (--std-scale)."
    return note


def write_run_table(path: Path, rendered: str, note: str) -> None:
    """A run's ``table.md``: ``run_table_text``."""
    path.write_text(run_table_text(rendered, note))


def run_table_text(rendered: str, note: str) -> str:
    """A run's table as its ``table.md`` holds it: the rendered table, then ``note`` (``actions_note``) if any."""
    return rendered + "\n" + (f"\n{note}\n" if note else "")


def evaluation_name(eval_seed: int, deterministic: bool, sample_after: str | None = None,
                    std_scale: float = 1.0) -> str:
    """The folder name of an evaluation: ``eval`` for the standard one, else ``eval-<what differs>``.

    Each combination of evaluation settings has its own folder (in each seed's folder for the episodes, in the
    run folder for its tables), so evaluations of one model with other settings never share rows. The number
    of episodes is not part of it: episode i is the same episode in a longer evaluation, which extends it.
    """
    parts = [] if eval_seed == EVAL_BASE_SEED else [f"seed{eval_seed}"]
    if sample_after is not None:
        parts.append(f"sampled-after-{sample_after}")
    elif not deterministic:
        parts.append("stochastic")
    if std_scale != 1.0:
        parts.append(f"std{std_scale:g}")
    return "-".join(["eval", *parts])


def chunk_starts(n_episodes: int) -> range:
    """First episode of each evaluation chunk."""
    return range(0, n_episodes, EVAL_CHUNK)


def chunk_dir(eval_dir: Path, start: int) -> Path:
    return eval_dir / f"chunk{start // EVAL_CHUNK:03d}"


def collect_evaluation(eval_dirs: Sequence[Path], eval_seed: int, n_episodes: int) -> pd.DataFrame:
    """The rows of exactly one evaluation: episodes ``0 .. n_episodes - 1`` in each of ``eval_dirs``.

    A chunk may hold more episodes than asked for (an earlier, longer evaluation of the same model); they
    are left out, so the tables describe the command that made them.
    """
    frames = [read_episodes(chunk_dir(d, start)) for d in eval_dirs for start in chunk_starts(n_episodes)]
    if not frames:
        raise ToolkitError(f"no evaluated episodes under {', '.join(map(str, eval_dirs))}")
    rows = concat_episodes(frames)
    return rows[(rows["seed"] >= eval_seed) & (rows["seed"] < eval_seed + n_episodes)].reset_index(drop=True)


def file_sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def seed_path(path: Path | None, seed: int) -> Path | None:
    """``--model``/``--from-model`` may hold ``{seed}``: each training seed gets its own file."""
    return Path(str(path).format(seed=seed)) if path else None


def model_digests(path: Path, seeds: Sequence[int]) -> dict[str, str]:
    """The sha256 of each seed's model file (``{seed}`` in ``path``): which agents a run folder is of."""
    return {str(seed): file_sha256(seed_path(path, seed)) for seed in seeds}


def check_models(
    seeds: Sequence[int], model: Path | None, from_model: Path | None, env_id: str, env_kwargs: Mapping[str, Any],
    appended_inputs: int = 0,
) -> None:
    """Load each seed's ``--model``/``--from-model`` now and check it fits the env: a missing, corrupt or
    other-env model fails before any training or a worker's traceback."""
    import gymnasium as gym

    from toolkit.training.trainer import check_model_fits, import_env_package, load_model

    checks = [(seed_path(model, seed), 0) for seed in seeds if model is not None]
    checks += [(seed_path(from_model, seed), appended_inputs) for seed in seeds if from_model is not None]
    if not checks:
        return
    import_env_package(env_id)
    env = gym.make(env_id, **env_kwargs)
    try:
        for path, appended in checks:
            check_model_fits(load_model(path), env, path, appended)
    finally:
        env.close()


def finished_training(seed_dir: Path, timesteps: int) -> dict[str, Any] | None:
    """The seed's ``train.json`` when its model of ``timesteps`` steps is in ``seed_dir``, else None.

    Its ``model`` is the file's path now: the run folder may have moved since, or run from another directory.
    """
    from toolkit.training.trainer import MODEL_FILE

    done_file, model = seed_dir / "train.json", seed_dir / MODEL_FILE
    if not (done_file.is_file() and model.is_file()):
        return None
    done = json.loads(done_file.read_text())
    return {**done, "model": str(model)} if done.get("requested_timesteps") == timesteps else None


def record_training(seed_dir: Path, info: dict[str, Any], commit: str) -> dict[str, Any]:
    """Write a finished training's ``train.json`` with ``commit``, the code it ran (a run folder can mix seeds
    trained at different commits), and drop the evaluation rows of any older model of this seed."""
    info = {**info, "git_commit": commit, "finished_utc": utc_now()}
    (seed_dir / "train.json").write_text(json.dumps(info, indent=2) + "\n")
    shutil.rmtree(seed_dir / "eval", ignore_errors=True)
    return info


def check_writable(out: Path) -> None:
    try:
        out.mkdir(parents=True, exist_ok=True)
        probe = out / ".write-test"
        probe.write_text("")
        probe.unlink()
    except OSError as exc:
        raise ToolkitError(f"output directory {out} is not writable: {exc.strerror or exc}") from None


def evaluate_chunk(
    env_id: str,
    env_kwargs: Mapping[str, Any],
    model_path: Path,
    metrics: EpisodeMetrics,
    n_episodes: int,
    base_seed: int,
    chunk_dir: Path,
    constants: Mapping[str, Any],
    deterministic: bool = True,
    sample_after: str | None = None,
    std_scale: float = 1.0,
    first_episode: int = 0,
) -> int:
    """Record one chunk of a model's evaluation episodes (in a worker process: its own simulator).

    ``first_episode`` is the chunk's first episode number within its evaluation.
    ``deterministic``, ``sample_after`` and ``std_scale`` choose the actions as in ``SB3Policy``; the last two
    are recorded as the constant columns ``sampled_after`` and ``std_scale``, each only when set (so older
    chunks resume unchanged).

    The chunk's episodes are tied to the model file's content (``model.sha256``), not to its path, so a run
    folder moved, or run from another directory, resumes instead of recording its episodes twice; a chunk
    begun with another model is refused.
    """
    import gymnasium as gym
    import torch

    from toolkit.training.trainer import import_env_package, load_model

    torch.set_num_threads(1)
    import_env_package(env_id)
    model = load_model(model_path)
    _claim_chunk(chunk_dir, model_path)
    env = gym.make(env_id, **env_kwargs)
    try:
        constants = {**constants, "model_id": str(model_path), "deterministic": deterministic}
        if sample_after is not None:
            constants["sampled_after"] = sample_after
        if std_scale != 1.0:
            constants["std_scale"] = std_scale
        policy = sb3_policy(model, deterministic=deterministic, sample_after=sample_after, std_scale=std_scale)
        rows = record_episodes(
            env, policy, metrics, n_episodes, base_seed=base_seed,
            run_dir=chunk_dir, constants=constants, resume_key=[c for c in constants if c != "model_id"],
            first_episode=first_episode,
        )
        return sum(1 for _ in rows)
    finally:
        env.close()


def _claim_chunk(chunk_dir: Path, model_path: Path) -> None:
    """Stamp a new chunk with the model's sha256; refuse a stamped chunk of another model.

    Chunks recorded before the stamp existed carry none and resume unchecked.
    """
    digest = file_sha256(model_path)
    stamp = chunk_dir / MODEL_STAMP
    if stamp.exists():
        recorded = stamp.read_text(encoding="utf-8").strip()
        if recorded != digest:
            raise ToolkitError(
                f"{chunk_dir} holds episodes of another model (sha256 {recorded[:12]}; {model_path} is "
                f"{digest[:12]}): evaluate into a new --out, or delete {chunk_dir.parent} to re-record")
    elif not (chunk_dir / EPISODES_FILE).exists():
        chunk_dir.mkdir(parents=True, exist_ok=True)
        stamp.write_text(digest + "\n", encoding="utf-8")


def collect_episodes(out: Path, pattern: str = "seed*/eval/chunk*") -> pd.DataFrame:
    """Every per-episode row of a run folder (all seeds, all chunks), or of its compacted ``episodes.parquet``
    (``toolkit compact``: the same table)."""
    from toolkit.evaluation.compact import EPISODES_PARQUET, read_compacted_episodes

    chunks = sorted(out.glob(pattern))
    if (out / EPISODES_PARQUET).is_file():
        if chunks:
            raise ToolkitError(f"{out} holds a compacted {EPISODES_PARQUET} and evaluation chunks recorded since; "
                               f"delete one of them (or the chunks' seed*/eval folders) first")
        return read_compacted_episodes(out)
    if not chunks:
        raise ToolkitError(f"no evaluated episodes under {out}")
    return concat_episodes([read_episodes(c) for c in chunks])
