"""Shared evaluation layer: record seeded episodes, aggregate them with CIs, compare with the thesis.

Typical use (highway, Table 3.4)::

    from toolkit.evaluation import (TABLE_3_4, HighwayEpisodeMetrics, aggregate, read_episodes,
                                    record_episodes, render_comparison, sb3_policy)
    for row in record_episodes(make_env, sb3_policy(model), HighwayEpisodeMetrics(), 1000,
                               run_dir="runs/eval", constants={"style": "standard", "training_seed": 0}):
        ...
    table = aggregate(read_episodes("runs/eval"), by=["style"], seed_column="training_seed")
    print(render_comparison(table, TABLE_3_4))

Plots (matplotlib) and training-curve loaders (TensorBoard) live in ``toolkit.evaluation.plots`` and
``toolkit.evaluation.curves`` and are not imported here, to keep this import light.
"""

from toolkit.evaluation.aggregate import aggregate, totals
from toolkit.evaluation.episode_log import EPISODES_FILE, EpisodeLog, read_episodes
from toolkit.evaluation.export import EXPORT_FORMATS, export_run, read_table
from toolkit.evaluation.metrics import HIGHWAY_REWARD_COMPONENTS, EpisodeMetrics, HighwayEpisodeMetrics
from toolkit.evaluation.policies import Policy, constant_policy, random_policy, sb3_policy, scripted_policy
from toolkit.evaluation.recorder import record_episodes
from toolkit.evaluation.stats import Interval, t_interval, wilson_interval
from toolkit.evaluation.tables import render_comparison
from toolkit.evaluation.thesis import TABLE_3_1, TABLE_3_4, TABLE_3_5, THESIS_TABLES, ThesisTable

__all__ = [
    "EPISODES_FILE",
    "EXPORT_FORMATS",
    "HIGHWAY_REWARD_COMPONENTS",
    "TABLE_3_1",
    "TABLE_3_4",
    "TABLE_3_5",
    "THESIS_TABLES",
    "EpisodeLog",
    "EpisodeMetrics",
    "HighwayEpisodeMetrics",
    "Interval",
    "Policy",
    "ThesisTable",
    "aggregate",
    "constant_policy",
    "export_run",
    "random_policy",
    "read_episodes",
    "read_table",
    "record_episodes",
    "render_comparison",
    "sb3_policy",
    "scripted_policy",
    "t_interval",
    "totals",
    "wilson_interval",
]
