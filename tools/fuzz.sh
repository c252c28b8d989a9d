#!/usr/bin/env bash
# Runs every fuzz target (or those named) with DYAD_FUZZ_CASES inputs each (default 1,000,000),
# one target at a time, and prints each target's figures: inputs, inputs/s, share Ok, error
# kinds hit, panics, hangs, largest single allocation. `cargo test` runs the same targets with a
# small count; this is the long run for outside CI.
#
#   tools/fuzz.sh                      # all targets, 1,000,000 inputs each
#   DYAD_FUZZ_CASES=100000 tools/fuzz.sh bvh wav
#   DYAD_FUZZ_SECONDS=1200 DYAD_FUZZ_PROGRESS=20000 tools/fuzz.sh bundle   # at most 20 min
#
# Any panic fails the target (its input is saved under target/tmp/fuzz-crashes/; copy it to
# crates/<crate>/tests/fuzz_cases/<target>/ as a regression case once fixed); a hang or a huge
# allocation aborts it, saving the input the same way.
set -euo pipefail
cd "$(dirname "$0")/.."
export DYAD_FUZZ_CASES="${DYAD_FUZZ_CASES:-1000000}"
# target  test binary (crate tests/ file)
targets=(
  "bvh fuzz_parsers"
  "wav fuzz_parsers"
  "tokens_npy fuzz_parsers"
  "codebook fuzz_parsers"
  "joint_map fuzz_parsers"
  "synth_config fuzz_synth"
  "prepare_config fuzz_parsers"
  "cache_header fuzz_parsers"
  "cache_clip fuzz_parsers"
  "experiment_config fuzz_configs"
  "sweep_file fuzz_sweep"
  "bundle fuzz_bundle"
)
wanted=("$@")
cargo test --workspace --no-run --test fuzz_parsers --test fuzz_synth --test fuzz_configs --test fuzz_sweep --test fuzz_bundle >/dev/null
status=0
for t in "${targets[@]}"; do
  read -r name binary <<<"$t"
  if ((${#wanted[@]})) && [[ ! " ${wanted[*]} " == *" $name "* ]]; then
    continue
  fi
  echo "== $name ($DYAD_FUZZ_CASES inputs)"
  if ! DYAD_FUZZ_TARGET="$name" cargo test --workspace --test "$binary" "fuzz_$name" -- --nocapture 2>&1 |
    grep -E "^(fuzz $name| +[0-9]+ )|panicked|HANG|allocation of"; then
    status=1
  fi
  report="target/tmp/fuzz-report/$name.json"
  [[ -f $report ]] && cat "$report"
done
exit $status
