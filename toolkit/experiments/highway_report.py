"""Assemble the chapter-3 reproduction from run folders: Tables 3.1, 3.4, 3.5, the Fig. 3.5 curves and a
test of the style ordering Table 3.4 shows.

Run folders are the ones ``toolkit highway`` writes by default under ``results/highway``:
``<style>-maneuver`` (from scratch), ``<style>-maneuver-curriculum`` (fine-tuned from standard) and
``standard-low-level`` (the low-level action space of Table 3.1).
"""

from __future__ import annotations

import json
from pathlib import Path

import pandas as pd

from toolkit.errors import ToolkitError
from toolkit.evaluation import TABLE_3_1, TABLE_3_4, TABLE_3_5, render_comparison
from toolkit.evaluation.curves import read_training_log, training_log_file
from toolkit.evaluation.stats import claim_row, claims_markdown
from toolkit.experiments.common import collect_episodes
from toolkit.highway.config import STYLES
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
    scratch = _aggregated(results_folder(results), from_scratch)
    curriculum = _aggregated(results, ["comfort-maneuver-curriculum", "aggressive-maneuver-curriculum"])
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
        standard = _aggregated(results, ["standard-maneuver"])
        both = pd.concat([curriculum, standard]) if standard is not None else curriculum
        written.append(_write(out / "table_3_5.md", render_comparison(both, TABLE_3_5)))
    if table_3_1:
        written.append(_write(out / "table_3_1.md", table_3_1))
    if curves is not None:
        from toolkit.evaluation.plots import plot_training_curves

        curves.to_csv(out / "training_curves.csv", index=False)
        columns = ["episode_length_norm", "reward_high_speed", "reward_right_lane", "reward_collision"]
        written.append(plot_training_curves(curves, out / "fig_3_5_training_curves.png", columns=columns))
    return written


def _aggregated(results: Path, names: list[str]) -> pd.DataFrame | None:
    frames = [pd.read_csv(p) for n in names if (p := results / n / "aggregated.csv").is_file()]
    return pd.concat(frames, ignore_index=True) if frames else None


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


def _write(path: Path, text: str) -> Path:
    path.write_text(text + "\n")
    return path
