"""The thesis's published numbers (chapters 3 to 5), as data, to compare our runs against.

The values live in one data file beside this module, ``thesis_tables.csv`` (table, row, column = our metric
name, value, a note on any unit conversion), copied from the thesis text: Table 3.1 (high- vs low-level agent),
3.4 (driving styles from scratch), 3.5 (curriculum), 4.3 (the garage), 4.4 and 4.6 (Hybrid A* beside the DRL
agent), 4.7-4.10 (the obstacle levels), 4.13 (parking layouts), 5.1 (adversarial highway) and 5.2-5.5 (RAFT for
parking). Captions, column headers and decimals stay here, next to the metric names they describe. Keys are our
metric names as produced by :func:`aggregate` (so ``collided_pct`` is the thesis's "Collision rate" in %); row keys
are the thesis's row labels, looked up case-insensitively with :meth:`ThesisTable.row` (``"standard"`` finds
``"Standard"``).
"""

from __future__ import annotations

import csv
import io
from dataclasses import dataclass
from importlib import resources

import pandas as pd


@dataclass(frozen=True)
class Column:
    """A thesis table column: our metric name, the thesis header, and how many decimals to print."""

    metric: str
    header: str
    decimals: int


@dataclass(frozen=True)
class ThesisTable:
    """One published table: ``rows[row][metric]`` is the thesis's value."""

    number: str
    caption: str
    row_header: str
    columns: tuple[Column, ...]
    rows: dict[str, dict[str, float]]

    @property
    def metrics(self) -> tuple[str, ...]:
        return tuple(c.metric for c in self.columns)

    def row(self, label: str) -> dict[str, float] | None:
        """The thesis's values for ``label`` (case-insensitive), or None if the thesis has no such row."""
        for key, values in self.rows.items():
            if key.lower() == str(label).lower():
                return values
        return None

    def to_frame(self) -> pd.DataFrame:
        """Rows x metrics, in the thesis's order."""
        return pd.DataFrame.from_dict(self.rows, orient="index")[list(self.metrics)]


DRIVING_STYLE_COLUMNS: tuple[Column, ...] = (
    Column("episode_length_s", "Avg. ep. length [s]", 1),
    Column("collided_pct", "Collision rate [%]", 1),
    Column("km_travelled", "Avg. km travelled", 2),
    Column("avg_speed_mps", "Avg. speed [m/s]", 1),
    Column("avg_decel_mps2", "Avg. decel. [m/s²]", 2),
    Column("avg_accel_mps2", "Avg. acc. [m/s²]", 2),
    Column("decision_changes", "Avg. dec. change", 2),
    Column("left_lane_changes", "Avg. left change", 2),
    Column("right_lane_changes", "Avg. right change", 2),
)
TABLE_5_1_COLUMNS = tuple(c for c in DRIVING_STYLE_COLUMNS if c.metric != "decision_changes")  # not in 5.1
# Tables 5.2 and 5.3: the victim's success rate [%], alignment deviation A_err [°] (our final_alignment_error_deg)
# and reverse changes N_rev (our gear_changes), per episode.
PARKING_VICTIM_COLUMNS: tuple[Column, ...] = (
    Column("success_pct", "Success rate [%]", 2),
    Column("final_alignment_error_deg", "A_err [°]", 2),
    Column("gear_changes", "N_rev", 2),
)
# Tables 5.4 and 5.5: the adversary per episode: C_all total collisions, C_E collisions with E (parked cars) or
# walls, CR_V collisions with V [% of episodes], T_block time steps of A in Ar_T.
ADVERSARY_COLUMNS: tuple[Column, ...] = (
    Column("adversary_collisions", "C_all", 2),
    Column("adversary_collisions_environment", "C_E", 2),
    Column("adversary_hit_victim_pct", "CR_V [%]", 2),
    Column("adversary_steps_in_region", "T_block", 2),
)
# Table 4.13: one success rate [%] in two columns, the perpendicular baseline on each layout and the agents
# fine-tuned on their own layout; these are not aggregate() metrics, so a report maps them to success_pct.
TABLE_4_13_COLUMNS: tuple[Column, ...] = (
    Column("baseline_success_pct", "Baseline model [%]", 1),
    Column("finetuned_success_pct", "Fine-tuned models [%]", 1),
)

DATA_FILE = "thesis_tables.csv"  # beside this module, shipped as package data (pyproject.toml)


def read_thesis_values(text: str | None = None) -> dict[str, dict[str, dict[str, float]]]:
    """``values[table][row][metric]`` from the data file (or ``text`` in its format), rows in file order.

    One line per published cell: ``table,row,column,value,note``. An empty value is a cell the thesis leaves
    blank ("-"); ``note`` says how a value was converted to our units and is not read.
    """
    if text is None:
        text = resources.files(__package__).joinpath(DATA_FILE).read_text(encoding="utf-8")
    reader = csv.DictReader(io.StringIO(text))
    if reader.fieldnames is None or not {"table", "row", "column", "value"} <= set(reader.fieldnames):
        raise ValueError(f"{DATA_FILE}: expected the header table,row,column,value,note")
    values: dict[str, dict[str, dict[str, float]]] = {}
    for line in reader:
        row = values.setdefault(line["table"], {}).setdefault(line["row"], {})
        if line["column"] in row:
            raise ValueError(f"{DATA_FILE}: Table {line['table']}, {line['row']!r}: {line['column']} twice")
        if line["value"].strip():
            row[line["column"]] = float(line["value"])
    return values


_VALUES = read_thesis_values()


def _table(number: str, caption: str, row_header: str, columns: tuple[Column, ...]) -> ThesisTable:
    """Table ``number`` of the data file with this caption and these columns; refuses a cell no column names."""
    if number not in _VALUES:
        raise ValueError(f"{DATA_FILE} has no Table {number}")
    metrics = {c.metric for c in columns}
    for label, row in _VALUES[number].items():
        if unknown := set(row) - metrics:
            raise ValueError(f"{DATA_FILE}: Table {number}, {label!r}: no column for {sorted(unknown)}")
    return ThesisTable(number, caption, row_header, columns, _VALUES[number])


TABLE_3_4 = _table(
    "3.4", "Performance over 1000 episodes of the different driving styles obtained from scratch.",
    "Style", DRIVING_STYLE_COLUMNS,
)
TABLE_3_5 = _table(
    "3.5", "Performance over 1000 episodes of the different driving styles obtained from curriculum learning.",
    "Style", DRIVING_STYLE_COLUMNS,
)
TABLE_3_1 = _table(
    "3.1", "Performance over 60-second episodes (totals; the thesis does not say over how many episodes).",
    "Model", (Column("collided_total", "Collisions", 0), Column("km_travelled_total", "Km travelled", 1)),
)
# §4.1.1's garage, Table 4.3 (100 test episodes, any of the 10 lots): one row per subexperiment, "<No.>: <sensor>,
# <lots in training>".
TABLE_4_3 = _table("4.3", "Testing results of each experiment.", "Subexperiment",
                   (Column("success_pct", "Success rate in test [%]", 0),))
# §4.1.1's random obstacles, Tables 4.7-4.10: the agent trained up to N obstacles tested on 3-6 (1,000 episodes).
OBSTACLE_COLUMNS: tuple[Column, ...] = (
    Column("success_pct", "Goal ratio [%]", 1),
    Column("collision_pct", "Collision ratio [%]", 1),
    Column("timeout_pct", "Timeout ratio [%]", 1),
)
OBSTACLE_TABLES: dict[int, ThesisTable] = {  # obstacles in training -> its table
    n: _table(number, "Testing results obtained using different environmental complexities with the agent trained "
              f"with {n} obstacles.", "Env.", OBSTACLE_COLUMNS)
    for n, number in ((3, "4.7"), (4, "4.8"), (5, "4.9"), (6, "4.10"))
}
# §4.1.1's planner comparisons (Hybrid A*, cells 25 cm in the garage, 0.5 m in the obstacle field): "Time for path
# planning" is the time of a plan, our first plan's mean.
PLANNER_COLUMNS: tuple[Column, ...] = (
    Column("success_pct", "Success rate [%]", 1),
    Column("gear_changes", "Gear inversions per episode", 2),
    Column("first_plan_time_s", "Time for path planning [s]", 3),
)
TABLE_4_4 = _table(
    "4.4", "Comparison of 100 episodes of Hybrid A* PPO and DRL PPO in the Garage environment.",
    "Path planning algorithm", PLANNER_COLUMNS,
)
TABLE_4_6 = _table(
    "4.6", "Comparison of 100 episodes between Hybrid A* and DRL PPO in the Random Obstacles environment at the final "
    "difficulty level.", "Path planning algorithm", (PLANNER_COLUMNS[0], PLANNER_COLUMNS[2]),
)
# Table 4.13 (§4.3.2), "Success rate of the proposed models over 1,000 evaluation episodes".
TABLE_4_13 = _table(
    "4.13", "Success rate of the proposed models over 1,000 evaluation episodes.", "Environment",
    TABLE_4_13_COLUMNS,
)
TABLE_4_13_ROWS = {"perpendicular": "90° Perpendicular Parking", "skewed": "60° Skewed Parking",
                   "parallel": "Parallel Parking"}  # our layout -> its row


def table_4_13_column(trained: str, recipe: str, evaluated: str) -> tuple[float | None, str]:
    """The thesis's Table 4.13 number an agent trained on layout ``trained`` (``recipe``: curriculum from scratch,
    fine-tuned with --from-model, or a loaded model) compares with on layout ``evaluated``, and which it is.

    Its baseline column is the perpendicular agent on every layout, not retrained; its fine-tuned column the
    perpendicular agent fine-tuned on skewed or parallel lots, on its own layout. An agent trained from scratch on
    skewed or parallel lots is neither, nor is a fine-tune off its layout or a loaded agent of unrecorded origin."""
    row = TABLE_4_13.rows[TABLE_4_13_ROWS[evaluated]]
    if trained == "perpendicular":
        return row.get("baseline_success_pct"), "baseline (the perpendicular agent, not retrained)"
    if recipe == "fine-tuned" and evaluated == trained:
        return row.get("finetuned_success_pct"), "fine-tuned (the thesis: from its perpendicular agent)"
    if recipe == "fine-tuned":
        return None, f"fine-tuned on {trained}, evaluated on {evaluated}: no thesis number"
    if recipe == "loaded":
        return None, f"a loaded {trained} agent, how it was trained not recorded: no thesis number"
    return None, f"trained from scratch on {trained}: no thesis number"
# Table 5.1 (§5.1.2), "Performance over 1000 episodes of the victim models", one row per column of the thesis's
# table. Converted to our units (the data file's notes): its collision counts per 1000 episodes as a rate in %
# (14 -> 1.4), its speeds from km/h to m/s (111 km/h -> 30.8).
TABLE_5_1 = _table(
    "5.1", "Performance over 1000 episodes of the victim models (collisions per 1000 episodes given as %, "
    "speeds converted from km/h).", "Victim", TABLE_5_1_COLUMNS,
)
# §5.2.2, RAFT for self-parking. Table 5.2 is V in its static ODD (0-2 parked cars, no adversary) before and after
# re-training against each adversary; Table 5.3 is V against each adversary ("Base ODD" repeats Table 5.2's first
# row); Tables 5.4 and 5.5 the adversary.
TABLE_5_2 = _table(
    "5.2", "Evaluation of the AP agent in the ODD environment, pre/post adversarial re-training, per episode.",
    "Agent", PARKING_VICTIM_COLUMNS,
)
TABLE_5_3 = _table(
    "5.3", "Evaluation of the victim (V) in the adversarial environment.", "Environment", PARKING_VICTIM_COLUMNS,
)
TABLE_5_4 = _table(
    "5.4", "Evaluation of the adversary models against V pre/post regularization, per episode.",
    "Adversarial Model", ADVERSARY_COLUMNS,
)
TABLE_5_5 = _table("5.5", "Sensitivity analysis on weight ω (Eq. 5.3).", "ω", ADVERSARY_COLUMNS)
# The row of Tables 5.2 and 5.3 that is V before any re-training, alone in its static ODD.
V0_ROWS = {TABLE_5_2.number: "Unity Baseline Ch. 4.1", TABLE_5_3.number: "Base ODD"}

# The tables whose columns are aggregate() metrics (``toolkit table --thesis-table``); Table 4.13 is not one.
THESIS_TABLES: dict[str, ThesisTable] = {
    t.number: t for t in (TABLE_3_1, TABLE_3_4, TABLE_3_5, TABLE_5_1, TABLE_5_2, TABLE_5_3, TABLE_5_4, TABLE_5_5)
}
# Every table of the data file, in the thesis's order.
ALL_THESIS_TABLES: tuple[ThesisTable, ...] = (
    TABLE_3_1, TABLE_3_4, TABLE_3_5, TABLE_4_3, TABLE_4_4, TABLE_4_6, *OBSTACLE_TABLES.values(), TABLE_4_13,
    TABLE_5_1, TABLE_5_2, TABLE_5_3, TABLE_5_4, TABLE_5_5,
)
