"""The RAFT report's claims of Tables 5.3-5.5, each tested over the adversaries' training seeds (V alone, one
evaluation of one V0, over its episodes)."""

import pandas as pd

from toolkit.experiments.raft_report import label_rows, raft_claims


def _episodes(adversaries: dict[tuple[str, float], list[tuple[float, float, int]]], v0_success: float,
              n: int = 100) -> pd.DataFrame:
    """V0 alone (static ODD) and V0 against each adversary: ``adversaries[(reward, omega)][k]`` is seed k's
    (V's success rate, the rate of episodes A hit V in, A's steps in the target region per episode)."""
    rows = []
    for (reward, omega), per_seed in adversaries.items():
        for seed, (success, hits, blocks) in enumerate(per_seed):
            run = f"{reward}-omega{omega:g}-seed{seed}"
            for i in range(n):
                common = {"reward": reward, "omega": omega, "run": run, "training_seed": seed, "assist": "off",
                          "seed": 1_000_000 + i, "pair_id": f"{run}/A"}
                rows.append({**common, "column": "Pre-trained", "success": i < round(v0_success * n)})
                rows.append({**common, "column": "Pre-trained vs A", "success": i < round(success * n),
                             "adversary_hit_victim": i < round(hits * n), "adversary_steps_in_region": blocks})
    return pd.DataFrame(rows)


def _verdicts(table: str | None) -> dict[str, str]:
    assert table is not None
    return {cells[1]: cells[7] for cells in (line.split(" | ") for line in table.splitlines()) if len(cells) > 7
            and " > " in cells[1]}


def test_tables_5_3_to_5_5_claims_are_tested_over_the_seeds():
    adversaries = {("baseline", 1.0): [(0.10, 0.80, 12), (0.12, 0.85, 11), (0.08, 0.82, 13)],
                   ("raft", 1.0): [(0.30, 0.60, 1), (0.33, 0.58, 2), (0.31, 0.61, 1)],
                   ("collision", 1.0): [(0.90, 0.02, 8), (0.92, 0.01, 9), (0.91, 0.03, 7)],
                   ("raft", 2.0): [(0.95, 0.01, 0), (0.96, 0.02, 0), (0.94, 0.01, 0)],
                   ("raft", 3.0): [(0.97, 0.70, 0), (0.96, 0.60, 0), (0.95, 0.65, 0)]}
    claims = raft_claims(label_rows(_episodes(adversaries, v0_success=0.97)))
    table_5_3 = _verdicts(claims["5.3"])
    assert table_5_3 == {"Base ODD > Baseline Adversarial, V's assist off": "holds",
                         "Base ODD > Proposed Adversarial, V's assist off": "holds"}
    assert "| 97.00 (100) |" in claims["5.3"]  # V0 alone: one evaluation, its 100 episodes are the values
    table_5_4 = _verdicts(claims["5.4"])
    assert table_5_4["Baseline (-R_V) > Proposed (-R_V + R_rs), V's assist off"] == "holds"
    assert table_5_4["Proposed (-R_V + R_rs) > -R_V + R_r, V's assist off"] == "holds"
    table_5_5 = _verdicts(claims["5.5"])
    assert table_5_5["1 > 2, V's assist off"] == "holds"
    assert table_5_5["1 > 3, V's assist off"] == "opposite direction, not significant"  # ω = 3 hits V again
    assert "| 1.03 |" not in claims["5.5"] and "59.44 vs 1.03" in claims["5.5"]


def test_a_claim_without_its_rows_is_left_out():
    claims = raft_claims(label_rows(_episodes({("raft", 1.0): [(0.3, 0.6, 1), (0.3, 0.6, 1)]}, 0.97)))
    assert set(_verdicts(claims["5.3"]).values()) == {"holds"} and len(_verdicts(claims["5.3"])) == 1
    assert claims["5.4"] is None and claims["5.5"] is None
