#!/usr/bin/env bash
# Reproduce thesis chapter 3 (Tables 3.1, 3.4, 3.5, Fig. 3.5) on this toolkit's SUMO highway.
# Each command is resumable: a rerun reuses finished trainings and recorded evaluation episodes.
# Extra arguments (e.g. --n-envs 8 --no-progress) are passed to every training command.
set -euo pipefail
cd "$(dirname "$0")/../.."
seeds=(0 1 2 3 4)
out=results/highway
for style in standard comfort aggressive; do          # Table 3.4: from scratch, 200k steps each, 5 seeds
    toolkit highway --style "$style" --seed "${seeds[@]}" --out "$out/$style-maneuver" "$@"
done
for style in comfort aggressive; do                   # Table 3.5: fine-tuned from standard, 100k steps
    toolkit highway --style "$style" --seed "${seeds[@]}" --out "$out/$style-maneuver-curriculum" \
        --from-model "$out/standard-maneuver/seed{seed}/model.zip" "$@"
done
toolkit highway --style standard --actions low-level --seed 0 --out "$out/standard-low-level" "$@"  # Table 3.1
# The same agents evaluated with actions sampled from their policies (greedy ones are all near collision-free).
for name in standard-maneuver comfort-maneuver aggressive-maneuver comfort-maneuver-curriculum \
            aggressive-maneuver-curriculum; do
    toolkit highway --style "${name%%-*}" --model "$out/$name/seed{seed}/model.zip" --seed "${seeds[@]}" \
        --stochastic --out "$out/stochastic/$name" "$@"
done
# Table 3.4 again with ent_coef 0.01 (thesis §3.2: 0.1), 2026-12-17: standard and aggressive 5 seeds, comfort 3.
for style in standard aggressive comfort; do
    if [ "$style" = comfort ]; then ent_seeds=(0 1 2); else ent_seeds=("${seeds[@]}"); fi
    toolkit highway --style "$style" --seed "${ent_seeds[@]}" --ppo "$out/ppo_ent_coef_0.01.json" \
        --out "$out/ent_coef_0.01/$style-maneuver" "$@"
done
# Table 3.4 and 3.5 in highway-env's traffic (2026-12-18; traffic_column.json): 10 NPVs in a column ahead of the
# ego, 47.5 m apart on random lanes, every lane at 22.5 ± 0.9 m/s (highway-env: U(21, 24)), no keep-right pull,
# the ego starting at 25 m/s (highway-env's).
col=results/highway/column_traffic
for style in standard aggressive comfort; do
    if [ "$style" = comfort ]; then col_seeds=(0 1 2); else col_seeds=("${seeds[@]}"); fi
    toolkit highway --style "$style" --seed "${col_seeds[@]}" --config "$out/traffic_column.json" \
        --out "$col/$style-maneuver" "$@"
done
for style in comfort aggressive; do
    toolkit highway --style "$style" --seed 0 1 2 --config "$out/traffic_column.json" \
        --out "$col/$style-maneuver-curriculum" --from-model "$col/standard-maneuver/seed{seed}/model.zip" "$@"
done
# Tables 3.4 (every style, 5 seeds) and 3.5 (3 seeds) into DIR, with the options that follow (--config, --ppo).
tables_3_4_and_3_5() {
    local dir=$1 style
    shift
    for style in comfort standard aggressive; do
        toolkit highway --style "$style" --seed "${seeds[@]}" --out "$dir/$style-maneuver" "$@"
    done
    for style in comfort aggressive; do
        toolkit highway --style "$style" --seed 0 1 2 --out "$dir/$style-maneuver-curriculum" \
            --from-model "$dir/standard-maneuver/seed{seed}/model.zip" "$@"
    done
}
# In highway-env's traffic (2026-12-18).
cent=results/highway/column_ent_coef_0.01
tables_3_4_and_3_5 "$cent" --config "$out/traffic_column.json" --ppo "$out/ppo_ent_coef_0.01.json" "$@"
# There with overtake's lane changes unchecked, rightmost's still assisted (2026-12-18;
# traffic_column_rightmost_assist.json: ego.lane_change_assist "rightmost").
rma=results/highway/column_rightmost_assist
tables_3_4_and_3_5 "$rma" --config "$out/traffic_column_rightmost_assist.json" --ppo "$out/ppo_ent_coef_0.01.json" "$@"
# The default traffic and PPO with overtake's lane changes unchecked, as the thesis's "lane left" (2026-12-18;
# rightmost_assist.json: ego.lane_change_assist "rightmost").
ra=results/highway/rightmost_assist
tables_3_4_and_3_5 "$ra" --config "$out/rightmost_assist.json" "$@"
toolkit report highway                                              # tables and figures in results/highway/report
toolkit report highway --results "$out/ent_coef_0.01" --out "$out/report/ent_coef_0.01"
toolkit report highway --results "$out/stochastic" --out "$out/report/stochastic"
toolkit report highway --results "$col" --out "$out/report/column_traffic"
toolkit report highway --results "$cent" --out "$out/report/column_ent_coef_0.01"
toolkit report highway --results "$rma" --out "$out/report/column_rightmost_assist"
toolkit report highway --results "$ra" --out "$out/report/rightmost_assist"
