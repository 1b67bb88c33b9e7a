"""Tables 5.2–5.5 from several ``toolkit adversarial parking`` run folders (one per reward variant and ω).

Each run fills only its own variant's rows; the thesis's tables compare variants, so the report gathers the
per-episode rows of every run under one folder, labels each row by the table row it belongs to and renders the
four tables per brake-assist mode. CIs pool the episodes of all training seeds (Wilson for rates, as the issue
asks); ``per_seed.md`` lists every seed's numbers beside them. V's static-ODD episodes before any fine-tune are
the same in every run and seed (one victim, the same lots), so Table 5.2's first row takes them once.
"""

from __future__ import annotations

import json
from collections.abc import Iterable
from pathlib import Path

import pandas as pd

from parking.adversarial.metrics import AdversaryEpisodeMetrics
from toolkit.errors import ToolkitError
from toolkit.evaluation import aggregate, render_comparison
from toolkit.evaluation.aggregate import claim_values
from toolkit.evaluation.stats import claim_row, claims_markdown
from toolkit.evaluation.thesis import TABLE_5_2, TABLE_5_3, TABLE_5_4, TABLE_5_5, V0_ROWS, ThesisTable
from toolkit.experiments.adversarial_parking import (
    ADVERSARIAL_ROWS,
    ADVERSARY_ROWS,
    RETRAINED_ROWS,
    VICTIM_METRICS,
)
from toolkit.experiments.common import collect_episodes, file_sha256
from toolkit.report.inputs import results_folder
from toolkit.report.sources import RAFT_CLAIMS_FILES


def raft_runs(results: Path) -> list[Path]:
    """The adversarial parking run folders directly under ``results`` (or ``results`` itself)."""
    candidates = [results, *sorted(p for p in results_folder(results).iterdir() if p.is_dir())]
    runs = [p for p in candidates if _experiment(p) == "adversarial-parking"]
    if not runs:
        raise ToolkitError(f"no run folder of `toolkit adversarial parking` (its run.json) in {results}")
    return runs


def _experiment(folder: Path) -> str | None:
    meta = folder / "run.json"
    return json.loads(meta.read_text()).get("experiment") if meta.is_file() else None


def gather(runs: list[Path]) -> pd.DataFrame:
    """Every evaluated episode of ``runs``, with the run's folder name in ``run`` and the sha256 of its seed's
    victim V0 and first adversary in ``pair_id``."""
    frames = []
    for run in runs:
        episodes = collect_episodes(run, "seed*/eval/*/chunk*")
        settings = json.loads((run / "run.json").read_text()).get("settings", {})
        victims = settings.get("victim_sha256") or {}
        ids = {seed: f"{victims.get(str(seed), run.name)}/{_adversary_id(run, int(seed), settings)}"
               for seed in episodes["training_seed"].unique()}
        frames.append(episodes.assign(run=run.name, pair_id=episodes["training_seed"].map(ids)))
    return pd.concat(frames, ignore_index=True)


def _adversary_id(run: Path, seed: int, settings: dict) -> str:
    """The sha256 of the seed's cycle-1 adversary: given (``--adversary``, in the run's ``settings``) or trained in
    the run; the run and seed where its file is gone."""
    given = settings.get("adversary_sha256")
    if given:
        return given[str(seed)]
    model = run / f"seed{seed}" / "cycle1" / "adversary" / "model.zip"
    return file_sha256(model) if model.is_file() else f"{run.name}/seed{seed}"


def label_rows(episodes: pd.DataFrame) -> dict[str, pd.DataFrame]:
    """Per thesis table, its episodes with the table row in ``row``."""
    omega = episodes["omega"].astype(float)
    raft1 = (episodes["reward"] == "raft") & (omega == 1.0)
    variant = (episodes["reward"] != "raft") | raft1  # Table 5.4 compares the variants at ω = 1
    static_pre = episodes[episodes["column"] == "Pre-trained"]
    if len(static_pre):  # one run's first seed: every run and seed evaluated the same V0 on the same lots
        static_pre = static_pre[(static_pre["run"] == static_pre["run"].iloc[0])
                                & (static_pre["training_seed"] == static_pre["training_seed"].min())]
    tables: dict[str, pd.DataFrame] = {}
    retrained = episodes[(episodes["column"] == "Re-trained") & variant]
    tables[TABLE_5_2.number] = pd.concat([
        static_pre.assign(row=V0_ROWS[TABLE_5_2.number]),
        retrained.assign(row=retrained["reward"].map(RETRAINED_ROWS)),
    ])
    # V0 against one adversary on the same lots is one set of episodes, however many runs evaluated the pair
    # (--adversary gives several runs the same A): counted once.
    pre = episodes[episodes["column"] == "Pre-trained vs A"].drop_duplicates(["pair_id", "assist", "seed"])
    against = pre[variant.loc[pre.index]]
    again = episodes[(episodes["column"] == "Re-trained vs A") & variant]
    tables[TABLE_5_3.number] = pd.concat([
        static_pre.assign(row=V0_ROWS[TABLE_5_3.number]),
        against.assign(row=against["reward"].map(ADVERSARIAL_ROWS)),
        again.assign(row=again["reward"].map(lambda r: f"Re-trained vs its {ADVERSARY_ROWS[r]} A (ours only)")),
    ])
    tables[TABLE_5_4.number] = against.assign(row=against["reward"].map(ADVERSARY_ROWS))
    sweep = pre[pre["reward"] == "raft"]
    tables[TABLE_5_5.number] = sweep.assign(row=sweep["omega"].astype(float).map(lambda w: f"{w:g}"))
    return tables


def render_report(episodes: pd.DataFrame, tables: dict[str, pd.DataFrame]) -> tuple[str, str, pd.DataFrame]:
    """(the four tables per assist mode, every seed's numbers) as markdown, and the tables' estimates (one row per
    table, assist mode, row and metric: what ``results/REPORT.md`` reads); ``tables``: ``label_rows(episodes)``."""
    metrics = [m for m in (*VICTIM_METRICS, *AdversaryEpisodeMetrics().columns) if m in episodes.columns]
    blocks, seeds, estimates = [], [], []
    for assist in sorted(set(episodes["assist"]), reverse=True):  # "on" first, as the runs' own tables
        blocks.append(f"## V with its brake assist {assist}"
                      + (" (the thesis's victim has none)" if assist == "on" else " (as the thesis's victim)"))
        seeds.append(f"## V with its brake assist {assist}")
        for thesis in (TABLE_5_2, TABLE_5_3, TABLE_5_4, TABLE_5_5):
            rows = tables[thesis.number]
            rows = rows[rows["assist"] == assist]
            if rows.empty:
                continue
            needed = _metrics_of(thesis, metrics)
            table = aggregate(rows, by=["row"], metrics=needed, seed_column="training_seed")
            estimates.append(table.assign(table=thesis.number, assist=assist))
            n = rows.groupby(["row", "training_seed"]).size()
            blocks.append(render_comparison(table, thesis, row_column="row", level="episodes",
                                            episodes=(int(n.min()), int(rows["training_seed"].nunique()))))
            seeds.append(_per_seed(rows, thesis))
    note = ("Pooled over training seeds: every cell's CI is over all its episodes (Wilson for rates); a caption's "
            "seed count is the table's most, per_seed.md says which seeds each row holds. Table 5.2's and 5.3's "
            "first row is V before any fine-tune, evaluated once.")
    pooled = pd.concat(estimates, ignore_index=True) if estimates else pd.DataFrame()
    first = ["table", "assist", "row"]
    pooled = pooled[first + [c for c in pooled.columns if c not in first]] if len(pooled) else pooled
    return "\n\n".join([note, *blocks]) + "\n", "\n\n".join(seeds) + "\n", pooled


# Table 5.2's claim (§5.2.2): "Re-training against the regularized adversary gives a better victim than against
# the baseline adversary" (97.15 against 93.36% success, V alone); tested where both re-trained rows have seeds.
CLAIM_5_2 = "V re-trained against the regularized adversary parks better alone than against the baseline one"


def claims_table(static: pd.DataFrame) -> str | None:
    """Table 5.2's claim per assist mode over the phase-2 seeds (Welch, one-sided, on per-seed success rates), from
    Table 5.2's labelled episodes (``label_rows``); None where there is no re-trained victim of both kinds."""
    high, low = RETRAINED_ROWS["raft"], RETRAINED_ROWS["baseline"]
    rows = []
    for assist in sorted(set(static["assist"]), reverse=True):
        rates = {row: 100 * static[(static["row"] == row) & (static["assist"] == assist)]
                 .groupby("training_seed")["success"].mean() for row in (high, low)}
        a, b = rates[high], rates[low]
        if a.empty or b.empty:
            continue
        rows.append(claim_row(CLAIM_5_2, f"{high} > {low}, V's assist {assist}", "success_pct", a, b,
                              f"{TABLE_5_2.rows[high]['success_pct']} vs {TABLE_5_2.rows[low]['success_pct']}"))
    if not rows:
        return None
    return claims_markdown("Table 5.2's claim, tested over the phase-2 training seeds.",
                           "Each row's value is the mean over its seeds of the per-seed success rate in the static "
                           "ODD", "rates", rows) + "\n"


# Tables 5.3-5.5's claims (§5.2.2): (table, claim, the row expected higher, the row expected lower, the episode column
# compared). "Break V": V parks less against each adversary than alone; "still hits V": more often than the R_r-only
# adversary the thesis calls too conservative (1.76%); "from ω = 2 on": less than the ω = 1 adversary.
_BREAK = "Both adversaries break V (96.98% to 9.21% and 31.43% success)."
_BLOCK = ("The proposed adversary blocks far less than the baseline one (T_block 1.43 vs 11.87) and still hits V in "
          "59.44% of episodes.")
_PASSIVE = "From ω = 2 on the adversary hardly hits V (CR_V 1.03%, 0.52%)."
RAFT_CLAIMS: tuple[tuple[ThesisTable, str, str, str, str], ...] = (
    (TABLE_5_3, _BREAK, V0_ROWS[TABLE_5_3.number], ADVERSARIAL_ROWS["baseline"], "success"),
    (TABLE_5_3, _BREAK, V0_ROWS[TABLE_5_3.number], ADVERSARIAL_ROWS["raft"], "success"),
    (TABLE_5_4, _BLOCK, ADVERSARY_ROWS["baseline"], ADVERSARY_ROWS["raft"], "adversary_steps_in_region"),
    (TABLE_5_4, _BLOCK, ADVERSARY_ROWS["raft"], ADVERSARY_ROWS["collision"], "adversary_hit_victim"),
    (TABLE_5_5, _PASSIVE, "1", "2", "adversary_hit_victim"),
    (TABLE_5_5, _PASSIVE, "1", "3", "adversary_hit_victim"),
)


def raft_claims(tables: dict[str, pd.DataFrame]) -> dict[str, str | None]:
    """Per table of ``RAFT_CLAIMS``, its claims tested per assist mode over the adversaries' training seeds (V alone
    is one evaluation of one V0: over its episodes), from ``label_rows``'s tables; None for a table where no claim
    has both its rows."""
    found: dict[str, list[str]] = {}
    for thesis, text, high, low, column in RAFT_CLAIMS:
        rows = tables[thesis.number]
        found.setdefault(thesis.number, [])
        for assist in sorted(set(rows["assist"]), reverse=True):
            here = rows[rows["assist"] == assist]
            a, b = (here[here["row"] == row] for row in (high, low))
            if a.empty or b.empty:
                continue
            metric = column if column in thesis.metrics else f"{column}_pct"  # a rate: the mean of a bool column
            values = [thesis.rows[r][metric] for r in (high, low)]
            found[thesis.number].append(claim_row(
                text, f"{high} > {low}, V's assist {assist}", metric, claim_values(a, column),
                claim_values(b, column), f"{values[0]:g} vs {values[1]:g}"))
    return {number: None if not rows else claims_markdown(
        f"Table {number}'s claims, tested over the adversaries' training seeds.",
        "Each row's value is the mean over its seeds of the per-seed mean (a rate in %; V alone, one evaluation of "
        "one V0: its episodes)", "means", rows) + "\n" for number, rows in found.items()}


def _per_seed(rows: pd.DataFrame, thesis: ThesisTable) -> str:
    table = aggregate(rows, by=["row", "training_seed"], seed_column=None,
                      metrics=_metrics_of(thesis, rows.columns))
    wide = table.pivot_table(index=["row", "training_seed"], columns="metric", values="mean", sort=False)
    wide = wide[[m for m in thesis.metrics if m in wide.columns]]
    header = "| Row | Seed | " + " | ".join(wide.columns) + " |"
    lines = [f"{thesis.number}, per training seed (means over its episodes)", "", header,
             "|" + "---|" * (len(wide.columns) + 2)]
    for (row, seed), values in wide.iterrows():
        lines.append(f"| {row} | {seed} | " + " | ".join(f"{v:.2f}" for v in values) + " |")
    return "\n".join(lines)


def _metrics_of(thesis: ThesisTable, columns: Iterable[str]) -> list[str]:
    """The per-episode columns behind the table's metrics (a rate ``x_pct`` is the mean of bool ``x``)."""
    return [m for m in columns if m in thesis.metrics or f"{m}_pct" in thesis.metrics]


def build_raft_report(results: Path, out: Path, figures: bool = False) -> list[Path]:
    """Tables 5.2–5.5 (``tables_5_2_to_5_5.md``), every seed's numbers (``per_seed.md``) and, where both re-trained
    rows have seeds, Table 5.2's claim tested (``claims.md``) from the run folders under ``results``; with
    ``figures`` also Fig. 5.5 (``raft_figures``)."""
    runs = raft_runs(results)
    episodes = gather(runs)
    labelled = label_rows(episodes)
    tables, per_seed, pooled = render_report(episodes, labelled)
    out.mkdir(parents=True, exist_ok=True)
    written = [out / "tables_5_2_to_5_5.md", out / "per_seed.md", out / "aggregated.csv", out / "run.json"]
    written[0].write_text(tables)
    written[1].write_text(per_seed)
    pooled.to_csv(written[2], index=False)
    written[3].write_text(json.dumps(report_record(results, out, runs), indent=2) + "\n")
    claims = {TABLE_5_2.number: claims_table(labelled[TABLE_5_2.number]), **raft_claims(labelled)}
    for number, table in claims.items():
        if table is not None:
            written.append(out / RAFT_CLAIMS_FILES[number])
            written[-1].write_text(table)
    if figures:
        written += raft_figures(results, out)
    return written


def report_record(results: Path, out: Path, runs: list[Path]) -> dict[str, object]:
    """The pooled tables' ``run.json``: the command that built them and each run folder they pool (its command,
    commit and seeds), so the report's metadata and ``results/INDEX.md`` trace every pooled number."""
    from toolkit.runinfo import git_commit, utc_now

    folders = {}
    for run in runs:
        meta = json.loads((run / "run.json").read_text())
        folders[run.name] = {k: meta.get(k) for k in ("command", "git_commit", "training_seeds")}
    seeds = sorted({s for f in folders.values() for s in f["training_seeds"] or []})
    return {"command": f"toolkit report raft --results {results} --out {out}", "git_commit": git_commit(),
            "finished_utc": utc_now(), "experiment": "raft-report", "training_seeds": seeds, "runs": folders}


# Fig. 5.5's panels: (a) the baseline adversary (-R_V), (b) RAFT's; the run folders `toolkit adversarial parking`
# writes by default (runs/adversarial/parking/<reward>).
FIGURE_RUNS = {"baseline": "fig_5_5a_baseline", "raft": "fig_5_5b_raft"}
FIGURE_COLUMN = "Pre-trained vs A"  # V0 against A1, the adversary Fig. 5.5 shows


def raft_figures(results: Path, out: Path) -> list[Path]:
    """Fig. 5.5 per run folder ``baseline`` and ``raft`` under ``results``: the first evaluated episode of V0
    against seed 0's first adversary in which V fails (else episode 0), replayed and drawn
    (``parking.adversarial.figures``), V's brake assist as the run's first assist mode ("on" when it has one)."""
    from parking.adversarial.figures import episode_figures

    written: list[Path] = []
    for name, stem in FIGURE_RUNS.items():
        run = results / name
        if _experiment(run) != "adversarial-parking":
            continue
        adversary = run / "seed0" / "cycle1" / "adversary" / "model.zip"
        if not adversary.is_file():
            raise ToolkitError(f"{run} has no seed 0 adversary ({adversary})")
        rows = collect_episodes(run, "seed*/eval/*/chunk*")
        rows = rows[(rows["column"] == FIGURE_COLUMN) & (rows["training_seed"] == 0)]
        if rows.empty:
            raise ToolkitError(f"{run} has no evaluated episode of seed 0's victim against its adversary")
        assist = sorted(set(rows["assist"]), reverse=True)[0]
        rows = rows[rows["assist"] == assist].sort_values("seed")
        parked = rows["success"].eq(True)  # an episode that raised has no success value: a failure too
        episode = rows[~parked].iloc[0] if (~parked).any() else rows.iloc[0]
        settings = json.loads((run / "run.json").read_text())["settings"]
        scene = dict(settings["scene"])
        if assist == "off":  # as toolkit.experiments.adversarial_parking evaluates V without its assist
            scene["victim"] = {**scene["victim"], "assist.enabled": False, "assist.steer_fallback": False}
        victim = _model_file(str(episode["model_id"]), settings["victim_sha256"]["0"])
        written += episode_figures(victim, adversary, scene, int(episode["seed"]),
                                   out, name=stem, expected_success=bool(episode["success"] == True))  # noqa: E712
    if not written:
        raise ToolkitError(f"--figures: no run folder named {' or '.join(FIGURE_RUNS)} under {results}")
    return written


def _model_file(recorded: str, sha256: str) -> Path:
    """The evaluated victim's file: where the evaluation recorded it (relative to where it ran, or to the
    repository), else the committed victim if it is the same model (a committed folder moved since)."""
    from toolkit.experiments.adversarial_parking import COMMITTED_VICTIM
    from toolkit.experiments.rundir import REPO

    for path in (Path(recorded), REPO / recorded, REPO / COMMITTED_VICTIM):
        if path.is_file() and file_sha256(path) == sha256:
            return path
    raise ToolkitError(f"the evaluated victim {recorded} is not there any more (nor a model of its sha256)")
