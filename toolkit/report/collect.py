"""Read what :mod:`toolkit.report.sources` names into plain records for the renderers.

Numbers are copied from the committed files as they are (a mean, its interval, the count behind it); nothing
is computed here, so the report can never show a number the results folder does not hold. An absent file makes
its row "not reproduced yet".
"""

from __future__ import annotations

import json
import math
import subprocess
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pandas as pd

from toolkit.errors import ToolkitError
from toolkit.evaluation import read_table
from toolkit.evaluation.thesis import Column
from toolkit.report.sources import Figure, Ours, OursMarkdown, Section, Untestable

NOT_REPRODUCED = "not reproduced yet"
GIT_TIMEOUT_S = 30  # `git ls-files` of a few paths
HOLDS, DOES_NOT_HOLD, INCONCLUSIVE, UNTESTED = "holds", "does not hold", "inconclusive", "untested"
# run.json keys behind each metadata field, first present wins (the experiments name their counts differently).
EPISODE_KEYS = {"eval_episodes_per_seed": "per seed", "eval_episodes_per_seed_and_layout": "per seed and layout",
                "eval_episodes_per_seed_and_column": "per seed and column"}


@dataclass(frozen=True)
class Cell:
    """One thesis column of one of our rows, as the committed file holds it."""

    column: Column
    thesis: float | None
    mean: float | None = None
    low: float | None = None
    high: float | None = None
    over: str = ""  # what the interval is over: "5 seeds (t)", "1000 episodes (wilson)"
    missing: str = ""  # why there is no number of ours


@dataclass(frozen=True)
class Row:
    """One of our rows beside its thesis row (None: ours only)."""

    thesis_row: str | None
    label: str
    run: str
    cells: tuple[Cell, ...]
    reproduced: bool


@dataclass(frozen=True)
class Claim:
    """One claim of the thesis and what a committed test says of it."""

    claim: str
    tested: str = ""
    verdict: str = ""
    mark: str = UNTESTED
    source: str = ""


@dataclass(frozen=True)
class RunInfo:
    """A run folder's metadata from its run.json (None: the run is not there yet)."""

    run: str
    meta: dict[str, Any] | None


@dataclass
class SectionResult:
    """Everything the report shows of one section."""

    section: Section
    rows: list[Row] = field(default_factory=list)
    claims: list[Claim] = field(default_factory=list)
    figures: list[tuple[Figure, bool]] = field(default_factory=list)  # (figure, file present)
    runs: list[RunInfo] = field(default_factory=list)

    @property
    def status(self) -> str:
        done = [r.reproduced for r in self.rows]
        if all(done):
            return "reproduced"
        return "partly reproduced" if any(done) else NOT_REPRODUCED


def collect(results: Path, sections: tuple[Section, ...]) -> list[SectionResult]:
    """Every section of ``sections`` read from the files under ``results``."""
    return [collect_section(results, s) for s in sections]


def collect_section(results: Path, section: Section) -> SectionResult:
    """One section: its rows (thesis rows without one of ours too), its claims, figures and runs."""
    out = SectionResult(section)
    for ours in section.ours:
        out.rows.append(_markdown_row(results, section, ours) if isinstance(ours, OursMarkdown)
                        else _aggregated_row(results, section, ours))
    covered = {o.thesis_row for o in section.ours}
    for label, values in section.table.rows.items():
        if label not in covered:
            cells = tuple(Cell(c, values.get(c.metric), missing=NOT_REPRODUCED) for c in section.table.columns)
            out.rows.append(Row(label, "", "", cells, reproduced=False))
    for test in section.tests:
        out.claims.extend(_tested_claims(results, test))
    out.claims.extend(_untestable(claim) for claim in section.claims)
    tracked = tracked_files(results, [f.path for f in section.figures])
    out.figures = [(f, (results / f.path).is_file() and (tracked is None or f.path in tracked))
                   for f in section.figures]
    runs = dict.fromkeys(o.run for o in section.ours)
    out.runs = [RunInfo(run, _run_json(results / run)) for run in runs]
    return out


def tracked_files(results: Path, paths: list[str]) -> set[str] | None:
    """Those of ``paths`` (relative to ``results``) that git tracks; None outside a git work tree.

    A figure on disk that is not committed would be a broken image in the committed page of a fresh clone, so
    the report leaves it out (``git add`` it first).
    """
    if not paths:
        return set()
    try:
        done = subprocess.run(["git", "-C", str(results), "ls-files", "-z", "--", *paths],
                              capture_output=True, text=True, timeout=GIT_TIMEOUT_S)
    except (OSError, subprocess.TimeoutExpired):
        return None
    if done.returncode != 0:
        return None
    return {p for p in done.stdout.split("\0") if p}


def _aggregated_row(results: Path, section: Section, ours: Ours) -> Row:
    table = section.table
    thesis = table.row(ours.thesis_row) if ours.thesis_row else None
    metrics = ours.metrics if ours.metrics is not None else {c.metric: c.metric for c in table.columns}
    columns = [c for c in table.columns if c.metric in metrics]
    path = results / (ours.estimates or f"{ours.run}/aggregated.csv")
    if not path.is_file():
        cells = tuple(Cell(c, (thesis or {}).get(c.metric), missing=NOT_REPRODUCED) for c in columns)
        return Row(ours.thesis_row, ours.label, ours.run, cells, reproduced=False)
    aggregated = read_table(path)
    for key, value in ours.where.items():
        if key not in aggregated.columns:
            raise ToolkitError(f"{path} has no column {key!r} (toolkit/report/sources.py)")
        aggregated = aggregated[aggregated[key].astype(str) == value]
    cells = tuple(_cell(aggregated, c, metrics[c.metric], (thesis or {}).get(c.metric), ours.level, path)
                  for c in columns)
    return Row(ours.thesis_row, ours.label, ours.run, cells, reproduced=not aggregated.empty)


def _cell(aggregated: pd.DataFrame, column: Column, metric: str, thesis: float | None, level: str,
          path: Path) -> Cell:
    """The committed estimate at ``level``, or at the episodes where that level has no interval (one seed)."""
    rows = aggregated[aggregated["metric"] == metric]
    if rows.empty:
        return Cell(column, thesis, missing=f"no {metric} in the run's aggregated.csv")
    for lvl in dict.fromkeys((level, "episodes")):
        at = rows[rows["level"] == lvl]
        if len(at) > 1:
            raise ToolkitError(f"{path}: several {metric} rows at level {lvl}; narrow `where` in sources.py")
        if at.empty:
            continue
        r = at.iloc[0]
        low, high = _number(r["ci_low"]), _number(r["ci_high"])
        if low is None and lvl != "episodes" and (rows["level"] == "episodes").any():
            continue
        n = r.get("n")
        unit = "seeds" if lvl == "seeds" else "episodes"
        over = f"{int(n)} {unit}" + (f" ({r['method']})" if isinstance(r.get("method"), str) else "") \
            if _number(n) is not None else lvl
        return Cell(column, thesis, _number(r["mean"]), low, high, over)
    return Cell(column, thesis, missing=f"no {metric} at level {level} in the run's aggregated.csv")


def _number(value: Any) -> float | None:
    try:
        number = float(value)
    except (TypeError, ValueError):
        return None
    return None if math.isnan(number) else number


def _markdown_row(results: Path, section: Section, ours: OursMarkdown) -> Row:
    thesis = section.table.row(ours.thesis_row) or {}
    columns = [c for c in section.table.columns if c.metric in ours.metrics]
    path = results / ours.file
    found = None
    if path.is_file() and (results / ours.run).is_dir():
        for table in markdown_tables(path.read_text(encoding="utf-8")):
            found = next((r for r in table if next(iter(r.values()), None) == ours.row), None)
            if found is not None and all(h in found for h in ours.metrics.values()):
                break
            found = None
    if found is None:
        cells = tuple(Cell(c, thesis.get(c.metric), missing=NOT_REPRODUCED) for c in columns)
        return Row(ours.thesis_row, ours.label, ours.run, cells, reproduced=False)
    cells = tuple(Cell(c, thesis.get(c.metric), _number(found[ours.metrics[c.metric]].replace(",", "")),
                       over=ours.ci_note) for c in columns)
    return Row(ours.thesis_row, ours.label, ours.run, cells, reproduced=True)


def markdown_tables(text: str) -> list[list[dict[str, str]]]:
    """Each pipe table of a markdown text as rows keyed by its header cells."""
    tables: list[list[dict[str, str]]] = []
    block: list[list[str]] = []
    for line in [*text.splitlines(), ""]:
        if line.startswith("|"):
            block.append([c.strip() for c in line.strip().strip("|").split("|")])
            continue
        if len(block) >= 2:
            header = block[0]
            tables.append([dict(zip(header, cells, strict=False)) for cells in block[2:]])
        block = []
    return tables


def _tested_claims(results: Path, test: str) -> list[Claim]:
    """The claims a committed verdict table tests, each marked by its verdict."""
    path = results / test
    if not path.is_file():
        return [Claim(f"the claims {test} tests", mark=UNTESTED, verdict=NOT_REPRODUCED, source=test)]
    claims = []
    for table in markdown_tables(path.read_text(encoding="utf-8")):
        for row in table:
            if "claim" not in row or "verdict" not in row:
                continue
            verdict = row["verdict"]
            mark = verdict_mark(verdict)
            tested = " ".join(x for x in (row.get("tested", ""), row.get("metric", "")) if x)
            if row.get("p") not in (None, "", "—"):
                tested += f", p = {row['p']}"
            claims.append(Claim(row["claim"], tested, verdict, mark, test))
    return claims


def verdict_mark(verdict: str) -> str:
    """A committed test's verdict as the report's mark: holds, inconclusive (the test could not be made: too few
    values a side), else does not hold (not significant, a tie or reversed)."""
    if verdict == "holds":
        return HOLDS
    return INCONCLUSIVE if verdict.startswith(INCONCLUSIVE) else DOES_NOT_HOLD


def _untestable(claim: Untestable) -> Claim:
    return Claim(claim.claim, f"no test: {claim.reason}", INCONCLUSIVE, INCONCLUSIVE)


def _run_json(run: Path) -> dict[str, Any] | None:
    path = run / "run.json"
    if not path.is_file():
        return None
    return json.loads(path.read_text(encoding="utf-8"))


def run_summary(meta: dict[str, Any]) -> dict[str, str]:
    """The fields the report shows of a run.json, each as its text (absent ones as '—')."""
    seeds = meta.get("training_seeds")
    steps = meta.get("timesteps_per_seed")
    if steps is not None:
        steps_text = f"{steps:,} per seed"
    elif isinstance(meta.get("phases"), dict):  # adversarial runs: each learner's phases per seed
        steps_text = "; ".join(
            f"seed {seed}: " + ", ".join(f"{p.get('learner')} {p.get('timesteps'):,}" for p in phases)
            for seed, phases in meta["phases"].items()
        )
    else:
        steps_text = "— (evaluation of a loaded model)" if meta.get("recipe") == "loaded" else "—"
    key = next((k for k in EPISODE_KEYS if k in meta), None)
    episodes = meta[key] if key else None
    wall = meta.get("total_wall_time_s")
    return {
        "command": str(meta.get("command", "—")),
        "commit": str(meta.get("git_commit", "—")),
        "finished": str(meta.get("finished_utc", "—")),
        "seeds": ", ".join(map(str, seeds)) if isinstance(seeds, list) else "—",
        "steps": steps_text,
        "evaluation episodes": f"{episodes:,} {EPISODE_KEYS[key]}" if key and isinstance(episodes, int) else "—",
        "wall time": f"{wall:,} s" if wall is not None else "—",
    }
