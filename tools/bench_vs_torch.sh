#!/usr/bin/env bash
# dyad's window timing next to the PyTorch / ONNX Runtime anchor, on the same machine, one
# after the other; prints one table with the ratios (issue 11).
#
#   tools/bench_vs_torch.sh [runs]            (default $RUNS or 10 timed runs per measurement)
#   tools/bench_vs_torch.sh --train [runs]    training steps instead: tools/bench_vs_torch_train.sh
#
# The machine's speed drifts by tens of percent over minutes (the same PyTorch window measured
# 508, 720 and 540 ms within one hour here), so one dyad block next to one anchor block is
# not a fair ratio. The script runs ROUNDS rounds (default 3), each round every size and
# thread count with dyad and the anchor back to back; a ratio is taken within a round (dyad
# next to the anchor block it ran beside) and the table shows the median over rounds, with
# the range, and the median of each cell's block medians.
#
# Environment:
#   TORCH_PY     python with torch (+ onnxruntime for the ORT column); default
#                .venv-torch/bin/python (set up as ../shared/bench/README.md says)
#   ANCHOR       the anchor script; default ../shared/bench/torch_denoiser.py
#   THREADS      thread counts to run, default "2 1"
#   SIZES        anchor sizes, default "paper camdm" (d_model 512 and 256)
#   ROUNDS       rounds of the whole set, default 3
#   PROFILE      cargo profile for dyad, default dev (reuses the test build: dependencies are
#                fully optimised there; only dyad's own glue runs at opt-level 1)
#   MATMULS      dyad's inference matmuls to run, default "default f32": the process default
#                (bf16x3 on the AMX tile unit where the CPU has it, else f32) and DYAD_MATMUL=f32
#                (Flex's f32 gemm). One table row per size, threads and matmul; the anchor is
#                always f32 (PyTorch eager, MKL).
#
# Run it on a quiet machine: PyTorch's 2-thread mode slows 3-40x when another process is
# busy, and so does Flex's. Every timed block reports the CPU share other processes used while
# it ran; the table marks blocks above 5 % and the script warns. Nothing is installed here.
set -euo pipefail
if [[ "${1:-}" == --train ]]; then
    shift
    exec "$(dirname "$0")/bench_vs_torch_train.sh" "$@"
fi

cd "$(dirname "$0")/.."
RUNS="${1:-${RUNS:-10}}"
TORCH_PY="${TORCH_PY:-.venv-torch/bin/python}"
ANCHOR="${ANCHOR:-../shared/bench/torch_denoiser.py}"
THREADS="${THREADS:-2 1}"
SIZES="${SIZES:-paper camdm}"
PROFILE="${PROFILE:-dev}"
ROUNDS="${ROUNDS:-3}"
MATMULS="${MATMULS:-default f32}"

if [[ ! -x "$TORCH_PY" ]]; then
    echo "error: no python with torch at $TORCH_PY: set TORCH_PY or follow ../shared/bench/README.md" >&2
    exit 1
fi
if [[ ! -f "$ANCHOR" ]]; then
    echo "error: anchor script $ANCHOR not found: set ANCHOR" >&2
    exit 1
fi
ONNX=""
if "$TORCH_PY" -c "import onnxruntime, onnx" 2>/dev/null; then ONNX="--onnx"; fi

echo "load before: $(cut -d' ' -f1-3 /proc/loadavg)" >&2
if awk '{ exit !($1 > 0.5) }' /proc/loadavg; then
    echo "WARNING: load average $(cut -d' ' -f1 /proc/loadavg) > 0.5: the machine is not quiet" >&2
fi
cargo build --workspace --examples --profile "$PROFILE" >&2
dir="debug"
[[ "$PROFILE" != "dev" ]] && dir="$PROFILE"
DYAD="target/$dir/examples/window_timing"

OUT="$(mktemp -d)"
trap 'rm -rf "$OUT"' EXIT
for round in $(seq 1 "$ROUNDS"); do
    for size in $SIZES; do
        for threads in $THREADS; do
            for matmul in $MATMULS; do
                echo "[round $round/$ROUNDS] [dyad, matmul $matmul] $size, $threads thread(s)" >&2
                if [[ "$matmul" == default ]]; then
                    env -u DYAD_MATMUL RAYON_NUM_THREADS="$threads" "$DYAD" "$size" "$RUNS"
                else
                    DYAD_MATMUL="$matmul" RAYON_NUM_THREADS="$threads" "$DYAD" "$size" "$RUNS"
                fi | sed "s/^{/{\"round\": $round, /" >>"$OUT/dyad.jsonl"
            done
            echo "[round $round/$ROUNDS] [anchor] $size, $threads thread(s)" >&2
            OMP_NUM_THREADS="$threads" "$TORCH_PY" "$ANCHOR" --size "$size" --threads "$threads" \
                --runs "$RUNS" --gemm $ONNX | sed "s/^{/{\"round\": $round, /" >>"$OUT/torch.jsonl"
        done
    done
done
echo "load after: $(cut -d' ' -f1-3 /proc/loadavg)" >&2

python3 - "$OUT/dyad.jsonl" "$OUT/torch.jsonl" <<'EOF'
import json, statistics, sys

dyad = [json.loads(l) for l in open(sys.argv[1]) if l.strip()]
torch = [json.loads(l) for l in open(sys.argv[2]) if l.strip()]
key = lambda r: (r["size"], str(r["threads"]))
rounds = {}
# One row per (size, threads, dyad's matmul); every row of a round shares that round's anchor.
for r in dyad:
    k = key(r) + (r.get("matmul", "f32"),)
    rounds.setdefault(k, {}).setdefault(r["round"], {})["dyad"] = r
for r in torch:
    for k in rounds:
        if k[:2] == key(r):
            rounds[k].setdefault(r["round"], {})["torch"] = r
noisy = []

def block(r, side, name):
    b = r.get(side, {}).get(name)
    if not b:
        return None
    other = b.get("other_cpu_frac")
    if other is not None and other == other and other > 0.05:
        noisy.append(f"round {r[side]['round']} {r[side]['size']} {r[side]['threads']}t "
                     f"{side} {name} (other processes: {other:.0%} of the CPU)")
    return b

def med(xs):
    xs = [x for x in xs if x is not None]
    return statistics.median(xs) if xs else None

def cell(blocks):
    ms = med([b["median_ms"] for b in blocks if b])
    gf = med([b["gflops"] for b in blocks if b])
    return f"{ms:.0f} ms / {gf:.0f}" if ms else "-"

def ratio(values):
    values = [v for v in values if v is not None]
    if not values:
        return "-"
    m = statistics.median(values)
    return f"{m:.2f}x ({min(values):.2f}-{max(values):.2f})" if len(values) > 1 else f"{m:.2f}x"

print("| size | threads | dyad matmul | PyTorch eager | ONNX Runtime | dyad full | dyad cached | full / torch | cached / torch | cached % of ceiling | cached % of dyad matmul | dyad matmul GFLOP/s | torch matmul (ceiling) |")
print("|---|---|---|---|---|---|---|---|---|---|---|---|---|")
for k in sorted(rounds, key=lambda k: (k[0] != "paper", k[0], -int(k[1]), k[2] == "f32")):
    rs = list(rounds[k].values())
    torch_w = [block(r, "torch", "torch_window") for r in rs]
    ort_w = [block(r, "torch", "ort_window") for r in rs]
    full = [block(r, "dyad", "window") for r in rs]
    cached = [block(r, "dyad", "window_cached") for r in rs]
    over = lambda a, b: a["median_ms"] / b["median_ms"] if a and b else None
    peaks = [r.get("torch", {}).get("gemm_peak_gflops") for r in rs]
    share = med([c["gflops"] / p if c and p else None for c, p in zip(cached, peaks)])
    peak = med(peaks)
    # dyad's own 2048^2 matmul on the kernel its window runs on (the AMX one for bf16x3).
    mm = lambda d: (d.get("matmul_2048_packed") or d.get("matmul_2048") or {}).get("gflops")
    own = [mm(r.get("dyad", {})) for r in rs]
    dyad_mm = med(own)
    own_share = med([c["gflops"] / p if c and p else None for c, p in zip(cached, own)])
    print(f"| {k[0]} | {k[1]} | {k[2]} | {cell(torch_w)} | {cell(ort_w)} | {cell(full)} | {cell(cached)} "
          f"| {ratio([over(f, t) for f, t in zip(full, torch_w)])} "
          f"| {ratio([over(c, t) for c, t in zip(cached, torch_w)])} "
          f"| {f'{share:.0%}' if share else '-'} | {f'{own_share:.0%}' if own_share else '-'} "
          f"| {f'{dyad_mm:.0f}' if dyad_mm else '-'} "
          f"| {f'{peak:.0f}' if peak else '-'} |")
n = max(len(v) for v in rounds.values())
print()
print(f"Cells: the median over {n} round(s) of each block's median ms per two-person window (8 steps,")
print("guidance) / GFLOP/s on the work done; the cached window does about a third of the full")
print("window's FLOPs. Ratios: dyad time over the PyTorch eager time of the same round (< 1: dyad")
print("faster), median over rounds (range); goals: full <= 1.11x, cached <= 0.33x. matmul: 2048^2")
print("fp32 GFLOP/s (torch: best of 2048/4096, the machine's ceiling); cached % of ceiling: the")
print("cached window's GFLOP/s on the work it does over that round's ceiling (goal >= 70 %); of")
print("dyad matmul: the same over dyad's own 2048^2 matmul in that round, on the kernel its window")
print("runs on (Flex's gemm for f32, the AMX kernel for bf16x3). dyad matmul f32: Flex's gemm;")
print("bf16x3-amx: three bf16 products on the AMX tile unit (about 16 mantissa bits, within 5e-6 of")
print("an f64 product's term scale; crates/kernels/src/matmul/), dyad's default where the CPU has")
print("AMX. The anchor is f32 (MKL) in every row.")
if noisy:
    print()
    print("WARNING: the machine was not quiet; these blocks are contaminated:")
    for n in noisy:
        print(f"  - {n}")
    print("Rerun when nothing else is running.")
EOF
