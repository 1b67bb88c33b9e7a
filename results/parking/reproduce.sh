#!/usr/bin/env bash
# Reproduce the parking runs in results/parking (thesis Table 4.13, Fig. 4.14) with the commands that wrote them.
# Each command resumes: a rerun reuses finished trainings and recorded evaluation episodes.
set -euo pipefail
cd "$(dirname "$0")/../.."
out=results/parking
common=(--observation ego_frame --net 64,64 --no-progress)
# A copy of a finished run, without its run-level tables, for a longer --resume beside the original.
copy_run() {
    if [ ! -d "$2" ]; then
        cp -r "$1" "$2"
        rm -f "$2"/{run.json,table.md,aggregated.csv}
    fi
}
# Perpendicular with the §4.2.1 curriculum, trained in steps of 2M/4M/8M (each a --resume of the last).
for steps in 2000000 4000000 8000000; do
    toolkit parking --layout perpendicular "${common[@]}" --timesteps "$steps" --eval-layouts all \
        --out "$out/perpendicular-egoframe-64x64" --resume
done
# The same agent continued to the issue's 10M-step budget in a copy (the fine-tunes below start from 8M).
copy_run "$out/perpendicular-egoframe-64x64" "$out/perpendicular-egoframe-64x64-10M"
toolkit parking --layout perpendicular "${common[@]}" --timesteps 10000000 --eval-layouts all \
    --out "$out/perpendicular-egoframe-64x64-10M" --resume
base="$out/perpendicular-egoframe-64x64/seed0/model.zip"
# Fine-tuned from it (§4.3.2 ODD expansion), 2M steps each in the final phase.
for layout in skewed parallel; do
    toolkit parking --layout "$layout" "${common[@]}" --from-model "$base" --timesteps 2000000 \
        --out "$out/$layout-finetuned-egoframe-64x64"
done
# Measured alternatives: no early exit by crashing (fine-tuned from the 8M agent), the thesis's observation.
toolkit parking --layout perpendicular "${common[@]}" --from-model "$base" --config "$out/no_early_exit.json" \
    --timesteps 2000000 --eval-layouts all --out "$out/perpendicular-egoframe-64x64-noexit"
toolkit parking --layout perpendicular --observation thesis --net 64,64 --no-progress --timesteps 2000000 \
    --eval-layouts all --out "$out/perpendicular-thesisobs-64x64"
# The same curriculum from scratch with a 10 km/h speed limit (parking-assist speed; design choice) instead of 5 m/s.
toolkit parking --layout perpendicular "${common[@]}" --config "$out/low_speed.json" --timesteps 10000000 \
    --eval-layouts all --out "$out/perpendicular-egoframe-64x64-10kmh" --resume
for layout in skewed parallel; do
    toolkit parking --layout "$layout" "${common[@]}" --config "$out/low_speed.json" --timesteps 2000000 \
        --from-model "$out/perpendicular-egoframe-64x64-10kmh/seed0/model.zip" \
        --out "$out/$layout-finetuned-egoframe-64x64-10kmh"
done
# Two single changes to that 10 km/h recipe (design choices, not the thesis's): a dense clearance penalty
# near obstacles, and contacts with NPVs terminal from phase 2 on.
toolkit parking --layout perpendicular "${common[@]}" --config "$out/low_speed_clearance.json" \
    --timesteps 10000000 --eval-layouts all --out "$out/perpendicular-egoframe-64x64-10kmh-clearance" --resume
toolkit parking --layout perpendicular "${common[@]}" --config "$out/low_speed_terminal_contacts.json" \
    --timesteps 10000000 --eval-layouts all --out "$out/perpendicular-egoframe-64x64-10kmh-terminal" --resume
toolkit parking --layout perpendicular "${common[@]}" --config "$out/low_speed.json" --ppo "$out/ppo_lr_1e-4.json" \
    --timesteps 10000000 --eval-layouts all --out "$out/perpendicular-egoframe-64x64-10kmh-lr1e-4" --resume
for layout in skewed parallel; do  # fine-tuned from the terminal-contact agent (10M), as from the baseline above
    toolkit parking --layout "$layout" "${common[@]}" --config "$out/low_speed.json" --timesteps 2000000 \
        --from-model "$out/perpendicular-egoframe-64x64-10kmh-terminal/seed0/model.zip" \
        --out "$out/$layout-finetuned-egoframe-64x64-10kmh-terminal"
done
# The terminal-contact agent continued from 10M to 16M steps in a copy (trained under runs/, then moved here).
copy_run "$out/perpendicular-egoframe-64x64-10kmh-terminal" "$out/perpendicular-egoframe-64x64-10kmh-terminal-16M"
toolkit parking --layout perpendicular "${common[@]}" --config "$out/low_speed_terminal_contacts.json" \
    --timesteps 16000000 --eval-layouts perpendicular --out "$out/perpendicular-egoframe-64x64-10kmh-terminal-16M" \
    --resume
# Fine-tuned 2M steps on perpendicular from the terminal-contact agent (10M) with a 10x collision penalty, and
# with the thesis's reward but a discount factor of 0.999 (trained under runs/, then moved here).
terminal="$out/perpendicular-egoframe-64x64-10kmh-terminal/seed0/model.zip"
toolkit parking --layout perpendicular "${common[@]}" --config "$out/low_speed_collision10.json" --timesteps 2000000 \
    --from-model "$terminal" --eval-layouts perpendicular --out "$out/perpendicular-finetuned-egoframe-64x64-10kmh-terminal-collision10"
toolkit parking --layout perpendicular "${common[@]}" --config "$out/low_speed.json" --ppo "$out/ppo_gamma_0.999.json" \
    --timesteps 2000000 --from-model "$terminal" --eval-layouts perpendicular \
    --out "$out/perpendicular-finetuned-egoframe-64x64-10kmh-terminal-gamma0999"
# Two single changes to the terminal-contact recipe, from scratch for 4M steps: a 10 m lidar and the ego's
# pose in the lot in the observation (trained under runs/, then moved here).
for variant in lidar10 lot_pose; do
    toolkit parking --layout perpendicular "${common[@]}" --config "$out/low_speed_terminal_$variant.json" \
        --timesteps 4000000 --eval-layouts all --out "$out/perpendicular-egoframe-64x64-10kmh-terminal-${variant/_/-}" \
        --resume
done
# The 10 m lidar agent continued in copies to 6M and to the issue's 10M-step budget, and skewed and parallel
# fine-tuned 1M steps from its 4M and 10M agents (trained under runs/, then moved here).
lidar10="$out/perpendicular-egoframe-64x64-10kmh-terminal-lidar10"
continue_lidar10() {  # SRC DST STEPS EVAL_LAYOUTS
    copy_run "$1" "$2"
    toolkit parking --layout perpendicular "${common[@]}" --config "$out/low_speed_terminal_lidar10.json" \
        --timesteps "$3" --eval-layouts "$4" --out "$2" --resume
}
finetune_lidar10() {  # RUN NAME_SUFFIX
    for layout in skewed parallel; do
        toolkit parking --layout "$layout" "${common[@]}" --config "$out/low_speed_terminal_lidar10.json" \
            --timesteps 1000000 --from-model "$1/seed0/model.zip" \
            --out "$out/$layout-finetuned-egoframe-64x64-10kmh-terminal-$2"
    done
}
continue_lidar10 "$lidar10" "$lidar10-6M" 6000000 perpendicular
finetune_lidar10 "$lidar10" lidar10
continue_lidar10 "$lidar10-6M" "$lidar10-10M" 10000000 all
finetune_lidar10 "$lidar10-10M" lidar10-10M
# Short pilots beside it (trained under runs/, then moved here): a 20 m lidar, and the 10 m lidar recipe on
# training seed 1.
toolkit parking --layout perpendicular "${common[@]}" --config "$out/low_speed_terminal_lidar20.json" \
    --timesteps 2500000 --eval-layouts perpendicular --out "$out/perpendicular-egoframe-64x64-10kmh-terminal-lidar20"
toolkit parking --layout perpendicular "${common[@]}" --config "$out/low_speed_terminal_lidar10.json" \
    --timesteps 2000000 --seed 1 --eval-layouts perpendicular --out "$lidar10-seed1"
# Seed 1 again with a fine copy of the target offset (obs.near_target_m 2.5), then continued to 4M in a copy.
near="$lidar10-near-target-seed1"
toolkit parking --layout perpendicular "${common[@]}" --config "$out/low_speed_terminal_lidar10_near_target.json" \
    --timesteps 2000000 --seed 1 --eval-layouts perpendicular --out "$near"
toolkit parking --layout perpendicular "${common[@]}" --config "$out/low_speed_terminal_lidar10_near_target.json" \
    --timesteps 2000000 --seed 2 --eval-layouts perpendicular --out "${near%seed1}seed2"
copy_run "$near" "$near-4M"
toolkit parking --layout perpendicular "${common[@]}" --config "$out/low_speed_terminal_lidar10_near_target.json" \
    --timesteps 4000000 --seed 1 --eval-layouts perpendicular --out "$near-4M" --resume
# The same recipe with the thesis's 2x512 MLP (§4.2.1) on seeds 1 and 2, 2M steps, each continued to 4M in a copy.
# Their model files (11 MB) are not committed: to redo a run as recorded, delete its folders first (the 2M
# one and its -4M copy); otherwise the committed episode tables are kept and the copies train from scratch.
big="$out/perpendicular-egoframe-512x512-10kmh-terminal-lidar10-near-target"
for seed in 1 2; do
    toolkit parking --layout perpendicular --observation ego_frame --net 512,512 --no-progress \
        --config "$out/low_speed_terminal_lidar10_near_target.json" --timesteps 2000000 --seed "$seed" \
        --eval-layouts perpendicular --out "$big-seed$seed"
    copy_run "$big-seed$seed" "$big-seed$seed-4M"
    toolkit parking --layout perpendicular --observation ego_frame --net 512,512 --no-progress \
        --config "$out/low_speed_terminal_lidar10_near_target.json" --timesteps 4000000 --seed "$seed" \
        --eval-layouts perpendicular --out "$big-seed$seed-4M" --resume
done
# The 10M lidar10 agent evaluated again (same 1000 episodes, same outcomes) to record each spawn's parked cars,
# start distance and clearance, which the first evaluation predates (report/success_by_parked_cars.md).
toolkit parking --layout perpendicular "${common[@]}" --config "$out/low_speed_terminal_lidar10.json" \
    --model "$lidar10-10M/seed0/model.zip" --eval-layouts perpendicular --out "$lidar10-10M-spawns"
# ... and once more for what each first contact was with (report/collisions_by_object.md).
toolkit parking --layout perpendicular "${common[@]}" --config "$out/low_speed_terminal_lidar10.json" \
    --model "$lidar10-10M/seed0/model.zip" --eval-layouts perpendicular --out "$lidar10-10M-objects"
# Fine-tunes in lots of 10-20 (and 15-20) parked cars, phase 3's npv_range in low_speed_terminal_lidar10_dense*.json,
# beside a control in the recipe's 0-20 lots (2026-12-17; trained under runs/, then moved here). A run's own
# evaluation uses its own lots; each dense agent is evaluated again in the standard 0-20 lots (<run>-eval).
# 2M steps from the 10M agent, continued to 4M in a copy; 4M from the 6M agent, which keeps the recipe within
# the 10M-step budget; skewed and parallel fine-tuned 1M steps from the 10M + 2M dense agent.
ft="$out/perpendicular-finetuned-egoframe-64x64-10kmh-terminal-lidar10"
finetune_perpendicular() {  # FROM_RUN CONFIG STEPS OUT [TRAINING_SEED [MORE_OPTIONS...]]
    toolkit parking --layout perpendicular "${common[@]}" --config "$out/$2.json" --timesteps "$3" \
        --from-model "$1/seed0/model.zip" --seed "${5:-0}" --eval-layouts perpendicular --out "$4" --resume "${@:6}"
}
evaluate_in_standard_lots() {  # RUN EVAL_LAYOUTS [TRAINING_SEED [CONFIG]]
    toolkit parking --layout perpendicular "${common[@]}" --config "$out/${4:-low_speed_terminal_lidar10}.json" \
        --model "$1/seed${3:-0}/model.zip" --eval-layouts "$2" --out "$1-eval"
}
finetune_perpendicular "$lidar10-10M" low_speed_terminal_lidar10 2000000 "$ft-10M-control"
finetune_perpendicular "$lidar10-10M" low_speed_terminal_lidar10_dense 2000000 "$ft-10M-dense"
evaluate_in_standard_lots "$ft-10M-dense" all
# The same pair on training seeds 1 and 2 (the fine-tune's own randomness; the same 10M agent to start from).
for seed in 1 2; do
    finetune_perpendicular "$lidar10-10M" low_speed_terminal_lidar10 2000000 "$ft-10M-control-seed$seed" "$seed"
    finetune_perpendicular "$lidar10-10M" low_speed_terminal_lidar10_dense 2000000 "$ft-10M-dense-seed$seed" "$seed"
    evaluate_in_standard_lots "$ft-10M-dense-seed$seed" perpendicular "$seed"
done
copy_run "$ft-10M-dense" "$ft-10M-dense-4M"
finetune_perpendicular "$lidar10-10M" low_speed_terminal_lidar10_dense 4000000 "$ft-10M-dense-4M"
evaluate_in_standard_lots "$ft-10M-dense-4M" perpendicular
for lots in dense dense15; do
    finetune_perpendicular "$lidar10-6M" "low_speed_terminal_lidar10_$lots" 4000000 "$ft-6M-$lots"
    evaluate_in_standard_lots "$ft-6M-$lots" perpendicular
done
for seed in 1 2; do
    finetune_perpendicular "$lidar10-6M" low_speed_terminal_lidar10_dense 4000000 "$ft-6M-dense-seed$seed" "$seed"
    evaluate_in_standard_lots "$ft-6M-dense-seed$seed" perpendicular "$seed"
done
finetune_lidar10 "$ft-10M-dense" lidar10-10M-dense
# 2026-12-17, third session (trained under runs/, then moved here). The learning rate annealed linearly to 0
# over a fine-tune (ppo_anneal_lr.json, CleanRL's anneal_lr): from the 10M + 2M dense agent, and from the 6M agent.
anneal=(--ppo "$out/ppo_anneal_lr.json")
finetune_perpendicular "$ft-10M-dense" low_speed_terminal_lidar10_dense 2000000 "$ft-10M-dense-anneal" 0 "${anneal[@]}"
evaluate_in_standard_lots "$ft-10M-dense-anneal" all
toolkit parking --layout parallel "${common[@]}" --config "$out/low_speed_terminal_lidar10.json" --timesteps 1000000 \
    --from-model "$ft-10M-dense-anneal/seed0/model.zip" \
    --out "$out/parallel-finetuned-egoframe-64x64-10kmh-terminal-lidar10-10M-dense-anneal"
finetune_perpendicular "$lidar10-6M" low_speed_terminal_lidar10_dense 4000000 "$ft-6M-dense-anneal" 0 "${anneal[@]}"
evaluate_in_standard_lots "$ft-6M-dense-anneal" perpendicular
# The dense and heading terms along the free-space path to the target (reward.guidance), reward only.
finetune_perpendicular "$ft-10M-dense" low_speed_terminal_lidar10_dense_path 2000000 "$ft-10M-dense-path"
evaluate_in_standard_lots "$ft-10M-dense-path" perpendicular
# The route in the observation too (obs.path_ahead), from scratch: seed 0 for 10M steps (its 4M and 6M
# checkpoints evaluated on perpendicular), seed 1 for 2M.
path="$lidar10-path"
toolkit parking --layout perpendicular "${common[@]}" --config "$out/low_speed_terminal_lidar10_path.json" \
    --timesteps 10000000 --eval-layouts all --out "$path" --resume
for steps in 4000000 6000000; do
    toolkit parking --layout perpendicular "${common[@]}" --config "$out/low_speed_terminal_lidar10_path.json" \
        --model "$path/seed0/checkpoints/ppo_${steps}_steps.zip" --eval-layouts perpendicular \
        --out "$path-$((steps / 1000000))M-eval"
done
toolkit parking --layout perpendicular "${common[@]}" --config "$out/low_speed_terminal_lidar10_path.json" \
    --timesteps 2000000 --seed 1 --eval-layouts perpendicular --out "$path-seed1"
# Skewed and parallel fine-tuned 1M steps from its 10M agent; its 6M checkpoint + 4M steps in dense lots with the
# annealed learning rate (the 10M-step budget), evaluated again in the standard lots.
for layout in skewed parallel; do
    toolkit parking --layout "$layout" "${common[@]}" --config "$out/low_speed_terminal_lidar10_path.json" \
        --timesteps 1000000 --from-model "$path/seed0/model.zip" \
        --out "$out/$layout-finetuned-egoframe-64x64-10kmh-terminal-lidar10-path"
done
route_model() {  # TRAINING_SEED [STEPS]: the route agent of that seed after 6M steps, or its checkpoint at STEPS
    local steps=${2:-6000000}
    if [ "$1" = 0 ]; then echo "$path/seed0/checkpoints/ppo_${steps}_steps.zip"
    elif [ "$steps" = 6000000 ]; then echo "$path-seed$1-6M/seed$1/model.zip"
    else echo "$path-seed$1-6M/seed$1/checkpoints/ppo_${steps}_steps.zip"; fi
}
finetune_route() {  # TRAINING_SEED CONFIG OUT [PPO [ROUTE_STEPS]]: from route_model at ROUTE_STEPS (default 6M),
    local route_steps=${5:-6000000}  # annealed steps in dense lots up to 10M in all
    toolkit parking --layout perpendicular "${common[@]}" --config "$out/$2.json" --ppo "$out/${4:-ppo_anneal_lr}.json" \
        --timesteps $((10000000 - route_steps)) \
        --from-model "$(route_model "$1" "$route_steps")" --seed "$1" --eval-layouts perpendicular --out "$3" --resume
}
finetune_route 0 low_speed_terminal_lidar10_path_dense "$ft-path-6M-dense-anneal"
evaluate_in_standard_lots "$ft-path-6M-dense-anneal" all 0 low_speed_terminal_lidar10_path
# Skewed and parallel fine-tuned 1M steps from that agent.
for layout in skewed parallel; do
    toolkit parking --layout "$layout" "${common[@]}" --config "$out/low_speed_terminal_lidar10_path.json" \
        --timesteps 1000000 --from-model "$ft-path-6M-dense-anneal/seed0/model.zip" \
        --out "$out/$layout-finetuned-egoframe-64x64-10kmh-terminal-lidar10-path-6M-dense-anneal"
done
# 2026-12-17, fourth session: the 84.8% recipe (route, 6M from scratch + 4M dense annealed) on training seeds 1
# and 2. Seed 1's 6M resumed the 2M run above (its checkpoints copied into the new folder); --resume with no
# checkpoint trains from scratch, so the same command reproduces it.
train_route_6m() {  # TRAINING_SEED: the route agent from scratch, 6M steps (route_model's model for that seed)
    toolkit parking --layout perpendicular "${common[@]}" --config "$out/low_speed_terminal_lidar10_path.json" \
        --timesteps 6000000 --seed "$1" --eval-layouts perpendicular --out "$path-seed$1-6M" --resume
}
for seed in 1 2; do
    train_route_6m "$seed"
    finetune_route "$seed" low_speed_terminal_lidar10_path_dense "$ft-path-6M-dense-anneal-seed$seed"
    evaluate_in_standard_lots "$ft-path-6M-dense-anneal-seed$seed" all "$seed" low_speed_terminal_lidar10_path
done
# 2026-12-17, fifth session: the same 4M dense annealed fine-tune on seeds 0 and 2, the route kept to the aisles
# round one-slot gaps (reward.guidance_narrow_weight 20), evaluated in the standard lots with the same route.
for seed in 0 2; do
    finetune_route "$seed" low_speed_terminal_lidar10_path_narrow_dense "$ft-path-narrow-6M-dense-anneal-seed$seed"
    evaluate_in_standard_lots "$ft-path-narrow-6M-dense-anneal-seed$seed" all "$seed" low_speed_terminal_lidar10_path_narrow
done
# 2026-12-17, sixth session (trained under runs/, then moved here): the brake assist (assist.enabled). First the
# route agents of seeds 0 and 2 (84.8%, 77.9%) evaluated with it, without retraining; then their recipe's 4M dense
# annealed fine-tune with it on, from the same 6M checkpoints, evaluated in the standard lots with it on.
for seed in 0 2; do
    run="$ft-path-6M-dense-anneal"; [ "$seed" = 0 ] || run="$run-seed$seed"
    toolkit parking --layout perpendicular "${common[@]}" --config "$out/low_speed_terminal_lidar10_path_assist.json" \
        --model "$run/seed$seed/model.zip" --eval-layouts perpendicular --out "$run-assist-eval"
    finetune_route "$seed" low_speed_terminal_lidar10_path_dense_assist "$ft-path-assist-6M-dense-anneal-seed$seed"
    evaluate_in_standard_lots "$ft-path-assist-6M-dense-anneal-seed$seed" all "$seed" low_speed_terminal_lidar10_path_assist
done
# The seed-0 fine-tune once more with each braked decision charged 0.1 (assist.brake_penalty).
finetune_route 0 low_speed_terminal_lidar10_path_dense_assist_penalty "$ft-path-assist-penalty-6M-dense-anneal-seed0"
evaluate_in_standard_lots "$ft-path-assist-penalty-6M-dense-anneal-seed0" all 0 low_speed_terminal_lidar10_path_assist
# 2026-12-17, seventh session (trained under runs/, then moved here): the agent held by the assist stands still,
# its frames repeat and the deterministic policy repeats the braked action to the timeout. obs.assist_hold observes
# the hold; the fine-tune starts from the same 6M checkpoint widened to the two new inputs (zero weights), with the
# brake penalty; then with an entropy bonus of 0.01 (ppo_anneal_lr_ent.json) that keeps the policy exploring (its
# spread fell from 0.24-0.31 to 0.06-0.16 over the penalty run), with and without the hold inputs, and on seed 2.
# Each: TRAINING_SEED RUN_NAME TRAINING_CONFIG PPO (evaluated with the training config less "dense_" and "_penalty").
# 2026-12-17, eighth session (trained under runs/, then moved here), in the same loop: the bonus of 0.01 without the
# hold inputs on seed 2, and a bonus of 0.02 (ppo_anneal_lr_ent02.json) on seeds 0, 1 and 2.
eighth_session=("2 penalty-ent low_speed_terminal_lidar10_path_dense_assist_penalty ppo_anneal_lr_ent"
                "0 penalty-ent02 low_speed_terminal_lidar10_path_dense_assist_penalty ppo_anneal_lr_ent02"
                "1 penalty-ent02 low_speed_terminal_lidar10_path_dense_assist_penalty ppo_anneal_lr_ent02"
                "2 penalty-ent02 low_speed_terminal_lidar10_path_dense_assist_penalty ppo_anneal_lr_ent02")
# 2026-12-17, ninth session (trained under runs/, then moved here), in the same loop: the bonus-0.02 recipe end to end
# on a fourth training seed, 3 (its route agent trained from scratch first), and a bonus of 0.03
# (ppo_anneal_lr_ent03.json) on seeds 0 and 1.
train_route_6m 3
ninth_session=("3 penalty-ent02 low_speed_terminal_lidar10_path_dense_assist_penalty ppo_anneal_lr_ent02"
               "0 penalty-ent03 low_speed_terminal_lidar10_path_dense_assist_penalty ppo_anneal_lr_ent03"
               "1 penalty-ent03 low_speed_terminal_lidar10_path_dense_assist_penalty ppo_anneal_lr_ent03")
for spec in "0 hold-penalty low_speed_terminal_lidar10_path_dense_assist_hold_penalty ppo_anneal_lr" \
            "0 hold-penalty-ent low_speed_terminal_lidar10_path_dense_assist_hold_penalty ppo_anneal_lr_ent" \
            "0 penalty-ent low_speed_terminal_lidar10_path_dense_assist_penalty ppo_anneal_lr_ent" \
            "2 hold-penalty-ent low_speed_terminal_lidar10_path_dense_assist_hold_penalty ppo_anneal_lr_ent" \
            "${eighth_session[@]}" "${ninth_session[@]}"; do
    read -r seed name config ppo <<< "$spec"
    run="$ft-path-assist-$name-6M-dense-anneal-seed$seed"
    finetune_route "$seed" "$config" "$run" "$ppo"
    eval_config=${config/dense_/}
    evaluate_in_standard_lots "$run" all "$seed" "${eval_config%_penalty}"
done
evaluate_sampled() {  # RUN TRAINING_SEED CONFIG [NAME [OPTIONS...]]: on perpendicular, sampled (OPTIONS: --stochastic)
    local options=("${@:5}")
    [ ${#options[@]} -gt 0 ] || options=(--stochastic)
    toolkit parking --layout perpendicular "${common[@]}" --config "$out/$3.json" --model "$1/seed$2/model.zip" \
        --eval-layouts perpendicular "${options[@]}" --out "$1-${4:-stochastic}-eval"
}
# The unassisted 84.8% recipe (the same 6M checkpoints + 4M dense annealed) with the bonus of 0.02, seeds 0 and 2,
# evaluated in the standard lots, greedy on all layouts and sampled (--stochastic) on perpendicular.
for seed in 0 2; do
    run="$ft-path-ent02-6M-dense-anneal-seed$seed"
    finetune_route "$seed" low_speed_terminal_lidar10_path_dense "$run" ppo_anneal_lr_ent02
    evaluate_in_standard_lots "$run" all "$seed" low_speed_terminal_lidar10_path
    evaluate_sampled "$run" "$seed" low_speed_terminal_lidar10_path
done
# The seventh session's penalty agent (no bonus) and every agent fine-tuned with a bonus, evaluated on perpendicular
# once more with its actions sampled from the policy (--stochastic) instead of the policy's mean: the spread the bonus
# keeps lets a held car try another action.
for spec in "0 penalty assist" "0 hold-penalty-ent assist_hold" "2 hold-penalty-ent assist_hold" "0 penalty-ent assist" \
            "2 penalty-ent assist" "0 penalty-ent02 assist" "1 penalty-ent02 assist" "2 penalty-ent02 assist" \
            "3 penalty-ent02 assist" "0 penalty-ent03 assist" "1 penalty-ent03 assist"; do
    read -r seed name assist <<< "$spec"
    run="$ft-path-assist-$name-6M-dense-anneal-seed$seed"
    evaluate_sampled "$run" "$seed" "low_speed_terminal_lidar10_path_$assist"
done
# Ninth session: the four bonus-0.02 agents sampled once more, the sampling now seeded by each episode's seed (f90376d).
for seed in 0 1 2 3; do
    evaluate_sampled "$ft-path-assist-penalty-ent02-6M-dense-anneal-seed$seed" "$seed" \
        low_speed_terminal_lidar10_path_assist stochastic-seeded
done
# Tenth session: the same four agents with their most likely action, sampled only on a decision after one the brake
# assist held (--stochastic-when-held): the greedy agents' caution, and a way out of a hold.
for seed in 0 1 2 3; do
    evaluate_sampled "$ft-path-assist-penalty-ent02-6M-dense-anneal-seed$seed" "$seed" \
        low_speed_terminal_lidar10_path_assist stochastic-when-held --stochastic-when-held
done
# A shorter route stage and a longer fine-tune in the same 10M steps: the route agents' training success is flat
# from about 4M steps on (74-76%), the fine-tune's was still rising at its end. 6M annealed fine-tune steps from the
# route agents' 4M checkpoints, training seeds 0, 3 and 2 (seed 1's 4M checkpoint was not kept), bonus 0.02.
for seed in 0 3 2; do
    run="$ft-path-assist-penalty-ent02-4M-dense-anneal-6M-seed$seed"
    finetune_route "$seed" low_speed_terminal_lidar10_path_dense_assist_penalty "$run" ppo_anneal_lr_ent02 4000000
    evaluate_in_standard_lots "$run" all "$seed" low_speed_terminal_lidar10_path_assist
    evaluate_sampled "$run" "$seed" low_speed_terminal_lidar10_path_assist
    evaluate_sampled "$run" "$seed" low_speed_terminal_lidar10_path_assist stochastic-validation --stochastic \
        --eval-seed 2000000  # beside the 6M + 4M agents' std1 validation runs below: other lots, the same draw
done
# The recipe's 4M fine-tune from the 6M route agents, replaying the seeds of failed episodes in a quarter of the
# episodes (replay.failed_probability 0.25, parking.replay), training seed 0 (seed 3's run was stopped at the start
# to free its core for the 4M + 6M run of seed 2).
for seed in 0; do
    run="$ft-path-assist-penalty-ent02-replay-6M-dense-anneal-seed$seed"
    finetune_route "$seed" low_speed_terminal_lidar10_path_dense_assist_penalty_replay "$run" ppo_anneal_lr_ent02
    evaluate_in_standard_lots "$run" all "$seed" low_speed_terminal_lidar10_path_assist
    evaluate_sampled "$run" "$seed" low_speed_terminal_lidar10_path_assist
done
# The samples' spread (--std-scale), tried on other lots than the standard ones: 1000 validation episodes from seed
# 2000000 per agent and scale. No scale beat the policy's own (1) beyond the noise, so none was taken to the standard lots.
for scale in 0.5 0.75 1 1.5; do
    for seed in 0 1 2 3; do
        evaluate_sampled "$ft-path-assist-penalty-ent02-6M-dense-anneal-seed$seed" "$seed" \
            low_speed_terminal_lidar10_path_assist "stochastic-std$scale-validation" --stochastic --std-scale "$scale" \
            --eval-seed 2000000
    done
done
# Eleventh session: the bonus-0.02 fine-tune with the policy's spread capped at σ = 1 (ppo_anneal_lr_ent02_std1.json,
# PPOConfig.log_std_max 0): the free σ of the clipped throttle grew to 2.5-3.8 (6M + 4M) and 10-24 (4M + 6M). From the
# 6M route agents of training seeds 1, 2 and 3 (seed 0's 6M checkpoint is not committed).
for seed in 1 2 3; do
    run="$ft-path-assist-penalty-ent02-std1-6M-dense-anneal-seed$seed"
    finetune_route "$seed" low_speed_terminal_lidar10_path_dense_assist_penalty "$run" ppo_anneal_lr_ent02_std1
    evaluate_in_standard_lots "$run" all "$seed" low_speed_terminal_lidar10_path_assist
    evaluate_sampled "$run" "$seed" low_speed_terminal_lidar10_path_assist
done
# The same with σ capped at 0.5 (log_std_max = ln 0.5, ppo_anneal_lr_ent02_std05.json), training seed 1; the agents of
# both caps also sampled on the validation lots.
run="$ft-path-assist-penalty-ent02-std05-6M-dense-anneal-seed1"
finetune_route 1 low_speed_terminal_lidar10_path_dense_assist_penalty "$run" ppo_anneal_lr_ent02_std05
evaluate_sampled "$run" 1 low_speed_terminal_lidar10_path_assist
for spec in "std1 1" "std05 1" "std1 2" "std1 3"; do
    read -r cap seed <<< "$spec"
    evaluate_sampled "$ft-path-assist-penalty-ent02-$cap-6M-dense-anneal-seed$seed" "$seed" \
        low_speed_terminal_lidar10_path_assist stochastic-validation --stochastic --eval-seed 2000000
done
# Beyond the 10M-step budget: the σ ≤ 1 agent of seed 1 fine-tuned 2M steps more the same way (its own annealed
# schedule, from its 10M model), sampled on the standard and the validation lots.
run="$ft-path-assist-penalty-ent02-std1-6M-dense-anneal-seed1-plus2M"
toolkit parking --layout perpendicular "${common[@]}" --config "$out/low_speed_terminal_lidar10_path_dense_assist_penalty.json" \
    --ppo "$out/ppo_anneal_lr_ent02_std1.json" --timesteps 2000000 --seed 1 --eval-layouts perpendicular --resume \
    --from-model "$ft-path-assist-penalty-ent02-std1-6M-dense-anneal-seed1/seed1/model.zip" --out "$run"
evaluate_sampled "$run" 1 low_speed_terminal_lidar10_path_assist
evaluate_sampled "$run" 1 low_speed_terminal_lidar10_path_assist stochastic-validation --stochastic --eval-seed 2000000
# The lots the sampled agents fail together: the four 6M + 4M (seeded draw), three 4M + 6M and three σ ≤ 1 agents.
toolkit failures "$ft"-path-assist-penalty-ent02-6M-dense-anneal-seed{0,1,2,3}-stochastic-seeded-eval \
    "$ft"-path-assist-penalty-ent02-4M-dense-anneal-6M-seed{0,3,2}-stochastic-eval \
    "$ft"-path-assist-penalty-ent02-std1-6M-dense-anneal-seed{1,2,3}-stochastic-eval > "$out/report/shared_failures_sampled.md"
# Twelfth session: the assist steers before it brakes (assist.steer_fallback: the same pedals and gear with the
# nearest steering of STEER_FALLBACKS that the check lets through; it brakes only when none does). The σ ≤ 1 agents
# (trained with the braking assist) evaluated with it, not retrained, sampled on the standard and validation lots.
for seed in 1 2 3; do
    run="$ft-path-assist-penalty-ent02-std1-6M-dense-anneal-seed$seed"
    evaluate_sampled "$run" "$seed" low_speed_terminal_lidar10_path_assist_steer stochastic-steer
    evaluate_sampled "$run" "$seed" low_speed_terminal_lidar10_path_assist_steer stochastic-steer-validation \
        --stochastic --eval-seed 2000000
done
# ... and greedy (the most likely action), on the standard lots.
for seed in 1 2 3; do
    run="$ft-path-assist-penalty-ent02-std1-6M-dense-anneal-seed$seed"
    toolkit parking --layout perpendicular "${common[@]}" --config "$out/low_speed_terminal_lidar10_path_assist_steer.json" \
        --model "$run/seed$seed/model.zip" --eval-layouts perpendicular --out "$run-steer-eval"
done
# The free-σ bonus-0.02 agents (6M + 4M, seeds 0-3; 4M + 6M, seeds 0, 3, 2) the same way, on the standard lots.
for spec in "6M-dense-anneal 0" "6M-dense-anneal 1" "6M-dense-anneal 2" "6M-dense-anneal 3" \
        "4M-dense-anneal-6M 0" "4M-dense-anneal-6M 3" "4M-dense-anneal-6M 2"; do
    read -r kind seed <<< "$spec"
    evaluate_sampled "$ft-path-assist-penalty-ent02-$kind-seed$seed" "$seed" low_speed_terminal_lidar10_path_assist_steer \
        stochastic-steer
done
# The σ ≤ 1 fine-tune trained with the steering assist, from the same 6M route agents.
for seed in 1 2 3; do
    run="$ft-path-assist-steer-penalty-ent02-std1-6M-dense-anneal-seed$seed"
    finetune_route "$seed" low_speed_terminal_lidar10_path_dense_assist_penalty_steer "$run" ppo_anneal_lr_ent02_std1
    evaluate_in_standard_lots "$run" all "$seed" low_speed_terminal_lidar10_path_assist_steer
    evaluate_sampled "$run" "$seed" low_speed_terminal_lidar10_path_assist_steer
    evaluate_sampled "$run" "$seed" low_speed_terminal_lidar10_path_assist_steer stochastic-validation \
        --stochastic --eval-seed 2000000
done
# Skewed and parallel fine-tuned 1M steps from seed 2's steering agent (Table 4.13's fine-tuned column), with the
# steering assist and the brake penalty in their own lots, the recipe's PPO settings.
for layout in skewed parallel; do
    toolkit parking --layout "$layout" "${common[@]}" --config "$out/low_speed_terminal_lidar10_path_assist_penalty_steer.json" \
        --ppo "$out/ppo_anneal_lr_ent02_std1.json" --timesteps 1000000 --resume \
        --from-model "$ft-path-assist-steer-penalty-ent02-std1-6M-dense-anneal-seed2/seed2/model.zip" \
        --out "$out/$layout-finetuned-egoframe-64x64-10kmh-terminal-lidar10-path-assist-steer-std1-6M-dense-anneal-seed2"
done
toolkit report parking
