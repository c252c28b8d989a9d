#!/usr/bin/env bash
# The synthetic benchmark behind experiments/tables/synth_*.toml (the recipe: experiments/synth/bench.toml,
# docs/training.md): makes the synthetic set,
# trains every config of experiments/synth/ for the given training seeds, and evaluates each
# run as the paper does (Tables 3-5: two-person task, with the counterfactual probes for the
# auto-regressive models; Table 4: the interaction task with and
# without audio, for full and speech_null; Table 2: the single-person task on the BEAT-layout
# clips; "w/o blending": the Full runs evaluated with alpha = 1). Everything is
# resumable: a finished run or evaluation is skipped, an interrupted one continues.
#
#   tools/synth_benchmark.sh [config...]
#     (default: full cached wo_ref_mot wo_traj wo_sct lda_single lda_dual speech_null rest_start)
#
# Environment:
#   SEEDS    training seeds, default "0 1 2 3 4" (issue 24: five, for paired comparisons)
#   R        generation seeds per evaluation, default 3
#   JOBS     runs trained at once, default 2
#   DYAD     the dyad binary, default target/debug/dyad (built by `cargo build`)
# Outputs: out/bench/{synth,cache}, runs/synth/<config>/seed-<s>/ (run folders) and
# runs/eval/synth/<config>/seed-<s>/<task>/results.json; then
#   dyad table experiments/tables/synth_table5.toml  (and synth_table2, synth_table4, synth_cached)
set -euo pipefail
cd "$(dirname "$0")/.."
SEEDS="${SEEDS:-0 1 2 3 4}"
R="${R:-3}"
JOBS="${JOBS:-2}"
DYAD="${DYAD:-target/debug/dyad}"
CONFIGS=("$@")
[[ ${#CONFIGS[@]} -eq 0 ]] && CONFIGS=(full cached wo_ref_mot wo_traj wo_sct lda_single lda_dual speech_null rest_start)
[[ -x "$DYAD" ]] || cargo build
if [[ ! -f out/bench/cache/manifest.csv ]]; then
    "$DYAD" synth -o out/bench/synth --pairs 10 --seconds 30 --beat-clips 6
    "$DYAD" prepare synth out/bench/synth -o out/bench/cache
fi

one() {
    local config="$1" seed="$2"
    local run="runs/synth/$config/seed-$seed" ev="runs/eval/synth/$config/seed-$seed"
    local log="runs/synth/$config/seed-$seed.log"
    mkdir -p "runs/synth/$config"
    # A finished run resumes at its last step and stops at once.
    "$DYAD" train "experiments/synth/$config.toml" --set "experiment.seed=$seed" \
        -o "$run" --auto-resume >>"$log" 2>&1
    # The counterfactual probes (docs/metrics.md) for every auto-regressive model; the LDA
    # baselines generate whole sequences and take neither a given partner nor an activity.
    local probes=(--probes)
    [[ "$config" == lda_* ]] && probes=()
    "$DYAD" eval --model "$run" --data out/bench/cache -R "$R" --no-view "${probes[@]}" \
        -o "$ev/two_person" >>"$log" 2>&1
    if [[ "$config" == full ]]; then
        "$DYAD" eval --model "$run" --data out/bench/cache -R "$R" --no-view --alpha 1 \
            -o "$ev/wo_blending" >>"$log" 2>&1
        "$DYAD" eval --model "$run" --data out/bench/cache -R "$R" --no-view --task single \
            -o "$ev/single" >>"$log" 2>&1
    fi
    # Table 4: the partner's ground truth given, with and without audio (speech_null has the
    # trained null tokens; full's "without audio" is silence).
    if [[ "$config" == full || "$config" == speech_null ]]; then
        "$DYAD" eval --model "$run" --data out/bench/cache -R "$R" --no-view --task interaction \
            -o "$ev/interaction_audio" >>"$log" 2>&1
        "$DYAD" eval --model "$run" --data out/bench/cache -R "$R" --no-view --task interaction \
            --no-audio -o "$ev/interaction_no_audio" >>"$log" 2>&1
    fi
    echo "done $config seed $seed ($(date +%H:%M:%S))"
}
export -f one
export DYAD R
# Seed-major order: every config's first seed before any second seed.
for seed in $SEEDS; do
    for config in "${CONFIGS[@]}"; do
        echo "$config $seed"
    done
done | xargs -P "$JOBS" -L 1 bash -c 'one "$0" "$1"'
