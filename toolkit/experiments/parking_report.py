"""Parking figures and tables from run folders: the training success rate with the curriculum's phase switches
(Fig. 4.14), Table 4.13's rows, the success rate broken down by how many parked cars the lot held, what
the collisions were with, and how episodes ended with the brake assist; and, over several runs evaluated on the
same lots, which lots they fail together."""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pandas as pd
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from parking.env import COLLISION_OBJECTS, TERMINATION_REASONS
from toolkit.errors import ToolkitError
from toolkit.evaluation.aggregate import claim_values
from toolkit.evaluation.curves import read_training_log, training_log_file
from toolkit.evaluation.stats import claim_row, claims_markdown, wilson_interval
from toolkit.evaluation.thesis import TABLE_4_13, TABLE_4_13_ROWS
from toolkit.experiments.common import actions_note, run_table_text
from toolkit.experiments.parking import LAYOUTS, collect_parking_episodes, table_4_13_markdown
from toolkit.report.inputs import results_folder
from toolkit.report.sources import FINETUNED_FROM_SEED, FINETUNED_RUN, HEADLINE_RUN, PARKING_SEEDS

WINDOW = 100  # episodes in the rolling success rate, as the curriculum's switch criterion
# Parked cars per episode: §4.2.1 draws 0-20 on perpendicular (§4.3.1: 0-10 skewed, 0-2 parallel).
NPV_BINS = ((0, 5), (6, 10), (11, 15), (16, 20))


def plot_training_success(seed_dir: Path, path: Path) -> Path:
    """Rolling success rate and collision rate over training steps, dashed lines at phase switches."""
    if training_log_file(seed_dir) is None:
        raise ToolkitError(f"no training log in {seed_dir}")
    log = read_training_log(seed_dir)
    fig = Figure(figsize=(8, 3.5), layout="constrained")
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    for column, label in (("success", "success rate"), ("collided", "episodes with a collision")):
        ax.plot(log["timesteps"], log[column].rolling(WINDOW, min_periods=1).mean(), label=label)
    state = seed_dir / "curriculum.json"
    if state.is_file():
        for switch in json.loads(state.read_text())["switches"]:
            ax.axvline(switch["timesteps"], color="tab:blue", linestyle="--", linewidth=1)
            ax.text(switch["timesteps"], 1.02, f"phase {switch['to_phase']}", fontsize="small", ha="center")
    ax.set_xlabel("training steps")
    ax.set_ylabel(f"rate over the last {WINDOW} episodes")
    ax.set_ylim(0, 1.08)
    ax.legend(loc="lower right", fontsize="small")
    fig.savefig(path, dpi=110)
    return path


def success_by_parked_cars(episodes: pd.DataFrame) -> str:
    """Markdown: success and collision rate per evaluation layout and number of parked cars (Wilson 95% CI).

    Episodes recorded before the env reported ``n_npvs`` give an empty string.
    """
    if "n_npvs" not in episodes or episodes["n_npvs"].isna().all():
        return ""
    lines = ["| Environment | parked cars | episodes | success [%] | collision [%] |", "|---|---|---|---|---|"]
    for layout, group in episodes.groupby("layout_eval"):
        for lo, hi in NPV_BINS:
            rows = group[group["n_npvs"].between(lo, hi)]
            if rows.empty:
                continue
            ok = wilson_interval(int(rows["success"].sum()), len(rows))
            crash = 100.0 * rows["collision"].mean()
            lines.append(f"| {layout} | {lo}–{hi} | {len(rows)} | {100 * ok.mean:.1f} "
                         f"[{100 * ok.low:.1f}, {100 * ok.high:.1f}] | {crash:.1f} |")
    return "\n".join(lines)


def collisions_by_object(episodes: pd.DataFrame) -> str:
    """Markdown: per evaluation layout, the share of episodes whose first contact was with each object.

    Episodes recorded before the env reported ``collision_object`` give an empty string.
    """
    if "collision_object" not in episodes or episodes["collision_object"].isna().all():
        return ""
    objects = episodes["collision_object"].fillna("")
    header = " | ".join(f"{name.replace('_', ' ')} [%]" for name in COLLISION_OBJECTS)
    lines = [f"| Environment | episodes | collision [%] | {header} |",
             "|---|---|---|" + "---|" * len(COLLISION_OBJECTS)]
    for layout, group in objects.groupby(episodes["layout_eval"]):
        shares = " | ".join(f"{100 * (group == name).mean():.1f}" for name in COLLISION_OBJECTS)
        lines.append(f"| {layout} | {len(group)} | {100 * (group != '').mean():.1f} | {shares} |")
    return "\n".join(lines)


def outcomes_with_the_brake_assist(episodes: pd.DataFrame) -> str:
    """Markdown: per evaluation layout, how episodes ended and how often the brake assist braked (and, for
    runs recorded with the ``assist_steers`` column, steered: "—" before it existed).

    Only runs evaluated with the assist on (some braked decision recorded) give a table.
    """
    if "assist_brakes" not in episodes or not (episodes["assist_brakes"].fillna(0) > 0).any():
        return ""
    header = " | ".join(f"{reason.replace('_', ' ')} [%]" for reason in TERMINATION_REASONS)
    lines = [f"| Environment | episodes | {header} | braked decisions per episode | in timeouts | "
             "steered decisions per episode |",
             "|---|---|" + "---|" * len(TERMINATION_REASONS) + "---|---|---|"]
    for layout, group in episodes.groupby("layout_eval"):
        reasons = group["termination_reason"]
        shares = " | ".join(f"{100 * (reasons == reason).mean():.1f}" for reason in TERMINATION_REASONS)
        stuck = group.loc[reasons == "timeout", "assist_brakes"]
        steers = group["assist_steers"].dropna() if "assist_steers" in group else pd.Series(dtype=float)
        steered = f"{steers.mean():.1f}" if len(steers) else "—"
        lines.append(f"| {layout} | {len(group)} | {shares} | {group['assist_brakes'].mean():.1f} | "
                     f"{stuck.mean():.1f} | {steered} |")  # nan without timeouts
    return "\n".join(lines)


# Per-run breakdowns of the evaluation episodes, one file each: name, first line, markdown of one run's episodes.
BREAKDOWNS = (
    ("success_by_parked_cars.md", "Success by the number of parked cars in the episode's lot "
     "(95% Wilson CI over episodes).", success_by_parked_cars),
    ("collisions_by_object.md", "What the first contact of each episode was with, as a share of "
     "the episodes: a wall, a car parked in a slot touching the target, another parked car.", collisions_by_object),
    ("outcomes_with_the_brake_assist.md", "How the episodes ended with the brake assist on "
     "(assist.enabled), and how many decisions the assist braked.", outcomes_with_the_brake_assist),
)
ACTIONS = "Actions: the policy's mean (greedy) unless a run says they were sampled."


def run_heading(run: Path) -> str:
    """``## name`` for a breakdown, and a line saying so when the run's evaluation sampled its actions (its
    table.md says it already)."""
    metadata = json.loads((run / "run.json").read_text())
    note = actions_note(metadata.get("deterministic_evaluation", True), metadata.get("sampled_when_held", False),
                        metadata.get("std_scale", 1.0))
    return f"## {run.name}\n\n" + (f"{note}\n\n" if note else "")


def shared_failures(runs: Sequence[Path], layout: str = "perpendicular") -> str:
    """Markdown: how many lots (episode seeds) were failed by k of the runs, beside the count that
    independent failures at each run's own rate would give, and the lots failed by at least half of them.

    Failures that pile up on the same lots far beyond independence are the lots' (hard scenarios), not a
    run's bad luck. The runs must have been evaluated on the same episode seeds.
    """
    if layout not in LAYOUTS:
        raise ToolkitError(f"unknown layout {layout!r}; choose one of {', '.join(LAYOUTS)}")
    if len(runs) < 2:
        raise ToolkitError("shared failures need at least two runs evaluated on the same lots")
    failed = {}
    for run in runs:
        episodes = collect_parking_episodes(run)
        episodes = episodes[episodes["layout_eval"] == layout]
        if episodes.empty:
            raise ToolkitError(f"{run} holds no {layout} evaluation episodes")
        failed[str(run)] = ~episodes.drop_duplicates("seed").set_index("seed")["success"].astype(bool)
    table = pd.DataFrame(failed)
    if table.isna().any().any():
        raise ToolkitError("the runs were not evaluated on the same lots (episode seeds differ)")
    n, lots = table.shape[1], len(table)
    # Poisson-binomial: the distribution of the number of runs failing a lot if each failed independently.
    independent = np.array([1.0])
    for rate in table.mean():
        independent = np.convolve(independent, [1.0 - rate, rate])
    counts = table.sum(axis=1)
    lines = [f"{n} runs, {lots} {layout} lots, {100 * table.values.mean():.1f}% failed on average.", "",
             "| failed by k runs | lots | if independent |", "|---|---|---|"]
    lines += [f"| {k} | {int((counts == k).sum())} | {lots * independent[k]:.1f} |" for k in range(n + 1)]
    hard = counts[counts >= (n + 1) // 2].sort_values(ascending=False, kind="stable")
    share = table.loc[hard.index].values.sum() / max(table.values.sum(), 1)
    listed = ", ".join(f"{seed} ({k})" for seed, k in hard.items())
    lines += ["", f"Lots failed by at least half the runs: {len(hard)}, holding {100 * share:.0f}% of all the "
              f"failures" + (f": {listed}." if listed else ".")]
    return "\n".join(lines)


def build_parking_report(results: Path, out: Path) -> list[Path]:
    """Fig. 4.14 for every trained seed (those not drawn yet: delete one to redraw it), every run's Table 4.13
    rows and its ``BREAKDOWNS``, in ``out``. A folder with nothing of these to write is refused before anything
    is written."""
    figures = []  # (seed folder, figure file)
    tables = []
    sections: dict[str, list[str]] = {name: [] for name, _, _ in BREAKDOWNS}
    for run in sorted(p for p in results_folder(results).iterdir() if (p / "run.json").is_file()):
        for seed_dir in sorted(run.glob("seed*")):
            figure = out / f"fig_4_14_{run.name}_{seed_dir.name}.png"
            if training_log_file(seed_dir) and not figure.is_file():  # a committed log never changes: drawn once
                figures.append((seed_dir, figure))
        if (run / "table.md").is_file():
            tables.append(f"## {run.name}\n\n" + run_table(run))
            episodes, heading = collect_parking_episodes(run), run_heading(run)
            for name, _, breakdown in BREAKDOWNS:
                if text := breakdown(episodes):
                    sections[name].append(f"{heading}{text}\n")
    if not (figures or tables):
        raise ToolkitError(f"no finished parking runs under {results}: no run folder (one holding run.json) with a "
                           "table.md or a training log not drawn yet")
    out.mkdir(parents=True, exist_ok=True)
    written = [plot_training_success(seed_dir, figure) for seed_dir, figure in figures]
    if tables:
        table = out / "table_4_13.md"
        table.write_text("\n".join(tables))
        written.append(table)
    for name, intro, _ in BREAKDOWNS:
        if sections[name]:
            table = out / name
            table.write_text(f"{intro} {ACTIONS}\n\n" + "\n".join(sections[name]))
            written.append(table)
    if claims := table_4_13_claims(results):
        written.append(out / "claims.md")
        written[-1].write_text(claims)
    return written


def run_table(run: Path) -> str:
    """A run's table.md; a CARLA lot's Table 4.13 rows rendered again from its aggregated.csv and run.json, so that
    each agent stands beside the thesis number that describes it however old its table is (a §4.1 scene's as the
    run wrote it)."""
    meta = json.loads((run / "run.json").read_text())
    if meta.get("layout") not in LAYOUTS or not (run / "aggregated.csv").is_file():
        return (run / "table.md").read_text()
    rendered = table_4_13_markdown(pd.read_csv(run / "aggregated.csv"), meta["layout"], meta["recipe"],
                                   len(meta["training_seeds"]), meta["eval_episodes_per_seed_and_layout"])
    return run_table_text(rendered, actions_note(meta.get("deterministic_evaluation", True),
                                                 meta.get("sampled_when_held", False), meta.get("std_scale", 1.0)))


def table_4_13_claims(results: Path) -> str | None:
    """Table 4.13's claims (§4.3.2) from the committed agents (``toolkit.report.sources``' run folders): the
    perpendicular agent's success against the thesis's 97% and on the other layouts, over its training seeds (each
    seed's run folder one value); each fine-tune against the baseline of the seed it started from, over the two
    runs' episodes. None without any of these runs."""
    def success(name: str, layout: str) -> pd.Series | None:
        run = results / name
        if not (run / "aggregated.csv").is_file():
            return None
        episodes = collect_parking_episodes(run)
        return claim_values(episodes[episodes["layout_eval"] == layout], "success")

    def per_seed(suffix: str, layout: str) -> pd.Series | None:
        rates = [s.mean() for seed in PARKING_SEEDS
                 if (s := success(HEADLINE_RUN.format(seed=seed) + suffix, layout)) is not None]
        return pd.Series(rates, dtype=float) if rates else None

    thesis = {layout: TABLE_4_13.rows[row] for layout, row in TABLE_4_13_ROWS.items()}
    baseline = {layout: values["baseline_success_pct"] for layout, values in thesis.items()}
    rows = []
    for label, suffix in (("sampled actions", "-stochastic-eval"), ("greedy", "-eval")):
        if (rates := per_seed(suffix, "perpendicular")) is not None:
            rows.append(claim_row("The baseline parks in 97% of perpendicular episodes.",
                                  f"{label} > the thesis's 97%", "success_pct", rates, baseline["perpendicular"],
                                  f"{baseline['perpendicular']:g}"))
    for layout in ("skewed", "parallel"):
        a, b = per_seed("-eval", "perpendicular"), per_seed("-eval", layout)
        if a is not None and b is not None:
            rows.append(claim_row("The baseline falters on the other layouts (skewed 63%, parallel 2%).",
                                  f"perpendicular > {layout}, greedy", "success_pct", a, b,
                                  f"{baseline['perpendicular']:g} vs {baseline[layout]:g}"))
    for layout in ("skewed", "parallel"):
        tuned = success(FINETUNED_RUN.format(layout=layout), layout)
        start = success(HEADLINE_RUN.format(seed=FINETUNED_FROM_SEED) + "-eval", layout)
        if tuned is not None and start is not None:
            rows.append(claim_row("Fine-tuning on a layout restores it (skewed 99%, parallel 95%).",
                                  f"{layout} fine-tuned > {layout}, seed {FINETUNED_FROM_SEED}'s greedy baseline",
                                  "success_pct", tuned, start,
                                  f"{thesis[layout]['finetuned_success_pct']:g} vs {baseline[layout]:g}"))
    if not rows:
        return None
    return claims_markdown("Table 4.13's claims, tested over the agents' training seeds.",
                           "Each side's value is the mean over the training seeds (a run folder each) of the success "
                           "rate [%], or over one run's episodes", "rates", rows) + "\n"
