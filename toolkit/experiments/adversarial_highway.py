"""Adversarial highway (thesis §5.1): attack a trained victim, harden it, and tabulate Table 5.1.

Per training seed, ``toolkit.adversarial.loop`` runs the cycle from the committed victim of that seed; then the
victim before and after is evaluated in the four columns of Table 5.1 on the same seeded episodes:

    Baseline          V0 alone (NPVs only)            Baseline vs A       V0 against A1, the first adversary
    Re-trained vs A   V_final against A1               Re-trained          V_final alone
    (with ``reattack``) Re-trained vs re-attack: V_final against a fresh adversary trained on it with A1's budget

Run folder::

    <out>/run.json, aggregated.csv, table.md          Table 5.1 beside the thesis, CIs over seeds
    <out>/seed<k>/cycle<c>/{adversary,victim}/        the phases (toolkit.adversarial.loop)
    <out>/seed<k>/reattack/                           the re-attack's adversary
    <out>/seed<k>/eval/<column>/chunk<j>/episodes.csv per-episode rows, V's and A's columns
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import pandas as pd

from toolkit.adversarial.loop import Cycle, Side, StopRule, reattack, run_cycles
from toolkit.errors import ToolkitError
from toolkit.evaluation import HIGHWAY_REWARD_COMPONENTS, HighwayEpisodeMetrics, aggregate, render_comparison
from toolkit.evaluation.metrics import episode_bounds
from toolkit.evaluation.stats import claim_row, claims_markdown
from toolkit.evaluation.tables import format_estimate
from toolkit.evaluation.thesis import TABLE_5_1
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
from toolkit.experiments.rundir import claim, locked, resolved
from toolkit.highway import ENV_ID
from toolkit.highway.adversarial import ADVERSARY_REWARD_COMPONENTS, AdversarialHighwayConfig
from toolkit.highway.adversarial.metrics import AdversaryEpisodeMetrics, victim_against_adversary
from toolkit.parallel import run_jobs
from toolkit.runinfo import git_commit, write_metadata
from toolkit.training import PPOConfig

VIEW_ID = "toolkit/AdversarialHighway-v0"
ADVERSARY = "adversary_0"
VICTIM = "victim"
ADVERSARY_TIMESTEPS = 200_000  # phase 1: the from-scratch budget of §3.2 (the thesis gives none for A)
VICTIM_TIMESTEPS = 100_000  # phase 2: a continued training, like the §3.2.2 fine-tunes (half of it)
# Phase 1 ends at "a clear degradation of V performance" (§5.1): V colliding in 30% of A's last 200 training
# episodes, twice the 14.7% the thesis's best A reached in evaluation (training episodes also end on an overtake).
ADVERSARY_STOP = StopRule("victim_collided", 0.30, window=200)
# Phase 2 ends when V is robust again: at most 5% collisions in its last 200 episodes against A.
VICTIM_STOP = StopRule("collision", 0.05, window=200, above=False)
COLUMNS = ("Baseline", "Baseline vs A", "Re-trained vs A", "Re-trained", "Re-trained vs re-attack")


@dataclass(frozen=True, kw_only=True)
class AdversarialHighwayRun(RunOptions):
    """What ``toolkit adversarial highway`` does; fields (these and ``RunOptions``') are its CLI options."""

    victim: Path  # '{seed}' in the path: one victim per training seed
    cycles: int = 1
    victim_config: dict[str, Any] = field(default_factory=dict)  # V's env overrides (as `toolkit highway --config`)
    adversary_timesteps: int = ADVERSARY_TIMESTEPS
    victim_timesteps: int = VICTIM_TIMESTEPS
    adversary_stop: StopRule | None = ADVERSARY_STOP
    victim_stop: StopRule | None = VICTIM_STOP
    reattack: bool = False
    ppo: PPOConfig = field(default_factory=PPOConfig)  # §5.1: PPO, 2x64 MLP, for both agents (the §3.2 settings)
    n_envs: int = 2

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.victim_timesteps <= 0:
            raise ToolkitError(f"--victim-timesteps must be positive, got {self.victim_timesteps}")
        self.cycle()  # refuses a cycle count below 1, before any work
        self.scene_config()  # refuses bad overrides before any work

    @property
    def _checked_timesteps(self) -> int | None:
        return self.adversary_timesteps  # phase 1's budget, checked (and named) as --timesteps

    def scene_config(self) -> AdversarialHighwayConfig:
        return AdversarialHighwayConfig.from_dict(self.scene_overrides)

    @property
    def scene_overrides(self) -> dict[str, Any]:
        return {"base": self.victim_config}  # one adversary: the scene takes two, the cycle trains one

    @property
    def alone_config(self) -> dict[str, Any]:
        """V's single-agent env with the scene's traffic (§5.1's 10-15 NPVs): the columns without A."""
        traffic = self.scene_config().base.traffic
        return {**self.victim_config, "traffic": {**self.victim_config.get("traffic", {}),
                                                  "npv_count": list(traffic.npv_count)}}

    @property
    def out_dir(self) -> Path:
        return self.out if self.out is not None else Path("runs") / "adversarial" / "highway"

    def cycle(self) -> Cycle:
        adversary = Side(ADVERSARY, self.ppo, self.adversary_timesteps, self.adversary_stop,
                         ADVERSARY_REWARD_COMPONENTS, {"victim_collided": "victim_collided",
                                                       "npv_collision": "npv_collision", "overtaken": "overtaken"})
        victim = Side(VICTIM, self.ppo, self.victim_timesteps, self.victim_stop, HIGHWAY_REWARD_COMPONENTS)
        return Cycle(VIEW_ID, self.scene_overrides, victim, adversary, cycles=self.cycles, n_envs=self.n_envs)

    def settings(self) -> dict[str, Any]:
        return {
            "experiment": "adversarial-highway", "victim_sha256": model_digests(self.victim, self.seeds),
            "scene": resolved(self.scene_config()), "cycles": self.cycles,
            "adversary_timesteps": self.adversary_timesteps, "victim_timesteps": self.victim_timesteps,
            "adversary_stop": vars(self.adversary_stop) if self.adversary_stop else None,
            "victim_stop": vars(self.victim_stop) if self.victim_stop else None,
            "reattack": self.reattack, "ppo": self.ppo.to_dict(), "n_envs": self.n_envs,
        }


def run_adversarial_highway(run: AdversarialHighwayRun) -> pd.DataFrame:
    """The cycle per seed, then the Table 5.1 evaluation of every seed; the aggregated table."""
    commit = git_commit()
    if run.ray:
        run = replace(run, out=run.out_dir.absolute())
    check_models(run.seeds, run.victim, None, ENV_ID, {"config": run.alone_config})
    out = run.out_dir
    check_writable(out)
    with locked(out):
        settings = claim(out, run.settings(), resume=run.resume, force=run.force)
        t0 = time.perf_counter()
        phases = run_jobs(_train_seed, [(run, seed) for seed in run.seeds], workers=1, use_ray=run.ray,
                          cpus_per_job=run.n_envs)
        trained = dict(zip(run.seeds, phases, strict=True))
        train_wall = time.perf_counter() - t0
        jobs = [(run, seed, column, model, adversary, start)
                for seed, models in trained.items()
                for column, (model, adversary) in _columns(run, seed, models).items()
                for start in chunk_starts(run.eval_episodes)]
        run_jobs(_evaluate_chunk, jobs, workers=run.n_envs, use_ray=run.ray,
                 progress="evaluating" if run.progress else None)
        info = {"git_commit": commit, "experiment": "adversarial-highway", "settings": settings,
                "training_seeds": list(run.seeds), "phases": {str(s): m["phases"] for s, m in trained.items()},
                "training_wall_time_s": round(train_wall, 1)}
        if run.eval_episodes == 0:
            write_metadata(out / "run.json", **info)
            return pd.DataFrame()
        columns = [c for c in COLUMNS if c != COLUMNS[-1] or run.reattack]
        episodes = collect_evaluation([out / f"seed{s}" / "eval" / _slug(c) for s in run.seeds for c in columns],
                                      run.eval_seed, run.eval_episodes)
        table = tabulate(episodes, run.scene_config().base.episode_duration)
        table.to_csv(out / "aggregated.csv", index=False)
        write_run_table(out / "table.md", render_table_5_1(table, run.eval_episodes, len(run.seeds)), "")
        write_metadata(out / "run.json", **info, eval_episodes_per_seed_and_column=run.eval_episodes,
                       eval_seeds=[run.eval_seed, run.eval_seed + run.eval_episodes - 1],
                       total_wall_time_s=round(time.perf_counter() - t0, 1))
        return table


def adversary_table(table: pd.DataFrame, level: str) -> str:
    """What A did in each column with an adversary (not in the thesis): markdown, means with 95% CIs."""
    headers = {"adversary_npv_collision_pct": "A hit an NPV [%]", "adversary_hit_victim_pct": "A and V collided [%]",
               "adversary_time_ahead_s": "A ahead of V [s]", "adversary_cut_ins": "cut-ins",
               "adversary_min_cut_in_ttc_s": "min cut-in TTC [s]", "adversary_overtaken_pct": "V passed A [%]"}
    rows = table[(table["level"] == level) & table["metric"].isin(headers)]
    lines = ["The adversary, per episode (ours only):", "",
             "| Victim | " + " | ".join(headers.values()) + " |", "|---" * (len(headers) + 1) + "|"]
    for victim, group in rows.groupby("victim", sort=False):
        cells = {r["metric"]: format_estimate(r, 2) for _, r in group.iterrows()}
        lines.append(f"| {victim} | " + " | ".join(cells.get(m, "—") for m in headers) + " |")
    return "\n".join(lines)


def tabulate(episodes: pd.DataFrame, episode_s: float) -> pd.DataFrame:
    """Table 5.1's aggregate: V's metrics in every column, A's in the columns with an adversary; every interval
    inside its quantity's range, an episode's length and A's time ahead inside [0, ``episode_s``]."""
    with_adversary = episodes[episodes["victim"].str.contains(" vs ")]
    bounds = episode_bounds(episode_s)
    return pd.concat([
        aggregate(episodes, by=["victim"], metrics=list(HighwayEpisodeMetrics().columns), seed_column="training_seed",
                  bounds=bounds),
        aggregate(with_adversary, by=["victim"], metrics=list(AdversaryEpisodeMetrics().columns),
                  seed_column="training_seed", bounds=bounds),
    ], ignore_index=True)


# Table 5.1's claims as §5.1.2 reads them: (claim, column expected to collide more, column expected to collide less,
# the factor on the latter: "by an order of magnitude" is more than 10 times). Each training seed's victim, adversary
# and re-trained victim are one replicate, so the tests run over the seeds.
CLAIMS_5_1: tuple[tuple[str, str, str, int], ...] = (
    ("The adversary raises the victim's collisions by an order of magnitude (1.4 to 14.7%).", "Baseline vs A",
     "Baseline", 1),
    ("The adversary raises the victim's collisions by an order of magnitude (1.4 to 14.7%).", "Baseline vs A",
     "Baseline", 10),
    ("Re-training against the adversary lowers them (14.7 to 6.5%).", "Baseline vs A", "Re-trained vs A", 1),
    ("The re-trained victim without the adversary stays safe: it collides less than the baseline victim (0.2 vs "
     "1.4%).", "Baseline", "Re-trained", 1),
)


def claims_5_1(episodes: pd.DataFrame) -> str | None:
    """``CLAIMS_5_1`` tested over the training seeds (Welch, one-sided, on the per-seed collision rates) from the
    run's episodes; None where no claim has both its columns."""
    rates = {column: 100 * group.groupby("training_seed")["collided"].mean()
             for column, group in episodes.groupby("victim", sort=False)}
    rows = []
    for text, high, low, factor in CLAIMS_5_1:
        if high not in rates or low not in rates:
            continue
        times = f"{factor} × " if factor != 1 else ""
        thesis = TABLE_5_1.rows[high]["collided_pct"], factor * TABLE_5_1.rows[low]["collided_pct"]
        rows.append(claim_row(text, f"{high} > {times}{low}", "collided_pct", rates[high], factor * rates[low],
                              f"{thesis[0]:g} vs {thesis[1]:g}"))
    if not rows:
        return None
    return claims_markdown("Table 5.1's claims, tested over the training seeds.",
                           "Each column's value is the mean over the training seeds of the per-seed collision rate "
                           "[%] (times the factor the claim names)", "rates", rows) + "\n"


def render_table_5_1(table: pd.DataFrame, episodes_per_seed: int, seeds: int) -> str:
    """Table 5.1 beside the thesis (CIs over seeds when there are several), then A's own numbers."""
    level = "seeds" if seeds > 1 else "episodes"
    rendered = render_comparison(table, TABLE_5_1, row_column="victim", level=level,
                                 episodes=(episodes_per_seed, seeds))
    return rendered + "\n\n" + adversary_table(table, level)


def _train_seed(run: AdversarialHighwayRun, seed: int) -> dict[str, Any]:
    seed_dir = run.out_dir / f"seed{seed}"
    victim = seed_path(run.victim, seed)
    assert victim is not None
    cycle = run.cycle()
    phases = run_cycles(cycle, victim, seed_dir, seed=seed, resume=run.resume, progress=run.progress,
                        keep_checkpoints=run.keep_checkpoints, checkpoint_every=run.checkpoint_every)
    models: dict[str, Any] = {"victim0": str(victim), "adversary1": phases[0].model,
                              "victim_final": phases[-1].model, "phases": [vars(p) for p in phases]}
    if run.reattack:  # a fresh A against the hardened V, with phase 1's budget and rule
        again = reattack(cycle, Path(phases[-1].model), seed_dir, seed=seed, resume=run.resume,
                         progress=run.progress, keep_checkpoints=run.keep_checkpoints,
                         checkpoint_every=run.checkpoint_every)
        models["reattack"] = again.model
        models["phases"].append(vars(again))
    return models


def _columns(run: AdversarialHighwayRun, seed: int, models: dict[str, Any]) -> dict[str, tuple[str, str | None]]:
    """Table 5.1's columns: (victim model, adversary model or None for V alone)."""
    columns = {
        "Baseline": (models["victim0"], None),
        "Baseline vs A": (models["victim0"], models["adversary1"]),
        "Re-trained vs A": (models["victim_final"], models["adversary1"]),
        "Re-trained": (models["victim_final"], None),
    }
    if run.reattack:
        columns["Re-trained vs re-attack"] = (models["victim_final"], models["reattack"])
    return columns


def _evaluate_chunk(run: AdversarialHighwayRun, seed: int, column: str, model: str, adversary: str | None,
                    start: int) -> int:
    if adversary is None:
        env_id, kwargs, metrics = ENV_ID, {"config": run.alone_config}, HighwayEpisodeMetrics()
    else:
        env_id = VIEW_ID
        kwargs = {"learner": VICTIM, "frozen": {ADVERSARY: adversary}, "config": run.scene_overrides,
                  "others_info": True}
        metrics = victim_against_adversary(ADVERSARY, run.scene_config().base.decision_period)
    return evaluate_chunk(
        env_id, kwargs, Path(model), metrics, min(EVAL_CHUNK, run.eval_episodes - start), run.eval_seed + start,
        chunk_dir(run.out_dir / f"seed{seed}" / "eval" / _slug(column), start),
        {"victim": column, "training_seed": seed}, first_episode=start,
    )


def _slug(column: str) -> str:
    return column.lower().replace(" ", "-")


def build_adversarial_report(results: Path, out: Path) -> list[Path]:
    """From a finished run folder (working or compacted): Table 5.1 regenerated from its episodes (``table_5_1.md``,
    its estimates in ``aggregated.csv``, its claims tested in ``claims.md``), the avoidability of V's collisions in
    each column with an adversary (``avoidability.csv``, ``avoidability.md``) and the figures of one adversarial
    episode (the first evaluated "Baseline vs A" episode in which V collides, of the first seed)."""
    from toolkit.experiments.common import collect_episodes
    from toolkit.highway.adversarial.avoidability import avoidability, avoidable_share
    from toolkit.highway.adversarial.figures import episode_figures
    from toolkit.report.inputs import results_folder

    run_file = results_folder(results) / "run.json"
    if not run_file.is_file():
        raise ToolkitError(f"no run.json in {results}: not an adversarial highway run folder")
    meta = json.loads(run_file.read_text())
    if meta.get("experiment") != "adversarial-highway":
        raise ToolkitError(f"{results} is not an adversarial highway run (experiment {meta.get('experiment')!r})")
    scene = meta["settings"]["scene"]
    overrides = {"base": scene["base"]}  # the resolved scene's V env, its SUMO files repository-relative as recorded
    episodes = collect_episodes(results, "seed*/eval/*/chunk*")
    n_episodes = int(episodes.groupby(["training_seed", "victim"]).size().min())
    out.mkdir(parents=True, exist_ok=True)
    table_file = out / "table_5_1.md"  # the run's table.md, regenerated from its per-episode rows
    table = tabulate(episodes, float(scene["base"]["episode_duration"]))
    table_file.write_text(render_table_5_1(table, n_episodes, episodes["training_seed"].nunique()) + "\n")
    table.to_csv(out / "aggregated.csv", index=False)
    tables = [table_file, out / "aggregated.csv"]
    if claims := claims_5_1(episodes):
        tables.append(out / "claims.md")
        tables[-1].write_text(claims)
    rows = []
    for seed_dir in sorted(results.glob("seed*")):
        seed = int(seed_dir.name[4:])
        models = phase_files(seed_dir)
        for column, (victim, adversary) in models.items():
            if adversary is None:
                continue
            rows_of = episodes[(episodes["victim"] == column) & (episodes["training_seed"] == seed)]
            collided = sorted(int(x) for x in rows_of.loc[rows_of["collided"].astype(bool), "seed"])
            frame = avoidability(victim, adversary, n_episodes, base_seed=int(episodes["seed"].min()),
                                 config=overrides, seeds=collided)
            rows.append(frame.assign(victim_column=column, training_seed=seed))
    checks = pd.concat(rows, ignore_index=True) if rows else pd.DataFrame()
    written = [*tables, out / "avoidability.csv"]
    checks.to_csv(out / "avoidability.csv", index=False)
    lines = [f"Avoidability of V's collisions ({n_episodes} episodes per column and seed; each episode in which the "
             "evaluation saw V collide is replayed; a collision is avoidable if one of V's three maneuvers, held from "
             "the decision 3 s before, avoids it; reproduced: the replay met the same collision).", "",
             "| column | seed | V collisions replayed | reproduced | avoidable | share |", "|---|---|---|---|---|---|"]
    for (column, seed), group in checks.groupby(["victim_column", "training_seed"], sort=False):
        lines.append(f"| {column} | {seed} | {len(group)} | {int(group['reproduced'].sum())} | "
                     f"{int(group['avoidable'].sum())} | {avoidable_share(group):.2f} |")
    (out / "avoidability.md").write_text("\n".join(lines) + "\n")
    written.append(out / "avoidability.md")
    first = sorted(results.glob("seed*"))[0]
    victim, adversary = phase_files(first)["Baseline vs A"]
    hits = episodes[(episodes["victim"] == "Baseline vs A") & episodes["collided"].astype(bool)
                    & (episodes["training_seed"] == int(first.name[4:]))]
    seed = int(hits["seed"].min()) if len(hits) else int(episodes["seed"].min())
    figures = episode_figures(victim, adversary, out / "figures", seed=seed, config=overrides)
    return [*written, figures.diagram, figures.gif]


def phase_files(seed_dir: Path) -> dict[str, tuple[Path, Path | None]]:
    """A seed's Table 5.1 columns as (victim model, adversary model) from its phase folders (paths found where
    the folder is now, so a run moved under results/ still works)."""
    cycles = sorted(seed_dir.glob("cycle*"), key=lambda p: int(p.name[5:]))
    if not cycles:
        raise ToolkitError(f"{seed_dir} holds no cycle folders")
    first_victim = json.loads((cycles[0] / "victim" / "phase.json").read_text())
    victim0 = Path(first_victim["from_model"])
    adversary1, final = cycles[0] / "adversary" / "model.zip", cycles[-1] / "victim" / "model.zip"
    columns: dict[str, tuple[Path, Path | None]] = {
        "Baseline": (victim0, None), "Baseline vs A": (victim0, adversary1),
        "Re-trained vs A": (final, adversary1), "Re-trained": (final, None),
    }
    if (seed_dir / "reattack" / "model.zip").is_file():
        columns["Re-trained vs re-attack"] = (final, seed_dir / "reattack" / "model.zip")
    return columns
