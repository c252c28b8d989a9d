#!/usr/bin/env bash
# tools/gpu_check.sh [wgpu|cuda]: the GPU path checked against Flex, printed as one table
# (issue 26). Default backend: wgpu.
#
# 0. Builds `dyad` with `--features <backend>` into target-<backend>/ (its own target folder:
#    the CPU build in target/ is left alone; the first build is a second full Burn build,
#    about 25 min on 2 idle cores), unless DYAD_BIN=<binary> names a prebuilt one (e.g. a
#    `cargo build --release --features cuda` made on a machine that can reach crates.io and
#    copied to the GPU machine, which then needs no Rust toolchain). The same binary runs
#    both sides (`--backend flex` and `--backend <gpu>`), so only the device differs.
#    Then the device check: a tiny bench on the GPU backend (a missing driver ends here, in
#    one line), and for wgpu on Linux the same with the Vulkan loader pointed at no driver,
#    which must exit 1 with one line on stderr.
# 1. Trains experiments/tiny.toml for 30 steps (dropout off: Flex draws its masks with dyad's
#    kernel, a GPU with Burn's) on Flex and on the GPU from the same seed (the initial weights
#    are drawn on Flex for every backend, the noise, steps and masks on the CPU), and compares
#    the per-step motion and trajectory losses; then the same with train.precision = f16 and
#    bf16 (mixed precision, f32 master weights) against Flex at the same precision.
# 2. Exports the Flex f32 run and generates the same 20 s two-person clip (seed 0) from that
#    bundle on both backends; compares the frames (6D rotations, root positions in metres).
# 3. `dyad bench` at paper size on the GPU: full and cached windows (denoiser and the whole
#    two-person step, and the device memory Burn's pool holds); `dyad bench --train` at batch
#    64/256/1024 (paper size; the tiny size at 64/256 on lavapipe) when `dyad bench --help`
#    lists `--train`.
# Prints the table (also <dir>/report.md, the numbers in <dir>/report.json); exits non-zero
# when a comparison is outside its tolerance (tools/gpu_check_report.py says why each
# tolerance is what it is).
#
# Wall time, excluding the build: lavapipe (Mesa's software Vulkan, `mesa-vulkan-drivers`,
# LLVM 15) on 2 CPU cores shared with other jobs (2026-12-21, bench windows 1): training
# 743 s (f32) + 1112 s (f16) + bf16 refused, generation 127 s, bench full 924 s + cached
# 424 s, bench --train at the tiny size 670 s (batch 64) + 1735 s (batch 256): about 1.6 h.
# (A paper-size --train step at batch 64 did not finish in 26 minutes there.) The build into
# target-wgpu took 47 min beside trainings (about 25 min on 2 idle cores). On a real GPU expect
# the bench to dominate (10 windows per row).
#
# Environment:
#   DYAD_BIN=<path>            use this binary instead of building
#   GPU_CHECK_DIR=<dir>        work folder (default out/gpu-check-<backend>; replaced)
#   GPU_CHECK_PROFILE=release  build profile (default dev: the repository's one profile,
#                              dependencies at -O3; release is a third Burn build)
#   GPU_CHECK_WINDOWS=N        timed bench windows (default 10; 1 on lavapipe)
#   GPU_CHECK_TRAIN_BATCHES    bench --train batches (default "64 256 1024"; "64 256" on lavapipe)
#   GPU_CHECK_TRAIN_SIZE       bench --train model size (default paper; tiny on lavapipe, where
#                              one paper-size step at batch 64 is about 3x720 GFLOP at its
#                              1 GFLOP/s: over half an hour per step)
#   CUBECL_AUTOTUNE_LEVEL      passed through (set to "minimal" when unset: shorter first runs)
set -euo pipefail
cd "$(dirname "$0")/.."
root=$(pwd)
gpu=${1:-wgpu}
case "$gpu" in
  wgpu | cuda) ;;
  *) echo "usage: tools/gpu_check.sh [wgpu|cuda]" >&2; exit 2 ;;
esac
command -v python3 >/dev/null || { echo "error: python3 is needed for the comparison (apt-get install python3)" >&2; exit 1; }
export CUBECL_AUTOTUNE_LEVEL=${CUBECL_AUTOTUNE_LEVEL:-minimal}
export XDG_RUNTIME_DIR=${XDG_RUNTIME_DIR:-/tmp/xdg-runtime-$(id -u)}
mkdir -p "$XDG_RUNTIME_DIR" && chmod 700 "$XDG_RUNTIME_DIR"
start=$(date +%s)

profile=${GPU_CHECK_PROFILE:-dev}
if [ -n "${DYAD_BIN:-}" ]; then
  dyad=$DYAD_BIN
else
  echo "== build: cargo build --features $gpu --target-dir target-$gpu --profile $profile"
  cargo build --features "$gpu" --target-dir "target-$gpu" --profile "$profile" --bin dyad
  dir=$profile; [ "$profile" = dev ] && dir=debug
  dyad=$root/target-$gpu/$dir/dyad
fi
[ -x "$dyad" ] || { echo "error: no dyad binary at $dyad" >&2; exit 1; }
built=$(date +%s)

work=${GPU_CHECK_DIR:-$root/out/gpu-check-$gpu}
rm -rf "$work"
mkdir -p "$work"
log=$work/log.txt
echo "== work folder $work (command output in $log)"
run() { # run <command...>: output to the log; the exit status is returned
  echo "-- $*" >>"$log"
  "$@" >>"$log" 2>&1
}
# The device check first: a missing driver is one line here, not a failed table.
if ! "$dyad" bench --backend "$gpu" --size tiny --windows 1 --steps 1 --json >"$work/probe.json" 2>"$work/probe.err"; then
  cat "$work/probe.err" >&2
  exit 1
fi
adapter=$(python3 -c 'import json,sys; print(json.load(open(sys.argv[1]))["backend"])' "$work/probe.json")
echo "== device: $adapter"
# A missing driver must be one line and exit 1, not a panic or a hang: for wgpu, the Vulkan
# loader pointed at no driver (wgpu is pinned to Vulkan on Linux, crates/model/src/backend.rs).
if [ "$gpu" = wgpu ] && [ "$(uname -s)" = Linux ]; then
  rc=0
  VK_ICD_FILENAMES=/nonexistent.json timeout 120 "$dyad" bench --backend wgpu --size tiny \
    --windows 1 --steps 1 >/dev/null 2>"$work/no-driver.err" || rc=$?
  lines=$(wc -l <"$work/no-driver.err")
  echo "== no driver (VK_ICD_FILENAMES=/nonexistent.json): exit $rc, $lines line(s) on stderr"
  sed 's/^/   /' "$work/no-driver.err"
  if [ "$rc" != 1 ] || [ "$lines" != 1 ]; then
    echo "error: a missing Vulkan driver must give one line and exit 1" >&2
    exit 1
  fi
fi
windows=${GPU_CHECK_WINDOWS:-10}
batches=${GPU_CHECK_TRAIN_BATCHES:-64 256 1024}
train_size=${GPU_CHECK_TRAIN_SIZE:-paper}
case "$adapter" in
  *llvmpipe* | *lavapipe*)
    windows=${GPU_CHECK_WINDOWS:-1}
    batches=${GPU_CHECK_TRAIN_BATCHES:-64 256}
    train_size=${GPU_CHECK_TRAIN_SIZE:-tiny}
    ;;
esac

echo "== data: dyad synth + dyad prepare"
run "$dyad" synth -o "$work/synth"
run "$dyad" prepare synth "$work/synth" -o "$work/cache"

timed() { # timed <label> <command...>: stdout to $work/<label>.out, stderr to the log, and
  # the wall seconds and exit status into $work/times.tsv (a failure is a row of the table)
  local label=$1 t0 t1 rc=0
  shift
  echo "-- $*" >>"$log"
  t0=$(date +%s.%N)
  "$@" >"$work/$label.out" 2>>"$log" || rc=$?
  t1=$(date +%s.%N)
  [ "$rc" = 0 ] || tail -n 1 "$log" >"$work/$label.err"
  echo -e "$label\t$(python3 -c "print(round($t1 - $t0, 1))")\t$rc" >>"$work/times.tsv"
  return 0
}
train() { # train <backend> <precision>
  local b=$1 p=$2
  BURN_DEVICE=$b timed "train-$b-$p" "$dyad" train experiments/tiny.toml --backend "$b" \
    -o "$work/train-$b-$p" \
    --set "data.sources.0.path=\"$work/cache\"" --set "data.sources.1.path=\"$work/cache\"" \
    --set train.max_steps=30 --set train.log_every=1 --set train.validate_every=30 \
    --set train.checkpoint_every=30 --set model.transformer.dropout=0.0 \
    --set trajectory.transformer.dropout=0.0 --set "train.precision=\"$p\""
}
for p in f32 f16 bf16; do
  for b in flex "$gpu"; do
    echo "== (1) train tiny 30 steps: $b, precision $p"
    train "$b" "$p"
  done
done

echo "== (2) generate 20 s from one bundle on flex and $gpu"
run "$dyad" export "$work/train-flex-f32" -o "$work/bundle"
mapfile -t wavs < <(find "$work/synth/interact" -name '*.wav' | sort | head -2)
for b in flex "$gpu"; do
  BURN_DEVICE=$b timed "generate-$b" "$dyad" generate --backend "$b" --model "$work/bundle" \
    --a "${wavs[0]}" --b "${wavs[1]}" -o "$work/generate-$b" --seed 0 --no-preview --no-view
done

echo "== (3) bench on $gpu at paper size ($windows timed windows)"
for path in full cached; do
  flag=(); [ "$path" = cached ] && flag=(--cached)
  BURN_DEVICE=$gpu timed "bench-$path" "$dyad" bench --backend "$gpu" --size paper \
    --windows "$windows" "${flag[@]}" --json
done
if "$dyad" bench --help | grep -q -- '--train'; then
  for batch in $batches; do
    BURN_DEVICE=$gpu timed "bench-train-$batch" "$dyad" bench --backend "$gpu" \
      --size "$train_size" --train --batch "$batch" --json
  done
else
  echo "   (this dyad has no \`bench --train\`: the training rows stay empty)"
fi

end=$(date +%s)
python3 tools/gpu_check_report.py "$work" "$gpu" "$adapter" "$((built - start))" "$((end - built))"
