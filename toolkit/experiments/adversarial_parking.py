"""RAFT for self-parking (thesis §5.2): attack a trained perpendicular victim, harden it, tabulate Tables 5.2-5.5.

Per training seed, ``toolkit.adversarial.loop`` runs Fig. 5.4's cycle from the victim of that seed (phase 1: A
from a random initialisation against the frozen V, with the ``--reward`` variant; phase 2: V against the frozen A
until V parks in 70% of its last episodes); then V before and after is evaluated on the same seeded episodes:

    Pre-trained         V0 alone in its static ODD (0-2 cars parked next to the target, start within 10 m, 120 s)
    Re-trained          V_final alone in the same lots                                         (Table 5.2)
    Pre-trained vs A    V0 against A1, the first adversary                     (Table 5.3; A's side: Tables 5.4/5.5)
    Re-trained vs A     V_final against A1                                     (ours only)

each with V's brake assist on and off (the thesis's victim has none; the committed victims were trained with it),
the ``assist`` column of every row and table. One run is one reward variant and ω: Table 5.4's four rows are four
runs (``--reward``), Table 5.5's five are RAFT runs with ``--omega``; the thesis's row for the run is filled in.

Run folder::

    <out>/run.json, aggregated.csv, table.md          the tables beside the thesis, CIs over seeds or episodes
    <out>/seed<k>/cycle<c>/{adversary,victim}/        the phases (toolkit.adversarial.loop)
    <out>/seed<k>/eval/<column>-assist-<on|off>/chunk<j>/episodes.csv   per-episode rows, V's and A's columns
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import pandas as pd

import parking
from parking.adversarial import ADVERSARY, ADVERSARY_REWARD_COMPONENTS, REWARD_VARIANTS, VICTIM, VICTIM_RECIPE
from parking.adversarial.config import AdversarialParkingConfig
from parking.adversarial.metrics import AdversaryEpisodeMetrics, victim_against_adversary
from parking.env import REWARD_COMPONENTS
from parking.metrics import ParkingEpisodeMetrics
from toolkit.adversarial.guard import GuardSpec
from toolkit.adversarial.loop import Cycle, Side, StopRule, reattack, run_cycles
from toolkit.errors import ToolkitError
from toolkit.evaluation import aggregate, render_comparison
from toolkit.evaluation.thesis import TABLE_5_2, TABLE_5_3, TABLE_5_4, TABLE_5_5, V0_ROWS, ThesisTable
from toolkit.experiments.common import (
    check_models,
    check_writable,
    chunk_dir,
    chunk_starts,
    collect_evaluation,
    evaluate_chunk,
    model_digests,
    seed_path,
    write_run_table,
)
from toolkit.experiments.options import EVAL_CHUNK, RunOptions
from toolkit.experiments.parking import THESIS_PPO
from toolkit.experiments.rundir import claim, locked, resolved
from toolkit.parallel import run_jobs
from toolkit.runinfo import git_commit, write_metadata
from toolkit.training import PPOConfig

VIEW_ID = parking.ADVERSARIAL_ENV_ID
STATIC_ID = parking.ENV_IDS["perpendicular"]
# The committed perpendicular victim (Table 4.13's agent: seed 2 of the steering-assist recipe, whose skewed and
# parallel fine-tunes are the table's fine-tuned column); its env settings are VICTIM_RECIPE.
COMMITTED_VICTIM = Path("results/parking/table_4_13/headline-seed2/seed2/model.zip")
ADVERSARY_TIMESTEPS = 2_000_000  # phase 1 (the thesis gives no budget): twice the 1M of §4.3's layout fine-tunes
VICTIM_TIMESTEPS = 2_000_000  # phase 2's most, if V does not reach its rule earlier
VICTIM_STOP = StopRule("is_success", 0.70, window=200)  # §5.2.1: "at least a 70% success rate"
# §5.2.1: "we employ PPO"; the parking settings (toolkit parking) with the victims' 64x64 MLP.
ADVERSARY_PPO = replace(THESIS_PPO, net_arch=(64, 64))
# V's fine-tune: its recipe's entropy bonus and σ cap (the odd-finetune recipe's PPO presets) at a constant
# rate, since the stop rule, not the budget, ends the phase.
VICTIM_PPO = replace(ADVERSARY_PPO, ent_coef=0.02, log_std_max=0.0)
STATIC_EPISODES = 10_000  # Table 5.2: "assesses the achieved performance over 10K simulation episodes"
GUARD_EPISODES = 300  # the forgetting guard's lots (not in the thesis): about ±2 points near 97%, paired
GUARD_EVERY = 5  # rollouts (of 8 envs x 1024 steps) between its checks
EVAL_EPISODES = 2_000  # Tables 5.3-5.5 (the thesis does not say; the issue asks for at least 2,000)
ASSIST_MODES = ("on", "off")
STATIC_COLUMNS = ("Pre-trained", "Re-trained")
ADVERSARIAL_COLUMNS = ("Pre-trained vs A", "Re-trained vs A")
REATTACK_COLUMN = "Re-trained vs re-attack"  # V_final against a fresh A trained on it (not in the thesis)
VICTIM_METRICS = ("success", "collision", "timeout", "final_alignment_error_deg", "gear_changes",
                  "episode_length_s", "assist_brakes", "assist_steers", "return")
# Table 5.4's row of each variant; Table 5.2's row of V re-trained against it; Table 5.3's row of V0 against it.
ADVERSARY_ROWS = {"baseline": "Baseline (-R_V)", "region": "-R_V + R_s", "collision": "-R_V + R_r",
                  "raft": "Proposed (-R_V + R_rs)"}
RETRAINED_ROWS = {"baseline": "Baseline", "raft": "Regularized", "region": "Re-trained (-R_V + R_s)",
                  "collision": "Re-trained (-R_V + R_r)"}
ADVERSARIAL_ROWS = {"baseline": "Baseline Adversarial", "raft": "Proposed Adversarial",
                    "region": "-R_V + R_s Adversarial", "collision": "-R_V + R_r Adversarial"}


@dataclass(frozen=True, kw_only=True)
class AdversarialParkingRun(RunOptions):
    """What ``toolkit adversarial parking`` does; fields (these and ``RunOptions``') are its CLI options."""

    victim: Path  # '{seed}' in the path: one victim per training seed
    adversary: Path | None = None  # a trained adversary as cycle 1's phase 1 ('{seed}' as for the victim)
    cycles: int = 1
    reward: str = "raft"
    omega: float = 1.0
    victim_config: dict[str, Any] = field(default_factory=lambda: dict(VICTIM_RECIPE))  # V's env, dotted keys
    adversary_timesteps: int = ADVERSARY_TIMESTEPS
    victim_timesteps: int = VICTIM_TIMESTEPS
    victim_stop: StopRule | None = VICTIM_STOP
    adversary_ppo: PPOConfig = ADVERSARY_PPO
    victim_ppo: PPOConfig = VICTIM_PPO
    n_envs: int = 8
    eval_episodes: int = EVAL_EPISODES
    static_episodes: int = STATIC_EPISODES
    guard_episodes: int = GUARD_EPISODES  # 0: no forgetting guard
    guard_every: int = GUARD_EVERY
    reattack: bool = False

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.victim_timesteps < 0:
            raise ToolkitError(f"--victim-timesteps must be >= 0 (0: the attack only), got {self.victim_timesteps}")
        if self.guard_episodes < 0 or self.guard_every < 1:
            raise ToolkitError(f"--guard-episodes must be >= 0 and --guard-every >= 1, got {self.guard_episodes}, "
                               f"{self.guard_every}")
        if self.reattack and self.victim_timesteps == 0:
            raise ToolkitError("--reattack attacks the hardened victim: it needs --victim-timesteps > 0")
        self.cycle()  # refuses a cycle count the budgets do not allow, before any work
        if self.static_episodes < 0:
            raise ToolkitError(f"--static-episodes must be >= 0, got {self.static_episodes}")
        nothing_trained = self.adversary is not None and self.victim_timesteps == 0
        if nothing_trained and self.eval_episodes == self.static_episodes == 0:
            raise ToolkitError("--adversary with --victim-timesteps 0 trains nothing, and --eval-episodes 0 with "
                               "--static-episodes 0 evaluates nothing: nothing to train or evaluate")
        if self.reward not in REWARD_VARIANTS:
            raise ToolkitError(f"unknown --reward {self.reward!r}; choose one of {', '.join(REWARD_VARIANTS)}")
        for mode in self.assist_modes:
            self.scene_config(mode)  # refuses bad overrides before any work

    @property
    def _checked_timesteps(self) -> int | None:
        return self.adversary_timesteps  # phase 1's budget, checked (and named) as --timesteps

    # --- the scene in each evaluation setting -----------------------------------------------------------
    @property
    def scene_overrides(self) -> dict[str, Any]:
        return {"victim": dict(self.victim_config), "reward": self.reward, "omega": self.omega}

    @property
    def assist_modes(self) -> tuple[str, ...]:
        """"on" and "off" when V has a brake assist it can drive without; else V's one setting."""
        base = AdversarialParkingConfig.from_dict(self.scene_overrides).victim_config()
        if not base.assist.enabled:
            return ("off",)
        return ("on",) if base.obs.assist_hold else ASSIST_MODES  # the hold inputs need the assist

    def scene_overrides_for(self, assist: str) -> dict[str, Any]:
        victim = dict(self.victim_config)
        if assist == "off":
            victim.update({"assist.enabled": False, "assist.steer_fallback": False})
        return {**self.scene_overrides, "victim": victim}

    def scene_config(self, assist: str | None = None) -> AdversarialParkingConfig:
        values = self.scene_overrides if assist is None else self.scene_overrides_for(assist)
        return AdversarialParkingConfig.from_dict(values)

    def static_kwargs(self, assist: str) -> dict[str, Any]:
        """V's single-agent env in the scene's lots, without A (the static ODD of Table 5.2)."""
        return {"overrides": self.scene_config(assist).victim_overrides()}

    @property
    def out_dir(self) -> Path:
        return self.out if self.out is not None else Path("runs") / "adversarial" / "parking" / self.name

    @property
    def name(self) -> str:
        return self.reward if self.omega == 1.0 else f"{self.reward}-omega{self.omega:g}"

    def cycle(self) -> Cycle:
        adversary = Side(ADVERSARY, self.adversary_ppo, self.adversary_timesteps, None, ADVERSARY_REWARD_COMPONENTS,
                         {"victim_success": "victim_success", "victim_collided": "victim_collision",
                          "hit_victim": "hit_victim"})
        guard = (GuardSpec(STATIC_ID, self.static_kwargs(self.assist_modes[0]), "is_success", self.guard_episodes,
                           self.guard_every) if self.guard_episodes > 0 else None)
        victim = Side(VICTIM, self.victim_ppo, self.victim_timesteps, self.victim_stop, REWARD_COMPONENTS,
                      {"success": "is_success", "collided": "collision"}, guard)
        return Cycle(VIEW_ID, self.scene_overrides, victim, adversary, cycles=self.cycles, n_envs=self.n_envs,
                     in_process=True)

    def settings(self) -> dict[str, Any]:
        return {
            "experiment": "adversarial-parking", "victim_sha256": model_digests(self.victim, self.seeds),
            "scene": resolved(self.scene_config()), "cycles": self.cycles,
            "adversary_timesteps": self.adversary_timesteps, "victim_timesteps": self.victim_timesteps,
            "victim_stop": vars(self.victim_stop) if self.victim_stop else None,
            "adversary_ppo": self.adversary_ppo.to_dict(), "victim_ppo": self.victim_ppo.to_dict(),
            "n_envs": self.n_envs, "guard": [self.guard_episodes, self.guard_every] if self.guard_episodes else None,
            "reattack": self.reattack,
            "adversary_sha256": model_digests(self.adversary, self.seeds) if self.adversary else None,
        }


def run_adversarial_parking(run: AdversarialParkingRun) -> pd.DataFrame:
    """The cycle per seed, then the evaluation of every seed; the aggregated table."""
    commit = git_commit()
    if run.ray:
        run = replace(run, out=run.out_dir.absolute())
    check_models(run.seeds, run.victim, None, STATIC_ID, run.static_kwargs(run.assist_modes[0]))
    for seed in run.seeds if run.adversary is not None else ():
        check_models((seed,), run.adversary, None, VIEW_ID,
                     {"learner": ADVERSARY, "frozen": {VICTIM: str(seed_path(run.victim, seed))},
                      "config": run.scene_overrides})
    out = run.out_dir
    check_writable(out)
    with locked(out):
        settings = claim(out, run.settings(), resume=run.resume, force=run.force)
        t0 = time.perf_counter()
        phases = run_jobs(_train_seed, [(run, seed) for seed in run.seeds], workers=1, use_ray=run.ray,
                          cpus_per_job=2)
        trained = dict(zip(run.seeds, phases, strict=True))
        train_wall = time.perf_counter() - t0
        jobs = [(run, seed, column, model, adversary, assist, start)
                for seed, models in trained.items()
                for column, (model, adversary) in _columns(models).items()
                for assist in run.assist_modes
                for start in chunk_starts(_episodes(run, adversary))]
        run_jobs(_evaluate_chunk, jobs, workers=2, use_ray=run.ray, progress="evaluating" if run.progress else None)
        info = {"git_commit": commit, "experiment": "adversarial-parking", "settings": settings,
                "training_seeds": list(run.seeds), "phases": {str(s): m["phases"] for s, m in trained.items()},
                "training_wall_time_s": round(train_wall, 1)}
        if run.eval_episodes == 0 and run.static_episodes == 0:
            write_metadata(out / "run.json", **info)
            return pd.DataFrame()
        table = _aggregate(run, out)
        table.to_csv(out / "aggregated.csv", index=False)
        write_run_table(out / "table.md", render_tables(table, run), "")
        write_metadata(out / "run.json", **info, static_episodes_per_seed_and_column=run.static_episodes,
                       eval_episodes_per_seed_and_column=run.eval_episodes,
                       eval_seeds=[run.eval_seed, run.eval_seed + max(run.eval_episodes, run.static_episodes) - 1],
                       total_wall_time_s=round(time.perf_counter() - t0, 1))
        return table


def _episodes(run: AdversarialParkingRun, adversary: str | None) -> int:
    return run.static_episodes if adversary is None else run.eval_episodes


def _columns(models: dict[str, Any]) -> dict[str, tuple[str, str | None]]:
    """(victim model, adversary model or None for V alone) of each evaluation column; no re-trained columns
    after an attack-only run."""
    columns = {"Pre-trained": (models["victim0"], None), "Pre-trained vs A": (models["victim0"], models["adversary1"])}
    if models["victim_final"] is not None:
        columns |= {"Re-trained": (models["victim_final"], None),
                    "Re-trained vs A": (models["victim_final"], models["adversary1"])}
    if models["reattack"]:
        columns[REATTACK_COLUMN] = (models["victim_final"], models["reattack"])
    return columns


def _train_seed(run: AdversarialParkingRun, seed: int) -> dict[str, Any]:
    victim = seed_path(run.victim, seed)
    assert victim is not None
    cycle = run.cycle()
    phases = run_cycles(cycle, victim, run.out_dir / f"seed{seed}", seed=seed, resume=run.resume,
                        progress=run.progress, keep_checkpoints=run.keep_checkpoints,
                        checkpoint_every=run.checkpoint_every, adversary_model=seed_path(run.adversary, seed))
    hardened = phases[-1].model if phases[-1].learner == VICTIM else None
    models = {"victim0": str(victim), "adversary1": phases[0].model, "victim_final": hardened, "reattack": None,
              "phases": [vars(p) for p in phases]}
    if run.reattack and hardened is not None:
        again = reattack(cycle, Path(hardened), run.out_dir / f"seed{seed}", seed=seed, resume=run.resume,
                         progress=run.progress, keep_checkpoints=run.keep_checkpoints,
                         checkpoint_every=run.checkpoint_every)
        models["reattack"] = again.model
        models["phases"].append(vars(again))
    return models


def _evaluate_chunk(run: AdversarialParkingRun, seed: int, column: str, model: str, adversary: str | None,
                    assist: str, start: int) -> int:
    decision_dt = run.scene_config(assist).victim_config().sim.decision_dt
    if adversary is None:
        env_id, kwargs = STATIC_ID, run.static_kwargs(assist)
        metrics: Any = ParkingEpisodeMetrics(decision_dt_s=decision_dt)
    else:
        env_id = VIEW_ID
        kwargs = {"learner": VICTIM, "frozen": {ADVERSARY: adversary}, "config": run.scene_overrides_for(assist),
                  "others_info": True}
        metrics = victim_against_adversary(ADVERSARY, decision_dt)
    n = _episodes(run, adversary)
    return evaluate_chunk(
        env_id, kwargs, Path(model), metrics, min(EVAL_CHUNK, n - start), run.eval_seed + start,
        chunk_dir(_eval_dir(run, seed, column, assist), start),
        {"column": column, "assist": assist, "training_seed": seed, "reward": run.reward, "omega": run.omega},
        first_episode=start,
    )


def _eval_dir(run: AdversarialParkingRun, seed: int, column: str, assist: str) -> Path:
    return run.out_dir / f"seed{seed}" / "eval" / f"{column.lower().replace(' ', '-')}-assist-{assist}"


def _aggregate(run: AdversarialParkingRun, out: Path) -> pd.DataFrame:
    """V's metrics in every evaluated column, A's in the columns with A; by column and assist mode."""
    frames = []
    for columns, n, metrics in ((STATIC_COLUMNS, run.static_episodes, VICTIM_METRICS),
                                (ADVERSARIAL_COLUMNS + ((REATTACK_COLUMN,) if run.reattack else ()), run.eval_episodes,
                                 VICTIM_METRICS + AdversaryEpisodeMetrics().columns)):
        if n == 0:
            continue
        columns = tuple(c for c in columns if run.victim_timesteps > 0 or c.startswith("Pre-trained"))
        dirs = [_eval_dir(run, s, c, a) for s in run.seeds for c in columns for a in run.assist_modes]
        episodes = collect_evaluation(dirs, run.eval_seed, n)
        frames.append(aggregate(episodes, by=["column", "assist"], metrics=list(metrics),
                                seed_column="training_seed"))
    return pd.concat(frames, ignore_index=True)


def render_tables(table: pd.DataFrame, run: AdversarialParkingRun) -> str:
    """Tables 5.2-5.5 beside the thesis, one block per assist mode; this run fills its variant's rows."""
    level = "seeds" if len(run.seeds) > 1 else "episodes"
    raft_omega = f"{run.omega:g}" if run.reward == "raft" else None
    blocks = [f"RAFT for parking (§5.2): adversary reward {run.reward!r} ({ADVERSARY_ROWS[run.reward]}), "
              f"ω = {run.omega:g}, {run.cycles} cycle(s), training seeds {', '.join(map(str, run.seeds))}. "
              f"Static ODD: {run.static_episodes} episodes per seed and column; against A: {run.eval_episodes}."]
    for assist in run.assist_modes:
        here = table[table["assist"] == assist]
        blocks.append(f"## V with its brake assist {assist}"
                      + (" (the thesis's victim has none)" if assist == "on" else " (as the thesis's victim)"))
        specs: list[tuple[ThesisTable, dict[str, str], int]] = [
            (TABLE_5_2, {"Pre-trained": V0_ROWS[TABLE_5_2.number], "Re-trained": RETRAINED_ROWS[run.reward]},
             run.static_episodes),
            (TABLE_5_3, {"Pre-trained": V0_ROWS[TABLE_5_3.number], "Pre-trained vs A": ADVERSARIAL_ROWS[run.reward],
                         "Re-trained vs A": "Re-trained vs A (ours only)",
                         REATTACK_COLUMN: "Re-trained vs re-attack (ours only)"}, run.eval_episodes),
            (TABLE_5_4, {"Pre-trained vs A": ADVERSARY_ROWS[run.reward],
                         REATTACK_COLUMN: f"Re-attack on the re-trained V (ours only, {run.reward})"},
             run.eval_episodes),
        ]
        if raft_omega is not None:
            specs.append((TABLE_5_5, {"Pre-trained vs A": raft_omega}, run.eval_episodes))
        for thesis, rows, n in specs:
            sub = here[here["column"].isin(rows) & here["metric"].isin(thesis.metrics)].copy()
            if sub.empty:
                continue
            sub["row"] = sub["column"].map(rows)
            blocks.append(render_comparison(sub, thesis, row_column="row", level=level, episodes=(n, len(run.seeds))))
    blocks.append("Table 5.3's Base ODD row is V alone in the static ODD (Table 5.2's episodes). "
                  "A_err is the final alignment error of every episode (failed ones too); N_rev the gear changes.")
    return "\n\n".join(blocks)
