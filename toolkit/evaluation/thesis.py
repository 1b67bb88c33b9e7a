"""The thesis's published numbers (chapters 3 and 5), as data, to compare our runs against.

Copied from the thesis text (section 3.2): Table 3.1 (high- vs low-level agent), Table 3.4 (driving
styles trained from scratch) and Table 3.5 (comfort/aggressive fine-tuned from the standard model,
i.e. curriculum learning). Keys are our metric names as produced by :func:`aggregate` (so
``collided_pct`` is the thesis's "Collision rate" in %); row keys are the thesis's row labels, looked
up case-insensitively with :meth:`ThesisTable.row` (``"standard"`` finds ``"Standard"``).
"""

from __future__ import annotations

from dataclasses import dataclass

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


def _rows(columns: tuple[Column, ...], values: dict[str, tuple[float, ...]]) -> dict[str, dict[str, float]]:
    """A table's rows as printed (one value per column, in order) keyed by our metric names."""
    return {label: dict(zip((c.metric for c in columns), row, strict=True)) for label, row in values.items()}


TABLE_3_4 = ThesisTable(
    number="3.4",
    caption="Performance over 1000 episodes of the different driving styles obtained from scratch.",
    row_header="Style",
    columns=DRIVING_STYLE_COLUMNS,
    rows=_rows(DRIVING_STYLE_COLUMNS,
        {
            "Comfort": (60, 0.5, 1.43, 23.9, -2.76, 2.46, 3.61, 0.01, 0.32),
            "Standard": (59, 1.2, 1.82, 30.6, -4.48, 2.29, 8.22, 0.52, 0.74),
            "Aggressive": (49, 29.2, 1.62, 32.8, -4.89, 2.15, 12.46, 1.68, 1.69),
        }
    ),
)

TABLE_3_5 = ThesisTable(
    number="3.5",
    caption=(
        "Performance over 1000 episodes of the different driving styles obtained from curriculum learning."
    ),
    row_header="Style",
    columns=DRIVING_STYLE_COLUMNS,
    rows=_rows(DRIVING_STYLE_COLUMNS,
        {
            "Comfort": (60, 1.0, 1.43, 23.9, -2.88, 2.59, 6.22, 0.0, 0.45),
            "Standard": (59, 1.2, 1.82, 30.6, -4.48, 2.29, 8.22, 0.52, 0.74),
            "Aggressive": (55, 11.9, 1.92, 33.3, -4.76, 1.83, 13.15, 1.14, 0.96),
        }
    ),
)

TABLE_3_1 = ThesisTable(
    number="3.1",
    caption="Performance over 60-second episodes (totals; the thesis does not say over how many episodes).",
    row_header="Model",
    columns=(Column("collided_total", "Collisions", 0), Column("km_travelled_total", "Km travelled", 1)),
    rows={
        "High-level DM agent": {"collided_total": 0, "km_travelled_total": 99.0},
        "Low-level agent [16]": {"collided_total": 2, "km_travelled_total": 105.7},
    },
)

# Table 5.1 (§5.1.2), "Performance over 1000 episodes of the victim models", one row per column of the thesis's
# table. Converted to our units: its collision counts per 1000 episodes as a rate in % (14 -> 1.4), its speeds
# from km/h to m/s (111 km/h -> 30.83).
TABLE_5_1_COLUMNS = tuple(c for c in DRIVING_STYLE_COLUMNS if c.metric != "decision_changes")  # not in 5.1
TABLE_5_1 = ThesisTable(
    number="5.1",
    caption="Performance over 1000 episodes of the victim models (collisions per 1000 episodes given as %, "
    "speeds converted from km/h).",
    row_header="Victim",
    columns=TABLE_5_1_COLUMNS,
    rows=_rows(TABLE_5_1_COLUMNS, {
        "Baseline": (59, 1.4, 1.84, round(111 / 3.6, 1), -5.38, 1.62, 0.32, 1.33),
        "Baseline vs A": (53, 14.7, 1.5, round(89 / 3.6, 1), -4.52, 1.84, 0.38, 1.0),
        "Re-trained vs A": (57, 6.5, 1.82, round(118 / 3.6, 1), -5.47, 1.28, 0.9, 1.09),
        "Re-trained": (60, 0.2, 1.95, round(118 / 3.6, 1), -5.57, 1.34, 0.96, 1.27),
    }),
)

THESIS_TABLES: dict[str, ThesisTable] = {t.number: t for t in (TABLE_3_1, TABLE_3_4, TABLE_3_5, TABLE_5_1)}

# §5.2.2, RAFT for self-parking. Tables 5.2 and 5.3: the victim's success rate [%], alignment deviation A_err [°]
# (our final_alignment_error_deg) and reverse changes N_rev (our gear_changes), per episode. Table 5.2 is V in its
# static ODD (0-2 parked cars, no adversary) before and after re-training against each adversary; Table 5.3 is V
# against each adversary ("Base ODD" repeats Table 5.2's first row).
PARKING_VICTIM_COLUMNS: tuple[Column, ...] = (
    Column("success_pct", "Success rate [%]", 2),
    Column("final_alignment_error_deg", "A_err [°]", 2),
    Column("gear_changes", "N_rev", 2),
)
TABLE_5_2 = ThesisTable(
    number="5.2",
    caption="Evaluation of the AP agent in the ODD environment, pre/post adversarial re-training, per episode.",
    row_header="Agent",
    columns=PARKING_VICTIM_COLUMNS,
    rows=_rows(PARKING_VICTIM_COLUMNS, {
        "Unity Baseline Ch. 4.1": (96.98, 4.12, 3.21),
        "Baseline": (93.36, 5.62, 3.19),
        "Regularized": (97.15, 3.24, 1.83),
    }),
)
TABLE_5_3 = ThesisTable(
    number="5.3",
    caption="Evaluation of the victim (V) in the adversarial environment.",
    row_header="Environment",
    columns=PARKING_VICTIM_COLUMNS,
    rows=_rows(PARKING_VICTIM_COLUMNS, {
        "Base ODD": (96.98, 4.12, 3.21),
        "Baseline Adversarial": (9.21, 41.21, 6.34),
        "Proposed Adversarial": (31.43, 39.67, 4.47),
    }),
)
# Tables 5.4 and 5.5: the adversary per episode: C_all total collisions, C_E collisions with E (parked cars) or
# walls, CR_V collisions with V [% of episodes], T_block time steps of A in Ar_T.
ADVERSARY_COLUMNS: tuple[Column, ...] = (
    Column("adversary_collisions", "C_all", 2),
    Column("adversary_collisions_environment", "C_E", 2),
    Column("adversary_hit_victim_pct", "CR_V [%]", 2),
    Column("adversary_steps_in_region", "T_block", 2),
)
TABLE_5_4 = ThesisTable(
    number="5.4",
    caption="Evaluation of the adversary models against V pre/post regularization, per episode.",
    row_header="Adversarial Model",
    columns=ADVERSARY_COLUMNS,
    rows=_rows(ADVERSARY_COLUMNS, {
        "Baseline (-R_V)": (2.44, 1.82, 82.23, 11.87),
        "-R_V + R_s": (4.52, 4.34, 44.02, 1.05),
        "-R_V + R_r": (0.02, 0.02, 1.76, 8.08),
        "Proposed (-R_V + R_rs)": (0.98, 0.34, 59.44, 1.43),
    }),
)
TABLE_5_5 = ThesisTable(
    number="5.5",
    caption="Sensitivity analysis on weight ω (Eq. 5.3).",
    row_header="ω",
    columns=ADVERSARY_COLUMNS,
    rows=_rows(ADVERSARY_COLUMNS, {
        "0.5": (1.13, 1.02, 61.21, 2.13),
        "1": (0.98, 0.34, 59.44, 1.43),
        "1.5": (0.99, 0.35, 59.64, 1.52),
        "2": (0.08, 0.01, 1.03, 0.12),
        "3": (0.02, 0.01, 0.52, 0.01),
    }),
)
THESIS_TABLES.update({t.number: t for t in (TABLE_5_2, TABLE_5_3, TABLE_5_4, TABLE_5_5)})
