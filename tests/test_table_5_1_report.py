"""Table 5.1's report: its intervals inside each quantity's range over few seeds, its claims tested over the
training seeds, and the committed run holding every pre-registered seed."""

import json
from pathlib import Path

import pandas as pd

from toolkit import reproduce
from toolkit.evaluation import HighwayEpisodeMetrics
from toolkit.evaluation.compact import read_compacted_episodes
from toolkit.experiments.adversarial_highway import COLUMNS, claims_5_1, tabulate
from toolkit.highway.adversarial.metrics import AdversaryEpisodeMetrics

EPISODE_S = 60.0  # the scene's episode cap (HighwayConfig.episode_duration)
COMMITTED = Path(__file__).resolve().parents[1] / "results" / "adversarial" / "table_5_1"
PREREGISTERED_SEEDS = (0, 1, 2)  # docs/findings.md, Table 5.1, "Settings, fixed before the runs"


def episodes(collisions: dict[str, list[int]], n: int = 100) -> pd.DataFrame:
    """Per-episode rows of every Table 5.1 column: column -> its collisions per training seed (out of ``n``);
    a colliding episode is short, so the seeds' lengths are far apart."""
    rows = []
    for column, per_seed in collisions.items():
        for seed, hits in enumerate(per_seed):
            for k in range(n):
                collided = k < hits
                row = {c: 1.0 for c in HighwayEpisodeMetrics().columns}
                row.update(victim=column, training_seed=seed, seed=k, collided=collided,
                           episode_length_s=5.0 if collided else EPISODE_S, avg_decel_mps2=-1.0,
                           left_lane_changes=float(k % 2 * seed))
                if " vs " in column:
                    row.update({c: 1.0 for c in AdversaryEpisodeMetrics().columns},
                               adversary_hit_victim=collided, adversary_npv_collision=False, adversary_overtaken=False)
                rows.append(row)
    frame = pd.DataFrame(rows)  # as the evaluation's files read back: A's flags empty in the columns without A
    flags = [c for c in ("adversary_hit_victim", "adversary_npv_collision", "adversary_overtaken") if c in frame]
    return frame.astype(dict.fromkeys(flags, "boolean"))


def verdicts(table: str) -> dict[str, str]:
    lines = [line.split(" | ") for line in table.splitlines() if line.startswith("| ") and " > " in line]
    return {cells[1]: cells[7] for cells in lines}


def test_two_seeds_far_apart_keep_every_interval_inside_its_range():
    # seed 0 collides in 90 of 100 episodes (5 s each), seed 1 in 5: the old t interval over 2 seeds ran to
    # [-29, 112] s for a 60 s episode
    table = tabulate(episodes({c: [90, 5] for c in COLUMNS}), EPISODE_S)
    seeds = table[table["level"] == "seeds"]
    rates = seeds[seeds["metric"].str.endswith("_pct")]
    assert len(rates) and rates["ci_low"].ge(0).all() and rates["ci_high"].le(100).all()
    assert set(rates["method"]) == {"wilson, seed-clustered"}
    lengths = seeds[seeds["metric"].isin(["episode_length_s", "adversary_time_ahead_s"])]
    assert len(lengths) == len(COLUMNS) + 3 and lengths["ci_low"].ge(0).all() and lengths["ci_high"].le(60).all()
    assert set(seeds.loc[seeds["metric"] == "episode_length_s", "method"]) == {"t, clipped to [0, 60]"}
    changes = seeds[seeds["metric"] == "left_lane_changes"]
    assert changes["ci_low"].ge(0).all()


def test_the_claims_are_tested_over_the_training_seeds():
    three = episodes({"Baseline": [1, 2, 1], "Baseline vs A": [20, 22, 18], "Re-trained vs A": [8, 9, 7],
                      "Re-trained": [3, 4, 2]})
    table = claims_5_1(three)
    found = verdicts(table)
    assert found["Baseline vs A > Baseline"] == "holds"
    assert found["Baseline vs A > 10 × Baseline"] == "same direction, not significant"  # 20% vs 10 x 1.33%
    assert found["Baseline vs A > Re-trained vs A"] == "holds"
    assert found["Baseline > Re-trained"] == "reversed"  # the re-trained victim alone collides more
    assert "| 20.00 (3) | 1.33 (3) |" in table and "14.7 vs 1.4" in table
    one = claims_5_1(episodes({c: [10] for c in COLUMNS[:4]}))
    assert set(verdicts(one).values()) == {"inconclusive: fewer than 2 values a side"}
    assert claims_5_1(episodes({"Baseline": [1, 2]})) is None  # no column to compare it with: no claim tested


def test_the_committed_table_holds_every_preregistered_seed():
    record = json.loads((COMMITTED / "run.json").read_text())
    assert record["training_seeds"] == list(PREREGISTERED_SEEDS)
    assert sorted(record["settings"]["victim_sha256"]) == [str(s) for s in PREREGISTERED_SEEDS]
    assert sorted(record["phases"]) == [str(s) for s in PREREGISTERED_SEEDS]
    per_cell = read_compacted_episodes(COMMITTED).groupby(["training_seed", "victim"]).size()
    assert sorted(per_cell.index.get_level_values("training_seed").unique()) == list(PREREGISTERED_SEEDS)
    assert len(per_cell) == len(PREREGISTERED_SEEDS) * len(COLUMNS)
    assert set(per_cell) == {record["eval_episodes_per_seed_and_column"]}
    report = pd.read_csv(COMMITTED / "report" / "aggregated.csv")  # what REPORT.md's Table 5.1 reads
    assert set(report.loc[report["level"] == "seeds", "n"]) == {len(PREREGISTERED_SEEDS)}
    assert reproduce.VICTIM_SEEDS_5_1 == PREREGISTERED_SEEDS  # toolkit reproduce table-5.1 reruns these seeds
