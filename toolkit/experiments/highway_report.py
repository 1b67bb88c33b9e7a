"""Assemble the chapter-3 reproduction from run folders: Tables 3.1, 3.4, 3.5, the Fig. 3.5 curves, a
test of the style ordering Table 3.4 shows and of Tables 3.1's and 3.5's claims. Every run's episodes are
aggregated again (``aggregated.csv``, a row per run folder), so its intervals respect each quantity's range even
where the run's own table predates that.

Run folders are the ones ``toolkit highway`` writes by default under ``results/highway``:
``<style>-maneuver`` (from scratch), ``<style>-maneuver-curriculum`` (fine-tuned from standard) and
``standard-low-level`` (the low-level action space of Table 3.1).
"""

from __future__ import annotations

import json
from pathlib import Path

import pandas as pd

from toolkit.errors import ToolkitError
from toolkit.evaluation import TABLE_3_1, TABLE_3_4, TABLE_3_5, HighwayEpisodeMetrics, aggregate, render_comparison
from toolkit.evaluation.aggregate import claim_values
from toolkit.evaluation.curves import read_training_log, training_log_file
from toolkit.evaluation.metrics import episode_bounds
from toolkit.evaluation.stats import claim_row, claims_markdown
from toolkit.experiments.common import collect_episodes
from toolkit.highway.config import STYLES, HighwayConfig
from toolkit.report.inputs import results_folder

CURVE_BIN = 8192  # [steps] training episodes are averaged in bins of two thesis rollouts

# The style ordering of Table 3.4 as §3.2.2 reads it: (claim, style expected higher, style expected lower,
# metric). "Comfort ~0 left changes" is tested as fewer than standard's.
STYLE_ORDERING: tuple[tuple[str, str, str, str], ...] = (
    ("comfort slowest", "standard", "comfort", "avg_speed_mps"),
    ("comfort slowest", "aggressive", "comfort", "avg_speed_mps"),
    ("comfort fewest collisions", "standard", "comfort", "collided_pct"),
    ("comfort fewest collisions", "aggressive", "comfort", "collided_pct"),
    ("comfort fewest left changes", "standard", "comfort", "left_lane_changes"),
    ("aggressive fastest", "aggressive", "standard", "avg_speed_mps"),
    ("aggressive most collisions", "aggressive", "standard", "collided_pct"),
    ("aggressive most decision changes", "aggressive", "standard", "decision_changes"),
    ("aggressive most decision changes", "aggressive", "comfort", "decision_changes"),
    ("aggressive most left changes", "aggressive", "standard", "left_lane_changes"),
    ("aggressive most right changes", "aggressive", "standard", "right_lane_changes"),
)


def build_highway_report(results: Path, out: Path) -> list[Path]:
    """Write every table and figure the present run folders allow; returns the files written. A folder holding
    none of them is refused before anything is written."""
    from_scratch = [f"{s}-maneuver" for s in STYLES]
    scratch = aggregated_runs(results_folder(results), from_scratch)
    curriculum = aggregated_runs(results, CURRICULUM)
    table_3_1 = _table_3_1(results)
    curves = training_curves(results, from_scratch)
    if scratch is None and curriculum is None and table_3_1 is None and curves is None:
        raise ToolkitError(f"no finished highway runs under {results}: no <style>-maneuver, "
                           "<style>-maneuver-curriculum or standard-low-level folder with an aggregated.csv "
                           "or a training log")
    out.mkdir(parents=True, exist_ok=True)
    written = []
    if scratch is not None:
        written.append(_write(out / "table_3_4.md", render_comparison(scratch, TABLE_3_4)))
        from toolkit.evaluation.plots import plot_metric_bars

        written.append(plot_metric_bars(scratch, out / "table_3_4_bars.png", thesis=TABLE_3_4))
        ordering = style_ordering(results)
        if ordering:
            written.append(_write(out / "style_ordering.md", ordering))
    if curriculum is not None:
        standard = None if scratch is None else scratch[scratch["run"] == "standard-maneuver"]
        both = pd.concat([curriculum, standard]) if standard is not None and len(standard) else curriculum
        written.append(_write(out / "table_3_5.md", render_comparison(both, TABLE_3_5)))
    estimates = [t for t in (scratch, curriculum) if t is not None]
    if estimates:
        pd.concat(estimates, ignore_index=True).to_csv(out / "aggregated.csv", index=False)
        written.append(out / "aggregated.csv")
    if table_3_1:
        written.append(_write(out / "table_3_1.md", table_3_1))
    for name, claims in (("table_3_1_claims.md", table_3_1_claims(results)),
                         ("table_3_5_claims.md", table_3_5_claims(results))):
        if claims:
            written.append(_write(out / name, claims))
    if curves is not None:
        from toolkit.evaluation.plots import plot_training_curves

        curves.to_csv(out / "training_curves.csv", index=False)
        columns = ["episode_length_norm", "reward_high_speed", "reward_right_lane", "reward_collision"]
        written.append(plot_training_curves(curves, out / "fig_3_5_training_curves.png", columns=columns))
    return written


CURRICULUM = ["comfort-maneuver-curriculum", "aggressive-maneuver-curriculum"]  # Table 3.5's fine-tuned styles


def aggregated_runs(results: Path, names: list[str]) -> pd.DataFrame | None:
    """The finished runs among ``names`` (those with an aggregated.csv) aggregated again from their episodes, a row
    per run folder (``run``), style, metric and level; each episode's length inside the run's own cap."""
    frames = []
    for name in names:
        run = results / name
        if not (run / "aggregated.csv").is_file():
            continue
        overrides = json.loads((run / "run.json").read_text()).get("env_overrides") or {}
        episodes = collect_episodes(run)
        metrics = [c for c in HighwayEpisodeMetrics().columns if c in episodes.columns]
        table = aggregate(episodes, by=["style"], metrics=metrics, seed_column="training_seed",
                          bounds=episode_bounds(HighwayConfig.from_dict(overrides).episode_duration))
        frames.append(table.assign(run=name))
    if not frames:
        return None
    table = pd.concat(frames, ignore_index=True)
    return table[["run", *(c for c in table.columns if c != "run")]]


def training_curves(results: Path, names: list[str]) -> pd.DataFrame | None:
    """Training episodes of every seed, averaged per style in bins of ``CURVE_BIN`` steps (Fig. 3.5)."""
    frames = []
    for name in names:
        for seed_dir in sorted(d for d in (results / name).glob("seed*") if training_log_file(d)):
            df = read_training_log(seed_dir)
            df["style"] = name.split("-")[0]
            frames.append(df)
    if not frames:
        return None
    df = pd.concat(frames, ignore_index=True)
    df["timesteps"] = (df["timesteps"] // CURVE_BIN + 1) * CURVE_BIN
    df["episode_length_norm"] = df["episode_length"] / 60.0  # Fig. 3.5a: normalised to 60 s
    numeric = ["episode_length_norm", "collided", *[c for c in df.columns if c.startswith("reward_")]]
    return df.groupby(["style", "timesteps"], sort=False, as_index=False)[numeric].mean()


def _table_3_1(results: Path) -> str | None:
    """Maneuver-level vs low-level standard agents: collisions, km and steps to collision-free training."""
    rows = []
    for label, name in (("High-level DM agent", "standard-maneuver"), ("Low-level agent", "standard-low-level")):
        run = results / name
        if not (run / "aggregated.csv").is_file():
            continue
        episodes = collect_episodes(run)
        per_seed = episodes.groupby("training_seed").agg(
            episodes=("seed", "size"), collisions=("collided", "sum"), km=("km_travelled", "sum")
        )
        steps = []
        for seed in per_seed.index:
            train = run / f"seed{seed}" / "train.json"
            info = json.loads(train.read_text()) if train.is_file() else {}
            steps.append(info.get("steps_to_collision_free"))
        reached = [s for s in steps if s is not None]
        trained = json.loads((run / "run.json").read_text()).get("timesteps_per_seed")
        rows.append(
            f"| {label} | {len(per_seed)} | {int(per_seed['episodes'].iloc[0])} | "
            f"{per_seed['collisions'].mean():.1f} | {per_seed['km'].mean():.1f} | "
            f"{per_seed['km'].mean() / per_seed['episodes'].mean():.2f} | "
            + (f"{sum(reached) / len(reached):,.0f} ({len(reached)}/{len(steps)} seeds)" if reached else "not reached")
            + f" | {f'{trained:,}' if trained else '— (loaded)'} |"
        )
    if not rows:
        return None
    thesis = TABLE_3_1.rows
    return "\n".join([
        f"Table 3.1: {TABLE_3_1.caption}",
        "",
        "Ours: per training seed, totals over its evaluation episodes (60 s each), then the mean over seeds. "
        "Steps to collision-free: first training step after which 20 consecutive training episodes ended "
        "without a collision (thesis: 70k high-level vs 1.75M low-level).",
        "",
        "| Model | seeds | episodes/seed | collisions | km travelled | km/episode | steps to collision-free | "
        "trained steps |",
        "|---|---|---|---|---|---|---|---|",
        *rows,
        "",
        "| Thesis | collisions | km travelled | steps to collision-free |",
        "|---|---|---|---|",
        f"| High-level DM agent | {thesis['High-level DM agent']['collided_total']:.0f} | "
        f"{thesis['High-level DM agent']['km_travelled_total']} | 70k |",
        f"| Low-level agent [16] | {thesis['Low-level agent [16]']['collided_total']:.0f} | "
        f"{thesis['Low-level agent [16]']['km_travelled_total']} | 1.75M |",
    ])


def seed_means(run: Path) -> pd.DataFrame:
    """One row per training seed: the mean of each episode metric, the collision rate in % as collided_pct."""
    episodes = collect_episodes(run)
    means = episodes.groupby("training_seed").mean(numeric_only=True)
    means["collided_pct"] = 100 * episodes.groupby("training_seed")["collided"].mean()
    return means


def style_ordering(results: Path) -> str | None:
    """Test each claim of ``STYLE_ORDERING`` over training seeds (Welch, one-sided); None without two styles."""
    styles = {s: seed_means(results / f"{s}-maneuver") for s in STYLES
              if (results / f"{s}-maneuver" / "aggregated.csv").is_file()}
    rows = []
    for claim, high, low, metric in STYLE_ORDERING:
        if high not in styles or low not in styles:
            continue
        thesis = TABLE_3_4.row(high)[metric], TABLE_3_4.row(low)[metric]
        rows.append(claim_row(claim, f"{high} > {low}", metric, styles[high][metric], styles[low][metric],
                              f"{thesis[0]} vs {thesis[1]}"))
    if not rows:
        return None
    return claims_markdown("Style ordering of Table 3.4, tested over training seeds.",
                           "Each style's value is the mean over its training seeds of the per-seed means", "means",
                           rows, higher="higher style", lower="lower style")


# Table 3.1's claims (§3.2.2): (claim, the run expected higher, the run expected lower, what is compared).
_LOW_LEVEL, _HIGH_LEVEL = "standard-low-level", "standard-maneuver"
STEPS_TO_COLLISION_FREE = "steps to collision-free training"
CLAIMS_3_1: tuple[tuple[str, str], ...] = (
    ("The high-level agent collides less than the low-level one (0 vs 2) over similar distance.", "collided_pct"),
    ("The high-level agent trains collision-free in far fewer steps (70k vs 1.75M; ours in table_3_1.md).",
     STEPS_TO_COLLISION_FREE),
)


def table_3_1_claims(results: Path) -> str | None:
    """Table 3.1's claims, the low-level agent against the high-level one, over training seeds (a run of one seed:
    its episodes); None without both runs."""
    runs = {name: results / name for name in (_LOW_LEVEL, _HIGH_LEVEL)}
    if not all((run / "aggregated.csv").is_file() for run in runs.values()):
        return None
    thesis = TABLE_3_1.rows
    rows = []
    for text, compared in CLAIMS_3_1:
        if compared == STEPS_TO_COLLISION_FREE:
            low, high = (_steps_to_collision_free(runs[n]) for n in (_LOW_LEVEL, _HIGH_LEVEL))
            rows.append(claim_row(text, f"low-level > high-level, {compared}", "timesteps", low, high,
                                  "1.75M vs 70k"))
            continue
        low, high = (claim_values(collect_episodes(runs[n]), "collided") for n in (_LOW_LEVEL, _HIGH_LEVEL))
        rows.append(claim_row(text, "low-level > high-level", compared, low, high,
                              f"{thesis['Low-level agent [16]']['collided_total']:g} vs "
                              f"{thesis['High-level DM agent']['collided_total']:g} collisions"))
    return claims_markdown("Table 3.1's claims, the low-level against the high-level agent.",
                           "Each side's value is the mean over its training seeds of the per-seed collision rate [%] "
                           "or training steps", "values", rows, higher="low-level", lower="high-level")


def _steps_to_collision_free(run: Path) -> list[float]:
    """Each trained seed's first training step after which 20 training episodes ran without a collision."""
    trains = sorted(run.glob("seed*/train.json"))
    steps = [json.loads(train.read_text()).get("steps_to_collision_free") for train in trains]
    return [float(s) for s in steps if s is not None]


# Table 3.5's claims (§3.2.2): (claim, run expected higher, run expected lower, metric).
CLAIMS_3_5: tuple[tuple[str, str, str, str], ...] = (
    ("The curriculum aggressive agent collides much less than the one from scratch (11.9 vs 29.2%).",
     "aggressive-maneuver", "aggressive-maneuver-curriculum", "collided"),
    ("The curriculum comfort agent collides more and changes decision more often than the one from scratch (1.0 vs "
     "0.5%, 6.22 vs 3.61).", "comfort-maneuver-curriculum", "comfort-maneuver", "collided"),
    ("The curriculum comfort agent collides more and changes decision more often than the one from scratch (1.0 vs "
     "0.5%, 6.22 vs 3.61).", "comfort-maneuver-curriculum", "comfort-maneuver", "decision_changes"),
)


def table_3_5_claims(results: Path) -> str | None:
    """Table 3.5's claims, each curriculum agent against the same style from scratch, over training seeds; None
    where no claim has both its runs."""
    rows = []
    for text, high, low, column in CLAIMS_3_5:
        runs = [results / high, results / low]
        if not all((run / "aggregated.csv").is_file() for run in runs):
            continue
        a, b = (claim_values(collect_episodes(run), column) for run in runs)
        metric = f"{column}_pct" if column == "collided" else column
        style = high.split("-")[0]
        thesis = [(TABLE_3_5 if run.name.endswith("-curriculum") else TABLE_3_4).row(style)[metric] for run in runs]
        rows.append(claim_row(text, f"{_run_label(high)} > {_run_label(low)}", metric, a, b,
                              f"{thesis[0]:g} vs {thesis[1]:g}"))
    if not rows:
        return None
    return claims_markdown("Table 3.5's claims, each curriculum agent against the same style from scratch, tested "
                           "over training seeds.", "Each run's value is the mean over its training seeds of the "
                           "per-seed means (collisions as a rate in %)", "means", rows)


def _run_label(run: str) -> str:
    """``aggressive-maneuver-curriculum`` -> ``aggressive curriculum``, ``aggressive-maneuver`` -> ``aggressive``."""
    return run.replace("-maneuver", "").replace("-", " ")


def _write(path: Path, text: str) -> Path:
    path.write_text(text + "\n")
    return path
